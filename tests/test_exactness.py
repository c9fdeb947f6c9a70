"""Exactness of the fast detector against ``fluxpy.reference`` on streams with large values.

Issue #19 item 2: the running sums (the temporal mean and the vertical box sum) once kept
the rounding error of a spike, a step or a saturated pixel long after it had left the
window. These streams put one such event into a noisy scene and compare every frame's trace
with the float64 reference; the tolerance is relative to the values in the pixel's own
window, so an error left behind by a large value that has gone is caught.
"""

from __future__ import annotations

import numpy as np
import pytest

import fluxpy
from fluxpy import reference

T, H, W = 100, 256, 64
# A pixel's trace depends on frames t - 5 .. t + 5 and on pixels within 6 rows and columns
# (default n_ds = n_dt = 5, n_as = 9, n_at = 7).
REACH_T, REACH_XY = 5, 6


def _noisy(dtype: type, mean: float, sigma: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = rng.normal(mean, sigma, size=(T, H, W))
    if np.issubdtype(dtype, np.integer):
        v = np.clip(np.rint(v), 0, np.iinfo(dtype).max)
    return v.astype(dtype)


def _window_scale(ref: np.ndarray) -> np.ndarray:
    """Largest reference trace over each pixel's spatio-temporal window (what its error may
    scale with)."""
    from scipy import ndimage

    size = (2 * REACH_T + 1, 2 * REACH_XY + 1, 2 * REACH_XY + 1)
    return ndimage.maximum_filter(ref, size=size, mode="nearest")


def _check(video: np.ndarray, threshold: float) -> None:
    trace, _ = fluxpy.flux_video(video, threshold=threshold)
    ref = reference.flux_trace(video).astype(np.float64)
    err = np.abs(trace.astype(np.float64) - ref)
    # f32 against f64: a few ulps of the largest value the pixel's window holds, plus an
    # absolute floor well below the threshold.
    tol = 1e-5 * _window_scale(ref) + 1e-4 * threshold
    bad = err > tol
    if bad.any():
        t, y, x = np.argwhere(bad)[0]
        raise AssertionError(
            f"{int(bad.sum())} trace values off, first at frame {t} ({y}, {x}): "
            f"{trace[t, y, x]} vs reference {ref[t, y, x]} (tolerance {tol[t, y, x]:.3g})"
        )
    # Thresholded traces agree wherever the reference is not within the tolerance of T.
    tie = np.abs(ref - threshold) <= tol
    differs = ((trace > threshold) != (ref > threshold)) & ~tie
    assert not differs.any(), f"{int(differs.sum())} mask pixels differ away from ties"


def test_float32_spike_leaves_no_trace() -> None:
    video = _noisy(np.float32, 100.0, 3.0)
    video[70, 10, 30] = 1e6
    _check(video, 4.0)


def test_float32_spikes_in_the_same_rows() -> None:
    # Two spikes in one tile row, a few frames apart: the second must not keep the first's
    # error alive.
    video = _noisy(np.float32, 100.0, 3.0, seed=1)
    video[40, 100, 5] = 1e6
    video[44, 100, 50] = 3e6
    _check(video, 4.0)


def test_uint16_saturated_pixel_leaves_no_trace() -> None:
    video = _noisy(np.uint16, 1000.0, 3.0, seed=2)
    video[70, 20, 30] = 65535
    _check(video, 4.0)


@pytest.mark.parametrize("dtype", [np.float32, np.uint16])
def test_step_leaves_no_trace(dtype: type) -> None:
    # A 20 x 20 region jumps by about 5e4 at frame 40 and stays: its interior is static
    # again from frame 43 on.
    video = _noisy(dtype, 100.0, 3.0, seed=3)
    video[40:, 50:70, 20:40] += dtype(50000)
    _check(video, 4.0)
