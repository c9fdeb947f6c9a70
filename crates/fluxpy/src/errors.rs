//! Maps `fluxcore::Error` to the exception tree of `fluxpy._errors` (rooted at `FluxError`).
//!
//! The classes live in Python because shape errors must subclass both `FluxError` and
//! `ValueError`, which `create_exception!` cannot express.

use fluxcore::Error;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// Builds an instance of `fluxpy._errors.<class>` with `msg`.
pub fn raise(py: Python<'_>, class: &str, msg: String) -> PyErr {
    match py.import("fluxpy._errors").and_then(|m| m.getattr(class)) {
        Ok(cls) => match cls.call1((msg.clone(),)) {
            Ok(inst) => PyErr::from_value(inst),
            Err(e) => e,
        },
        // Only reachable when the package is broken; still say what happened.
        Err(_) => PyRuntimeError::new_err(format!("{class}: {msg}")),
    }
}

/// Converts a core error into the matching Python exception.
pub fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let class = match &e {
        Error::Config(_) => "ConfigError",
        Error::EmptyFrame { .. }
        | Error::ShapeMismatch { .. }
        | Error::SizeMismatch { .. }
        | Error::ArrayShape { .. }
        | Error::OutputSize { .. } => "ShapeError",
        Error::DtypeMismatch { .. } => "DtypeError",
        Error::Modality { .. } => "ModalityError",
        Error::NonFinite { .. } => "NonFiniteError",
    };
    raise(py, class, e.to_string())
}
