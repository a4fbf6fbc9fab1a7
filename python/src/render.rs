//! The renderer and its results. A `Renderer` keeps its backend's state
//! (device context, pipelines, cached attributes) across renders, so a
//! camera move re-runs only the ray casting, as the viewer's frames do.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use precast::gpu::{Context, ContextOptions};
use precast::picture::{FloatImage, PngOut};
use precast::render::{Backend, Rendered, Renderer};
use precast::scene::Scene;

use crate::scene::PyScene;
use crate::{arg_err, lib_err, tree, PrecastError};

/// A renderer of one scene on one backend.
#[pyclass(name = "Renderer", module = "precast._precast")]
pub struct PyRenderer {
    scene: Scene,
    renderer: Renderer,
    ctx: Option<Arc<Context>>,
}

#[pymethods]
impl PyRenderer {
    /// A renderer of `scene` on `backend` ("gpu" or "cpu"); `device` picks
    /// a Vulkan device by index or name substring; `validate` turns the
    /// validation layer on (so does PRECAST_VALIDATE=1).
    #[new]
    #[pyo3(signature = (scene, backend="gpu", device=None, validate=false))]
    fn new(
        scene: PyRef<'_, PyScene>,
        backend: &str,
        device: Option<String>,
        validate: bool,
    ) -> PyResult<PyRenderer> {
        let backend = match backend {
            "gpu" => Backend::Gpu,
            "cpu" => Backend::Cpu,
            other => {
                return Err(PyValueError::new_err(format!(
                    "backend must be \"gpu\" or \"cpu\", got {other:?}"
                )))
            }
        };
        if backend == Backend::Cpu && device.is_some() {
            return Err(PyValueError::new_err(
                "device picks a Vulkan device: it needs backend=\"gpu\"",
            ));
        }
        let ctx = match backend {
            Backend::Gpu => {
                let mut opts = ContextOptions::from_env(device);
                opts.validation |= validate;
                Some(Context::new(&opts).map_err(|e| lib_err(e.into()))?)
            }
            Backend::Cpu => None,
        };
        let scene = scene.inner.clone();
        let renderer = Renderer::new(&scene, backend, ctx.clone()).map_err(lib_err)?;
        Ok(PyRenderer {
            scene,
            renderer,
            ctx,
        })
    }

    /// Renders with `camera` (a `[camera]` table; the scene's camera for
    /// None) and `options` (`[render]` keys over the scene's).
    #[pyo3(signature = (camera=None, **options))]
    fn render(
        &mut self,
        py: Python<'_>,
        camera: Option<&Bound<'_, PyAny>>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyRendered> {
        let keys = tree::table(options)?;
        let opts = self
            .scene
            .render
            .with_keys(keys)
            .map_err(|m| PyValueError::new_err(format!("invalid render option: {m}")))?;
        let camera = match camera {
            None => self.scene.camera,
            Some(c) => {
                let value = tree::to_value(c, "camera")?;
                let aspect = f64::from(opts.width) / f64::from(opts.height.max(1));
                self.scene
                    .camera_from_value(value, aspect)
                    .map_err(arg_err)?
            }
        };
        // The interpreter runs other threads while the device renders.
        let renderer = &mut self.renderer;
        let out = py
            .detach(|| renderer.render(&camera, &opts))
            .map_err(arg_err)?;
        if let Some(ctx) = &self.ctx {
            if ctx.validation_enabled() && ctx.validation_errors() > 0 {
                return Err(PrecastError::new_err(format!(
                    "{} Vulkan validation error(s):\n{}",
                    ctx.validation_errors(),
                    ctx.validation_messages().join("\n")
                )));
            }
        }
        let passes = self.renderer.attribute_passes();
        Ok(PyRendered {
            inner: out,
            attribute_passes: passes,
        })
    }

    /// Renders `scene` from now on: another classification or shading of
    /// the same volume (the scene's own volume object), keeping the device
    /// state; the attribute pass reruns for the new transfer function.
    fn set_scene(&mut self, scene: PyRef<'_, PyScene>) -> PyResult<()> {
        if !scene.inner.volume.is(&self.scene.volume) {
            return Err(PyValueError::new_err(
                "a renderer renders one volume: this scene holds another (make a new Renderer \
                 for it, or build the scene from this renderer's scene's volume)",
            ));
        }
        self.renderer.set_transfer(scene.inner.transfer.clone());
        self.scene = scene.inner.clone();
        Ok(())
    }

    /// How many times the attribute pass has run on this renderer.
    #[getter]
    fn attribute_passes(&self) -> u32 {
        self.renderer.attribute_passes()
    }

    /// Vulkan validation errors reported so far (0 without the layer).
    #[getter]
    fn validation_errors(&self) -> u32 {
        self.ctx.as_ref().map_or(0, |c| c.validation_errors())
    }

    /// Whether the validation layer is on.
    #[getter]
    fn validation_enabled(&self) -> bool {
        self.ctx.as_ref().is_some_and(|c| c.validation_enabled())
    }

    /// The device's name ("cpu" for the CPU reference).
    #[getter]
    fn device(&self) -> String {
        match &self.ctx {
            Some(c) => c.device_name().to_string(),
            None => "cpu".into(),
        }
    }
}

/// One render's planes and statistics.
#[pyclass(name = "Rendered", module = "precast._precast", frozen)]
pub struct PyRendered {
    inner: Rendered,
    attribute_passes: u32,
}

/// `img` as an H x W float32 array.
fn plane<'py>(py: Python<'py>, img: &FloatImage) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let shape = (img.height as usize, img.width as usize);
    let a = Array2::from_shape_vec(shape, img.data.clone())
        .map_err(|e| PrecastError::new_err(format!("internal: image plane: {e}")))?;
    Ok(a.into_pyarray(py))
}

#[pymethods]
impl PyRendered {
    /// Intensity (gray levels, 0..255 scale), H x W; a colour render's luma.
    fn image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        plane(py, &self.inner.image)
    }

    /// A colour render's H x W x 4: R, G and B intensities and alpha = 1 -
    /// transmittance; None for a gray render.
    fn rgba<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray3<f32>>>> {
        let Some(rgb) = &self.inner.colour else {
            return Ok(None);
        };
        let t = &self.inner.transmittance;
        let (w, h) = (t.width as usize, t.height as usize);
        let mut data = Vec::with_capacity(w * h * 4);
        for i in 0..w * h {
            data.extend([
                rgb[0].data[i],
                rgb[1].data[i],
                rgb[2].data[i],
                1.0 - t.data[i],
            ]);
        }
        let a = Array3::from_shape_vec((h, w, 4), data)
            .map_err(|e| PrecastError::new_err(format!("internal: colour planes: {e}")))?;
        Ok(Some(a.into_pyarray(py)))
    }

    /// Transmittance left at the end of each ray, H x W.
    fn transmittance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        plane(py, &self.inner.transmittance)
    }

    /// Where each ray's opacity first passes 1/2 (world units from the eye;
    /// inf where it never does), H x W.
    fn depth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        plane(py, &self.inner.depth)
    }

    /// The per-pixel mode's a priori bound per pixel, else None.
    fn error_bound<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        self.inner
            .error_map
            .as_ref()
            .map(|m| plane(py, m))
            .transpose()
    }

    /// The per-pixel mode's a posteriori estimate per pixel, where the
    /// render made one, else None.
    fn error_estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        self.inner
            .error_estimate
            .as_ref()
            .map(|m| plane(py, m))
            .transpose()
    }

    /// The statistics (`render --json`'s line), with the renderer's
    /// attribute passes so far, as JSON.
    fn stats_json(&self) -> PyResult<String> {
        let mut v = serde_json::to_value(&self.inner.stats)
            .map_err(|e| PrecastError::new_err(e.to_string()))?;
        if let Some(m) = v.as_object_mut() {
            m.insert("attribute_passes".into(), self.attribute_passes.into());
        }
        Ok(v.to_string())
    }

    /// Writes the image as `precast render -o PATH` does.
    #[pyo3(signature = (path, png16=false, alpha=false))]
    fn save(&self, py: Python<'_>, path: PathBuf, png16: bool, alpha: bool) -> PyResult<()> {
        let r = &self.inner;
        py.detach(|| r.save(&path, png16, alpha)).map_err(lib_err)
    }

    /// The PNG `save` writes without `alpha`, as bytes.
    #[pyo3(signature = (png16=false))]
    fn png<'py>(&self, py: Python<'py>, png16: bool) -> PyResult<Bound<'py, PyBytes>> {
        let mut buf = Vec::new();
        self.inner
            .write_png(PngOut::Memory(&mut buf), png16)
            .map_err(lib_err)?;
        Ok(PyBytes::new(py, &buf))
    }
}
