//! The TOML schema of a scene file: the serde structs the text is read
//! into, one per table. They are strict (`deny_unknown_fields`), so a
//! misspelt key is an error naming it; turning them into the renderer's
//! types (and the range checks) happens in `camera`, `transfer` and
//! `volume`, apart from the shapes of the text.

use std::path::PathBuf;

use serde::Deserialize;

use crate::clip::Clip;
use crate::formats::{self, Endian, ScalarType};
use crate::params::RenderOptions;
use crate::transfer::IsoSurface;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneFile {
    #[serde(default)]
    #[allow(dead_code)]
    pub(super) description: Option<String>,
    /// Required in a file; absent where the volume is given apart
    /// (`Scene::from_value`).
    #[serde(default)]
    pub(super) volume: Option<VolumeSpec>,
    pub(super) camera: CameraSpec,
    #[serde(default)]
    pub(super) iso: Vec<IsoSurface>,
    #[serde(default)]
    pub(super) transfer: Option<TransferSpec>,
    #[serde(default)]
    pub(super) shading: Option<ShadingSpec>,
    #[serde(default)]
    pub(super) light: Vec<LightSpec>,
    #[serde(default)]
    pub(super) render: RenderOptions,
    #[serde(default)]
    pub(super) clip: Clip,
}

#[derive(Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub(super) enum VolumeSpec {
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
        /// The volume (from 0) of a 4-D NIfTI file.
        #[serde(default)]
        frame: Option<u32>,
        /// The series of a DICOM folder holding several (index or UID).
        #[serde(default)]
        series: Option<crate::formats::dicom::SeriesChoice>,
        /// Replaces the file's voxel spacing (for `.npy` and TIFF, which
        /// store none, or a file whose header is wrong).
        #[serde(default)]
        spacing: Option<[f64; 3]>,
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

pub(super) fn little() -> Endian {
    Endian::Little
}
pub(super) fn unit_spacing() -> [f64; 3] {
    [1.0; 3]
}

#[derive(Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CropSpec {
    pub(super) start: [u32; 3],
    pub(super) size: [u32; 3],
}

impl CropSpec {
    pub(super) fn region(&self) -> formats::Region {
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
pub(super) struct TransferSpec {
    /// (value, opacity per unit distance).
    #[serde(default)]
    pub(super) opacity: Option<Vec<[f64; 2]>>,
    /// (value, r, g, b) in [0, 1].
    #[serde(default)]
    pub(super) colour: Option<Vec<[f64; 4]>>,
    /// (gradient magnitude per world unit, factor).
    #[serde(default)]
    pub(super) gradient_opacity: Option<Vec<[f64; 2]>>,
    /// How `colour` interpolates: RGB (default), HSV, Lab, Diverging, Step.
    #[serde(default)]
    pub(super) colour_space: Option<String>,
    /// World units of thickness the opacities are for (default: the
    /// smallest voxel spacing).
    #[serde(default)]
    pub(super) unit_distance: Option<f64>,
    /// A ParaView JSON colormap preset file, and which preset in it.
    #[serde(default)]
    pub(super) preset: Option<PathBuf>,
    #[serde(default)]
    pub(super) name: Option<String>,
    /// A 3D Slicer volume property (.vp) file.
    #[serde(default)]
    pub(super) slicer: Option<PathBuf>,
    /// A built-in preset (`transfer_table::builtin`).
    #[serde(default)]
    pub(super) builtin: Option<String>,
    /// Map the preset's span of values onto `[lo, hi]` (ParaView presets
    /// are often given over [0, 1]).
    #[serde(default)]
    pub(super) rescale: Option<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CameraSpec {
    #[serde(default = "orthographic")]
    pub(super) projection: String,
    #[serde(default)]
    pub(super) eye: Option<[f64; 3]>,
    #[serde(default)]
    pub(super) target: Option<[f64; 3]>,
    #[serde(default)]
    pub(super) up: Option<[f64; 3]>,
    /// What the camera's (and the lights', shading view's and clip's)
    /// coordinates are in.
    #[serde(default)]
    pub(super) space: Option<Space>,
    /// An anatomical view in place of eye, target and up (patient space).
    #[serde(default)]
    pub(super) view: Option<crate::orientation::View>,
    #[serde(default)]
    pub(super) height: Option<f64>,
    #[serde(default)]
    pub(super) fov: Option<f64>,
}

#[derive(Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct ShadingSpec {
    pub(super) ambient: f64,
    pub(super) diffuse: f64,
    pub(super) specular: f64,
    pub(super) shininess: f64,
    pub(super) view: Option<[f64; 3]>,
}

impl CameraSpec {
    /// The space the scene's coordinates are in: patient for a `view`.
    pub(super) fn space(&self) -> Space {
        match (self.space, self.view) {
            (Some(s), _) => s,
            (None, Some(_)) => Space::Patient,
            (None, None) => Space::Volume,
        }
    }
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
pub(super) struct LightSpec {
    pub(super) direction: [f64; 3],
    #[serde(default = "one")]
    pub(super) intensity: f64,
}
fn orthographic() -> String {
    "orthographic".to_string()
}

/// The coordinates a scene's camera, lights and clip are given in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    /// The volume's voxel frame, centred (`camera`): what every scene
    /// without a `space` key means.
    #[default]
    Volume,
    /// Patient RAS millimetres (`orientation`), from the volume file's
    /// orientation.
    Patient,
}

pub(super) fn one() -> f64 {
    1.0
}
