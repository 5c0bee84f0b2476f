//! Image helpers on numpy arrays: `panonav.dot_matrix` (the SCAFFOLD dot lattice the MLLM
//! parser draws over each view).

use crate::convert::{array_to_rgb, rgb_to_array};
use crate::errors::value_err;
use numpy::PyArray3;
use panonav_panorama::{draw_dot_matrix, DotGrid};
use pyo3::prelude::*;

/// Draws the SCAFFOLD dot matrix (rows x cols labelled dots) over an RGB image.
///
/// image: a numpy uint8 array of shape (height, width, 3), RGB order. Returns a new array of
/// the same shape; the input is not modified.
#[pyfunction]
#[pyo3(signature = (image, rows=6, cols=6))]
pub fn dot_matrix<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    rows: u8,
    cols: u8,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let grid = DotGrid::new(rows, cols).map_err(|e| value_err(e.to_string()))?;
    let img = array_to_rgb(image, "image")?;
    let out = py.detach(move || draw_dot_matrix(&img, grid));
    Ok(rgb_to_array(py, &out))
}
