//! Conversions between Rust values and Python objects: serde values through the `json` module
//! (dicts, lists, numbers, strings), images as numpy arrays (`uint8` H×W×3 RGB, depth
//! `float32` H×W, instance ids `uint32` H×W), points as tuples.

use image::RgbImage;
use nalgebra::Point3;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyString;

/// A serde value as Python objects (via JSON: non-finite floats become `None`).
pub fn to_py<T: serde::Serialize + ?Sized>(py: Python<'_>, value: &T) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PyValueError::new_err(format!("cannot convert a result to Python: {e}")))?;
    let loads = py.import("json")?.getattr("loads")?;
    Ok(loads.call1((text,))?.unbind())
}

/// A Python object (dict, list, str, numbers, bools, None) as a JSON value.
pub fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    let text = json_dumps(obj)?;
    serde_json::from_str(&text)
        .map_err(|e| PyValueError::new_err(format!("not JSON-compatible: {e}")))
}

/// `json.dumps(obj)`, with the Python error (TypeError for non-JSON objects) on failure.
pub fn json_dumps(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let dumps = obj.py().import("json")?.getattr("dumps")?;
    dumps.call1((obj,))?.extract()
}

/// An RGB image as a fresh `uint8` array of shape (height, width, 3), RGB order.
pub fn rgb_to_array<'py>(py: Python<'py>, img: &RgbImage) -> Bound<'py, PyArray3<u8>> {
    let (w, h) = img.dimensions();
    Array3::from_shape_vec((h as usize, w as usize, 3), img.as_raw().clone())
        .expect("an RgbImage holds height*width*3 bytes")
        .into_pyarray(py)
}

/// A row-major per-pixel buffer as an (height, width) array.
pub fn plane_to_array<'py, T: numpy::Element + Clone>(
    py: Python<'py>,
    data: &[T],
    width: u32,
    height: u32,
) -> Bound<'py, PyArray2<T>> {
    Array2::from_shape_vec((height as usize, width as usize), data.to_vec())
        .expect("a plane holds height*width values")
        .into_pyarray(py)
}

/// A `uint8` array of shape (H, W, 3) (any strides) as an RGB image; anything else is a clear
/// `TypeError`/`ValueError` naming what was given.
pub fn array_to_rgb(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<RgbImage> {
    let Ok(arr) = obj.cast::<PyArray3<u8>>() else {
        let desc = describe_array(obj);
        return Err(PyTypeError::new_err(format!(
            "{what} must be a numpy uint8 array of shape (height, width, 3) in RGB order; got {desc}"
        )));
    };
    let shape = arr.shape().to_vec();
    if shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (height, width, 3) with height, width >= 1; got {shape:?}"
        )));
    }
    let ro = arr.try_readonly().map_err(|e| {
        PyValueError::new_err(format!("{what}: the array is being written elsewhere: {e}"))
    })?;
    let view = ro.as_array();
    let data: Vec<u8> = view.iter().copied().collect(); // logical (row-major) order
    RgbImage::from_raw(shape[1] as u32, shape[0] as u32, data)
        .ok_or_else(|| PyValueError::new_err(format!("{what}: image too large")))
}

fn describe_array(obj: &Bound<'_, PyAny>) -> String {
    let shape = obj.getattr("shape").ok().map(|s| s.to_string());
    let dtype = obj.getattr("dtype").ok().map(|d| d.to_string());
    match (shape, dtype) {
        (Some(s), Some(d)) => format!("an array of shape {s} and dtype {d}"),
        _ => format!(
            "an object of type {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "?".into())
        ),
    }
}

/// A point from `(x, z)` (height `floor(x, z)`) or `(x, y, z)`.
pub fn point_from_py(
    obj: &Bound<'_, PyAny>,
    what: &str,
    floor: impl Fn(f32, f32) -> f32,
) -> PyResult<Point3<f32>> {
    if obj.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(format!(
            "{what} must be a tuple (x, z) or (x, y, z) of numbers in metres, not a string"
        )));
    }
    let v: Vec<f32> = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be a tuple (x, z) or (x, y, z) of numbers in metres; got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what} must be finite; got {v:?}"
        )));
    }
    match v.as_slice() {
        [x, z] => Ok(Point3::new(*x, floor(*x, *z), *z)),
        [x, y, z] => Ok(Point3::new(*x, *y, *z)),
        _ => Err(PyValueError::new_err(format!(
            "{what} must have 2 (x, z) or 3 (x, y, z) coordinates; got {}",
            v.len()
        ))),
    }
}

/// `[x, y, z]` of a point.
pub fn xyz(p: &Point3<f32>) -> [f32; 3] {
    [p.x, p.y, p.z]
}

/// `navmesh=` of the wheel: "auto" (the default), "build", "recast", or a `.navmesh` path
/// (a `str` or any path-like object).
pub(crate) fn navmesh_choice(
    v: Option<std::path::PathBuf>,
) -> PyResult<panonav_sim::NavMeshChoice> {
    v.as_deref()
        .map_or(std::borrow::Cow::Borrowed("auto"), |p| p.to_string_lossy())
        .parse()
        .map_err(crate::errors::value_err)
}
