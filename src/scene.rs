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
use crate::transfer::{IsoSurface, Light, Shading, Transfer};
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
    pub transfer: Transfer,
    /// Defaults for the CLI; flags override them.
    pub render: RenderOptions,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    volume: VolumeSpec,
    camera: CameraSpec,
    iso: Vec<IsoSurface>,
    #[serde(default)]
    shading: ShadingSpec,
    #[serde(default)]
    light: Vec<LightSpec>,
    #[serde(default)]
    render: RenderOptions,
    #[serde(default)]
    clip: Clip,
}

#[derive(Deserialize)]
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

#[derive(Deserialize)]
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

#[derive(Deserialize)]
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
        let volume = load_volume(file.volume, base, opts)?;

        let camera = camera_from(&file.camera).map_err(err)?;
        camera.validate().map_err(err)?;

        let sh = &file.shading;
        let view = match sh.view {
            Some(v) => unit(v, "shading.view").map_err(err)?,
            None => (camera.eye - camera.target).normalize(),
        };
        if file.light.len() > MAX_LIGHTS as usize {
            return Err(err(format!(
                "at most {MAX_LIGHTS} [[light]] entries, got {}",
                file.light.len()
            )));
        }
        let mut lights = Vec::new();
        for (i, l) in file.light.iter().enumerate() {
            let direction = unit(l.direction, &format!("light[{i}].direction")).map_err(err)?;
            if !(l.intensity.is_finite() && l.intensity >= 0.0) {
                return Err(err(format!(
                    "light[{i}].intensity must be >= 0, got {}",
                    l.intensity
                )));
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
            surfaces: file.iso.clone(),
            shading: Shading {
                ambient: sh.ambient,
                diffuse: sh.diffuse,
                specular: sh.specular,
                shininess: sh.shininess,
                view,
                lights,
            },
        };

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
        })
    }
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

fn load_volume(spec: VolumeSpec, base: &Path, opts: &LoadOptions) -> Result<VolumeSource> {
    let budget = |scene: Option<u64>| {
        opts.host_memory_budget
            .or(scene)
            .unwrap_or_else(source::default_host_budget)
    };
    Ok(match spec {
        VolumeSpec::MarschnerLobb { size, bits } => volume::marschner_lobb(size, bits)?.into(),
        VolumeSpec::SheppLogan {
            size,
            bits,
            noise,
            seed,
        } => volume::shepp_logan(size, bits, noise, seed)?.into(),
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
                if let Some(s) = VolumeSource::stream(probe, region, window, bits, b)? {
                    return Ok(s);
                }
            }
            // A crop reads only its box where the format allows
            // (`formats::load_path_region`).
            let file = match region {
                Some(r) => formats::load_path_region(&path, &r)?,
                None => formats::load_path(&path)?,
            };
            file.to_volume(window, bits)?.into()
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
                return Ok(s);
            }
            formats::raw::load_region(&path, &spec, region.as_ref())?
                .to_volume(window, bits)?
                .into()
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
            Volume::new(v.dims, spacing, v.bits, v.data)?.into()
        }
        VolumeSpec::Constant { dims, bits, value } => volume::constant(dims, bits, value)?.into(),
    })
}

/// The text of a scene file that reproduces an interactive view: `original`
/// (the scene's own text, so the volume, comments-free, stays as written)
/// with `[camera]`, `[[iso]]`, `[shading]` (the view vector made explicit,
/// since its default follows the camera), `[[light]]`, the `[render]`
/// options and `[clip]` replaced by `camera`, `transfer` and `render`. Loading the result
/// renders the same image headless as the viewer showed (tested).
pub fn with_view(
    original: &str,
    label: &Path,
    camera: &Camera,
    transfer: &Transfer,
    render: &RenderOptions,
) -> Result<String> {
    use toml::{Table, Value};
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
            t.insert("value".into(), s.value.into());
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
