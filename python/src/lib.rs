//! `precast._precast`: the native module of the Python package `precast`.
//!
//! Thin bindings over the library: a volume from a numpy array or a file,
//! a scene from a file or from a tree with the scene file's structure, a
//! renderer that keeps its attributes across renders, and a render's
//! planes as numpy arrays. Everything a user gives passes through the
//! library's own readers and checks (`Scene::from_value`,
//! `RenderOptions::with_keys`), so a key, a range and a message are the
//! CLI's. The typed, documented API is the pure-Python layer
//! (`python/precast/__init__.py`); this module is private to it.
//!
//! Errors: what the caller passed (an array, a dict, a keyword) that the
//! library refuses raises `ValueError`; what goes wrong in the library
//! (a file, the device, a render) raises `precast.PrecastError`. No input
//! reaches a panic: the library returns errors, and the module's entry
//! points catch nothing else because nothing else is thrown.

use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

mod array;
mod render;
mod scene;
mod tree;

pyo3::create_exception!(
    _precast,
    PrecastError,
    PyException,
    "An error of the precast library: a file it cannot read, a device it cannot use, a render that failed."
);

/// The library's error as `PrecastError`.
fn lib_err(e: precast::error::Error) -> PyErr {
    PrecastError::new_err(e.to_string())
}

/// The library's error about something the caller passed, as `ValueError`
/// (scene trees, keywords and arrays), else as `PrecastError`.
fn arg_err(e: precast::error::Error) -> PyErr {
    use precast::error::Error;
    match e {
        Error::Scene { msg, .. } => PyValueError::new_err(msg),
        Error::Options(msg) => PyValueError::new_err(format!("invalid render option: {msg}")),
        Error::Volume(precast::volume::VolumeError::Invalid(msg)) => PyValueError::new_err(msg),
        other => lib_err(other),
    }
}

/// Every Vulkan device with whether precast can use it (`precast info`):
/// (index, name, kind, api_version, driver, usable, reason).
#[pyfunction]
fn devices() -> PyResult<Vec<(usize, String, String, String, String, bool, Option<String>)>> {
    let list = precast::gpu::Context::list_devices().map_err(|e| lib_err(e.into()))?;
    Ok(list
        .into_iter()
        .map(|d| {
            (
                d.index,
                d.name,
                d.kind,
                d.api_version,
                d.driver,
                d.usable,
                d.reason,
            )
        })
        .collect())
}

#[pymodule]
fn _precast(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PrecastError", m.py().get_type::<PrecastError>())?;
    m.add_function(wrap_pyfunction!(devices, m)?)?;
    m.add_class::<scene::PyVolume>()?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<render::PyRenderer>()?;
    m.add_class::<render::PyRendered>()?;
    Ok(())
}
