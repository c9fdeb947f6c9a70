//! Bindings of the `fluxtrack` command's library: `track_folder` runs `fluxtrack track`
//! in-process (same argument parser, same checks, same writer: byte-identical outputs),
//! with the GIL released.
//!
//! No signal handler is installed (the library never installs one): a call is not stopped
//! by Ctrl-C until its sequence is done, and a process killed during a call leaves only
//! hidden staging entries (`.NAME.partial-<pid>`) that the next run into that folder removes.

use fluxtrack::error::CliError;
use fluxtrack::track::TrackSummary;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{from_core, ConfigError, FluxError, FormatError, ShapeError};

/// Event kinds in the order of `fluxtrack::track::EventCounts`.
const EVENT_KINDS: [fluxcore::EventKind; 6] = [
    fluxcore::EventKind::Appearance,
    fluxcore::EventKind::Disappearance,
    fluxcore::EventKind::Merge,
    fluxcore::EventKind::Split,
    fluxcore::EventKind::Stop,
    fluxcore::EventKind::Start,
];

/// The Python exception of a CLI error: bad arguments and config files are `ConfigError`,
/// frames of another size `ShapeError`, undecodable or unsupported images `FormatError`,
/// the core's errors their usual classes, the rest (missing folders, I/O) `FluxError`.
fn cli_error(e: CliError) -> PyErr {
    let msg = e.to_string();
    match e {
        CliError::Flux(core) => from_core(core),
        CliError::Usage(_) | CliError::ConfigFile { .. } => ConfigError::new_err(msg),
        CliError::SizeMismatch { .. } => ShapeError::new_err(msg),
        CliError::Decode { .. }
        | CliError::UnsupportedPixel { .. }
        | CliError::DepthMismatch { .. } => FormatError::new_err(msg),
        _ => FluxError::new_err(msg),
    }
}

fn summary_dict<'py>(py: Python<'py>, s: &TrackSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let wall = s.wall.as_secs_f64();
    d.set_item("frames", s.frames)?;
    d.set_item("wall_seconds", wall)?;
    d.set_item(
        "fps",
        if wall > 0.0 {
            s.frames as f64 / wall
        } else {
            f64::INFINITY
        },
    )?;
    let stages = PyDict::new(py);
    for (name, t) in ["motion", "segment", "track"].iter().zip(s.stages) {
        stages.set_item(name, t.as_secs_f64())?;
    }
    d.set_item("stage_seconds", stages)?;
    let io = PyDict::new(py);
    io.set_item("read", s.io.read.map(|t| t.as_secs_f64()))?;
    io.set_item("read_wait", s.io.read_wait.as_secs_f64())?;
    io.set_item("write", s.io.write.write.as_secs_f64())?;
    io.set_item("sync", s.io.write.sync.as_secs_f64())?;
    io.set_item("write_wait", s.io.write.waited.as_secs_f64())?;
    io.set_item("publish", s.io.publish.as_secs_f64())?;
    d.set_item("io_seconds", io)?;
    d.set_item("objects", s.objects)?;
    d.set_item("pruned", s.pruned)?;
    let events = PyDict::new(py);
    for (kind, n) in EVENT_KINDS.iter().zip(s.events) {
        events.set_item(kind.as_str(), n)?;
    }
    d.set_item("events", events)?;
    d.set_item("threshold", s.motion.threshold)?;
    d.set_item("noise_sigma", s.motion.noise_sigma)?;
    d.set_item("out", s.out.to_string_lossy().into_owned())?;
    d.set_item("text", s.to_string())?;
    Ok(d)
}

/// Runs `fluxtrack track` with the arguments `argv` (those after `fluxtrack track`) in this
/// process, the GIL released; returns its summary as a dict.
#[pyfunction]
pub fn track_folder<'py>(py: Python<'py>, argv: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
    let summary = py
        .allow_threads(|| fluxtrack::track_argv(argv))
        .map_err(cli_error)?;
    summary_dict(py, &summary)
}

/// The images of a folder in the order `fluxtrack` reads them (natural order of the names).
#[pyfunction]
pub fn list_images(dir: std::path::PathBuf) -> PyResult<Vec<std::path::PathBuf>> {
    fluxtrack::io::list_images(&dir).map_err(cli_error)
}
