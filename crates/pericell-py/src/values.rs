//! Values across the boundary: Python objects to TOML values (configs and
//! overrides), JSON (summaries, reports) to Python objects, and numpy
//! arrays.

use crate::errors::Failure;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// `obj` as a TOML value; `key` (dotted) names it in errors. Python bools
/// become `true`/`false`, ints and floats TOML numbers, `str` and
/// `os.PathLike` strings, sequences and numpy arrays arrays, dicts
/// tables; `None` has no TOML form and is refused.
pub fn toml_value(obj: &Bound<'_, PyAny>, key: &str) -> Result<toml::Value, Failure> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.is_truthy().unwrap_or(false)));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| bad(key, "is an integer beyond 64 bits"));
    }
    if obj.is_instance_of::<PyFloat>() {
        return obj
            .extract::<f64>()
            .map(toml::Value::Float)
            .map_err(|_| bad(key, "is not a float"));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_string()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return toml_table(d, key).map(toml::Value::Table);
    }
    if obj.is_none() {
        return Err(bad(
            key,
            "is None, which has no TOML form; leave the key out instead",
        ));
    }
    if obj.hasattr("__fspath__").unwrap_or(false) {
        let path: std::path::PathBuf = obj
            .extract()
            .map_err(|_| bad(key, "is a path that is not valid text"))?;
        return Ok(toml::Value::String(path.to_string_lossy().into_owned()));
    }
    // numpy arrays and scalars: their plain Python form.
    if obj.hasattr("tolist").unwrap_or(false) {
        let plain = obj
            .call_method0("tolist")
            .map_err(|_| bad(key, "could not be converted with .tolist()"))?;
        return toml_value(&plain, key);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj.try_iter().map_err(|_| bad(key, "is not iterable"))?;
        let mut array = Vec::new();
        for (i, item) in items.enumerate() {
            let item = item.map_err(|_| bad(key, "could not be iterated"))?;
            array.push(toml_value(&item, &format!("{key}[{i}]"))?);
        }
        return Ok(toml::Value::Array(array));
    }
    let type_name = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    Err(bad(
        key,
        &format!("is a {type_name}, which has no TOML form"),
    ))
}

/// A dict with string keys as a TOML table; `prefix` is its dotted key
/// (empty at the top).
pub fn toml_table(d: &Bound<'_, PyDict>, prefix: &str) -> Result<toml::Table, Failure> {
    let mut table = toml::Table::new();
    for (k, v) in d.iter() {
        let name: String = k
            .extract()
            .map_err(|_| bad(prefix, "has a key that is not a string"))?;
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        table.insert(name, toml_value(&v, &key)?);
    }
    Ok(table)
}

fn bad(key: &str, what: &str) -> Failure {
    let key = if key.is_empty() { "the config" } else { key };
    Failure::config(format!("`{key}` {what}"), Some(key))
}

/// JSON text as a Python object, by `json.loads` (objects become dicts in
/// the order of the text).
pub fn py_of_json_text<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// Any serializable value as a Python object, through JSON (keys in the
/// order of its fields, as in the files pericell writes).
pub fn py_of<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py_of_json_text(py, &text)
}

/// A JSON file written by pericell, as a Python object.
pub fn py_of_json_file<'py>(
    py: Python<'py>,
    path: &std::path::Path,
) -> PyResult<Bound<'py, PyAny>> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Failure {
            message: format!("cannot read `{}`: {e}", path.display()),
            kind: "io",
            location: pericell_studies::error::Location {
                file: Some(path.to_path_buf()),
                ..Default::default()
            },
            index: None,
        }
        .to_py(py)
    })?;
    py_of_json_text(py, &text)
}

/// Rows as a 2-D float64 array (`rows × N`).
pub fn matrix<'py, const N: usize>(
    py: Python<'py>,
    rows: &[[f64; N]],
) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let dims = [rows.len(), N];
    // The length is rows × N by construction, so the reshape cannot fail.
    PyArray1::from_vec(py, flat)
        .reshape(dims)
        .unwrap_or_else(|_| PyArray2::zeros(py, dims, false))
}

/// A sequence of numbers (list, tuple, numpy array) as floats; `what`
/// names the argument in errors.
pub fn floats(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let plain = if obj.hasattr("tolist")? {
        obj.call_method0("tolist")?
    } else {
        obj.clone()
    };
    if let Ok(x) = plain.extract::<f64>() {
        return Ok(vec![x]);
    }
    plain.extract::<Vec<f64>>().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!("{what}: give a sequence of numbers"))
    })
}
