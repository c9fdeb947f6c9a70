"""IR ↔ RGB registration by a homography, as the paper registers its two sensors.

A homography here maps RGB pixel coordinates to IR pixel coordinates: ``(x, y)`` with
``x`` the column and ``y`` the row, 0-based, pixel centres at integer coordinates (the
convention of OpenCV's ``findHomography`` and ``warpPerspective``). Give it to
:class:`fluxpy.Tracker` (``homography=H``) and the colour frames, of any size, are warped
onto the IR grid before fusion.

>>> import numpy as np, fluxpy
>>> rgb = [[0, 0], [639, 0], [639, 479], [0, 479]]
>>> ir = [[10, 5], [329.5, 5], [329.5, 244.5], [10, 244.5]]
>>> h, rms, worst = fluxpy.estimate_homography(rgb, ir)
>>> np.allclose(h @ [320, 240, 1], [170, 125, 1]) and worst < 1e-6
True
"""

from __future__ import annotations

import os
from typing import NamedTuple, Union

import numpy as np
import numpy.typing as npt

from . import _fluxpy
from ._errors import ShapeError

__all__ = [
    "HomographyEstimate",
    "as_homography",
    "estimate_homography",
    "read_homography",
    "warp_rgb",
]

PathLike = Union[str, "os.PathLike[str]"]


class HomographyEstimate(NamedTuple):
    """What :func:`estimate_homography` returns (a tuple: ``h, rms, worst = ...``)."""

    homography: npt.NDArray[np.float64]
    """The (3, 3) matrix, RGB to IR, scaled so that its bottom-right entry is 1."""
    rms_error: float
    """Root mean square distance (IR pixels) between each IR point and its RGB point mapped
    through the homography."""
    max_error: float
    """The largest of those distances."""


def _points(points: npt.ArrayLike, what: str) -> list[list[float]]:
    a = np.asarray(points, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ShapeError(f"{what} must have shape (N, 2), [x, y] per point, got {a.shape}")
    return a.tolist()


def as_homography(homography: npt.ArrayLike) -> list[list[float]]:
    """A (3, 3) array-like as the nested list the compiled module takes.

    Raises
    ------
    ShapeError
        When it is not 3x3.
    """
    a = np.asarray(homography, dtype=np.float64)
    if a.shape != (3, 3):
        raise ShapeError(f"a homography must have shape (3, 3), got {a.shape}")
    return a.tolist()


def estimate_homography(rgb_points: npt.ArrayLike, ir_points: npt.ArrayLike) -> HomographyEstimate:
    """The homography mapping each RGB point onto its IR point (normalised DLT).

    Parameters
    ----------
    rgb_points : array-like, shape (N, 2)
        ``[x, y]`` of N >= 4 points in the colour frame (pixel coordinates, module docs).
    ir_points : array-like, shape (N, 2)
        The same scene points in the IR frame, in the same order.

    Returns
    -------
    HomographyEstimate
        ``(homography, rms_error, max_error)``: the (3, 3) float64 matrix and the
        reprojection error in IR pixels. Exact for 4 points in general position, least
        squares (in the algebraic error, after Hartley's normalisation) for more.

    Raises
    ------
    RegistrationError
        (a ``ValueError``) for fewer than 4 pairs, a point given twice, all points (or with
        4 pairs, 3 of them) on one line, or pairs that determine no single homography; the
        message says which.
    ShapeError
        When the points are not (N, 2).
    """
    rgb = _points(rgb_points, "rgb_points")
    ir = _points(ir_points, "ir_points")
    h, rms, worst = _fluxpy.estimate_homography(rgb, ir)
    return HomographyEstimate(h, float(rms), float(worst))


def read_homography(path: PathLike) -> npt.NDArray[np.float64]:
    """The (3, 3) matrix of a homography file: three lines of three numbers, whitespace-
    or comma-separated, ``#`` comments allowed (what ``fluxtrack register`` writes).

    Raises
    ------
    RegistrationError
        For a wrong count of numbers, a non-finite value or a singular matrix.
    FormatError
        When the file cannot be read.
    """
    return _fluxpy.read_homography(os.fspath(path))


def warp_rgb(
    rgb: npt.NDArray[np.uint8 | np.uint16 | np.float32],
    homography: npt.ArrayLike,
    shape: tuple[int, int],
) -> npt.NDArray[np.uint8 | np.uint16 | np.float32]:
    """The colour frame warped onto an IR grid of ``shape`` (what the tracker fuses).

    Each IR pixel is mapped back through the homography and sampled bilinearly; points
    outside the colour frame take the nearest border pixel.

    Parameters
    ----------
    rgb : ndarray, shape (M, N, 3)
        The colour frame, uint8, uint16 or float32, channels in RGB order.
    homography : array-like, shape (3, 3)
        RGB to IR pixel coordinates.
    shape : tuple of int
        ``(H, W)`` of the IR frames.

    Returns
    -------
    ndarray, shape (H, W, 3)
        Of ``rgb``'s dtype (integers rounded).
    """
    h, w = (int(v) for v in shape)
    return _fluxpy.warp_rgb(rgb, as_homography(homography), (h, w))
