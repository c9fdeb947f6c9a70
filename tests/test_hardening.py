"""Hardening: no NaN out of huge finite input, clear errors for empty videos, and no Python
objects leaked per output array."""

from __future__ import annotations

import gc
import sys

import numpy as np
import pytest

import fluxpy

LIMIT = 1e8


def test_huge_ir_values_are_rejected_with_the_limit_named():
    ft = fluxpy.FluxTensor()
    frame = np.zeros((24, 32), np.float32)
    frame[5, 7] = 1e19
    with pytest.raises(fluxpy.NonFiniteError, match=r"row 5, column 7.*1e8"):
        ft.push(frame)
    # The detector is unchanged and keeps going.
    for _ in range(12):
        r = ft.push(np.zeros((24, 32), np.float32))
    assert r is not None and np.isfinite(r.trace).all()


def test_huge_rgb_values_are_rejected():
    ir = np.zeros((24, 32), np.float32)
    rgb = np.zeros((24, 32, 3), np.float32)
    rgb[3, 4, 1] = 1e15
    with pytest.raises(fluxpy.NonFiniteError, match="row 3, column 4"):
        fluxpy.edge_indicators(ir, rgb)
    tracker = fluxpy.Tracker()
    with pytest.raises(fluxpy.NonFiniteError):
        tracker.update(ir, rgb)


@pytest.mark.parametrize("scale", [1e6, LIMIT])
def test_values_up_to_the_limit_give_finite_results(scale):
    rng = np.random.default_rng(0)
    frames = (rng.random((14, 24, 32)) * scale).astype(np.float32)
    trace, mask = fluxpy.flux_video(frames)
    assert np.isfinite(trace).all()
    assert mask.dtype == bool
    rgb = (rng.random((24, 32, 3)) * scale).astype(np.float32)
    for color_edge in ["beltrami", "cumani", "harris", "shi_tomasi"]:
        maps = fluxpy.edge_indicators(frames[0], rgb, color_edge=color_edge)
        for g in maps:
            assert np.isfinite(g).all(), color_edge


def test_a_video_without_frames_says_so():
    with pytest.raises(fluxpy.ShapeError, match="the video has no frames"):
        fluxpy.flux_video(np.zeros((0, 10, 10), np.uint8))


def test_output_arrays_leak_no_python_objects():
    frame = np.zeros((16, 16), np.uint8)

    def cycle():
        ft = fluxpy.FluxTensor()
        for _ in range(7):
            ft.push(frame)

    for _ in range(50):
        cycle()
    gc.collect()
    before = sys.getallocatedblocks()
    n = 2000
    for _ in range(n):
        cycle()
    gc.collect()
    grown = sys.getallocatedblocks() - before
    # Each cycle makes fresh output arrays; a leak of even one object per array would grow
    # by thousands of blocks here.
    assert grown < n // 10, f"{grown} blocks more after {n} detectors"
