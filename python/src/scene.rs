//! Volumes and scenes: `Volume` from an array or through the CLI's readers,
//! `Scene` from a scene file or from a tree with its structure.

use std::path::{Path, PathBuf};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use precast::scene::{LoadOptions, Scene, SceneVolume};

use crate::{arg_err, array, lib_err, tree};

/// What errors name a scene made from a dict by.
const DICT_LABEL: &str = "<dict>";

/// A volume ready to render: the renderer's 8/16-bit grid, how the values
/// the scene gives (iso values, transfer tables) map onto it, and where it
/// lies in the patient.
#[pyclass(name = "Volume", module = "precast._precast", frozen)]
pub struct PyVolume {
    pub inner: SceneVolume,
}

#[pymethods]
impl PyVolume {
    /// From a 3-D numpy array (axes as `array` says) of spacing (x, y, z),
    /// through `window` to `bits`, as a file's voxels; `affine` (4 x 4,
    /// rows) maps its (x, y, z) index to RAS millimetres, spacing included,
    /// in place of `spacing`.
    #[staticmethod]
    #[pyo3(signature = (array, spacing, window=None, bits=None, affine=None))]
    fn from_array(
        array: &Bound<'_, PyAny>,
        spacing: Option<[f64; 3]>,
        window: Option<[f64; 2]>,
        bits: Option<u8>,
        affine: Option<[[f64; 4]; 4]>,
    ) -> PyResult<PyVolume> {
        let (spacing, orientation) = match (affine, spacing) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "give spacing or affine, not both: an affine's columns carry the spacing",
                ))
            }
            (Some(m), None) => {
                let (spacing, o) = array::placement(&m)?;
                (spacing, Some(o))
            }
            (None, s) => (s.unwrap_or([1.0; 3]), None),
        };
        let fv = array::file_volume(array, spacing)?;
        if window.is_none() && !fv.is_direct() {
            let range = match fv.range() {
                Some((lo, hi)) => format!("its values span {lo} ..= {hi}"),
                None => "it has no finite value".into(),
            };
            return Err(PyValueError::new_err(format!(
                "{} voxels need a value window: give window=(lo, hi) in the array's units ({range})",
                fv.samples.scalar().name()
            )));
        }
        // Everything refused here is about the array or its keywords.
        let inner = SceneVolume::from_samples(fv, window, bits, orientation)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyVolume { inner })
    }

    /// Through the scene file's readers: `keys` are the keys of a
    /// `[volume]` table of kind "file" besides `path`.
    #[staticmethod]
    #[pyo3(signature = (path, **keys))]
    fn load(path: PathBuf, keys: Option<&Bound<'_, PyDict>>) -> PyResult<PyVolume> {
        let mut table = tree::table(keys)?;
        if let Some(t) = table.as_object_mut() {
            t.insert("kind".into(), "file".into());
            t.insert("path".into(), path.to_string_lossy().into_owned().into());
        }
        let inner = SceneVolume::from_value(table, &path, Path::new("."), &LoadOptions::default())
            .map_err(arg_err)?;
        Ok(PyVolume { inner })
    }

    /// Voxels along x, y and z.
    #[getter]
    fn dims(&self) -> [u32; 3] {
        self.inner.source.dims()
    }

    /// World distance between voxel centres along x, y and z.
    #[getter]
    fn spacing(&self) -> [f64; 3] {
        self.inner.source.spacing()
    }

    /// The renderer's precision: 8 or 16 bits.
    #[getter]
    fn bits(&self) -> u8 {
        self.inner.source.bits()
    }

    /// The patient orientation code of the axes (e.g. "RAS", "LPS").
    #[getter]
    fn orientation(&self) -> String {
        self.inner.orientation.code()
    }

    /// The scene's value (the window's units) of raw value `raw`.
    fn physical_value(&self, raw: f64) -> f64 {
        self.inner.physical_value(raw)
    }
}

/// A scene: volume, camera, classification, shading and default render
/// options.
#[pyclass(name = "Scene", module = "precast._precast", frozen)]
pub struct PyScene {
    pub inner: Scene,
}

#[pymethods]
impl PyScene {
    /// Loads a scene file (TOML).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyScene> {
        let inner = Scene::load(&path).map_err(lib_err)?;
        Ok(PyScene { inner })
    }

    /// From `tree`, a dict with the scene file's structure, its volume
    /// `volume` where given (else its "volume" table), paths relative to
    /// `base`.
    #[staticmethod]
    #[pyo3(signature = (tree, volume=None, base=None))]
    fn from_dict(
        tree: &Bound<'_, PyAny>,
        volume: Option<PyRef<'_, PyVolume>>,
        base: Option<PathBuf>,
    ) -> PyResult<PyScene> {
        let value = tree::to_value(tree, "")?;
        if !value.is_object() {
            return Err(PyValueError::new_err("a scene is a dict of tables"));
        }
        let base = base.unwrap_or_else(|| PathBuf::from("."));
        let inner = Scene::from_value(
            value,
            volume.map(|v| v.inner.clone()),
            Path::new(DICT_LABEL),
            &base,
            &LoadOptions::default(),
        )
        .map_err(arg_err)?;
        Ok(PyScene { inner })
    }

    /// The scene's volume (shared, not copied).
    fn volume(&self) -> PyVolume {
        PyVolume {
            inner: self.inner.scene_volume(),
        }
    }

    /// The scene's render options (its `[render]` table) as JSON.
    fn render_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner.render).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The volume's voxels along x, y and z.
    #[getter]
    fn dims(&self) -> [u32; 3] {
        self.inner.volume.dims()
    }

    /// The file the scene came from, or "<dict>".
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.path.clone()
    }
}
