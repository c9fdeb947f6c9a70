"""Plain NumPy/SciPy reference for the flux tensor motion detector.

This module is written directly from the equations of Bunyak et al. 2007, "Flux Tensor
Constrained Geodesic Active Contours with Sensor Fusion for Persistent Object Tracking"
(J. Multimedia 2(4)), Section II-B/C, eqs. 9-13:

    trace(J_F)(x) = integral over Omega(x) of || d/dt grad I ||^2
                  = < I_xt^2 + I_yt^2 + I_tt^2 >_Omega,

with the derivatives computed by separable 1-D filters (a derivative filter along the
differentiated axis, a smoothing filter along the other spatial axis) and the integral over
the spatio-temporal neighbourhood ``Omega`` computed as a separable box average.

It is deliberately simple (whole-frame ``scipy.ndimage`` passes, float64 throughout) and is the
independent reference against which the fast implementation is tested. It does not import the
compiled extension.

Filter convention
-----------------
Every 1-D kernel is stored as *correlation* weights listed for offsets ``-h .. +h``
(``h = (n - 1) // 2``), i.e. the filtered value is ``sum_k w[k] * f(x + k)``. A first-derivative
kernel therefore has first moment ``sum_k k * w[k] = 1`` (e.g. ``[-0.5, 0, 0.5]``), a
second-derivative kernel has second moment ``sum_k k**2 * w[k] = 2`` (unit gain on ``f''``),
and a smoothing kernel sums to 1.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy import ndimage

__all__ = [
    "DERIV",
    "DERIV2",
    "SMOOTH",
    "SPATIAL_LENGTHS",
    "TEMPORAL_LENGTHS",
    "derivative_kernel",
    "flux_mask",
    "flux_masks",
    "flux_trace",
    "second_derivative_kernel",
    "smoothing_kernel",
    "temporal_padding",
]

# --------------------------------------------------------------------------------------------
# Kernels (correlation weights for offsets -h..+h), as typed, before normalisation.
# n = 3: Scharr 3-tap pair; n = 5, 7: Farid & Simoncelli 2004 (IEEE TIP 13(4)) matched
# prefilter / derivative pairs.
# --------------------------------------------------------------------------------------------

_SMOOTH_RAW: dict[int, list[float]] = {
    3: [3.0 / 16.0, 10.0 / 16.0, 3.0 / 16.0],
    5: [0.030320, 0.249724, 0.439911, 0.249724, 0.030320],
    7: [0.004711, 0.069321, 0.245410, 0.361117, 0.245410, 0.069321, 0.004711],
}

_DERIV_RAW: dict[int, list[float]] = {
    3: [-0.5, 0.0, 0.5],
    5: [-0.104550, -0.292315, 0.0, 0.292315, 0.104550],
    7: [-0.018708, -0.125376, -0.193091, 0.0, 0.193091, 0.125376, 0.018708],
}

_DERIV2_RAW: dict[int, list[float]] = {
    3: [1.0, -2.0, 1.0],
    5: [0.232905, 0.002668, -0.471147, 0.002668, 0.232905],
    7: [0.055336, 0.137778, -0.056554, -0.273118, -0.056554, 0.137778, 0.055336],
}

SPATIAL_LENGTHS: tuple[int, ...] = (3, 5, 7)
"""Allowed spatial derivative filter lengths ``n_ds``."""

TEMPORAL_LENGTHS: tuple[int, ...] = (3, 5, 7)
"""Allowed temporal derivative filter lengths ``n_dt``."""


def _offsets(n: int) -> np.ndarray:
    h = (n - 1) // 2
    return np.arange(-h, h + 1, dtype=np.float64)


def _normalise_smooth(raw: list[float]) -> np.ndarray:
    w = np.asarray(raw, dtype=np.float64)
    return w / w.sum()


def _normalise_deriv(raw: list[float]) -> np.ndarray:
    w = np.asarray(raw, dtype=np.float64)
    return w / np.sum(_offsets(w.size) * w)


def _normalise_deriv2(raw: list[float]) -> np.ndarray:
    w = np.asarray(raw, dtype=np.float64)
    w = w - w.mean()
    return w * (2.0 / np.sum(_offsets(w.size) ** 2 * w))


SMOOTH: Mapping[int, np.ndarray] = {n: _normalise_smooth(v) for n, v in _SMOOTH_RAW.items()}
"""Smoothing (prefilter) kernels ``p`` by length; each sums to 1."""

DERIV: Mapping[int, np.ndarray] = {n: _normalise_deriv(v) for n, v in _DERIV_RAW.items()}
"""First-derivative kernels ``d`` by length; each has first moment ``sum_k k w[k] = 1``."""

DERIV2: Mapping[int, np.ndarray] = {n: _normalise_deriv2(v) for n, v in _DERIV2_RAW.items()}
"""Temporal second-derivative kernels by length; sum 0, second moment ``sum_k k^2 w[k] = 2``."""

for _table in (SMOOTH, DERIV, DERIV2):
    for _w in _table.values():
        _w.setflags(write=False)
del _table, _w


def smoothing_kernel(n: int) -> np.ndarray:
    """Return a copy of the spatial smoothing kernel ``p`` of length `n`.

    Parameters
    ----------
    n : int
        Kernel length, one of 3, 5, 7.

    Returns
    -------
    numpy.ndarray
        Shape (n,), float64 correlation weights for offsets ``-h..+h``; sums to 1.
    """
    return _lookup(SMOOTH, n, "smoothing kernel length").copy()


def derivative_kernel(n: int) -> np.ndarray:
    """Return a copy of the first-derivative kernel ``d`` of length `n`.

    The same kernel serves as spatial derivative (length ``n_ds``) and temporal first
    derivative (length ``n_dt``).

    Parameters
    ----------
    n : int
        Kernel length, one of 3, 5, 7.

    Returns
    -------
    numpy.ndarray
        Shape (n,), float64 correlation weights; antisymmetric, first moment 1.
    """
    return _lookup(DERIV, n, "derivative kernel length").copy()


def second_derivative_kernel(n: int) -> np.ndarray:
    """Return a copy of the temporal second-derivative kernel of length `n`.

    Parameters
    ----------
    n : int
        Kernel length, one of 3, 5, 7.

    Returns
    -------
    numpy.ndarray
        Shape (n,), float64 correlation weights; symmetric, sum 0, second moment 2.
    """
    return _lookup(DERIV2, n, "second-derivative kernel length").copy()


def _lookup(table: Mapping[int, np.ndarray], n: int, what: str) -> np.ndarray:
    if not _is_int(n) or int(n) not in table:
        raise ValueError(f"{what} must be one of {sorted(table)}, got {n!r}")
    return table[int(n)]


# --------------------------------------------------------------------------------------------
# Flux tensor trace
# --------------------------------------------------------------------------------------------


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _check_odd_positive(name: str, v: Any) -> int:
    if not _is_int(v) or v < 1 or v % 2 == 0:
        raise ValueError(f"{name} must be an odd positive integer, got {v!r}")
    return int(v)


def temporal_padding(n_dt: int = 5, n_at: int = 7) -> int:
    """Number of frames ``R`` replicated at each end of the video by :func:`flux_trace`.

    Parameters
    ----------
    n_dt : int
        Temporal derivative filter length.
    n_at : int
        Temporal averaging window length.

    Returns
    -------
    int
        ``R = (n_dt - 1) // 2 + (n_at - 1) // 2``.
    """
    return (int(n_dt) - 1) // 2 + (int(n_at) - 1) // 2


def _correlate_valid_t(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Correlate along axis 0 keeping only the 'valid' part.

    ``out[j] = sum_k w[k] * x[j + k]`` for ``j = 0 .. len(x) - len(w)``; output frame ``j``
    belongs to input frame ``j + h``.
    """
    n = w.size
    m = x.shape[0] - n + 1
    out = np.zeros((m,) + x.shape[1:], dtype=np.float64)
    for k in range(n):
        if w[k] != 0.0:
            out += w[k] * x[k : k + m]
    return out


def _spatial(frames: np.ndarray, wy: np.ndarray, wx: np.ndarray) -> np.ndarray:
    """Separable spatial correlation of a (N, H, W) stack: `wy` along rows, `wx` along columns.

    Each 1-D pass replicates the edge of its own input (``mode='nearest'``).
    """
    tmp = ndimage.correlate1d(frames, wy, axis=1, mode="nearest")
    return ndimage.correlate1d(tmp, wx, axis=2, mode="nearest")


def flux_trace(
    video: np.ndarray,
    n_ds: int = 5,
    n_dt: int = 5,
    n_as: int = 9,
    n_at: int = 7,
) -> np.ndarray:
    """Trace of the flux tensor, eq. 11 / 13, for every frame of a video.

    Computation (float64 throughout):

    a. the video is padded in time by replicating its first and last frame
       ``R = (n_dt - 1) // 2 + (n_at - 1) // 2`` times (``np.pad(mode='edge')``);
    b. ``I_xt = d_t * (d_x * p_y * I)``, ``I_yt = d_t * (p_x * d_y * I)`` and
       ``I_tt = d2_t * (p_x * p_y * I)``, every ``*`` a 1-D correlation; spatial kernels have
       length `n_ds` (x = column axis, y = row axis), each spatial pass replicates the edge of
       its own input; temporal kernels have length `n_dt` and only the 'valid' part is kept;
    c. ``E = I_xt**2 + I_yt**2 + I_tt**2``;
    d. ``E`` is averaged over an ``n_as x n_as`` box (``mode='nearest'``) and then over
       `n_at` consecutive frames centred on the output frame ('valid' part).

    Output frame ``t`` describes input frame ``t``; it depends on input frames
    ``t - R .. t + R`` (clamped to the video, which is what the padding does).

    Parameters
    ----------
    video : numpy.ndarray
        Shape (T, H, W), real numbers (uint8, uint16, float32, ...), all finite.
    n_ds : int
        Spatial smoothing/derivative filter length, one of 3, 5, 7.
    n_dt : int
        Temporal derivative filter length, one of 3, 5, 7.
    n_as : int
        Spatial averaging window side, odd positive.
    n_at : int
        Temporal averaging window length, odd positive.

    Returns
    -------
    numpy.ndarray
        Shape (T, H, W), float32: the averaged trace ``<I_xt^2 + I_yt^2 + I_tt^2>``.

    Raises
    ------
    ValueError
        If an argument is out of range, or `video` is not a non-empty, finite, real 3-D array.
    """
    if not _is_int(n_ds) or int(n_ds) not in SPATIAL_LENGTHS:
        raise ValueError(f"n_ds must be one of {list(SPATIAL_LENGTHS)}, got {n_ds!r}")
    if not _is_int(n_dt) or int(n_dt) not in TEMPORAL_LENGTHS:
        raise ValueError(f"n_dt must be one of {list(TEMPORAL_LENGTHS)}, got {n_dt!r}")
    n_ds, n_dt = int(n_ds), int(n_dt)
    n_as = _check_odd_positive("n_as", n_as)
    n_at = _check_odd_positive("n_at", n_at)

    video = np.asarray(video)
    if video.ndim != 3:
        raise ValueError(f"video must be a 3-D array (T, H, W), got shape {video.shape}")
    if video.size == 0:
        raise ValueError(f"video must be non-empty, got shape {video.shape}")
    if video.dtype.kind not in "uif":
        raise ValueError(f"video must hold real numbers (integer or float), got {video.dtype}")
    if video.dtype.kind == "f" and not np.all(np.isfinite(video)):
        raise ValueError("video must be finite (no NaN or infinity)")

    # Output frames are computed in blocks to bound memory. Every step is frame-local or a
    # 'valid' temporal correlation, so the result does not depend on the block size. Block
    # [t0, t1) needs padded frames [t0, t1 + 2R), i.e. input frames t0 - R .. t1 - 1 + R with
    # indices clamped to the video: exactly np.pad(video, R, mode='edge') along time.
    r = temporal_padding(n_dt, n_at)
    n_frames = video.shape[0]
    out = np.empty(video.shape, dtype=np.float32)
    for t0 in range(0, n_frames, _BLOCK_FRAMES):
        t1 = min(t0 + _BLOCK_FRAMES, n_frames)
        src = np.clip(np.arange(t0 - r, t1 + r), 0, n_frames - 1)
        padded = video[src].astype(np.float64)  # (t1 - t0 + 2R, H, W)
        out[t0:t1] = _trace_block(padded, n_ds, n_dt, n_as, n_at)
    return out


_BLOCK_FRAMES = 64


def _trace_block(padded: np.ndarray, n_ds: int, n_dt: int, n_as: int, n_at: int) -> np.ndarray:
    """Trace for the ``N - 2R`` central frames of a (N, H, W) float64 stack of padded frames."""
    p = SMOOTH[n_ds]
    d = DERIV[n_ds]
    d_t = DERIV[n_dt]
    d2_t = DERIV2[n_dt]

    # Spatial passes, frame by frame (axis 0 untouched).
    i_xs = _spatial(padded, p, d)  # d_x along columns, p_y along rows
    i_sy = _spatial(padded, d, p)  # p_x along columns, d_y along rows
    i_ss = _spatial(padded, p, p)

    # Temporal derivatives, valid part: N - (n_dt - 1) frames.
    energy = _correlate_valid_t(i_xs, d_t) ** 2
    del i_xs
    energy += _correlate_valid_t(i_sy, d_t) ** 2
    del i_sy
    energy += _correlate_valid_t(i_ss, d2_t) ** 2
    del i_ss

    # Spatial box average, then temporal average (valid part): N - 2R frames.
    if n_as > 1:
        energy = ndimage.uniform_filter(energy, size=(1, n_as, n_as), mode="nearest")
    return _correlate_valid_t(energy, np.full(n_at, 1.0 / n_at))


# --------------------------------------------------------------------------------------------
# Motion mask
# --------------------------------------------------------------------------------------------


def flux_mask(
    trace: np.ndarray,
    threshold: float = 4.0,
    closing_radius: int = 2,
    fill_holes: bool = True,
    min_area: int = 20,
) -> np.ndarray:
    """Motion mask ``FG_M`` of one frame: threshold the trace and post-process it.

    Steps, in order:

    1. ``m = trace > threshold``;
    2. binary closing with a ``(2r + 1) x (2r + 1)`` square, ``r = closing_radius``, in which
       pixels outside the image never count: the dilation treats the outside as background,
       the erosion treats it as foreground (so the closing never removes a pixel of ``m``,
       and a gap of at most ``r`` pixels between a blob and the image border is filled);
       skipped when ``r == 0``;
    3. if `fill_holes`: background regions not 4-connected to the image border become
       foreground (``scipy.ndimage.binary_fill_holes``);
    4. 8-connected foreground components with fewer than `min_area` pixels are removed
       (``min_area == 0`` or 1 keeps all).

    Parameters
    ----------
    trace : numpy.ndarray
        Shape (H, W), real: the flux tensor trace of one frame.
    threshold : float
        Trace threshold (strictly greater is foreground).
    closing_radius : int
        Radius ``r >= 0`` of the square structuring element.
    fill_holes : bool
        Whether to fill holes.
    min_area : int
        Smallest component area kept, in pixels, ``>= 0``.

    Returns
    -------
    numpy.ndarray
        Shape (H, W), bool.

    Raises
    ------
    ValueError
        If `trace` is not 2-D or an argument is out of range.
    """
    trace = np.asarray(trace)
    if trace.ndim != 2:
        raise ValueError(f"trace must be a 2-D array (H, W), got shape {trace.shape}")
    if not _is_int(closing_radius) or closing_radius < 0:
        raise ValueError(f"closing_radius must be an integer >= 0, got {closing_radius!r}")
    if not _is_int(min_area) or min_area < 0:
        raise ValueError(f"min_area must be an integer >= 0, got {min_area!r}")
    if np.isnan(float(threshold)):
        raise ValueError(f"threshold must be a number, got {threshold!r}")

    m = trace > threshold
    if m.size == 0:
        return m

    r = int(closing_radius)
    if r > 0:
        square = np.ones((2 * r + 1, 2 * r + 1), dtype=bool)
        # Dilation: outside = background. Erosion: outside = foreground.
        dil = ndimage.binary_dilation(np.pad(m, r, constant_values=False), square)[r:-r, r:-r]
        m = ndimage.binary_erosion(np.pad(dil, r, constant_values=True), square)[r:-r, r:-r]

    if fill_holes:
        m = ndimage.binary_fill_holes(m)

    if min_area > 1:
        labels, n = ndimage.label(m, structure=np.ones((3, 3), dtype=bool))
        if n > 0:
            areas = np.bincount(labels.ravel(), minlength=n + 1)
            keep = areas >= min_area
            keep[0] = False
            m = keep[labels]
    return np.asarray(m, dtype=bool)


def flux_masks(traces: np.ndarray, **kw: Any) -> np.ndarray:
    """Apply :func:`flux_mask` to every frame of a stack of traces.

    Parameters
    ----------
    traces : numpy.ndarray
        Shape (T, H, W), real.
    **kw
        Keyword arguments of :func:`flux_mask` (`threshold`, `closing_radius`, `fill_holes`,
        `min_area`).

    Returns
    -------
    numpy.ndarray
        Shape (T, H, W), bool.

    Raises
    ------
    ValueError
        If `traces` is not 3-D or an argument is out of range.
    """
    traces = np.asarray(traces)
    if traces.ndim != 3:
        raise ValueError(f"traces must be a 3-D array (T, H, W), got shape {traces.shape}")
    out = np.zeros(traces.shape, dtype=bool)
    for t in range(traces.shape[0]):
        out[t] = flux_mask(traces[t], **kw)
    if traces.shape[0] == 0:
        flux_mask(np.zeros(traces.shape[1:]), **kw)  # still validate the arguments
    return out


# Sections III-V (edge indicators, level set, shape split) live in their own module.
from . import reference_segment as _segment  # noqa: E402
from .reference_segment import *  # noqa: E402, F403

__all__ += _segment.__all__
