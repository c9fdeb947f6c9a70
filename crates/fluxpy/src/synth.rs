//! Bindings of `fluxsynth`: the registered IR + RGB scene generator.
//!
//! Its errors are raised as `ConfigError`, with the message they had when the generator
//! was part of `fluxcore`.

use fluxsynth::{self as synth, SceneName};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4};
use pyo3::prelude::*;

use crate::errors::from_core;
use crate::threads;

/// The generator's error as the `ConfigError` of a bad argument.
fn synth_error(e: synth::Error) -> PyErr {
    from_core(fluxcore::Error::Config(e.to_string()))
}

/// Columns of the box table returned by `synth_scene`.
const BOX_COLUMNS: usize = 7;

/// `(ir, rgb, labels, cdnet, boxes, visibility, hot_spots)`.
type SceneArrays<'py> = (
    Bound<'py, PyArray3<u8>>,
    Bound<'py, PyArray4<u8>>,
    Bound<'py, PyArray3<u32>>,
    Bound<'py, PyArray3<u8>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray2<bool>>,
);

/// Renders a scene (the GIL is released meanwhile). Returns `(ir (T, H, W) uint8, rgb
/// (T, H, W, 3) uint8, labels (T, H, W) uint32, cdnet (T, H, W) uint8, boxes (N, 7) int64
/// with columns frame (0-based), id, x, y, w, h, MOT17 class, visibility (N,) float32,
/// hot_spots (H, W) bool)`. With `objects=False`, the same sequence without its objects.
#[pyfunction]
#[pyo3(signature = (name, n_frames, height, width, seed, objects=true))]
pub fn synth_scene<'py>(
    py: Python<'py>,
    name: &str,
    n_frames: usize,
    height: usize,
    width: usize,
    seed: u64,
    objects: bool,
) -> PyResult<SceneArrays<'py>> {
    let scene_name: SceneName = name.parse().map_err(synth_error)?;
    let rendered = py.allow_threads(|| {
        threads::run(|| {
            if objects {
                synth::scene(scene_name, n_frames, height, width, seed)
            } else {
                synth::scene_background(scene_name, n_frames, height, width, seed)
            }
        })
    });
    let s = rendered.map_err(synth_error)?;
    let mut table = Array2::<i64>::zeros((s.boxes.len(), BOX_COLUMNS));
    for (mut row, b) in table.rows_mut().into_iter().zip(&s.boxes) {
        let values = [
            b.frame as i64,
            i64::from(b.id),
            b.x as i64,
            b.y as i64,
            b.w as i64,
            b.h as i64,
            i64::from(b.class.mot_class()),
        ];
        for (dst, v) in row.iter_mut().zip(values) {
            *dst = v;
        }
    }
    let visibility: Array1<f32> = s.boxes.iter().map(|b| b.visibility).collect();
    Ok((
        s.ir.into_pyarray(py),
        s.rgb.into_pyarray(py),
        s.labels.into_pyarray(py),
        s.cdnet.into_pyarray(py),
        table.into_pyarray(py),
        visibility.into_pyarray(py),
        s.hot_spots.into_pyarray(py),
    ))
}

/// The scene names, in `fluxsynth`'s order.
#[pyfunction]
pub fn synth_scene_names() -> Vec<&'static str> {
    SceneName::ALL.iter().map(|n| n.as_str()).collect()
}
