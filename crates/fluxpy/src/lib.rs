//! pyo3 bindings of `fluxcore`: conversion, error mapping, GIL release. No algorithms here.

mod convert;
mod errors;
mod flux;
mod segment;
mod synth;
mod threads;
mod track;

use pyo3::prelude::*;

/// The compiled part of the `fluxpy` package.
#[pymodule]
fn _fluxpy(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<flux::PyFluxTensor>()?;
    m.add_class::<flux::PyFluxFrame>()?;
    m.add_function(wrap_pyfunction!(flux::flux_video, m)?)?;
    m.add_class::<segment::PySegmenter>()?;
    m.add_function(wrap_pyfunction!(segment::edge_indicators, m)?)?;
    m.add_function(wrap_pyfunction!(segment::signed_distance, m)?)?;
    m.add_function(wrap_pyfunction!(segment::levelset_step, m)?)?;
    m.add_function(wrap_pyfunction!(segment::shape_split, m)?)?;
    m.add_class::<track::PyTracker>()?;
    m.add_function(wrap_pyfunction!(synth::synth_scene, m)?)?;
    m.add_function(wrap_pyfunction!(synth::synth_scene_names, m)?)?;
    m.add_function(wrap_pyfunction!(threads::set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(threads::get_num_threads, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
