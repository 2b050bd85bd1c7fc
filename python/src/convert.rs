//! Between Python objects and the core's types: JSON-like values both ways,
//! float vectors from anything array-like, the core's errors as `ValueError`.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use pyo3::IntoPyObjectExt;
use serde_json::{Map, Number, Value};

/// A `ValueError` carrying the core's message.
pub fn value_error(message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(message.to_string())
}

/// A 1-D float vector from a numpy array, a list or a tuple (ints are
/// converted; the core's own checks judge length and finiteness).
pub type Floats<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

pub fn floats(x: &Floats<'_>) -> Vec<f64> {
    x.as_array().to_vec()
}

/// `x` as exactly `N` finite numbers, `name` in the error.
pub fn fixed<const N: usize>(name: &str, x: &[f64]) -> PyResult<[f64; N]> {
    let a: [f64; N] = x
        .try_into()
        .map_err(|_| value_error(format!("{name} has {} numbers, it needs {N}", x.len())))?;
    if let Some(i) = a.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!("{name}[{i}] is not finite")));
    }
    Ok(a)
}

/// A finite number, `name` in the error.
pub fn finite(name: &str, x: f64) -> PyResult<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(value_error(format!("{name} must be finite, not {x}")))
    }
}

/// A JSON value as the Python object `json.loads` would give.
pub fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_bound_py_any(py)?,
            (None, Some(u)) => u.into_bound_py_any(py)?,
            _ => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A Python object of dicts, lists, strings, numbers, booleans and `None`
/// as a JSON value; NaN, infinities and other types are refused.
pub fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        return Ok(Value::from(obj.extract::<u64>()?));
    }
    if let Ok(x) = obj.extract::<f64>() {
        return Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| value_error(format!("{x} is not a finite number (JSON has none)")));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_string()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut m = Map::new();
        for (k, x) in d.iter() {
            let key = k
                .cast::<PyString>()
                .map_err(|_| value_error(format!("a key {k} is not a string")))?;
            m.insert(key.to_str()?.to_string(), from_py(&x)?);
        }
        return Ok(Value::Object(m));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj
            .try_iter()?
            .map(|x| from_py(&x?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(Value::Array(items));
    }
    Err(value_error(format!(
        "{} is not JSON-like (dicts, lists, strings, numbers, booleans, None)",
        obj.get_type().name()?
    )))
}

/// A 3-vector as a numpy array.
pub fn vec3<'py>(py: Python<'py>, v: &nalgebra::Vector3<f64>) -> Bound<'py, PyAny> {
    Array1::from(vec![v.x, v.y, v.z])
        .into_pyarray(py)
        .into_any()
}

pub fn array1<'py>(py: Python<'py>, x: &[f64]) -> Bound<'py, PyAny> {
    Array1::from(x.to_vec()).into_pyarray(py).into_any()
}

/// A matrix as a 2-D numpy array (row-major, as numpy indexes it).
pub fn matrix<'py>(py: Python<'py>, m: &nalgebra::DMatrix<f64>) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(r, c)| m[(r, c)])
        .into_pyarray(py)
        .into_any()
}

/// Rows of `N` numbers as an `(n, N)` array.
pub fn rows<'py, const N: usize>(py: Python<'py>, x: &[[f64; N]]) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((x.len(), N), |(r, c)| x[r][c])
        .into_pyarray(py)
        .into_any()
}

/// Per row four 3-vectors, as an `(n, 4, 3)` array.
pub fn quads<'py>(py: Python<'py>, x: &[[[f64; 3]; 4]]) -> Bound<'py, PyAny> {
    Array3::from_shape_fn((x.len(), 4, 3), |(r, k, c)| x[r][k][c])
        .into_pyarray(py)
        .into_any()
}
