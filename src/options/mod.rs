//! Render options: everything about one render other than the scene
//! content, and the values both backends derive from them.
//!
//! A scene's `[render]` table deserialises into [`RenderOptions`], the CLI
//! overrides it flag by flag, the viewer saves it; [`RenderOptions::validate`]
//! checks it before any render. The GPU parameter block (`params`) is built
//! from these options and knows nothing the CPU side does not.

use crate::blend::Blend;
use crate::brick::Brick;
use crate::clip::Clip;
use crate::params::layout;
use crate::transfer::Transfer;

/// The ray-casting method.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// R(SC): reconstruct value and gradient, then classify and shade, per sample.
    Rsc,
    /// (SC)R: trilinear interpolation of voxel tau and sigma computed in advance.
    Scr,
    /// The pre-attributed adaptive method (attribute pass + Eq. 12 sampling).
    Adaptive,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Rsc => "rsc",
            Method::Scr => "scr",
            Method::Adaptive => "adaptive",
        }
    }
    pub fn id(self) -> u32 {
        match self {
            Method::Rsc => layout::METHOD_RSC,
            Method::Scr => layout::METHOD_SCR,
            Method::Adaptive => layout::METHOD_ADAPTIVE,
        }
    }
}

/// Storage format of the voxel intensity and opacity textures.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum TexFormat {
    /// 8-bit unsigned normalised (the paper's Table 1: 1 byte each).
    R8,
    /// 16-bit unsigned normalised.
    R16,
    /// 32-bit float.
    R32f,
}

impl TexFormat {
    pub fn bytes(self) -> u32 {
        match self {
            TexFormat::R8 => 1,
            TexFormat::R16 => 2,
            TexFormat::R32f => 4,
        }
    }
    /// Quantisation levels of the format over [0, 1] (2^24 for f32, whose
    /// relative rounding is 2^-24).
    pub fn levels(self) -> f64 {
        match self {
            TexFormat::R8 => 255.0,
            TexFormat::R16 => 65535.0,
            TexFormat::R32f => 16_777_216.0,
        }
    }

    /// Round-trip a value in [0, 1] through the format, as the GPU stores it.
    pub fn quantize(self, v: f64) -> f64 {
        let v = v.clamp(0.0, 1.0);
        match self {
            TexFormat::R8 => (v * 255.0).round() / 255.0,
            TexFormat::R16 => (v * 65535.0).round() / 65535.0,
            TexFormat::R32f => v as f32 as f64,
        }
    }
}

/// Expands `fields.rs` into [`RenderOptions`], its `Default`, and the GPU
/// block's `options` group ([`OptionParams`], [`RenderOptions::gpu`]).
macro_rules! render_options {
    ($(
        $(#[$meta:meta])*
        pub $field:ident : $ty:ty = $default:expr $(=> $glsl:ident)?
    ),* $(,)?) => {
        /// Everything about one render other than the scene content. This
        /// is the one definition of every render option (`fields.rs`): a
        /// scene's `[render]` table deserialises into it (missing keys take
        /// [`Default`], unknown keys are refused), the viewer's saved views
        /// serialise it, the CLI overrides it field by field
        /// (`cli::RenderArgs::apply`), and [`RenderOptions::validate`]
        /// checks it before any render.
        #[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct RenderOptions {
            $(
                $(#[$meta])*
                pub $field: $ty,
            )*
        }

        impl Default for RenderOptions {
            fn default() -> Self {
                RenderOptions {
                    $($field: $default,)*
                }
            }
        }

        /// The options the shaders read, by the same names: the `options`
        /// group of the GPU block (`params::Params`), padded to whole
        /// 16-byte slots.
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct OptionParams {
            $($(
                pub $field: option_type!($glsl),
            )?)*
            pub _pad: [u32; OPTION_PADS],
        }

        /// Scalars padding [`OptionParams`] to a multiple of four.
        const OPTION_PADS: usize =
            (4 - <[&str]>::len(&[$($(stringify!($glsl),)?)*]) % 4) % 4;

        impl OptionParams {
            /// Every member but the padding, for `params::members`:
            /// (name, GLSL type, offset).
            pub fn members() -> Vec<(&'static str, &'static str, u32)> {
                vec![$($(
                    (
                        stringify!($field),
                        stringify!($glsl),
                        std::mem::offset_of!(OptionParams, $field) as u32,
                    ),
                )?)*]
            }
        }

        impl RenderOptions {
            /// The options the shaders read, as they read them.
            pub fn gpu(&self) -> OptionParams {
                OptionParams {
                    $($(
                        $field: ToGpu::<option_type!($glsl)>::to_gpu(&self.$field),
                    )?)*
                    _pad: [0; OPTION_PADS],
                }
            }
        }
    };
}

/// The Rust type of an option's GPU member: a 4-byte scalar (the group's
/// padding counts scalars, so vectors are not accepted here).
macro_rules! option_type {
    (float) => {
        f32
    };
    (uint) => {
        u32
    };
}

/// How an option's value reaches the GPU.
pub trait ToGpu<T> {
    fn to_gpu(&self) -> T;
}

impl ToGpu<f32> for f64 {
    fn to_gpu(&self) -> f32 {
        *self as f32
    }
}

impl ToGpu<u32> for u32 {
    fn to_gpu(&self) -> u32 {
        *self
    }
}

impl ToGpu<u32> for bool {
    fn to_gpu(&self) -> u32 {
        u32::from(*self)
    }
}

/// `None` is 0 (a budget of 0 means "not this mode" to the shaders).
impl ToGpu<f32> for Option<f64> {
    fn to_gpu(&self) -> f32 {
        self.unwrap_or(0.0) as f32
    }
}

impl ToGpu<u32> for Method {
    fn to_gpu(&self) -> u32 {
        self.id()
    }
}

include!("fields.rs");

/// Default early-termination residual, gray levels: a tenth of the 8-bit
/// quantum, so a terminated ray's pixel differs from the untermintated one
/// by at most 0.1 gray level (it rounds to the same 8-bit value unless it
/// sits within 0.1 of a rounding boundary).
pub const DEFAULT_ERT_RESIDUAL: f64 = 0.1;

/// The per-pixel mode's first-pass factor (`RenderOptions::refine`) by
/// default: one pass. Refinement (`--refine 3` takes the fewest samples
/// on most measured scenes) pays on llvmpipe only where it takes far
/// fewer samples than one pass (docs/design.md, "Refinement").
pub const DEFAULT_REFINE: f64 = 1.0;
/// Largest first-pass factor accepted.
pub const MAX_REFINE: f64 = 64.0;

/// Smallest constant step accepted (the paper's finest is 0.01).
pub const MIN_STEP: f64 = 1e-3;
/// Largest image edge accepted.
pub const MAX_IMAGE_EDGE: u32 = 16384;

impl RenderOptions {
    /// `layout::ERROR_MODEL_*` of these options: which D(c) the attribute
    /// pass stores (part of the attribute cache key).
    pub fn error_model(&self) -> u32 {
        if self.pixel_error.is_some() {
            layout::ERROR_MODEL_PIXEL
        } else {
            layout::ERROR_MODEL_PAPER
        }
    }

    /// The fixed early-termination residual a render uses (gray levels; 0:
    /// none). The per-pixel mode has none: it stops on the budget a ray has
    /// left (`ert_on_budget`).
    pub fn ert_residual_used(&self) -> f64 {
        // A part of a bricked render cannot know the opacity in front of it.
        if self.brick.is_some() || self.pixel_error.is_some() {
            return 0.0;
        }
        // A projection's every sample can change it: no termination.
        if self.blend.projects() {
            return 0.0;
        }
        self.ert_residual
    }

    /// Whether the per-pixel mode stops a ray early: once what could still
    /// reach its pixel, T times the largest emission, is at most the budget
    /// it has left, which that residual then spends. Off with `--no-ert`
    /// and in the parts of a bricked render.
    pub fn ert_on_budget(&self) -> bool {
        self.pixel_error.is_some()
            && self.brick.is_none()
            && self.ert_residual > 0.0
            && !self.blend.projects()
    }

    /// The per-pixel mode's cap on its termination's residual (gray
    /// levels): `pixel_ert_cap`, else the budget (which a ray's budget left
    /// never exceeds); 0 where it does not stop early.
    pub fn pixel_ert_cap_used(&self) -> f64 {
        match self.pixel_error {
            Some(e) if self.ert_on_budget() => self.pixel_ert_cap.unwrap_or(e).min(e),
            _ => 0.0,
        }
    }

    /// Whether a render is refined: the per-pixel mode with `refine` > 1,
    /// not a brick part.
    pub fn refines(&self) -> bool {
        self.pixel_error.is_some()
            && self.refine > 1.0
            && self.brick.is_none()
            && self.method == Method::Adaptive
            && !self.blend.projects()
    }

    /// Whether the caster makes the a posteriori estimate: asked for, or
    /// for refinement, in a whole per-pixel render.
    pub fn estimates(&self) -> bool {
        self.pixel_error.is_some() && (self.estimate || self.refines()) && !self.blend.projects()
    }

    /// A refinement round's options for a pixel rendered with quadrature
    /// budget `budget`: its early termination still leaves at most the
    /// render's budget (or the cap asked for, if lower), so at `budget` =
    /// the render's budget these derive what the render's own options do.
    pub fn at_budget(&self, budget: f64) -> RenderOptions {
        let e = self.pixel_error.unwrap_or(budget);
        RenderOptions {
            pixel_error: Some(budget),
            pixel_ert_cap: Some(self.pixel_ert_cap.unwrap_or(e).min(e)),
            ..self.clone()
        }
    }

    /// These options with the `[render]` keys of `keys` (an object, keys
    /// and values as a scene file's `[render]` table gives them) put in
    /// their place, validated: the Python package's keyword arguments.
    /// What no table holds (the clip, a brick, the bench's cap) is kept.
    pub fn with_keys(&self, keys: serde_json::Value) -> Result<RenderOptions, String> {
        let serde_json::Value::Object(keys) = keys else {
            return Err("render options must be a table of keys".into());
        };
        let mut all = match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => return Err("internal: render options do not serialise as a table".into()),
        };
        let blend_alone = keys.contains_key("blend") && !keys.contains_key("method");
        all.extend(keys);
        let mut o: RenderOptions = crate::tree::from_tree(serde_json::Value::Object(all))?;
        if blend_alone {
            o.project_by_default();
        }
        o.clip = self.clip.clone();
        o.brick = self.brick;
        o.pixel_ert_cap = self.pixel_ert_cap;
        o.validate()?;
        Ok(o)
    }

    /// A projection asked for (`blend`) without a method, over options
    /// whose method is the adaptive one without a pixel budget (a scene
    /// made for compositing, as the shipped ones are): R(SC) at the
    /// constant step, since the adaptive method projects only under a
    /// pixel budget. The CLI's `--blend` and the Python package's `blend=`
    /// without a method apply it; an explicit method is never changed.
    pub fn project_by_default(&mut self) {
        if self.blend.projects() && self.method == Method::Adaptive && self.pixel_error.is_none() {
            self.method = Method::Rsc;
        }
    }

    /// The values both backends derive from these options and the
    /// transfer function, computed here once (the GPU block carries them,
    /// the CPU casters read them).
    pub fn derived(&self, tf: &Transfer) -> Derived {
        let ert_residual = self.ert_residual_used();
        Derived {
            ert_residual,
            estimate: self.estimates(),
            pixel_ert_cap: self.pixel_ert_cap_used(),
            ert_transmittance: crate::composite::ert_transmittance(ert_residual, tf.shade_max()),
            scr_quantum: (tf.tau_max() + tf.shade_max() * tf.sigma_max())
                / (2.0 * self.tau_sigma_format.levels()),
        }
    }

    /// Checks every option; the message names the bad one and its value.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.step.is_finite() && self.step >= MIN_STEP) {
            return Err(format!(
                "step must be a number >= {MIN_STEP} voxel, got {}",
                self.step
            ));
        }
        if !(self.eb.is_finite() && self.eb >= 0.0) {
            return Err(format!(
                "error bound E_b must be a finite number >= 0, got {}",
                self.eb
            ));
        }
        if !(1..=layout::MAX_RRL_BITS).contains(&self.bits) {
            return Err(format!(
                "RRL bits must be in 1..={}, got {}",
                layout::MAX_RRL_BITS,
                self.bits
            ));
        }
        if self.width == 0
            || self.height == 0
            || self.width > MAX_IMAGE_EDGE
            || self.height > MAX_IMAGE_EDGE
        {
            return Err(format!(
                "image size must be 1..={MAX_IMAGE_EDGE} per side, got {}x{}",
                self.width, self.height
            ));
        }
        if self.blend.projects() && self.method == Method::Adaptive && self.pixel_error.is_none() {
            return Err(format!(
                "blend = \"{}\" with the adaptive method needs a pixel error budget \
                 (--pixel-error E): the paper's E_b bounds compositing, not a projection \
                 (or use method rsc or scr at a constant step)",
                self.blend.name()
            ));
        }
        if let Some(e) = self.pixel_error {
            if !(e.is_finite() && e > 0.0) {
                return Err(format!(
                    "the pixel error budget must be a finite number of gray levels > 0, got {e}"
                ));
            }
            if self.method != Method::Adaptive {
                return Err(format!(
                    "a pixel error budget needs the adaptive method (got {}): constant-step \
                     methods have no error control",
                    self.method.name()
                ));
            }
        }
        if !(self.refine.is_finite() && (1.0..=MAX_REFINE).contains(&self.refine)) {
            return Err(format!(
                "the refinement factor must be a number in 1..={MAX_REFINE}, got {}",
                self.refine
            ));
        }
        if let Some(c) = self.pixel_ert_cap {
            if !(c.is_finite() && c > 0.0) {
                return Err(format!(
                    "the per-pixel termination cap must be a finite number > 0, got {c}"
                ));
            }
        }
        if !(self.ert_residual.is_finite() && self.ert_residual >= 0.0) {
            return Err(format!(
                "the early-termination residual must be a finite number of gray levels >= 0, got {}",
                self.ert_residual
            ));
        }
        self.clip.validate()?;
        if self.brick.is_some() && self.pixel_error.is_some() {
            return Err(
                "the per-pixel mode cannot render a brick part: its budget follows the \
                 transmittance in front of each segment, which a part does not know"
                    .into(),
            );
        }
        if !(self.rmf_tolerance.is_finite() && self.rmf_tolerance >= 0.0) {
            return Err(format!(
                "RMF tolerance must be a finite number >= 0, got {}",
                self.rmf_tolerance
            ));
        }
        Ok(())
    }
}

/// What a render derives from its options and transfer function
/// ([`RenderOptions::derived`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derived {
    /// The fixed early-termination residual (gray levels; 0: none; 0 in the
    /// per-pixel mode, which stops on the budget a ray has left).
    pub ert_residual: f64,
    /// Per-pixel mode: the most its termination may leave (gray levels; 0:
    /// it does not stop early).
    pub pixel_ert_cap: f64,
    /// Whether the caster makes the a posteriori estimate
    /// (`RenderOptions::estimates`).
    pub estimate: bool,
    /// The transmittance at or below which a ray stops for the fixed
    /// residual (`ert_transmittance`).
    pub ert_transmittance: f64,
    /// Error bound per unit length of an (SC)R sample from the tau/sigma
    /// texture quantisation: (largest tau + largest emission x largest
    /// sigma) / (2 levels of the texture format).
    pub scr_quantum: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::{IsoSurface, Light, Shading};
    use glam::DVec3;

    /// One surface of opacity 0.5 under Phong constants summing to 1 with
    /// one light of intensity 1: sigma_max = 0.5, the largest emission
    /// 255 (ambient + I (diffuse + specular)) = 255, tau_max = 127.5.
    fn transfer() -> Transfer {
        Transfer {
            surfaces: vec![IsoSurface {
                value: 100.5,
                opacity: 0.5,
                thickness: 1.0,
            }],
            shading: Shading {
                ambient: 0.2,
                diffuse: 0.5,
                specular: 0.3,
                shininess: 20.0,
                view: DVec3::Z,
                lights: vec![Light {
                    direction: DVec3::Z,
                    intensity: 1.0,
                }],
            },
            table: None,
        }
    }

    /// The derived values by hand, for the transfer above: the (SC)R
    /// quantum is (127.5 + 255 x 0.5) / (2 levels) = 255 / (2 levels); the
    /// stop transmittance is the residual over the largest emission; the
    /// per-pixel mode has no fixed residual and stops on its budget, capped.
    #[test]
    fn derived_values_by_hand() {
        let tf = transfer();
        let d = RenderOptions::default().derived(&tf);
        assert_eq!(d.ert_residual, 0.1);
        assert_eq!(d.pixel_ert_cap, 0.0);
        assert!((d.ert_transmittance - 0.1 / 255.0).abs() < 1e-18);
        assert!((d.scr_quantum - 0.5).abs() < 1e-15);
        let r16 = RenderOptions {
            tau_sigma_format: TexFormat::R16,
            ..RenderOptions::default()
        };
        assert!((r16.derived(&tf).scr_quantum - 255.0 / 131070.0).abs() < 1e-15);
        let pixel = RenderOptions {
            method: Method::Adaptive,
            pixel_error: Some(2.0),
            ..RenderOptions::default()
        };
        let d = pixel.derived(&tf);
        assert_eq!(
            (d.ert_residual, d.pixel_ert_cap, d.ert_transmittance),
            (0.0, 2.0, 0.0)
        );
        let capped = RenderOptions {
            pixel_ert_cap: Some(0.5),
            ..pixel.clone()
        };
        assert_eq!(capped.derived(&tf).pixel_ert_cap, 0.5);
        let no_ert = RenderOptions {
            ert_residual: 0.0,
            ..pixel
        };
        assert_eq!(
            no_ert.derived(&tf).pixel_ert_cap,
            0.0,
            "--no-ert: never stops early"
        );
    }
}
