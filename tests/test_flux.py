"""The flux tensor detector (paper Section II): agreement with the NumPy reference, physics,
the stream contract and bad input."""

from __future__ import annotations

import itertools
import weakref

import numpy as np
import pytest

import fluxpy
from fluxpy import reference

from conftest import moving_square_video, square_position

# f32 arithmetic in the Rust against f64 in the reference: errors stay ~1e-5 of the trace's
# scale (sums of ~1e3 terms of f32 products).
RTOL_OF_MAX = 2e-5


def stream(ft: fluxpy.FluxTensor, video: np.ndarray) -> list[fluxpy.FluxFrame]:
    out = [r for frame in video if (r := ft.push(frame)) is not None]
    return out + ft.flush()


def assert_trace_close(got: np.ndarray, want: np.ndarray) -> None:
    scale = max(float(np.abs(want).max()), 1.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=RTOL_OF_MAX * scale)


@pytest.mark.parametrize("n_ds,n_dt", list(itertools.product([3, 5, 7], [3, 5, 7])))
def test_matches_reference_on_random_video(n_ds: int, n_dt: int) -> None:
    rng = np.random.default_rng(n_ds * 10 + n_dt)
    video = rng.integers(0, 256, (11, 37, 53), dtype=np.uint8)
    got, _ = fluxpy.flux_video(video, n_ds=n_ds, n_dt=n_dt)
    want = reference.flux_trace(video, n_ds=n_ds, n_dt=n_dt)
    assert got.dtype == np.float32 and got.shape == video.shape
    assert_trace_close(got, want)


@pytest.mark.parametrize("n_ds,n_dt", list(itertools.product([3, 5, 7], [3, 5, 7])))
def test_matches_reference_on_moving_pattern(n_ds: int, n_dt: int) -> None:
    video = moving_square_video(n_frames=14, size=(48, 64), noise=2.0, seed=n_ds + n_dt)
    got, _ = fluxpy.flux_video(video.astype(np.float32), n_ds=n_ds, n_dt=n_dt)
    want = reference.flux_trace(video, n_ds=n_ds, n_dt=n_dt)
    assert_trace_close(got, want)


@pytest.mark.parametrize("n_as,n_at", [(1, 1), (3, 5), (9, 7), (15, 3)])
def test_matches_reference_for_other_windows(n_as: int, n_at: int) -> None:
    video = moving_square_video(n_frames=12, noise=3.0)
    got, _ = fluxpy.flux_video(video, n_as=n_as, n_at=n_at)
    assert_trace_close(got, reference.flux_trace(video, n_as=n_as, n_at=n_at))


def test_tall_frame_crosses_many_bands() -> None:
    # Taller than several internal row bands, with a height that is not a multiple of them.
    rng = np.random.default_rng(3)
    video = rng.integers(0, 256, (9, 203, 17), dtype=np.uint8)
    got, _ = fluxpy.flux_video(video)
    assert_trace_close(got, reference.flux_trace(video))


def test_mask_matches_reference_postprocessing() -> None:
    video = moving_square_video(n_frames=14, noise=4.0, seed=5)
    traces, masks = fluxpy.flux_video(video, threshold=4.0, closing_radius=2, min_area=20)
    want = reference.flux_masks(
        reference.flux_trace(video), threshold=4.0, closing_radius=2, fill_holes=True, min_area=20
    )
    # Pixels whose trace is within rounding of T may fall either way; everywhere else the
    # masks must agree exactly.
    undecided = np.abs(traces - 4.0) < 1e-3
    assert not np.any((masks != want) & ~undecided)


def test_uint16_and_float_inputs_agree_with_uint8() -> None:
    video = np.random.default_rng(1).integers(0, 256, (10, 30, 40), dtype=np.uint8)
    t8, m8 = fluxpy.flux_video(video)
    t16, m16 = fluxpy.flux_video(video.astype(np.uint16))
    tf, mf = fluxpy.flux_video(video.astype(np.float32))
    np.testing.assert_array_equal(t8, t16)
    np.testing.assert_array_equal(t8, tf)
    np.testing.assert_array_equal(m8, mf)
    np.testing.assert_array_equal(m8, m16)


def test_uint16_scaled_video_needs_scaled_threshold() -> None:
    # Documented rule: a gain g on the input scales the trace by g^2, so T scales by g^2.
    video = moving_square_video(n_frames=12, noise=1.0)
    t8, m8 = fluxpy.flux_video(video.astype(np.float32))
    g = 200.0
    t16, m16 = fluxpy.flux_video((video * g).astype(np.uint16), threshold=4.0 * g * g)
    scale = float(t8.max())
    rounding = np.abs(t16 / (g * g) - t8) <= 1e-3 * scale
    assert np.all(rounding)
    decided = np.abs(t8 - 4.0) > 1e-2 * scale
    np.testing.assert_array_equal(m8[decided], m16[decided])


# --- physics -------------------------------------------------------------------------------


def test_static_scene_gives_zero_trace() -> None:
    frame = np.random.default_rng(0).integers(0, 256, (40, 50), dtype=np.uint8)
    video = np.repeat(frame[None], 12, axis=0)
    trace, mask = fluxpy.flux_video(video)
    # Temporal derivative kernels sum to zero exactly up to f32 rounding of ~255-level values.
    assert np.abs(trace).max() < 1e-6 * 255**2
    assert not mask.any()


def test_linear_brightness_change_gives_no_motion() -> None:
    frame = np.random.default_rng(0).uniform(50, 150, (40, 50)).astype(np.float32)
    t = np.arange(20, dtype=np.float32)[:, None, None]
    video = frame[None] + 3.0 * t  # a global ramp of 3 grey levels per frame
    trace, mask = fluxpy.flux_video(video)
    r = fluxpy.FluxTensor().latency
    # Away from the replicated ends (which break linearity), I_xt, I_yt and I_tt all vanish.
    inner = trace[r:-r]
    assert np.abs(inner).max() < 1e-3
    assert not mask[r:-r].any()


def test_moving_square_is_detected_where_it_is_in_its_frame() -> None:
    # The paper's T = 4: on this noiseless video the automatic threshold is the
    # quantisation floor, and the mask is the whole support of the windows.
    video = moving_square_video(n_frames=20, speed=2)
    trace, mask = fluxpy.flux_video(video, preset="paper")
    for t in range(6, 14):
        y0, x0 = square_position(t)
        assert mask[t, y0 + 6, x0 + 6], f"square centre not detected in frame {t}"
        # The blob is centred on the square of that very frame, not a neighbour's.
        ys, xs = np.nonzero(mask[t])
        assert abs(xs.mean() - (x0 + 5.5)) < 2.0 and abs(ys.mean() - (y0 + 5.5)) < 2.0
        # Far from the square: nothing.
        assert not mask[t, :, min(x0 + 30, 63) :].any()
        assert trace[t, 40:, :].max() < 1.0


def test_adding_a_constant_changes_nothing() -> None:
    video = moving_square_video(n_frames=12, noise=2.0)
    t1, m1 = fluxpy.flux_video(video)
    t2, m2 = fluxpy.flux_video(video + 50.0)
    np.testing.assert_allclose(t1, t2, atol=RTOL_OF_MAX * float(t1.max()))
    undecided = np.abs(t1 - 4.0) < 1e-2
    assert not np.any((m1 != m2) & ~undecided)


# --- stream contract ---------------------------------------------------------------------


@pytest.mark.parametrize("n_frames", [1, 3, 5, 6, 17])
def test_one_result_per_frame_in_order(n_frames: int) -> None:
    video = moving_square_video(n_frames=n_frames).astype(np.uint8)
    ft = fluxpy.FluxTensor()
    assert ft.latency == 5
    returned_at = []
    for i, frame in enumerate(video):
        r = ft.push(frame)
        if r is not None:
            returned_at.append((i, r.index))
    # Result for frame k comes with input k + latency.
    assert all(i - idx == ft.latency for i, idx in returned_at)
    tail = ft.flush()
    indices = [idx for _, idx in returned_at] + [r.index for r in tail]
    assert indices == list(range(n_frames))


@pytest.mark.parametrize("n_dt,n_at", [(3, 1), (3, 7), (7, 3), (5, 9)])
def test_latency_follows_filter_lengths(n_dt: int, n_at: int) -> None:
    ft = fluxpy.FluxTensor(n_dt=n_dt, n_at=n_at)
    assert ft.latency == (n_dt - 1) // 2 + (n_at - 1) // 2
    video = moving_square_video(n_frames=10).astype(np.uint8)
    first = next(i for i, f in enumerate(video) if ft.push(f) is not None)
    assert first == ft.latency


def test_flux_video_equals_stream_and_results_have_types() -> None:
    video = moving_square_video(n_frames=13, noise=2.0).astype(np.uint8)
    results = stream(fluxpy.FluxTensor(), video)
    trace, mask = fluxpy.flux_video(video)
    np.testing.assert_array_equal(np.stack([r.trace for r in results]), trace)
    np.testing.assert_array_equal(np.stack([r.mask for r in results]), mask)
    r = results[0]
    assert isinstance(r.index, int)
    assert r.trace.dtype == np.float32 and r.trace.shape == (48, 64)
    assert r.mask.dtype == np.bool_ and r.mask.shape == (48, 64)


def test_released_results_are_refilled_but_held_ones_never_change() -> None:
    # push refills output arrays that Python has let go of; whatever the caller still holds
    # (a whole result, or only its trace or mask) must keep its values.
    video = moving_square_video(n_frames=30, noise=2.0).astype(np.uint8)
    want_trace, want_mask = fluxpy.flux_video(video)
    ft = fluxpy.FluxTensor()
    held: dict[int, object] = {}
    # The id of the trace released by the last result: the pool keeps that array alive, so
    # the next result's trace has its id only if it is that array, refilled. (Not a weak
    # reference: the pool leaves weakly referenced arrays alone.)
    released_id = None
    refilled = 0
    for frame in video:
        r = ft.push(frame)
        if r is None:
            continue
        refilled += id(r.trace) == released_id
        released_id = None
        if r.index % 3 == 0:
            held[r.index] = r
        elif r.index % 3 == 1:
            held[r.index] = r.trace
        else:
            held[r.index] = r.mask
            released_id = id(r.trace)
        del r
    for i, kept in held.items():
        if i % 3 == 0:
            np.testing.assert_array_equal(kept.trace, want_trace[i])
            np.testing.assert_array_equal(kept.mask, want_mask[i])
        elif i % 3 == 1:
            np.testing.assert_array_equal(kept, want_trace[i])
        else:
            np.testing.assert_array_equal(kept, want_mask[i])
    # The traces of every third result were released, and their arrays came back.
    assert refilled > 0


def test_views_of_released_results_never_change() -> None:
    # A result's arrays are views of slightly longer ones (so that their data starts a
    # cache line); a slice of a released trace, or that longer array itself, names the
    # longer one as its base, and must still keep its values.
    video = moving_square_video(n_frames=30, noise=2.0).astype(np.uint8)
    want_trace, want_mask = fluxpy.flux_video(video)
    ft = fluxpy.FluxTensor()
    kept: dict[int, tuple[str, np.ndarray]] = {}
    for frame in video:
        r = ft.push(frame)
        if r is None:
            continue
        assert r.trace.ctypes.data % 64 == 0 and r.mask.ctypes.data % 64 == 0
        assert r.trace.flags.c_contiguous and r.trace.flags.writeable
        if r.index % 3 == 0:
            kept[r.index] = ("slice", r.trace[1::2, 3:])
        elif r.index % 3 == 1:
            base = r.mask if r.mask.base is None else r.mask.base
            start = r.mask.ctypes.data - base.ctypes.data
            kept[r.index] = ("base", base.ravel()[start : start + r.mask.size])
        del r
    for i, (kind, a) in kept.items():
        if kind == "slice":
            np.testing.assert_array_equal(a, want_trace[i][1::2, 3:])
        else:
            np.testing.assert_array_equal(a.reshape(want_mask[i].shape), want_mask[i])


def test_weakly_referenced_results_are_not_refilled() -> None:
    # A weak reference can hand back an array the pool still holds: it must not change.
    video = moving_square_video(n_frames=30, noise=2.0).astype(np.uint8)
    want_trace, want_mask = fluxpy.flux_video(video)
    ft = fluxpy.FluxTensor()
    refs: list[tuple[int, weakref.ref, weakref.ref]] = []
    for frame in video:
        r = ft.push(frame)
        if r is None:
            continue
        base = r.mask if r.mask.base is None else r.mask.base
        refs.append((r.index, weakref.ref(r.trace), weakref.ref(base)))
        del r, base
    alive = 0
    for i, trace_ref, base_ref in refs:
        trace, base = trace_ref(), base_ref()
        if trace is not None:
            alive += 1
            np.testing.assert_array_equal(trace, want_trace[i])
        if base is not None:
            flat = np.asarray(base).ravel()
            assert np.count_nonzero(flat) == np.count_nonzero(want_mask[i])
    # The pool keeps its last arrays alive, so some of the weak references still resolve.
    assert alive > 0


def test_released_arrays_someone_changed_are_not_reused() -> None:
    video = moving_square_video(n_frames=20, noise=2.0).astype(np.uint8)
    want_trace, _ = fluxpy.flux_video(video)
    ft = fluxpy.FluxTensor()
    got = {}
    for frame in video:
        r = ft.push(frame)
        if r is None:
            continue
        got[r.index] = r.trace.copy()
        t = r.trace
        del r
        if len(got) % 2:
            t.flags.writeable = False
        else:
            t.shape = (t.shape[1], t.shape[0])
        del t
    for i, trace in got.items():
        np.testing.assert_array_equal(trace, want_trace[i])


def test_flush_and_reset_start_a_new_stream() -> None:
    ft = fluxpy.FluxTensor()
    a = moving_square_video(n_frames=8).astype(np.uint8)
    first = stream(ft, a)
    assert ft.frames_in == 0
    # A new stream may have another size after flush.
    b = np.zeros((20, 30), np.uint8)
    assert ft.push(b) is None
    ft.reset()
    again = stream(ft, a)
    for x, y in zip(first, again):
        np.testing.assert_array_equal(x.trace, y.trace)


def test_non_contiguous_input_is_accepted() -> None:
    video = moving_square_video(n_frames=10).astype(np.uint8)
    wide = np.zeros((10, 48, 128), np.uint8)
    wide[:, :, ::2] = video
    t1, _ = fluxpy.flux_video(video)
    t2, _ = fluxpy.flux_video(wide[:, :, ::2])
    np.testing.assert_array_equal(t1, t2)
    ft = fluxpy.FluxTensor()
    out = stream(ft, [f for f in wide[:, :, ::2]])
    np.testing.assert_array_equal(np.stack([r.trace for r in out]), t1)


def test_set_num_threads_changes_nothing_in_results() -> None:
    video = moving_square_video(n_frames=10, noise=2.0)
    try:
        fluxpy.set_num_threads(1)
        assert fluxpy.get_num_threads() == 1
        t1, _ = fluxpy.flux_video(video)
        fluxpy.set_num_threads(2)
        assert fluxpy.get_num_threads() == 2
        t2, _ = fluxpy.flux_video(video)
    finally:
        fluxpy.set_num_threads(0)
    np.testing.assert_array_equal(t1, t2)


# --- bad input ---------------------------------------------------------------------------


def started() -> fluxpy.FluxTensor:
    ft = fluxpy.FluxTensor()
    ft.push(np.zeros((20, 30), np.uint8))
    return ft


def test_other_shape_mid_stream() -> None:
    ft = started()
    with pytest.raises(fluxpy.ShapeError, match=r"21x30 differs from .* first frame 20x30"):
        ft.push(np.zeros((21, 30), np.uint8))
    assert issubclass(fluxpy.ShapeError, ValueError)


def test_other_dtype_mid_stream() -> None:
    ft = started()
    with pytest.raises(fluxpy.DtypeError, match="uint16 differs from the stream's first frame"):
        ft.push(np.zeros((20, 30), np.uint16))


def test_three_d_frame() -> None:
    ft = started()
    with pytest.raises(fluxpy.ShapeError, match=r"must have shape \(H, W\).*\[20, 30, 3\]"):
        ft.push(np.zeros((20, 30, 3), np.uint8))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite(bad: float) -> None:
    ft = started()
    frame = np.zeros((20, 30), np.float32)
    frame[7, 11] = bad
    ft2 = fluxpy.FluxTensor()
    with pytest.raises(fluxpy.NonFiniteError, match="row 7, column 11"):
        ft2.push(frame)
    with pytest.raises(fluxpy.NonFiniteError):
        fluxpy.flux_video(np.stack([frame] * 3))
    del ft


def test_empty_arrays() -> None:
    with pytest.raises(fluxpy.ShapeError, match="no pixels"):
        fluxpy.FluxTensor().push(np.zeros((0, 30), np.uint8))
    with pytest.raises(fluxpy.ShapeError, match="the video has no frames"):
        fluxpy.flux_video(np.zeros((0, 20, 30), np.uint8))
    with pytest.raises(fluxpy.ShapeError, match="no pixels"):
        fluxpy.flux_video(np.zeros((4, 0, 30), np.uint8))


def test_unsupported_dtypes_and_objects() -> None:
    ft = fluxpy.FluxTensor()
    with pytest.raises(fluxpy.DtypeError, match="float64"):
        ft.push(np.zeros((20, 30), np.float64))
    with pytest.raises(fluxpy.DtypeError, match="numpy array"):
        ft.push([[1, 2], [3, 4]])
    with pytest.raises(fluxpy.ShapeError, match=r"\(T, H, W\)"):
        fluxpy.flux_video(np.zeros((20, 30), np.uint8))


def test_detector_stays_usable_after_errors() -> None:
    video = moving_square_video(n_frames=9).astype(np.uint8)
    ft = fluxpy.FluxTensor()
    results = []
    for i, frame in enumerate(video):
        if i == 4:
            for bad in (np.zeros((5, 5), np.uint8), frame.astype(np.float32), frame[None]):
                with pytest.raises(fluxpy.FluxError):
                    ft.push(bad)
        if (r := ft.push(frame)) is not None:
            results.append(r)
    results += ft.flush()
    trace, _ = fluxpy.flux_video(video)
    np.testing.assert_array_equal(np.stack([r.trace for r in results]), trace)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"n_ds": 4}, "n_ds must be 3, 5 or 7"),
        ({"n_dt": 9}, "n_dt must be 3, 5 or 7"),
        ({"n_as": 8}, "n_as must be an odd"),
        ({"n_at": 0}, "n_at must be an odd"),
        ({"threshold": float("nan")}, 'threshold must be "auto" or a finite number >= 0'),
        ({"threshold": -1.0}, 'threshold must be "auto" or a finite number >= 0'),
        ({"threshold": "high"}, "threshold"),
        ({"noise_factor": 0.0}, "noise_factor"),
    ],
)
def test_bad_config(kwargs: dict, match: str) -> None:
    with pytest.raises(fluxpy.ConfigError, match=match):
        fluxpy.FluxTensor(**kwargs)
    with pytest.raises(fluxpy.ConfigError, match=match):
        fluxpy.flux_video(np.zeros((3, 8, 8), np.uint8), **kwargs)
