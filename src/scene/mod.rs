//! Scene files (TOML): a volume source, a camera, the classification and
//! shading, and default render options. Parsing is strict: unknown keys,
//! wrong types, missing required keys and out-of-range numbers are errors
//! that name the file, the key and the problem. Paths inside a scene are
//! relative to the scene file's folder.
//!
//! See README.md ("Scene format") for the schema with examples.

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Deserialize;

use crate::camera::{Camera, Projection};
use crate::clip::Clip;
use crate::error::{Error, Result};
use crate::formats::{self, raw::RawSpec, Endian, ScalarType};
use crate::layout::MAX_LIGHTS;
use crate::params::RenderOptions;
use crate::source::{self, VolumeSource};
use crate::transfer::{IsoSurface, Light, Shading, Table, Transfer};
use crate::transfer_table::{self as tt, TransferTable};
use crate::volume::{self, Volume};

/// How a scene's volume is loaded.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadOptions {
    /// Host memory budget for the volume (overrides the scene's
    /// `[volume] host_memory_budget`; default: [`source::default_host_budget`]).
    /// A file volume beyond it is streamed brick by brick.
    pub host_memory_budget: Option<u64>,
}

/// A loaded scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The file it came from (or a label for built-in scenes).
    pub path: PathBuf,
    /// Shared with the renderers made from the scene (a GPU renderer keeps
    /// it to cut bricks from): in host memory, or streamed from its file
    /// when it is larger than the host memory budget (`source`).
    pub volume: VolumeSource,
    pub camera: Camera,
    /// The renderer's transfer function: its iso values are raw values (the
    /// scene file's physical ones through the volume's window;
    /// [`Scene::physical_value`] maps them back).
    pub transfer: Transfer,
    /// Defaults for the CLI; flags override them.
    pub render: RenderOptions,
    /// How presets map into this scene (`Scene::preset_table`).
    pub presets: PresetContext,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    volume: VolumeSpec,
    camera: CameraSpec,
    #[serde(default)]
    iso: Vec<IsoSurface>,
    #[serde(default)]
    transfer: Option<TransferSpec>,
    #[serde(default)]
    shading: Option<ShadingSpec>,
    #[serde(default)]
    light: Vec<LightSpec>,
    #[serde(default)]
    render: RenderOptions,
    #[serde(default)]
    clip: Clip,
}

#[derive(Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
enum VolumeSpec {
    /// Marschner-Lobb test function, `size`^3 samples.
    MarschnerLobb { size: u32, bits: u8 },
    /// The 3D Shepp-Logan head phantom, `size`^3 samples, with seeded noise
    /// (`volume::shepp_logan`).
    SheppLogan {
        size: u32,
        bits: u8,
        #[serde(default)]
        noise: f64,
        #[serde(default)]
        seed: u64,
    },
    /// A volume file (MetaImage, NRRD, NIfTI-1) or a DICOM series folder,
    /// optionally cropped and requantized through a value window (required
    /// for signed, float and rescaled data; see `FileVolume::to_volume`).
    File {
        path: PathBuf,
        #[serde(default)]
        crop: Option<CropSpec>,
        #[serde(default)]
        window: Option<[f64; 2]>,
        #[serde(default)]
        bits: Option<u8>,
        /// Host memory the volume may take (bytes, or a string with a unit);
        /// beyond it the file is streamed box by box (`source`).
        #[serde(default, deserialize_with = "crate::bytes::deserialize_opt")]
        host_memory_budget: Option<u64>,
    },
    /// Headerless raw file.
    Raw {
        path: PathBuf,
        dims: [u32; 3],
        #[serde(rename = "type")]
        scalar: ScalarType,
        #[serde(default = "little")]
        endian: Endian,
        #[serde(default = "unit_spacing")]
        spacing: [f64; 3],
        #[serde(default)]
        header_bytes: u64,
        #[serde(default)]
        crop: Option<CropSpec>,
        #[serde(default)]
        window: Option<[f64; 2]>,
        #[serde(default)]
        bits: Option<u8>,
        #[serde(default, deserialize_with = "crate::bytes::deserialize_opt")]
        host_memory_budget: Option<u64>,
    },
    /// Linear ramp along one axis (tests).
    Ramp {
        dims: [u32; 3],
        bits: u8,
        axis: usize,
        offset: f64,
        slope: f64,
        #[serde(default = "unit_spacing")]
        spacing: [f64; 3],
    },
    /// Constant field (tests).
    Constant {
        dims: [u32; 3],
        bits: u8,
        value: u16,
    },
}

fn little() -> Endian {
    Endian::Little
}
fn unit_spacing() -> [f64; 3] {
    [1.0; 3]
}

#[derive(Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CropSpec {
    start: [u32; 3],
    size: [u32; 3],
}

impl CropSpec {
    fn region(&self) -> formats::Region {
        formats::Region {
            start: self.start,
            size: self.size,
        }
    }
}

/// `[transfer]`: a transfer table classifying instead of `[[iso]]`, from
/// points, a ParaView JSON preset, a 3D Slicer volume property or a
/// built-in preset; values in the volume's physical units (its `window`'s).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TransferSpec {
    /// (value, opacity per unit distance).
    #[serde(default)]
    opacity: Option<Vec<[f64; 2]>>,
    /// (value, r, g, b) in [0, 1].
    #[serde(default)]
    colour: Option<Vec<[f64; 4]>>,
    /// (gradient magnitude per world unit, factor).
    #[serde(default)]
    gradient_opacity: Option<Vec<[f64; 2]>>,
    /// How `colour` interpolates: RGB (default), HSV, Lab, Diverging, Step.
    #[serde(default)]
    colour_space: Option<String>,
    /// World units of thickness the opacities are for (default: the
    /// smallest voxel spacing).
    #[serde(default)]
    unit_distance: Option<f64>,
    /// A ParaView JSON colormap preset file, and which preset in it.
    #[serde(default)]
    preset: Option<PathBuf>,
    #[serde(default)]
    name: Option<String>,
    /// A 3D Slicer volume property (.vp) file.
    #[serde(default)]
    slicer: Option<PathBuf>,
    /// A built-in preset (`transfer_table::builtin`).
    #[serde(default)]
    builtin: Option<String>,
    /// Map the preset's span of values onto `[lo, hi]` (ParaView presets
    /// are often given over [0, 1]).
    #[serde(default)]
    rescale: Option<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    projection: String,
    eye: [f64; 3],
    #[serde(default)]
    target: [f64; 3],
    up: [f64; 3],
    #[serde(default)]
    height: Option<f64>,
    #[serde(default)]
    fov: Option<f64>,
}

#[derive(Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ShadingSpec {
    ambient: f64,
    diffuse: f64,
    specular: f64,
    shininess: f64,
    view: Option<[f64; 3]>,
}

impl Default for ShadingSpec {
    fn default() -> Self {
        ShadingSpec {
            ambient: 0.15,
            diffuse: 0.65,
            specular: 0.2,
            shininess: 20.0,
            view: None,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightSpec {
    direction: [f64; 3],
    #[serde(default = "one")]
    intensity: f64,
}
fn one() -> f64 {
    1.0
}

impl Scene {
    /// Loads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        Scene::load_with(path, &LoadOptions::default())
    }

    /// [`Scene::load`] with `opts`.
    pub fn load_with(path: &Path, opts: &LoadOptions) -> Result<Scene> {
        let text = std::fs::read(path).map_err(|e| Error::Io {
            path: path.to_path_buf(),
            cause: e,
        })?;
        let text = String::from_utf8(text).map_err(|e| Error::Scene {
            path: path.to_path_buf(),
            msg: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Scene::parse_with(&text, path, base, opts)
    }

    /// Parses scene text; `label` names it in errors and `base` resolves
    /// relative paths.
    pub fn parse(text: &str, label: &Path, base: &Path) -> Result<Scene> {
        Scene::parse_with(text, label, base, &LoadOptions::default())
    }

    /// [`Scene::parse`] with `opts`.
    pub fn parse_with(text: &str, label: &Path, base: &Path, opts: &LoadOptions) -> Result<Scene> {
        let err = |msg: String| Error::Scene {
            path: label.to_path_buf(),
            msg,
        };
        let file: SceneFile =
            toml::from_str(text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        let (volume, values) = load_volume(file.volume.clone(), base, opts)?;

        let camera = camera_from(&file.camera).map_err(err)?;
        camera.validate().map_err(err)?;

        let unit_length = volume
            .spacing()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let (transfer, presets) =
            transfer_of(&file, &camera, base, unit_length, values, volume.bits()).map_err(err)?;
        transfer.validate().map_err(err)?;
        file.clip
            .validate()
            .map_err(|m| err(format!("[clip]: {m}")))?;
        let mut render = file.render;
        render.clip = file.clip;
        render
            .validate()
            .map_err(|m| err(format!("[render]: {m}")))?;
        Ok(Scene {
            path: label.to_path_buf(),
            volume,
            camera,
            transfer,
            render,
            presets,
        })
    }

    /// The scene's (physical) value of the renderer's raw value `raw`:
    /// what `[[iso]]` values are written in (`transfer.surfaces` holds raw
    /// values).
    pub fn physical_value(&self, raw: f64) -> f64 {
        self.presets.values.physical(raw)
    }

    /// [`Scene::physical_value`] for people ([`value_text`]: the inverse of
    /// the window's map would show as `90.50000000000001`).
    pub fn physical_value_text(&self, raw: f64) -> String {
        value_text(self.physical_value(raw))
    }

    /// `table` (a preset, in its own values) as this scene's renderer
    /// table: its values through the scene's `rescale` map (the affine that
    /// took the scene's base preset's span onto `rescale`; none without
    /// one) and the volume's window, its opacity per the scene's
    /// `unit_distance` (default: the smallest voxel spacing). The viewer
    /// cycles the built-in presets so.
    pub fn preset_table(&self, table: &TransferTable) -> Table {
        let c = &self.presets;
        let (offset, scale) = c.preset_to_physical;
        let mut t = TransferTable {
            opacity: table.opacity.map_x(|x| offset + scale * x),
            colour: table.colour.map_x(|x| offset + scale * x),
            ..table.clone()
        };
        t.unit_distance = c.unit_distance.unwrap_or(c.unit_length);
        Table::from_preset(
            &t,
            |v| c.values.raw(v),
            c.values.scale() * c.unit_length,
            c.unit_length,
        )
    }

    /// The files the scene's transfer function comes from: the scene file
    /// and its preset or Slicer file, if any (the viewer reloads the
    /// transfer function when one changes).
    pub fn transfer_files(&self) -> Vec<PathBuf> {
        let mut v = vec![self.path.clone()];
        v.extend(self.presets.file.clone());
        v
    }

    /// Reads the scene file again for its transfer function and shading
    /// (the volume, camera and render options stay).
    pub fn reload_transfer(&mut self) -> Result<()> {
        let err = |msg: String| Error::Scene {
            path: self.path.clone(),
            msg,
        };
        let text = std::fs::read_to_string(&self.path).map_err(|e| Error::Io {
            path: self.path.clone(),
            cause: e,
        })?;
        let file: SceneFile =
            toml::from_str(&text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        let base = self.path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let camera = camera_from(&file.camera).map_err(err)?;
        let c = self.presets.clone();
        let (transfer, presets) = transfer_of(
            &file,
            &camera,
            &base,
            c.unit_length,
            c.values,
            self.volume.bits(),
        )
        .map_err(err)?;
        transfer.validate().map_err(err)?;
        self.transfer = transfer;
        self.presets = presets;
        Ok(())
    }
}

/// How presets become this scene's renderer tables (`Scene::preset_table`).
#[derive(Clone, Debug)]
pub struct PresetContext {
    values: ValueMap,
    unit_length: f64,
    unit_distance: Option<f64>,
    /// preset value -> physical value: `offset + scale v`.
    preset_to_physical: (f64, f64),
    /// The preset or Slicer file of the scene's table.
    file: Option<PathBuf>,
}

/// The scene's transfer function (surfaces or table, shading, lights) and
/// how presets map into it. Iso values are given in the volume's physical
/// values, like a table's, and become the renderer's raw values here; a
/// finite one outside what the volume's `bits` can hold is an error (its
/// surface could not appear: most likely a value in other units).
fn transfer_of(
    file: &SceneFile,
    camera: &Camera,
    base: &Path,
    unit_length: f64,
    values: ValueMap,
    bits: u8,
) -> std::result::Result<(Transfer, PresetContext), String> {
    let max_raw = f64::from((1u32 << bits) - 1);
    let mut surfaces = Vec::with_capacity(file.iso.len());
    for (i, s) in file.iso.iter().enumerate() {
        let raw = values.raw(s.value);
        // With a [transfer] table too, `Transfer::validate` says "not both".
        if file.transfer.is_none() && s.value.is_finite() && !(0.0..=max_raw).contains(&raw) {
            return Err(format!(
                "iso[{i}].value {} lies outside the volume's values {}..={} (iso values, \
                 like a [transfer] table's, are in the units of the volume's window, or \
                 its stored values without one)",
                s.value,
                value_text(values.physical(0.0)),
                value_text(values.physical(max_raw)),
            ));
        }
        surfaces.push(IsoSurface { value: raw, ..*s });
    }
    // A transfer table, in physical values; its preset's shading stands
    // in for a missing [shading].
    let (preset, preset_to_physical) = match &file.transfer {
        Some(t) => {
            let (p, map) = transfer_table_from(t, base, unit_length)?;
            (Some(p), map)
        }
        None => (None, (0.0, 1.0)),
    };
    let sh = match (&file.shading, preset.as_ref().and_then(|p| p.shading)) {
        (Some(s), _) => s.clone(),
        (None, Some(p)) => ShadingSpec {
            ambient: p.ambient,
            diffuse: p.diffuse,
            specular: p.specular,
            shininess: p.specular_power,
            view: None,
        },
        (None, None) => ShadingSpec::default(),
    };
    let sh = &sh;
    let view = match sh.view {
        Some(v) => unit(v, "shading.view")?,
        None => (camera.eye - camera.target).normalize(),
    };
    if file.light.len() > MAX_LIGHTS as usize {
        return Err(format!(
            "at most {MAX_LIGHTS} [[light]] entries, got {}",
            file.light.len()
        ));
    }
    let mut lights = Vec::new();
    for (i, l) in file.light.iter().enumerate() {
        let direction = unit(l.direction, &format!("light[{i}].direction"))?;
        if !(l.intensity.is_finite() && l.intensity >= 0.0) {
            return Err(format!(
                "light[{i}].intensity must be >= 0, got {}",
                l.intensity
            ));
        }
        lights.push(Light {
            direction,
            intensity: l.intensity,
        });
    }
    if lights.is_empty() {
        lights.push(Light {
            direction: view,
            intensity: 1.0,
        });
    }
    let transfer = Transfer {
        surfaces,
        shading: Shading {
            ambient: sh.ambient,
            diffuse: sh.diffuse,
            specular: sh.specular,
            shininess: sh.shininess,
            view,
            lights,
        },
        table: preset.map(|p| {
            Table::from_preset(
                &p,
                |v| values.raw(v),
                values.scale() * unit_length,
                unit_length,
            )
        }),
    };

    let presets = PresetContext {
        values,
        unit_length,
        unit_distance: file.transfer.as_ref().and_then(|t| t.unit_distance),
        preset_to_physical,
        file: file.transfer.as_ref().and_then(|t| {
            t.preset
                .as_ref()
                .or(t.slicer.as_ref())
                .map(|p| base.join(p))
        }),
    };
    Ok((transfer, presets))
}

/// The `[transfer]` table in physical values, checked; errors name the
/// field, or the preset file and what in it is wrong. `unit_length` is the
/// default opacity unit distance (the smallest voxel spacing).
fn transfer_table_from(
    t: &TransferSpec,
    base: &Path,
    unit_length: f64,
) -> std::result::Result<(TransferTable, (f64, f64)), String> {
    let bases = [t.preset.is_some(), t.slicer.is_some(), t.builtin.is_some()];
    if bases.iter().filter(|&&b| b).count() > 1 {
        return Err(
            "[transfer] takes at most one of preset (a ParaView JSON file), slicer \
                    (a 3D Slicer .vp file) and builtin (a preset name)"
                .into(),
        );
    }
    if t.name.is_some() && t.preset.is_none() {
        return Err("[transfer] name picks a preset in a ParaView file: give preset too".into());
    }
    let read = |field: &str, p: &PathBuf| {
        let path = base.join(p);
        std::fs::read_to_string(&path)
            .map(|text| (text, path.clone()))
            .map_err(|e| format!("[transfer] {field} {}: {e}", path.display()))
    };
    // The base table: a preset (its span mapped by `rescale`), or points.
    let mut map = (0.0, 1.0);
    let mut table = if let Some(p) = &t.preset {
        let (text, path) = read("preset", p)?;
        tt::paraview::parse(&text, t.name.as_deref())
            .map_err(|e| format!("[transfer] preset {}: {e}", path.display()))?
    } else if let Some(p) = &t.slicer {
        let (text, path) = read("slicer", p)?;
        tt::slicer::parse(&text)
            .map_err(|e| format!("[transfer] slicer {}: {e}", path.display()))?
    } else if let Some(name) = &t.builtin {
        tt::builtin::get(name).map_err(|e| format!("[transfer] builtin: {e}"))?
    } else {
        if t.opacity.is_none() {
            return Err(
                "[transfer] needs opacity points, or a preset, slicer or builtin \
                        table (which opacity, gradient_opacity and colour points then replace)"
                    .into(),
            );
        }
        if t.rescale.is_some() {
            return Err(
                "[transfer] rescale maps a preset's values: the points are the \
                        volume's already"
                    .into(),
            );
        }
        TransferTable {
            opacity: tt::Piecewise { points: Vec::new() },
            colour: tt::ColourMap {
                points: Vec::new(),
                space: tt::colour::ColourSpace::Rgb,
            },
            gradient_opacity: None,
            unit_distance: unit_length,
            shading: None,
        }
    };
    if let Some([lo, hi]) = t.rescale {
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(format!(
                "[transfer] rescale [{lo}, {hi}] must be finite with hi > lo"
            ));
        }
        // The affine `rescaled` applies: the span onto [lo, hi].
        let (a, b) = table.span();
        if b > a {
            let scale = (hi - lo) / (b - a);
            map = (lo - a * scale, scale);
        }
        table = table.rescaled(lo, hi);
    }
    // Points given replace the base's functions (in the volume's values).
    if let Some(p) = &t.opacity {
        table.opacity = tt::Piecewise { points: p.clone() };
    }
    if let Some(p) = &t.gradient_opacity {
        table.gradient_opacity = Some(tt::Piecewise { points: p.clone() });
    }
    if let Some(p) = &t.colour {
        table.colour.points = p.clone();
        table.colour.space = tt::colour::ColourSpace::Rgb;
    }
    if let Some(n) = &t.colour_space {
        if t.colour.is_none() {
            return Err(
                "[transfer] colour_space is for colour points (a preset names its own)".into(),
            );
        }
        table.colour.space = tt::colour::ColourSpace::from_name(n).ok_or_else(|| {
            format!("[transfer] colour_space: '{n}' is not one of RGB, HSV, Lab, Diverging, Step")
        })?;
    }
    table.unit_distance = t.unit_distance.unwrap_or(unit_length);
    // Checks naming the function; colour may be absent (a gray table).
    table
        .opacity
        .validate("opacity")
        .and_then(|_| match &table.gradient_opacity {
            Some(g) => g.validate("gradient_opacity"),
            None => Ok(()),
        })
        .and_then(|_| {
            if table.colour.points.is_empty() {
                Ok(())
            } else {
                table.colour.validate("colour")
            }
        })
        .map_err(|e| format!("[transfer] {e}"))?;
    if !(table.unit_distance.is_finite() && table.unit_distance > 0.0) {
        return Err(format!(
            "[transfer] unit_distance must be a finite number > 0, got {}",
            table.unit_distance
        ));
    }
    Ok((table, map))
}

fn unit(v: [f64; 3], name: &str) -> std::result::Result<DVec3, String> {
    let v = DVec3::from_array(v);
    if !v.is_finite() || v.length() == 0.0 {
        return Err(format!(
            "{name} must be a finite non-zero vector, got {v:?}"
        ));
    }
    // A vector already of unit length is kept bit for bit, so that a
    // saved view (`with_view`) loads back exactly.
    if (v.length() - 1.0).abs() < 1e-12 {
        return Ok(v);
    }
    Ok(v.normalize())
}

fn camera_from(c: &CameraSpec) -> std::result::Result<Camera, String> {
    let projection = match c.projection.as_str() {
        "orthographic" => Projection::Orthographic {
            height: c
                .height
                .ok_or("camera.height is required for an orthographic camera")?,
        },
        "perspective" => Projection::Perspective {
            fov_y: c
                .fov
                .ok_or("camera.fov is required for a perspective camera")?,
        },
        other => {
            return Err(format!(
                "camera.projection must be \"orthographic\" or \"perspective\", got \"{other}\""
            ))
        }
    };
    Ok(Camera {
        eye: DVec3::from_array(c.eye),
        target: DVec3::from_array(c.target),
        up: DVec3::from_array(c.up),
        projection,
    })
}

/// How a physical value of the volume's file (its `window`'s units) maps to
/// the renderer's raw value: `raw = (v - lo) / width * max`, the formula of
/// `FileVolume::to_volume` before its clamp and rounding (so the window's
/// ends map exactly to 0 and `max`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ValueMap {
    lo: f64,
    width: f64,
    max: f64,
}

impl ValueMap {
    const IDENTITY: ValueMap = ValueMap {
        lo: 0.0,
        width: 1.0,
        max: 1.0,
    };

    /// The map of `FileVolume::to_volume(window, bits)` for a file of
    /// `file_bits` stored bits giving a volume of `out_bits`.
    fn of(window: Option<[f64; 2]>, file_bits: u8, out_bits: u8) -> ValueMap {
        let max = |b: u8| f64::from((1u32 << b) - 1);
        match window {
            Some([lo, hi]) => ValueMap {
                lo,
                width: hi - lo,
                max: max(out_bits),
            },
            None if file_bits != out_bits => ValueMap {
                lo: 0.0,
                width: max(file_bits),
                max: max(out_bits),
            },
            None => ValueMap::IDENTITY,
        }
    }

    /// Raw units per physical unit.
    fn scale(&self) -> f64 {
        self.max / self.width
    }

    fn raw(&self, v: f64) -> f64 {
        (v - self.lo) / self.width * self.max
    }

    /// The physical value for raw value `r`: the one of fewest significant
    /// digits that maps back to `r` exactly, found by rounding the affine
    /// inverse (so an iso value a scene gave comes back as written, bit for
    /// bit); where none does (not every raw value has a physical one, since
    /// `v - lo` rounds at the scale of `lo`: a viewer's edit in raw steps),
    /// the closest of the inverse and its neighbours within 8 ulps.
    fn physical(&self, r: f64) -> f64 {
        let p = r / self.max * self.width + self.lo;
        if !p.is_finite() {
            return p;
        }
        for digits in 1..=17 {
            let q = format!("{:.*e}", digits - 1, p).parse::<f64>().unwrap_or(p);
            if self.raw(q) == r {
                return q;
            }
        }
        let miss = |q: f64| (self.raw(q) - r).abs();
        let (mut best, mut up, mut down) = (p, p, p);
        for _ in 0..8 {
            up = next_float(up, true);
            down = next_float(down, false);
            for q in [up, down] {
                if miss(q) < miss(best) {
                    best = q;
                }
            }
        }
        best
    }
}

/// A value for people: at most 6 decimals, trailing zeros dropped.
pub fn value_text(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// The next f64 after a finite `x` towards +inf (`up`) or -inf
/// (`f64::next_up` / `next_down`, stable only since Rust 1.86).
fn next_float(x: f64, up: bool) -> f64 {
    if x == 0.0 {
        let tiny = f64::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let b = x.to_bits();
    f64::from_bits(if (x > 0.0) == up { b + 1 } else { b - 1 })
}

fn load_volume(
    spec: VolumeSpec,
    base: &Path,
    opts: &LoadOptions,
) -> Result<(VolumeSource, ValueMap)> {
    let budget = |scene: Option<u64>| {
        opts.host_memory_budget
            .or(scene)
            .unwrap_or_else(source::default_host_budget)
    };
    let id = |v: Volume| (VolumeSource::from(v), ValueMap::IDENTITY);
    Ok(match spec {
        VolumeSpec::MarschnerLobb { size, bits } => id(volume::marschner_lobb(size, bits)?),
        VolumeSpec::SheppLogan {
            size,
            bits,
            noise,
            seed,
        } => id(volume::shepp_logan(size, bits, noise, seed)?),
        VolumeSpec::File {
            path,
            crop,
            window,
            bits,
            host_memory_budget,
        } => {
            let path = base.join(path);
            let region = crop.map(|c| c.region());
            if let Some(probe) = formats::probe_path(&path)? {
                let b = budget(host_memory_budget);
                let file_bits = probe.scalar.bits();
                if let Some(s) = VolumeSource::stream(probe, region, window, bits, b)? {
                    let map = ValueMap::of(window, file_bits, s.bits());
                    return Ok((s, map));
                }
            }
            // A crop reads only its box where the format allows
            // (`formats::load_path_region`).
            let file = match region {
                Some(r) => formats::load_path_region(&path, &r)?,
                None => formats::load_path(&path)?,
            };
            let v = file.to_volume(window, bits)?;
            let map = ValueMap::of(window, file.samples.scalar().bits(), v.bits);
            (v.into(), map)
        }
        VolumeSpec::Raw {
            path,
            dims,
            scalar,
            endian,
            spacing,
            header_bytes,
            crop,
            window,
            bits,
            host_memory_budget,
        } => {
            let path = base.join(path);
            let spec = RawSpec {
                dims,
                scalar,
                endian,
                spacing,
                header_bytes,
            };
            let region = crop.map(|c| c.region());
            let probe = formats::raw::probe(&path, &spec);
            if let Some(s) =
                VolumeSource::stream(probe, region, window, bits, budget(host_memory_budget))?
            {
                let map = ValueMap::of(window, scalar.bits(), s.bits());
                return Ok((s, map));
            }
            let v = formats::raw::load_region(&path, &spec, region.as_ref())?
                .to_volume(window, bits)?;
            let map = ValueMap::of(window, scalar.bits(), v.bits);
            (v.into(), map)
        }
        VolumeSpec::Ramp {
            dims,
            bits,
            axis,
            offset,
            slope,
            spacing,
        } => {
            let v = volume::linear_ramp(dims, bits, axis, offset, slope)?;
            id(Volume::new(v.dims, spacing, v.bits, v.data)?)
        }
        VolumeSpec::Constant { dims, bits, value } => id(volume::constant(dims, bits, value)?),
    })
}

/// The text of a scene file that reproduces an interactive view: `original`
/// (the scene's own text, so the volume, comments-free, stays as written)
/// with `[camera]`, `[[iso]]`, `[shading]` (the view vector made explicit,
/// since its default follows the camera), `[[light]]`, the `[render]`
/// options and `[clip]` replaced by `camera`, `transfer` and `render`, iso
/// values written in `scene`'s physical values. Loading the result
/// renders the same image headless as the viewer showed (tested).
pub fn with_view(
    original: &str,
    scene: &Scene,
    camera: &Camera,
    transfer: &Transfer,
    render: &RenderOptions,
) -> Result<String> {
    use toml::{Table, Value};
    let label = scene.path.as_path();
    let mut doc: Table = original
        .parse()
        .map_err(|e: toml::de::Error| Error::Scene {
            path: label.to_path_buf(),
            msg: e.to_string(),
        })?;
    let v3 = |v: DVec3| Value::Array(vec![v.x.into(), v.y.into(), v.z.into()]);
    let mut cam = Table::new();
    match camera.projection {
        Projection::Orthographic { height } => {
            cam.insert("projection".into(), "orthographic".into());
            cam.insert("height".into(), height.into());
        }
        Projection::Perspective { fov_y } => {
            cam.insert("projection".into(), "perspective".into());
            cam.insert("fov".into(), fov_y.into());
        }
    }
    cam.insert("eye".into(), v3(camera.eye));
    cam.insert("target".into(), v3(camera.target));
    cam.insert("up".into(), v3(camera.up));
    doc.insert("camera".into(), Value::Table(cam));
    let iso = transfer
        .surfaces
        .iter()
        .map(|s| {
            let mut t = Table::new();
            t.insert("value".into(), scene.physical_value(s.value).into());
            t.insert("opacity".into(), s.opacity.into());
            t.insert("thickness".into(), s.thickness.into());
            Value::Table(t)
        })
        .collect();
    doc.insert("iso".into(), Value::Array(iso));
    let sh = &transfer.shading;
    let mut shading = Table::new();
    shading.insert("ambient".into(), sh.ambient.into());
    shading.insert("diffuse".into(), sh.diffuse.into());
    shading.insert("specular".into(), sh.specular.into());
    shading.insert("shininess".into(), sh.shininess.into());
    shading.insert("view".into(), v3(sh.view));
    doc.insert("shading".into(), Value::Table(shading));
    let lights = sh
        .lights
        .iter()
        .map(|l| {
            let mut t = Table::new();
            t.insert("direction".into(), v3(l.direction));
            t.insert("intensity".into(), l.intensity.into());
            Value::Table(t)
        })
        .collect();
    doc.insert("light".into(), Value::Array(lights));
    let r = Value::try_from(render).map_err(|e| Error::Scene {
        path: label.to_path_buf(),
        msg: format!("cannot write the render options: {e}"),
    })?;
    doc.insert("render".into(), r);
    if render.clip.is_none() {
        doc.remove("clip");
    } else {
        let c = Value::try_from(&render.clip).map_err(|e| Error::Scene {
            path: label.to_path_buf(),
            msg: format!("cannot write the clip: {e}"),
        })?;
        doc.insert("clip".into(), c);
    }
    toml::to_string(&doc).map_err(|e| Error::Scene {
        path: label.to_path_buf(),
        msg: format!("cannot write the view: {e}"),
    })
}
