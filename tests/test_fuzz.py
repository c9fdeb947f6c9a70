"""Fuzzing of the public Python API with hypothesis: arbitrary shapes, dtypes, values
(NaN, infinities, huge floats), size changes mid-stream and config dicts. Whatever comes
in, what goes out is a result or a ``fluxpy.FluxError`` (never another exception, never a
crash), and the object keeps working afterwards.

CI runs a bounded number of examples; ``FLUXPY_FUZZ_EXAMPLES=5000 pytest tests/test_fuzz.py``
is the long run.
"""

from __future__ import annotations

import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import fluxpy

EXAMPLES = int(os.environ.get("FLUXPY_FUZZ_EXAMPLES", "150"))
SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

DTYPES = st.sampled_from(
    [np.uint8, np.uint16, np.float32, np.float64, np.int32, np.int16, np.bool_]
)


def arrays(min_dims: int = 0, max_dims: int = 3, max_side: int = 12):
    return DTYPES.flatmap(
        lambda dt: hnp.arrays(
            dt,
            hnp.array_shapes(min_dims=min_dims, max_dims=max_dims, min_side=0, max_side=max_side),
            elements=hnp.from_dtype(np.dtype(dt), allow_nan=True, allow_infinity=True)
            if np.dtype(dt).kind == "f"
            else None,
        )
    )


def good_frame(h: int = 10, w: int = 12) -> np.ndarray:
    return np.zeros((h, w), np.uint8)


@SETTINGS
@given(st.lists(arrays(), min_size=1, max_size=8))
def test_flux_push_gives_results_or_flux_errors(frames):
    ft = fluxpy.FluxTensor()
    for f in frames:
        try:
            r = ft.push(f)
        except fluxpy.FluxError:
            continue
        if r is not None:
            assert np.isfinite(r.trace).all()
            assert r.mask.shape == r.trace.shape
    # Still usable: a fresh stream of good frames gives results.
    ft.reset()
    out = [ft.push(good_frame()) for _ in range(8)]
    assert any(r is not None for r in out)


@SETTINGS
@given(arrays(min_dims=2, max_dims=3), arrays(min_dims=2, max_dims=2), st.booleans())
def test_segment_gives_labels_or_flux_errors(ir, motion, with_rgb):
    seg = fluxpy.Segmenter()
    rgb = np.zeros(ir.shape[:2] + (3,), np.uint8) if with_rgb and ir.ndim >= 2 else None
    try:
        labels = seg.segment(ir, rgb, motion)
    except fluxpy.FluxError:
        return
    assert labels.shape == ir.shape[:2]
    assert labels.dtype == np.uint32


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=6),
    lambda children: (
        st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=8), children, max_size=3)
    ),
    max_leaves=6,
)
KEYS = st.sampled_from(
    ["threshold", "n_at", "n_dt", "max_coast", "gate", "c", "split", "color_edge", "x", ""]
) | st.text(max_size=8)


@SETTINGS
@given(
    st.dictionaries(KEYS, JSON, max_size=3),
    st.dictionaries(KEYS, JSON, max_size=3),
    st.dictionaries(KEYS, JSON, max_size=3),
)
def test_tracker_config_dicts_give_a_tracker_or_config_errors(flux, segment, track):
    try:
        tracker = fluxpy.Tracker(flux=flux, segment=segment, track=track)
    except fluxpy.ConfigError:
        return
    for _ in range(7):
        tracker.update(good_frame(), None)
    tracker.finish()


@SETTINGS
@given(st.lists(st.tuples(st.integers(0, 14), st.integers(0, 14), st.booleans()), max_size=10))
def test_tracker_stream_with_size_and_modality_changes(steps):
    tracker = fluxpy.Tracker()
    for h, w, with_rgb in steps:
        ir = np.zeros((h, w), np.uint8)
        rgb = np.zeros((h, w, 3), np.uint8) if with_rgb else None
        try:
            tracker.update(ir, rgb)
        except fluxpy.FluxError:
            pass
    tracker.finish()
