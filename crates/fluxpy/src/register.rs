//! Bindings of `fluxcore::register`: homography estimation, parsing and the colour warp.
//! `python/fluxpy/register.py` checks and converts the array-likes.

use fluxcore::register::{estimate_homography as estimate, warp_rgb_into, Homography};
use fluxcore::{dispatch, OwnedColor};
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;

use crate::convert::PixelArray;
use crate::errors::{from_core, FormatError, ShapeError};

/// A homography from a 3x3 nested list (RGB to IR); errors as `fluxcore::Error`.
pub fn homography(m: [[f64; 3]; 3]) -> PyResult<Homography> {
    Homography::new(m).map_err(from_core)
}

/// `(matrix, rms_error, max_error)` of the homography mapping `rgb_points[i]` to
/// `ir_points[i]` (each a list of `[x, y]`).
#[pyfunction]
pub fn estimate_homography<'py>(
    py: Python<'py>,
    rgb_points: Vec<[f64; 2]>,
    ir_points: Vec<[f64; 2]>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, f64, f64)> {
    let e = py
        .allow_threads(|| estimate(&rgb_points, &ir_points))
        .map_err(from_core)?;
    let m = e.homography.matrix();
    let a = ndarray::Array2::from_shape_fn((3, 3), |(r, c)| m[r][c]);
    Ok((a.into_pyarray(py), e.rms_error, e.max_error))
}

/// The 3x3 matrix of a homography text file (three lines of three numbers).
#[pyfunction]
pub fn read_homography<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| FormatError::new_err(format!("cannot read {}: {e}", path.display())))?;
    let h: Homography = text.parse().map_err(|e: fluxcore::Error| {
        let err = from_core(e);
        // The file's name leads the message, as the CLI's does.
        let msg = format!("{}: {}", path.display(), err.value(py));
        PyErr::from_type(err.get_type(py), msg)
    })?;
    let m = h.matrix();
    Ok(ndarray::Array2::from_shape_fn((3, 3), |(r, c)| m[r][c]).into_pyarray(py))
}

/// The colour frame `rgb` (H, W, 3) warped onto an IR grid of `shape` through `homography`.
#[pyfunction]
pub fn warp_rgb<'py>(
    py: Python<'py>,
    rgb: &Bound<'py, PyAny>,
    homography: [[f64; 3]; 3],
    shape: (usize, usize),
) -> PyResult<Bound<'py, PyAny>> {
    let h = self::homography(homography)?;
    let a = PixelArray::extract_shaped(rgb, 3, "(H, W, 3)", "rgb")?;
    let Some(view) = a.color_view() else {
        return Err(ShapeError::new_err("rgb must have shape (H, W, 3)"));
    };
    let mut out: Option<OwnedColor> = None;
    py.allow_threads(|| warp_rgb_into(&h, view, shape, &mut out))
        .map_err(from_core)?;
    let Some(out) = out else {
        return Err(ShapeError::new_err("internal: no warped frame"));
    };
    Ok(dispatch!(out, a => a.into_pyarray(py).into_any()))
}
