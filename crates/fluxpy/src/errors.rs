//! fluxpy's exception tree (rooted at `FluxError`) and the one mapping of
//! `fluxcore::Error` onto it.
//!
//! Every class is made by `create_exception!` with `FluxError` as its base, so Rust code
//! raises it by type (`ShapeError::new_err(msg)`). Most classes are also builtin errors
//! (`ShapeError` is a `ValueError`, `DtypeError` a `TypeError`), which `create_exception!`
//! cannot say (one base only): [`register`] adds that second base when the module is
//! initialised, before any of them can be raised.

use fluxcore::Error;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};

create_exception!(
    fluxpy,
    FluxError,
    PyException,
    "Base class of every error raised by fluxpy."
);
create_exception!(
    fluxpy,
    ConfigError,
    FluxError,
    "A parameter is unknown, of the wrong type, or out of its allowed range."
);
create_exception!(
    fluxpy,
    ShapeError,
    FluxError,
    "An array has the wrong number of dimensions, no pixels, or another size than expected."
);
create_exception!(
    fluxpy,
    DtypeError,
    FluxError,
    "An array has an unsupported dtype, or another dtype than the stream started with."
);
create_exception!(
    fluxpy,
    NonFiniteError,
    FluxError,
    "A float frame holds NaN or an infinity."
);
create_exception!(
    fluxpy,
    ModalityError,
    FluxError,
    "RGB frames were given for some frames of a stream and not for others."
);
create_exception!(
    fluxpy,
    FormatError,
    FluxError,
    "A file does not hold what its format requires (a MOTChallenge text file, a mask image)."
);
create_exception!(
    fluxpy,
    RegistrationError,
    FluxError,
    "A homography cannot be used (wrong count of numbers, non-finite, singular) or point pairs \
     do not determine one (fewer than 4, duplicated, collinear)."
);

/// Adds every exception class to `m`, each `FluxError` subclass also deriving from its
/// builtin error (`FluxError` first, so the method resolution order is the one of
/// `class ShapeError(FluxError, ValueError)`).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let flux = py.get_type::<FluxError>();
    m.add("FluxError", &flux)?;
    let classes: [(&str, Bound<'_, PyType>, Bound<'_, PyType>); 7] = [
        (
            "ConfigError",
            py.get_type::<ConfigError>(),
            py.get_type::<PyValueError>(),
        ),
        (
            "ShapeError",
            py.get_type::<ShapeError>(),
            py.get_type::<PyValueError>(),
        ),
        (
            "DtypeError",
            py.get_type::<DtypeError>(),
            py.get_type::<PyTypeError>(),
        ),
        (
            "NonFiniteError",
            py.get_type::<NonFiniteError>(),
            py.get_type::<PyValueError>(),
        ),
        (
            "ModalityError",
            py.get_type::<ModalityError>(),
            py.get_type::<PyValueError>(),
        ),
        (
            "FormatError",
            py.get_type::<FormatError>(),
            py.get_type::<PyValueError>(),
        ),
        (
            "RegistrationError",
            py.get_type::<RegistrationError>(),
            py.get_type::<PyValueError>(),
        ),
    ];
    for (name, class, builtin) in classes {
        if !class.is_subclass(&builtin)? {
            class.setattr("__bases__", PyTuple::new(py, [&flux, &builtin])?)?;
        }
        m.add(name, class)?;
    }
    Ok(())
}

/// The Python exception of a core error: its class by variant, its message the error's.
///
/// The one mapping of `fluxcore::Error` (a function, not `From`: both types are foreign).
pub fn from_core(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::Config(_) => ConfigError::new_err(msg),
        Error::EmptyFrame { .. }
        | Error::ShapeMismatch { .. }
        | Error::SizeMismatch { .. }
        | Error::ArrayShape { .. }
        | Error::EmptyVideo { .. }
        | Error::OutputSize { .. }
        | Error::RoiSize { .. }
        | Error::EmptyRoi { .. } => ShapeError::new_err(msg),
        Error::Homography(_) | Error::DegeneratePoints(_) => RegistrationError::new_err(msg),
        Error::DtypeMismatch { .. } => DtypeError::new_err(msg),
        Error::Modality { .. } => ModalityError::new_err(msg),
        Error::NonFinite { .. } | Error::OutOfRange { .. } => NonFiniteError::new_err(msg),
    }
}
