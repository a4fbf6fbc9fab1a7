//! Render settings and the one GPU parameter block.
//!
//! `Params` is the only uniform block of every shader (`shaders/include/params.glsl`
//! declares the same members in the same order). It is `#[repr(C)]` and built
//! only from 16-byte vectors so its std140 layout equals its Rust layout; the
//! test `tests/shaders.rs` reads every member offset out of the compiled SPIR-V
//! with naga and compares it with `offset_of!` here, so the two cannot drift.

use glam::DVec3;

use crate::brick::Brick;
use crate::camera::{Camera, Projection};
use crate::clip::Clip;
use crate::grid::Grid;
use crate::transfer::Transfer;

#[path = "layout.rs"]
pub mod layout;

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

/// Everything about one render other than the scene content. This is the
/// one definition of every render option: a scene's `[render]` table
/// deserialises into it (missing keys take [`Default`], unknown keys are
/// refused), the viewer's saved views serialise it, the CLI overrides it
/// field by field (`cli::RenderArgs::apply`), and [`RenderOptions::validate`]
/// checks it before any render.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderOptions {
    pub method: Method,
    /// Constant step of R(SC) and (SC)R, in ray-length units (voxels).
    pub step: f64,
    /// The paper's error bound E_b of the adaptive method (gray levels):
    /// the bound Eq. 6 gives on the midpoint-rule error of one voxel
    /// segment's integral counted from full transmittance (Eqs. 9-12). It
    /// does not bound a pixel; [`pixel_error`](Self::pixel_error) does.
    pub eb: f64,
    /// RRL bits n of the adaptive method, 1..7 (the paper's mode).
    pub bits: u32,
    /// The per-pixel mode of the adaptive method: every pixel's intensity
    /// within this many gray levels of the exact integral of the same model
    /// (reconstruction, classification, shading), to the accuracy of the
    /// error model (docs/design.md, "Error model"). `None`: the paper's
    /// mode (`eb`, `bits`).
    pub pixel_error: Option<f64>,
    /// Early ray termination: a ray stops once what could still reach its
    /// pixel, its transmittance times the largest emission, is at most this
    /// many gray levels, which is then the termination's error bound. 0
    /// turns it off (`--no-ert`). In the per-pixel mode the residual is
    /// instead the budget the ray has left (off if this is 0).
    pub ert_residual: f64,
    /// Per-pixel mode: the most its early termination may leave (gray
    /// levels) where that is less than the budget a ray has left; `None`:
    /// the budget left. Not a scene key: `precast bench` holds it at E
    /// while it asks for k E, so that its calibration scales the
    /// quadrature's bound alone.
    #[serde(skip)]
    pub pixel_ert_cap: Option<f64>,
    pub width: u32,
    pub height: u32,
    /// Format of the voxel tau/sigma textures ((SC)R and adaptive).
    pub tau_sigma_format: TexFormat,
    /// Largest |Haar coefficient| still counted as zero for the RMF (default 0).
    pub rmf_tolerance: f64,
    /// Constant-step (SC)R at R8 tau/sigma reads a cell-gathered copy (one
    /// 16-byte texel per cell instead of 16 fetches; 16 B/voxel more GPU
    /// memory, kept with the cached attributes until they are replaced; the
    /// same image up to f32 rounding). `false` reads the plain textures
    /// (2 B/voxel). No effect at R16 / R32F or on other methods (see
    /// `cpu::scr_cells`).
    pub scr_cells: bool,
    /// What of the volume is rendered (the scene's `[clip]` table, not
    /// `[render]`'s: it is geometry, like the camera).
    #[serde(skip)]
    pub clip: Clip,
    /// Render only this slab's samples (`brick`; `render --brick i/N`).
    #[serde(skip)]
    pub brick: Option<Brick>,
    /// Cap on the device memory the GPU renderer allocates, in bytes
    /// (`--memory-budget`; default: the largest device-local heap). A
    /// volume whose render does not fit it (or `maxImageDimension3D`) is
    /// rendered in bricks (`gpu::renderer::bricked`). It applies to the
    /// device context for the render's duration and counts precast's own
    /// allocations (the allocator's blocks may hold more). Scenes may give
    /// a number of bytes or a string with a unit ("512 MiB", "2G").
    #[serde(deserialize_with = "crate::bytes::deserialize_opt")]
    pub memory_budget: Option<u64>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            method: Method::Rsc,
            step: 0.1,
            eb: 1.0,
            bits: 3,
            pixel_error: None,
            ert_residual: DEFAULT_ERT_RESIDUAL,
            pixel_ert_cap: None,
            width: 256,
            height: 256,
            tau_sigma_format: TexFormat::R8,
            rmf_tolerance: 0.0,
            scr_cells: true,
            clip: Clip::default(),
            brick: None,
            memory_budget: None,
        }
    }
}

/// Default early-termination residual, gray levels: a tenth of the 8-bit
/// quantum, so a terminated ray's pixel differs from the untermintated one
/// by at most 0.1 gray level (it rounds to the same 8-bit value unless it
/// sits within 0.1 of a rounding boundary).
pub const DEFAULT_ERT_RESIDUAL: f64 = 0.1;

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
        self.ert_residual
    }

    /// Whether the per-pixel mode stops a ray early: once what could still
    /// reach its pixel, T times the largest emission, is at most the budget
    /// it has left, which that residual then spends. Off with `--no-ert`
    /// and in the parts of a bricked render.
    pub fn ert_on_budget(&self) -> bool {
        self.pixel_error.is_some() && self.brick.is_none() && self.ert_residual > 0.0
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

/// The uniform block shared by every shader (std140; see module doc).
/// Every member is named for what it holds, in groups of 16 bytes (std140
/// packs a scalar after a 3-vector, and four scalars, into one 16-byte
/// slot); `_pad` members fill a group and are never read.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// Eye in ray-length units (world / unit).
    pub eye: [f32; 3],
    /// 0 orthographic, 1 perspective.
    pub perspective: u32,
    /// Unit forward.
    pub forward: [f32; 3],
    /// Half the view height in ray-length units (orthographic) or
    /// tan(fov / 2) (perspective).
    pub view_scale: f32,
    /// Unit right.
    pub right: [f32; 3],
    pub _pad0: u32,
    /// Unit image up.
    pub up: [f32; 3],
    pub _pad1: u32,
    /// Volume size (nx, ny, nz).
    pub dims: [u32; 3],
    /// Volume bits (8 or 16).
    pub volume_bits: u32,
    /// Index step length per axis in ray-length units.
    pub ratio: [f32; 3],
    pub _pad2: u32,
    /// Index coordinates of the volume centre.
    pub centre: [f32; 3],
    pub _pad3: u32,
    /// Image size in pixels.
    pub width: u32,
    pub height: u32,
    /// `layout::METHOD_*` of the render.
    pub method: u32,
    /// RRL bits n of the adaptive method.
    pub rrl_bits: u32,
    /// Constant step of R(SC) / (SC)R, ray-length units.
    pub step: f32,
    /// Error bound E_b of the adaptive method (gray levels).
    pub eb: f32,
    /// Voxel tau = texel * tau_scale, sigma = texel * sigma_scale (the
    /// largest tau and sigma the transfer function can give).
    pub tau_scale: f32,
    pub sigma_scale: f32,
    /// Phong constants.
    pub ambient: f32,
    pub diffuse: f32,
    pub specular: f32,
    pub shininess: f32,
    /// Fixed unit view vector for the half-vector.
    pub view: [f32; 3],
    pub _pad4: u32,
    /// Iso surfaces and lights of the transfer function. The shaders take
    /// the counts from their pipelines' specialization constants
    /// (ISO_COUNT, LIGHT_COUNT, built from the same Transfer); these are
    /// kept so a GPU capture of the block shows the shape it was rendered
    /// with.
    pub iso_count: u32,
    pub light_count: u32,
    /// Attribute pass: what it computes (`gpu::attributes::AttributeMode::code`).
    pub attribute_mode: u32,
    /// Largest |Haar coefficient| counted as zero for the RMF.
    pub rmf_tolerance: f32,
    /// `layout::ERROR_MODEL_*`: which error measure the attribute pass
    /// stores, and which subdivision rule the adaptive caster applies.
    pub error_model: u32,
    /// The largest emission tau / sigma of the transfer function
    /// (`Transfer::shade_max`): bounds what lies behind a ray's front.
    pub shade_max: f32,
    /// Per-pixel error budget in gray levels (per-pixel mode; else 0).
    pub pixel_error: f32,
    /// A ray stops once its transmittance times `shade_max` is at most
    /// this (gray levels; 0: never). In the per-pixel mode a ray stops on
    /// the budget it has left, at most this (`pixel_ert_cap_used`; 0: never).
    pub ert_residual: f32,
    /// Ray casting: pixel origin of the tile being dispatched.
    pub tile_origin: [u32; 2],
    /// Ray casting: the workgroup-to-block stride and the tile's blocks per
    /// row (`gpu::raycast::block_stride`).
    pub block_stride: u32,
    pub tile_blocks_x: u32,
    /// Slabbed passes (attribute pass, RMF support, cell gather): the first
    /// slice of the slab being dispatched.
    pub slab_first_slice: u32,
    /// Attribute pass: workgroups per row of its work-list dispatch
    /// (`gpu::attributes::list_row`).
    pub list_row: u32,
    /// Error bound per unit length of an (SC)R sample from the tau/sigma
    /// texture quantisation: (tau scale + shade_max sigma scale) / (2
    /// levels), for the error map.
    pub scr_quantum: f32,
    /// Early ray termination: a ray stops once its transmittance is at
    /// most this (`cpu::adaptive::ert_transmittance`).
    pub ert_transmittance: f32,
    /// Clipping (`clip::Bounds`): the index-space box rays integrate in
    /// (the volume box cut by the clip box), and `clip_plane_count` kept
    /// half-spaces `n . p >= c` as (n, c).
    pub clip_lo: [f32; 3],
    pub clip_plane_count: u32,
    pub clip_hi: [f32; 3],
    pub _pad6: u32,
    pub clip_planes: [[f32; 4]; layout::MAX_CLIP_PLANES as usize],
    /// Brick (`brick::Brick`): `brick_mode` (`layout::BRICK_*`; NONE for
    /// the whole render), its regions `brick_lo .. brick_hi` and its faces
    /// in index coordinates (+-INF at the volume's own faces).
    pub brick_lo: [u32; 3],
    pub brick_mode: u32,
    pub brick_hi: [u32; 3],
    pub _pad7: u32,
    pub brick_face_lo: [f32; 3],
    pub _pad8: u32,
    pub brick_face_hi: [f32; 3],
    pub _pad9: u32,
    /// The voxels `vox_lo ..= vox_hi` the voxel textures hold (texel 0 is
    /// voxel `vox_lo`): the whole volume, or a brick's voxel box in a
    /// bricked render.
    pub vox_lo: [u32; 3],
    pub _pad10: u32,
    pub vox_hi: [u32; 3],
    pub _pad11: u32,
    /// The paper's mode: the RRL of each attribute byte for the render's
    /// E_b and bits (`subdivision::rrl_table`), four bytes per word.
    pub rrl_table: [[u32; 4]; 16],
    /// Per surface (value, opacity, thickness, 0).
    pub iso: [[f32; 4]; layout::MAX_ISO as usize],
    /// Per light (direction xyz, intensity).
    pub lights: [[f32; 4]; layout::MAX_LIGHTS as usize],
    /// Per light, the half-way vector `transfer::half_vector` (xyz; w unused).
    pub halfway: [[f32; 4]; layout::MAX_LIGHTS as usize],
    /// A transfer table (`transfer::Table`), its point counts being the
    /// pipelines' specialisation constants: per point (opacity value,
    /// opacity, gradient magnitude, gradient factor) ...
    pub table_og: [[f32; 4]; layout::MAX_TABLE_POINTS as usize],
    /// ... and (value, red, green, blue).
    pub table_colour: [[f32; 4]; layout::MAX_TABLE_POINTS as usize],
    /// `Table::density`, and whether the emission is shaded (1) or 255.
    pub table_density: f32,
    pub table_shade: u32,
    pub _pad12: [u32; 2],
}

impl Default for Params {
    /// All zero (the arrays are longer than `Default` derives for).
    fn default() -> Self {
        bytemuck::Zeroable::zeroed()
    }
}

/// 256 bytes as 16 std140 `uvec4`s, byte 4 k + j in byte j of word k.
fn pack_table(t: &[u8; 256]) -> [[u32; 4]; 16] {
    let mut out = [[0u32; 4]; 16];
    for (i, &b) in t.iter().enumerate() {
        out[i / 16][(i / 4) % 4] |= u32::from(b) << (8 * (i % 4));
    }
    out
}

fn v3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn v4(v: DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

impl Params {
    /// Builds the block; `bits` is the volume's stored precision.
    pub fn new(
        grid: &Grid,
        bits: u8,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> Params {
        let unit = grid.unit();
        let b = camera.basis();
        let (kind, wscale) = match camera.projection {
            Projection::Orthographic { height } => (0, 0.5 * height / unit),
            Projection::Perspective { fov_y } => (1, (0.5 * fov_y.to_radians()).tan()),
        };
        let mut iso = [[0.0f32; 4]; layout::MAX_ISO as usize];
        for (dst, s) in iso.iter_mut().zip(&tf.surfaces) {
            *dst = [s.value as f32, s.opacity as f32, s.thickness as f32, 0.0];
        }
        let mut lights = [[0.0f32; 4]; layout::MAX_LIGHTS as usize];
        let mut halfway = [[0.0f32; 4]; layout::MAX_LIGHTS as usize];
        for ((dst, h), l) in lights.iter_mut().zip(&mut halfway).zip(&tf.shading.lights) {
            *dst = v4(l.direction, l.intensity);
            *h = v4(crate::transfer::half_vector(l, &tf.shading), 0.0);
        }
        let sh = &tf.shading;
        let bounds = opts.clip.bounds(grid);
        let mut clip_planes = [[0.0f32; 4]; layout::MAX_CLIP_PLANES as usize];
        for (dst, (n, c)) in clip_planes.iter_mut().zip(&bounds.planes) {
            *dst = v4(*n, *c);
        }
        let mut p = Params {
            eye: v3(camera.eye / unit),
            perspective: kind,
            forward: v3(b.forward),
            view_scale: wscale as f32,
            right: v3(b.right),
            up: v3(b.up),
            dims: grid.dims,
            volume_bits: bits as u32,
            ratio: v3(grid.ratio()),
            centre: v3(grid.centre()),
            width: opts.width,
            height: opts.height,
            method: opts.method.id(),
            rrl_bits: opts.bits,
            step: opts.step as f32,
            eb: opts.eb as f32,
            tau_scale: tf.tau_max() as f32,
            sigma_scale: tf.sigma_max() as f32,
            ambient: sh.ambient as f32,
            diffuse: sh.diffuse as f32,
            specular: sh.specular as f32,
            shininess: sh.shininess as f32,
            view: v3(sh.view),
            iso_count: tf.surfaces.len() as u32,
            light_count: sh.lights.len() as u32,
            rmf_tolerance: opts.rmf_tolerance as f32,
            error_model: opts.error_model(),
            shade_max: tf.shade_max() as f32,
            pixel_error: opts.pixel_error.unwrap_or(0.0) as f32,
            ert_residual: if opts.pixel_error.is_some() {
                opts.pixel_ert_cap_used() as f32
            } else {
                opts.ert_residual_used() as f32
            },
            ert_transmittance: crate::cpu::adaptive::ert_transmittance(
                opts.ert_residual_used(),
                tf.shade_max(),
            )
            .min(3.0e38) as f32,
            scr_quantum: ((tf.tau_max() + tf.shade_max() * tf.sigma_max())
                / (2.0 * opts.tau_sigma_format.levels())) as f32,
            clip_lo: v3(bounds.lo),
            clip_plane_count: bounds.planes.len() as u32,
            clip_hi: v3(bounds.hi),
            clip_planes,
            vox_hi: grid.dims.map(|n| n.saturating_sub(1)),
            rrl_table: pack_table(&crate::subdivision::rrl_table(opts.eb, opts.bits)),
            iso,
            lights,
            halfway,
            ..Params::default()
        };
        if let Some(t) = &tf.table {
            for (i, q) in t.opacity.iter().enumerate() {
                p.table_og[i][0] = q[0] as f32;
                p.table_og[i][1] = q[1] as f32;
            }
            for (i, q) in t.gradient.iter().enumerate() {
                p.table_og[i][2] = q[0] as f32;
                p.table_og[i][3] = q[1] as f32;
            }
            for (i, q) in t.colour.iter().enumerate() {
                p.table_colour[i] = q.map(|v| v as f32);
            }
            p.table_density = t.density as f32;
            p.table_shade = u32::from(t.shade);
        }
        if let Some(b) = &opts.brick {
            p.set_brick(b, layout::BRICK_PART);
        }
        p
    }

    /// Restricts the casters to brick `b`'s samples, in `mode`
    /// (`layout::BRICK_PART` or `BRICK_CARRY`).
    pub fn set_brick(&mut self, b: &Brick, mode: u32) {
        let (lo, hi) = b.faces();
        // The shaders' infinity is INF = 3e38 (grid.glsl).
        let f = |v: f64| v.clamp(-3.0e38, 3.0e38) as f32;
        self.brick_mode = mode;
        self.brick_lo = b.lo;
        self.brick_hi = b.hi;
        self.brick_face_lo = lo.map(f);
        self.brick_face_hi = hi.map(f);
    }

    /// Makes the voxel textures hold voxels `lo .. hi` (exclusive) of the
    /// volume (`brick::Brick::voxel_box`).
    pub fn set_voxel_box(&mut self, lo: [u32; 3], hi: [u32; 3]) {
        self.vox_lo = lo;
        self.vox_hi = [0, 1, 2].map(|a| hi[a] - 1);
    }
}
