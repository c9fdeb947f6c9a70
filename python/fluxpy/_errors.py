"""The exception tree of fluxpy. Every error fluxpy raises is a :class:`FluxError`.

The classes are made by the compiled module (so that Rust raises them directly); this
module names them for the Python code of the package.
"""

from __future__ import annotations

from ._fluxpy import (
    ConfigError,
    DtypeError,
    FluxError,
    FormatError,
    ModalityError,
    NonFiniteError,
    RegistrationError,
    ShapeError,
)

__all__ = [
    "ConfigError",
    "DtypeError",
    "FluxError",
    "FormatError",
    "MissingDependencyError",
    "ModalityError",
    "NonFiniteError",
    "RegistrationError",
    "ShapeError",
]


class MissingDependencyError(FluxError, ImportError):  # type: ignore[misc]
    """An optional dependency is not installed (the message says which extra installs it,
    such as ``pip install fluxpy[video]`` for PyAV)."""

