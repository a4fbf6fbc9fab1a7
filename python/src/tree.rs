//! Python values as the trees the library reads scene tables from
//! (`serde_json::Value`): dicts are tables, lists and tuples arrays, and
//! numbers, strings, booleans and paths themselves. numpy scalars and
//! arrays go through `tolist()`. A value no scene file can hold (NaN, an
//! infinity, a set, an object) is a `ValueError` naming where it sits.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::Value;

/// `obj` as a tree; `at` names its place in errors (`camera.eye[1]`).
pub fn to_value(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<Value> {
    let bad = |what: String| PyValueError::new_err(format!("{at}: {what}"));
    if obj.is_none() {
        return Ok(Value::Null);
    }
    // bool before int: Python's bool is an int.
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
        return Err(bad(format!("{obj} is too large")));
    }
    if obj.is_instance_of::<PyFloat>() {
        let v: f64 = obj.extract()?;
        return serde_json::Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| bad(format!("{v} is not a finite number")));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            let Ok(key) = k.cast::<PyString>() else {
                return Err(bad(format!("a key must be a string, got {}", k.repr()?)));
            };
            let key = key.to_str()?.to_owned();
            let place = if at.is_empty() {
                key.clone()
            } else {
                format!("{at}.{key}")
            };
            map.insert(key, to_value(&v, &place)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            items.push(to_value(&v?, &format!("{at}[{i}]"))?);
        }
        return Ok(Value::Array(items));
    }
    // os.PathLike (pathlib.Path): its path.
    if obj.hasattr("__fspath__")? {
        let os = obj.py().import("os")?;
        return to_value(&os.call_method1("fspath", (obj,))?, at);
    }
    // numpy scalars and arrays.
    if obj.hasattr("tolist")? {
        let plain = obj.call_method0("tolist")?;
        if !plain.is(obj) {
            return to_value(&plain, at);
        }
    }
    Err(bad(format!(
        "a {} is not a value a scene holds (numbers, strings, booleans, lists and dicts are)",
        obj.get_type().name()?
    )))
}

/// The keyword arguments `kwargs` as one table (empty for none).
pub fn table(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Value> {
    match kwargs {
        Some(d) => to_value(d.as_any(), ""),
        None => Ok(Value::Object(serde_json::Map::new())),
    }
}
