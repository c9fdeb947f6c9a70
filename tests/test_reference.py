"""Tests of the plain NumPy reference (``fluxpy.reference``) and of ``fluxpy.eval.cdnet``.

These tests use no compiled code. The CDnet tests use the shared data folder
``../shared/data/cdnet_highway_1_900`` (relative to the project root) and are skipped when it
is absent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fluxpy import reference
from fluxpy.eval import cdnet

DATA = Path(__file__).parents[1] / ".." / "shared" / "data"
HIGHWAY = DATA / "cdnet_highway_1_900"

LENGTHS = (3, 5, 7)


def _offsets(n: int) -> np.ndarray:
    return np.arange(n) - (n - 1) // 2


def _textured(t: int, h: int, w: int, seed: int = 0) -> np.ndarray:
    """A static random texture in 0..255, shape (t, h, w), float64."""
    rng = np.random.default_rng(seed)
    frame = rng.uniform(0.0, 255.0, size=(h, w))
    return np.repeat(frame[None], t, axis=0)


# --------------------------------------------------------------------------------------------
# Kernels
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", LENGTHS)
def test_kernel_moments(n: int) -> None:
    k = _offsets(n)
    p = reference.smoothing_kernel(n)
    d = reference.derivative_kernel(n)
    d2 = reference.second_derivative_kernel(n)
    for w in (p, d, d2):
        assert w.shape == (n,)
        assert w.dtype == np.float64
    # Smoothing: symmetric, sum 1.
    np.testing.assert_array_equal(p, p[::-1])
    assert abs(p.sum() - 1.0) < 1e-12
    # First derivative: antisymmetric, sum 0, first moment 1 (correlation convention).
    np.testing.assert_array_equal(d, -d[::-1])
    assert abs(d.sum()) < 1e-12
    assert abs(np.sum(k * d) - 1.0) < 1e-12
    assert d[-1] > 0  # correlation weights: positive weight at positive offset
    # Second derivative: symmetric, sum 0, first moment 0, second moment 2.
    np.testing.assert_array_equal(d2, d2[::-1])
    assert abs(d2.sum()) < 1e-12
    assert abs(np.sum(k * d2)) < 1e-12
    assert abs(np.sum(k**2 * d2) - 2.0) < 1e-12


def test_kernel_values_as_typed() -> None:
    np.testing.assert_allclose(reference.smoothing_kernel(3), [3 / 16, 10 / 16, 3 / 16])
    np.testing.assert_allclose(reference.derivative_kernel(3), [-0.5, 0.0, 0.5])
    np.testing.assert_allclose(reference.second_derivative_kernel(3), [1.0, -2.0, 1.0])
    # n = 5, 7 are only renormalised: they stay within 1 % of the typed values.
    np.testing.assert_allclose(
        reference.smoothing_kernel(5),
        [0.030320, 0.249724, 0.439911, 0.249724, 0.030320],
        rtol=1e-2,
    )
    np.testing.assert_allclose(
        reference.derivative_kernel(7),
        [-0.018708, -0.125376, -0.193091, 0, 0.193091, 0.125376, 0.018708],
        rtol=1e-2,
    )
    # The typed n=5 second derivative has second moment ~1.87, so it is rescaled by ~7 %.
    d2 = reference.second_derivative_kernel(5)
    np.testing.assert_allclose(
        d2 / d2[0],
        np.array([0.232905, 0.002668, -0.471147, 0.002668, 0.232905]) / 0.232905,
        atol=1e-4,
    )
    # Returned kernels are copies.
    reference.smoothing_kernel(5)[0] = 99.0
    assert reference.smoothing_kernel(5)[0] != 99.0


def test_temporal_padding() -> None:
    assert reference.temporal_padding(5, 7) == 5
    assert reference.temporal_padding(3, 1) == 1
    assert reference.temporal_padding(7, 9) == 7


# --------------------------------------------------------------------------------------------
# flux_trace
# --------------------------------------------------------------------------------------------


def test_output_shape_and_dtype() -> None:
    for dtype in (np.uint8, np.uint16, np.float32, np.float64):
        video = np.zeros((4, 6, 7), dtype=dtype)
        out = reference.flux_trace(video)
        assert out.shape == (4, 6, 7)
        assert out.dtype == np.float32
    # A single frame works too (all of its temporal neighbours are replicas).
    assert reference.flux_trace(np.ones((1, 5, 5), dtype=np.uint8)).shape == (1, 5, 5)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_ds": 4},
        {"n_ds": 9},
        {"n_dt": 1},
        {"n_dt": 5.0},
        {"n_as": 0},
        {"n_as": 4},
        {"n_at": -1},
        {"n_at": 2},
        {"n_at": True},
    ],
)
def test_bad_parameters(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        reference.flux_trace(np.zeros((3, 4, 4)), **kwargs)


def test_bad_video() -> None:
    with pytest.raises(ValueError, match="3-D"):
        reference.flux_trace(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="non-empty"):
        reference.flux_trace(np.zeros((0, 4, 4)))
    with pytest.raises(ValueError, match="finite"):
        reference.flux_trace(np.full((2, 4, 4), np.nan, dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        v = np.zeros((2, 4, 4))
        v[1, 2, 3] = np.inf
        reference.flux_trace(v)
    with pytest.raises(ValueError, match="real"):
        reference.flux_trace(np.zeros((2, 4, 4), dtype=complex))


@pytest.mark.parametrize("n_ds,n_dt", [(3, 3), (5, 5), (7, 7), (3, 7)])
def test_static_video_gives_zero(n_ds: int, n_dt: int) -> None:
    video = _textured(10, 20, 24)
    scale = 255.0**2
    out = reference.flux_trace(video, n_ds=n_ds, n_dt=n_dt, n_as=5, n_at=3)
    assert np.max(np.abs(out)) <= 1e-9 * scale
    out8 = reference.flux_trace(video.astype(np.uint8), n_ds=n_ds, n_dt=n_dt)
    assert np.max(np.abs(out8)) <= 1e-9 * scale


def test_linear_brightness_ramp_gives_zero_away_from_ends() -> None:
    # I(t, y, x) = a(y, x) + b t: I_xt = I_yt = 0 and I_tt = 0 exactly for the normalised
    # kernels (d2 has zero sum and zero first moment). The replication padding at both ends
    # makes the padded video constant before frame 0 and after frame T-1, which breaks the
    # linearity there, so only frames R .. T-1-R (whose whole temporal support lies inside
    # the real video) are exactly zero.
    n_dt, n_at = 5, 7
    r = reference.temporal_padding(n_dt, n_at)
    t_len = 2 * r + 6
    b = 3.0
    video = _textured(t_len, 20, 24) + b * np.arange(t_len)[:, None, None]
    out = reference.flux_trace(video, n_dt=n_dt, n_at=n_at)
    scale = float(np.max(np.abs(video))) ** 2
    assert np.max(np.abs(out[r : t_len - r])) <= 1e-9 * scale
    # ... while the padded ends do respond (this is the documented edge effect).
    assert out[0].min() > 1e-3 * b**2
    assert out[-1].min() > 1e-3 * b**2


@pytest.mark.parametrize("n_ds", LENGTHS)
@pytest.mark.parametrize("n_dt", LENGTHS)
def test_unit_gain(n_ds: int, n_dt: int) -> None:
    # I = c x t  ->  I_xt = c, I_yt = I_tt = 0, trace = c^2 away from the x border and the
    # padded ends. I = c t^2 / 2  ->  I_tt = c, trace = c^2 away from the padded ends.
    t_len, h, w, n_as, n_at = 18, 12, 30, 5, 3
    c = 1.5
    t = np.arange(t_len, dtype=np.float64)[:, None, None]
    x = np.arange(w, dtype=np.float64)[None, None, :]
    r = reference.temporal_padding(n_dt, n_at)
    margin = (n_ds - 1) // 2 + (n_as - 1) // 2
    out = reference.flux_trace(c * x * t + np.zeros((1, h, 1)), n_ds, n_dt, n_as, n_at)
    np.testing.assert_allclose(out[r : t_len - r, :, margin : w - margin], c**2, rtol=1e-6)
    out = reference.flux_trace(c * t**2 / 2 + np.zeros((1, h, w)), n_ds, n_dt, n_as, n_at)
    np.testing.assert_allclose(out[r : t_len - r], c**2, rtol=1e-6)
    # The same along y: I = c y t -> I_yt = c.
    y = np.arange(w, dtype=np.float64)[None, :, None]
    out = reference.flux_trace(c * y * t + np.zeros((1, 1, h)), n_ds, n_dt, n_as, n_at)
    np.testing.assert_allclose(out[r : t_len - r, margin : w - margin, :], c**2, rtol=1e-6)


def test_adding_a_constant_changes_nothing() -> None:
    rng = np.random.default_rng(1)
    video = rng.uniform(0.0, 200.0, size=(9, 16, 18))
    a = reference.flux_trace(video)
    b = reference.flux_trace(video + 37.0)
    np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-9 * 255.0**2)


def _square_video(t_len: int, h: int, w: int, size: int, row0: int, col0: int) -> np.ndarray:
    """A bright square (value 200) on 0, moving +1 column per frame; shape (t_len, h, w)."""
    video = np.zeros((t_len, h, w), dtype=np.uint8)
    for t in range(t_len):
        video[t, row0 : row0 + size, col0 + t : col0 + t + size] = 200
    return video


def test_moving_square() -> None:
    t_len, h, w, size, row0, col0 = 16, 44, 64, 8, 18, 14
    n_ds, n_dt, n_as, n_at = 5, 5, 9, 7
    video = _square_video(t_len, h, w, size, row0, col0)
    out = reference.flux_trace(video, n_ds, n_dt, n_as, n_at).astype(np.float64)
    r = reference.temporal_padding(n_dt, n_at)
    scale = 200.0**2
    rows = np.arange(h)[:, None]
    cols = np.arange(w)[None, :]
    # Chebyshev reach of one output pixel: spatial derivative + box half-widths, plus the
    # R frames (= R px of motion) of temporal support.
    reach = (n_ds - 1) // 2 + (n_as - 1) // 2 + r
    for t in range(r, t_len - r):
        c0 = col0 + t  # the square occupies rows row0..row0+size-1, cols c0..c0+size-1 at t
        frame = out[t]
        assert frame.max() > 1.0
        # The peak is near the square's boundary in the frame this output describes.
        pr, pc = np.unravel_index(np.argmax(frame), frame.shape)
        dist_r = min(abs(pr - row0), abs(pr - (row0 + size - 1)))
        dist_c = min(abs(pc - c0), abs(pc - (c0 + size - 1)))
        inside = row0 - 3 <= pr <= row0 + size + 2 and c0 - 3 <= pc <= c0 + size + 2
        assert inside and min(dist_r, dist_c) <= 3, (t, pr, pc)
        # Centroid of the response = centre of the square at time t (symmetry of the
        # kernels in space and time); this pins the time alignment to well below 1 frame.
        mass = frame.sum()
        cen_r = (frame * rows).sum() / mass
        cen_c = (frame * cols).sum() / mass
        assert abs(cen_r - (row0 + (size - 1) / 2)) < 0.25, (t, cen_r)
        assert abs(cen_c - (c0 + (size - 1) / 2)) < 0.25, (t, cen_c)
        # Far from the square (beyond the filters' reach) the trace is zero.
        far_r = np.maximum(row0 - rows, rows - (row0 + size - 1))
        far_c = np.maximum(c0 - cols, cols - (c0 + size - 1))
        far = np.maximum(far_r, far_c) > reach
        assert far.any()
        assert np.max(np.abs(frame[far])) <= 1e-9 * scale


def _naive_flux_trace(video: np.ndarray, n_ds: int, n_dt: int, n_as: int, n_at: int) -> np.ndarray:
    """Direct, loop-based transcription of the contract, for cross-checking."""
    vid = np.asarray(video, dtype=np.float64)
    t_len, h, w = vid.shape
    r = (n_dt - 1) // 2 + (n_at - 1) // 2

    def corr_nearest(a: np.ndarray, wts: np.ndarray, axis: int) -> np.ndarray:
        n = a.shape[axis]
        half = (len(wts) - 1) // 2
        out = np.zeros_like(a)
        for j, wt in enumerate(wts):
            idx = np.clip(np.arange(n) + j - half, 0, n - 1)
            out += wt * np.take(a, idx, axis=axis)
        return out

    p, d = reference.SMOOTH[n_ds], reference.DERIV[n_ds]
    dt, d2t = reference.DERIV[n_dt], reference.DERIV2[n_dt]
    out = np.zeros((t_len, h, w))
    for t in range(t_len):
        energy = []
        for s in range(t - (n_at - 1) // 2, t + (n_at - 1) // 2 + 1):
            ixt = np.zeros((h, w))
            iyt = np.zeros((h, w))
            itt = np.zeros((h, w))
            for j in range(n_dt):
                frame = vid[min(max(s + j - (n_dt - 1) // 2, 0), t_len - 1)]
                ixt += dt[j] * corr_nearest(corr_nearest(frame, p, 0), d, 1)
                iyt += dt[j] * corr_nearest(corr_nearest(frame, d, 0), p, 1)
                itt += d2t[j] * corr_nearest(corr_nearest(frame, p, 0), p, 1)
            e = ixt**2 + iyt**2 + itt**2
            box = np.ones(n_as) / n_as
            energy.append(corr_nearest(corr_nearest(e, box, 0), box, 1))
        out[t] = np.mean(energy, axis=0)
    assert r >= 0
    return out


@pytest.mark.parametrize("params", [(3, 3, 3, 3), (5, 5, 9, 7), (7, 3, 1, 1), (3, 7, 5, 5)])
def test_matches_naive_transcription(params: tuple[int, int, int, int]) -> None:
    rng = np.random.default_rng(2)
    video = rng.integers(0, 256, size=(6, 9, 11)).astype(np.uint8)
    expected = _naive_flux_trace(video, *params)
    got = reference.flux_trace(video, *params)
    np.testing.assert_allclose(got, expected, rtol=2e-6, atol=1e-6)


def test_block_processing_is_invisible() -> None:
    # More frames than one internal block: result equals frame-wise independent computation
    # of a shorter clip around each frame (the trace only sees frames t-R..t+R).
    rng = np.random.default_rng(3)
    video = rng.integers(0, 256, size=(70, 6, 7)).astype(np.uint8)
    out = reference.flux_trace(video, 3, 3, 3, 3)
    r = reference.temporal_padding(3, 3)
    for t in (0, 1, 30, 63, 64, 65, 69):
        lo, hi = max(t - r, 0), min(t + r + 1, 70)
        clip = reference.flux_trace(video[lo:hi], 3, 3, 3, 3)
        np.testing.assert_allclose(out[t], clip[t - lo], rtol=1e-6, atol=1e-6)


# --------------------------------------------------------------------------------------------
# flux_mask
# --------------------------------------------------------------------------------------------


def test_mask_threshold_only() -> None:
    trace = np.zeros((10, 10))
    trace[2, 3] = 4.0
    trace[5, 5] = 4.5
    m = reference.flux_mask(trace, closing_radius=0, fill_holes=False, min_area=0)
    assert m.dtype == np.bool_
    assert m.sum() == 1 and m[5, 5]  # strictly greater than the threshold


def test_mask_small_blob_removed_big_kept() -> None:
    trace = np.zeros((40, 40))
    trace[2:5, 2:5] = 10.0  # 9 px < 20
    trace[20:26, 20:26] = 10.0  # 36 px
    m = reference.flux_mask(trace, closing_radius=0)
    assert not m[2:5, 2:5].any()
    assert m[20:26, 20:26].all()
    assert m.sum() == 36
    # min_area=0 keeps everything.
    m0 = reference.flux_mask(trace, closing_radius=0, min_area=0)
    assert m0.sum() == 45
    # Components are 8-connected: two diagonal 4x3 blocks (12 + 12 px) form one of 24 px.
    trace = np.zeros((20, 20))
    trace[2:6, 2:5] = 10.0
    trace[6:10, 5:8] = 10.0
    assert reference.flux_mask(trace, closing_radius=0).sum() == 24


def test_mask_ring_hole_filled() -> None:
    trace = np.zeros((30, 30))
    trace[5:20, 5:20] = 10.0
    trace[8:17, 8:17] = 0.0  # 9x9 hole, too big for a radius-2 closing
    m = reference.flux_mask(trace)
    assert m[5:20, 5:20].all()
    assert m.sum() == 15 * 15
    m_nofill = reference.flux_mask(trace, fill_holes=False)
    assert not m_nofill[12, 12]
    # A background region touching the border is not a hole.
    trace = np.zeros((20, 20))
    trace[:, 5:15] = 10.0
    trace[0:8, 8:12] = 0.0  # a notch open to the top border
    m = reference.flux_mask(trace, closing_radius=0)
    assert not m[0:8, 8:12].any()


def test_mask_closing() -> None:
    # Two 6x6 blocks 2 px apart are joined by a radius-1 closing but not by radius 0.
    trace = np.zeros((20, 30))
    trace[5:11, 5:11] = 10.0
    trace[5:11, 13:19] = 10.0
    m1 = reference.flux_mask(trace, closing_radius=1, fill_holes=False, min_area=0)
    assert m1[5:11, 5:19].all()
    assert m1.sum() == 6 * 14
    m0 = reference.flux_mask(trace, closing_radius=0, fill_holes=False, min_area=0)
    assert m0.sum() == 72


def test_mask_closing_border() -> None:
    # Foreground touching the border is not eroded (outside counts as foreground for the
    # erosion) and nothing is added from outside (outside is background for the dilation).
    trace = np.zeros((20, 20))
    trace[0:6, 0:9] = 10.0
    trace[14:20, 17:20] = 10.0
    for r in (1, 2, 3):
        m = reference.flux_mask(trace, closing_radius=r, fill_holes=False, min_area=0)
        np.testing.assert_array_equal(m, trace > 4.0)
    # Consequence of 'outside = foreground' for the erosion: a gap of up to r px between a
    # blob and the border is closed (the dilation reaches the border, the erosion cannot
    # remove it there), while a wider gap is left open.
    trace = np.zeros((20, 20))
    trace[5:10, 2:8] = 10.0
    m = reference.flux_mask(trace, closing_radius=2, fill_holes=False, min_area=0)
    assert m[5:10, 0:8].all() and m.sum() == 5 * 8
    m = reference.flux_mask(trace, closing_radius=1, fill_holes=False, min_area=0)
    assert not m[:, 0:2].any() and m.sum() == 5 * 6


def test_mask_matches_explicit_padding() -> None:
    from scipy import ndimage

    rng = np.random.default_rng(4)
    trace = rng.uniform(0.0, 8.0, size=(25, 31))
    for r in (1, 2, 3):
        m = trace > 4.0
        s = np.ones((2 * r + 1, 2 * r + 1), dtype=bool)
        dil = ndimage.binary_dilation(m, s, border_value=0)
        expected = ndimage.binary_erosion(dil, s, border_value=1)
        got = reference.flux_mask(trace, closing_radius=r, fill_holes=False, min_area=0)
        np.testing.assert_array_equal(got, expected)
        assert np.all(got >= m)  # the closing never removes a pixel


def test_mask_errors_and_stack() -> None:
    with pytest.raises(ValueError):
        reference.flux_mask(np.zeros((2, 3, 4)))
    with pytest.raises(ValueError):
        reference.flux_mask(np.zeros((3, 4)), closing_radius=-1)
    with pytest.raises(ValueError):
        reference.flux_mask(np.zeros((3, 4)), min_area=-5)
    with pytest.raises(ValueError):
        reference.flux_masks(np.zeros((3, 4)))
    traces = np.zeros((3, 30, 30))
    traces[1, 5:20, 5:20] = 10.0
    traces[1, 8:17, 8:17] = 0.0
    traces[2, 1:3, 1:3] = 10.0
    ms = reference.flux_masks(traces, threshold=4.0)
    assert ms.shape == (3, 30, 30) and ms.dtype == np.bool_
    for t in range(3):
        np.testing.assert_array_equal(ms[t], reference.flux_mask(traces[t]))
    assert ms[1].sum() == 225 and ms[2].sum() == 0


# --------------------------------------------------------------------------------------------
# eval.cdnet, without data
# --------------------------------------------------------------------------------------------


def test_mask_scores_measures() -> None:
    s = cdnet.MaskScores(tp=30, fp=10, fn=20, tn=940)
    assert s.recall == pytest.approx(0.6)
    assert s.precision == pytest.approx(0.75)
    assert s.specificity == pytest.approx(940 / 950)
    assert s.fpr == pytest.approx(10 / 950)
    assert s.fnr == pytest.approx(0.4)
    assert s.pwc == pytest.approx(3.0)
    assert s.f_measure == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    d = s.as_dict()
    assert d["tp"] == 30 and d["f_measure"] == pytest.approx(s.f_measure)
    assert set(d) >= {"recall", "specificity", "fpr", "fnr", "pwc", "precision", "f_measure"}
    total = s + cdnet.MaskScores(1, 2, 3, 4)
    assert (total.tp, total.fp, total.fn, total.tn) == (31, 12, 23, 944)
    assert sum([s, s]) == cdnet.MaskScores(60, 20, 40, 1880)
    # Undefined F is 0.
    assert cdnet.MaskScores(0, 0, 0, 10).f_measure == 0.0
    assert cdnet.MaskScores(0, 0, 5, 10).f_measure == 0.0


def test_score_frame_labels() -> None:
    gt = np.array([[0, 50, 85, 170, 255], [255, 255, 0, 0, 170]], dtype=np.uint8)
    pred = np.array([[1, 1, 1, 1, 1], [0, 1, 0, 1, 0]], dtype=bool)
    s = cdnet.score_frame(pred, gt)
    assert (s.tp, s.fp, s.fn, s.tn) == (2, 3, 1, 1)
    roi = np.ones_like(pred)
    roi[1, :2] = False
    s = cdnet.score_frame(pred, gt, roi)
    assert (s.tp, s.fp, s.fn, s.tn) == (1, 3, 0, 1)
    with pytest.raises(ValueError):
        cdnet.score_frame(pred[:, :3], gt)
    with pytest.raises(ValueError):
        cdnet.score_frame(pred, gt.astype(np.uint8) + 1)


def test_load_cdnet_missing(tmp_path: Path) -> None:
    missing = tmp_path / "nope"
    with pytest.raises(FileNotFoundError, match="nope"):
        cdnet.load_cdnet(missing)
    (tmp_path / "input").mkdir()
    with pytest.raises(FileNotFoundError, match="input"):
        cdnet.load_cdnet(tmp_path)


# --------------------------------------------------------------------------------------------
# eval.cdnet on the shared highway data
# --------------------------------------------------------------------------------------------

needs_highway = pytest.mark.skipif(
    not HIGHWAY.is_dir(),
    reason=f"shared CDnet data not found at {HIGHWAY} (expected ../shared/data from the root)",
)


@pytest.fixture(scope="module")
def highway() -> cdnet.CdnetSequence:
    if not HIGHWAY.is_dir():
        pytest.skip(f"shared CDnet data not found at {HIGHWAY}")
    return cdnet.load_cdnet(HIGHWAY)


@needs_highway
def test_load_highway(highway: cdnet.CdnetSequence) -> None:
    assert len(highway.input_paths) == 900
    assert len(highway.gt_paths) == 900
    assert highway.input_paths[0].name == "in000001.jpg"
    assert highway.gt_paths[-1].name == "gt000900.png"
    assert highway.temporal_roi == (470, 900)
    assert highway.roi.shape == (240, 320)
    assert highway.roi.dtype == np.bool_
    assert highway.roi.mean() > 0.5  # ROI.bmp is a palette image: must go via its palette
    assert highway.gt_path(470) == highway.gt_paths[469]


@needs_highway
def test_highway_perfect_and_empty_frames(highway: cdnet.CdnetSequence) -> None:
    total_perfect = cdnet.MaskScores()
    for frame in (500, 650, 800):
        gt = cdnet.read_groundtruth(highway.gt_path(frame))
        assert gt.shape == (240, 320) and gt.dtype == np.uint8
        perfect = cdnet.score_frame(gt == 255, gt, highway.roi)
        assert perfect.tp > 0
        assert perfect.f_measure == 1.0 and perfect.fp == 0 and perfect.fn == 0
        empty = cdnet.score_frame(np.zeros_like(gt, dtype=bool), gt, highway.roi)
        assert empty.recall == 0.0 and empty.tp == 0 and empty.fp == 0
        assert empty.f_measure == 0.0
        total_perfect += perfect
    assert total_perfect.f_measure == 1.0 and total_perfect.pwc == 0.0


@needs_highway
def test_highway_score_sequence(highway: cdnet.CdnetSequence) -> None:
    first, last = highway.temporal_roi
    gts = {f - 1: cdnet.read_groundtruth(highway.gt_path(f)) for f in range(first, last + 1)}
    perfect = {i: g == 255 for i, g in gts.items()}
    s = cdnet.score_sequence(perfect, HIGHWAY)
    assert s.f_measure == 1.0 and s.recall == 1.0 and s.precision == 1.0 and s.pwc == 0.0
    empty_list = [np.zeros((240, 320), dtype=bool)] * last
    e = cdnet.score_sequence(empty_list, highway)
    assert e.recall == 0.0 and e.fn == s.tp and e.tn == s.tn
    # A prediction missing for a scored frame is an error.
    with pytest.raises(ValueError, match="frame 470"):
        cdnet.score_sequence({}, highway)
