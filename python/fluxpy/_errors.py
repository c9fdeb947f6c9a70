"""The exception tree of fluxpy. Every error fluxpy raises is a :class:`FluxError`."""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "DtypeError",
    "FluxError",
    "FormatError",
    "ModalityError",
    "NonFiniteError",
    "ShapeError",
]


class FluxError(Exception):
    """Base class of every error raised by fluxpy."""


class ConfigError(FluxError, ValueError):
    """A parameter is out of its allowed range."""


class ShapeError(FluxError, ValueError):
    """An array has the wrong number of dimensions, no pixels, or another size than expected."""


class DtypeError(FluxError, TypeError):
    """An array has an unsupported dtype, or another dtype than the stream started with."""


class NonFiniteError(FluxError, ValueError):
    """A float frame holds NaN or an infinity."""


class ModalityError(FluxError, ValueError):
    """RGB frames were given for some frames of a stream and not for others."""


class FormatError(FluxError, ValueError):
    """A file does not hold what its format requires (a MOTChallenge text file, a mask image)."""
