//! numpy arrays in: dtype and dimension checks with clear errors, zero-copy views.

use std::marker::PhantomData;

use fluxcore::dispatch;
use fluxcore::frame::{Pixels, StorageOf, VideoView};
use fluxcore::{ColorView, FrameView};
use ndarray::{Ix2, Ix3};
use numpy::{
    PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{DtypeError, ShapeError};

/// Storage family of borrowed numpy arrays of any dimension: `PyReadonlyArrayDyn<'py, T>`.
pub struct Numpy<'py>(PhantomData<&'py ()>);

impl<'py> StorageOf<u8> for Numpy<'py> {
    type Of = PyReadonlyArrayDyn<'py, u8>;
}

impl<'py> StorageOf<u16> for Numpy<'py> {
    type Of = PyReadonlyArrayDyn<'py, u16>;
}

impl<'py> StorageOf<f32> for Numpy<'py> {
    type Of = PyReadonlyArrayDyn<'py, f32>;
}

/// A borrowed numpy array of an accepted pixel type (uint8, uint16, float32).
pub struct PixelArray<'py>(Pixels<Numpy<'py>>);

impl<'py> PixelArray<'py> {
    /// Accepts a numpy array of `ndim` dimensions; `what` names it in errors.
    pub fn extract(obj: &Bound<'py, PyAny>, ndim: usize, what: &str) -> PyResult<Self> {
        let want = if ndim == 2 { "(H, W)" } else { "(T, H, W)" };
        Self::extract_shaped(obj, ndim, want, what)
    }

    /// As [`PixelArray::extract`], with `want` describing the expected shape in errors.
    pub fn extract_shaped(
        obj: &Bound<'py, PyAny>,
        ndim: usize,
        want: &str,
        what: &str,
    ) -> PyResult<Self> {
        let untyped = obj.downcast::<PyUntypedArray>().map_err(|_| {
            DtypeError::new_err(format!(
                "{what} must be a numpy array, got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
        if untyped.ndim() != ndim {
            let shape = untyped.shape().to_vec();
            return Err(ShapeError::new_err(format!(
                "{what} must have shape {want}, got an array of shape {shape:?}"
            )));
        }
        if let Ok(a) = obj.downcast::<PyArrayDyn<u8>>() {
            return Ok(PixelArray(Pixels::U8(a.readonly())));
        }
        if let Ok(a) = obj.downcast::<PyArrayDyn<u16>>() {
            return Ok(PixelArray(Pixels::U16(a.readonly())));
        }
        if let Ok(a) = obj.downcast::<PyArrayDyn<f32>>() {
            return Ok(PixelArray(Pixels::F32(a.readonly())));
        }
        let dtype = untyped
            .dtype()
            .str()
            .map(|s| s.to_string())
            .unwrap_or_else(|_| "?".into());
        Err(DtypeError::new_err(format!("{what} must be uint8, uint16 or float32, got dtype {dtype}; convert it with .astype(np.float32)"),
        ))
    }

    /// The array as a 2-D frame view (None when it is not 2-D; checked in `extract`).
    pub fn frame_view(&self) -> Option<FrameView<'_>> {
        Some(dispatch!(map &self.0, a => a.as_array().into_dimensionality::<Ix2>().ok()?))
    }

    /// The array as an `(H, W, 3)` colour view (None when it is not 3-D).
    pub fn color_view(&self) -> Option<ColorView<'_>> {
        Some(dispatch!(map &self.0, a => a.as_array().into_dimensionality::<Ix3>().ok()?))
    }

    /// Shape of the array.
    pub fn shape(&self) -> Vec<usize> {
        dispatch!(&self.0, a => a.shape().to_vec())
    }

    /// The array as a 3-D video view (None when it is not 3-D; checked in `extract`).
    pub fn video_view(&self) -> Option<VideoView<'_>> {
        Some(dispatch!(map &self.0, a => a.as_array().into_dimensionality::<Ix3>().ok()?))
    }
}
