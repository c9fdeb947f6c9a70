"""IR <-> RGB registration by a homography and regions of interest, from Python.

OpenCV is the anchor: its ``warpPerspective`` renders the colour camera's frames through a
known homography, and checks our warp; its ``findHomography`` checks our estimate.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import fluxpy
from fluxpy import synth
from fluxpy.eval import mot

cv2 = pytest.importorskip("cv2")


def camera(
    scale: float = 0.53, degrees: float = 2.0, shift: tuple[float, float] = (2.0, -1.5)
) -> np.ndarray:
    """RGB 640x480 to IR 320x240: scale, a small rotation and a shift, centre to centre."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    to_centre = np.array([[1, 0, -319.5], [0, 1, -239.5], [0, 0, 1]])
    rotate = np.array([[scale * c, -scale * s, 0], [scale * s, scale * c, 0], [0, 0, 1]])
    back = np.array([[1, 0, 159.5 + shift[0]], [0, 1, 119.5 + shift[1]], [0, 0, 1]])
    return back @ rotate @ to_centre


def project(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    q = np.c_[points, np.ones(len(points))] @ h.T
    return q[:, :2] / q[:, 2:]


def render_rgb(rgb: np.ndarray, h: np.ndarray, size: tuple[int, int] = (640, 480)) -> np.ndarray:
    """The colour camera's frames: each registered frame seen through `h` (RGB to IR)."""
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    return np.stack(
        [cv2.warpPerspective(f, h, size, flags=flags, borderMode=cv2.BORDER_REPLICATE) for f in rgb]
    )


@cache
def crossing() -> synth.SynthScene:
    return synth.scene("crossing", n_frames=120, seed=0)


# --- the warp and the estimate against OpenCV --------------------------------------------


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_warp_matches_opencv(dtype: type) -> None:
    yy, xx = np.mgrid[0:480, 0:640]
    big = np.stack(
        [100 + 80 * np.sin(xx / 23.0 + k) * np.cos(yy / 17.0 - k) for k in range(3)], axis=-1
    ).astype(dtype)
    h = camera(degrees=4.0)
    ours = fluxpy.warp_rgb(big, h, (240, 320))
    assert ours.shape == (240, 320, 3) and ours.dtype == dtype
    theirs = cv2.warpPerspective(
        big, h, (320, 240), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    # OpenCV quantises the sampling position to 1/32 pixel, so the two differ by a
    # fraction of a grey level on this smooth image.
    diff = np.abs(ours.astype(np.float64) - theirs.astype(np.float64))
    assert diff.mean() < 0.3 and diff.max() <= 2.0, (diff.mean(), diff.max())


def test_estimate_recovers_the_homography_from_8_noisy_pairs_like_opencv() -> None:
    h = camera(degrees=3.0)
    h[2, :2] = [2e-6, -3e-6]  # a little perspective too
    rng = np.random.default_rng(7)
    rgb = rng.uniform([20, 20], [620, 460], size=(8, 2))
    ir = project(h, rgb) + rng.normal(0, 0.3, size=(8, 2))
    est, rms, worst = fluxpy.estimate_homography(rgb, ir)
    assert est.shape == (3, 3) and est.dtype == np.float64 and est[2, 2] == pytest.approx(1.0)
    assert rms < 0.5 and worst < 1.0, (rms, worst)
    assert worst >= rms > 0
    # Reprojection error as reported.
    assert rms == pytest.approx(np.sqrt(np.mean(np.sum((project(est, rgb) - ir) ** 2, 1))))
    # Within half a pixel of the true mapping at the points, and as close as OpenCV's.
    ours = np.hypot(*(project(est, rgb) - project(h, rgb)).T)
    cv_h, _ = cv2.findHomography(rgb, ir, 0)
    theirs = np.hypot(*(project(cv_h, rgb) - project(h, rgb)).T)
    assert ours.max() < 0.5, ours
    assert ours.max() < theirs.max() + 0.05, (ours, theirs)
    assert np.abs(project(est, rgb) - project(cv_h, rgb)).max() < 0.1
    # Four exact pairs give the matrix itself.
    exact, _, worst4 = fluxpy.estimate_homography(rgb[:4], project(h, rgb[:4]))
    assert worst4 < 1e-8
    np.testing.assert_allclose(exact, h / h[2, 2], rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize(
    ("rgb", "ir", "says"),
    [
        ([[0, 0], [10, 0], [10, 10]], [[0, 0], [5, 0], [5, 5]], "at least 4 point pairs, got 3"),
        ([[0, 0], [10, 0], [10, 10], [10, 0]], [[0, 0], [5, 0], [5, 5], [0, 5]], "same RGB point"),
        ([[0, 0], [10, 0], [10, 10], [0, 10]], [[0, 0], [5, 0], [0, 0], [0, 5]], "same IR point"),
        (
            [[0, 0], [10, 5], [20, 10], [30, 15], [-10, -5]],
            [[0, 0], [5, 0], [5, 5], [0, 5], [9, 9]],
            "all 5 RGB points lie on one line",
        ),
        ([[0, 0], [5, 0], [10, 0], [0, 10]], [[0, 0], [5, 0], [5, 5], [0, 5]], "lie on one line"),
        ([[0, 0], [10, 0], [10, 10], [0, 10]], [[0, 0], [5, 0], [5, 5]], "4 RGB points but 3 IR"),
    ],
)
def test_degenerate_pairs_raise_registration_error(rgb: list, ir: list, says: str) -> None:
    with pytest.raises(fluxpy.RegistrationError, match=says) as e:
        fluxpy.estimate_homography(rgb, ir)
    assert isinstance(e.value, ValueError) and isinstance(e.value, fluxpy.FluxError)


def test_points_of_the_wrong_shape_raise_shape_error() -> None:
    with pytest.raises(fluxpy.ShapeError, match=r"rgb_points must have shape \(N, 2\)"):
        fluxpy.estimate_homography(np.zeros((4, 3)), np.zeros((4, 2)))


def test_bad_homographies_are_errors(tmp_path) -> None:
    with pytest.raises(fluxpy.RegistrationError, match="singular"):
        fluxpy.Tracker(homography=[[1, 2, 3], [2, 4, 6], [0, 0, 1]])
    with pytest.raises(fluxpy.RegistrationError, match=r"entry \(1, 2\) is NaN"):
        fluxpy.Tracker(homography=[[1, np.nan, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(fluxpy.ShapeError, match=r"shape \(3, 3\), got \(2, 3\)"):
        fluxpy.Tracker(homography=np.eye(3)[:2])
    path = tmp_path / "H.txt"
    path.write_text("1 0 0\n0 1\n0 0 1\n")
    with pytest.raises(fluxpy.RegistrationError, match="H.txt.*line 2 holds 2 numbers"):
        fluxpy.read_homography(path)
    with pytest.raises(fluxpy.FormatError, match="cannot read"):
        fluxpy.read_homography(tmp_path / "missing.txt")
    path.write_text("# from fluxtrack register\n0.5, 0, 4\n0 0.5 -2\n0 0 1\n")
    np.testing.assert_array_equal(
        fluxpy.read_homography(path), [[0.5, 0, 4], [0, 0.5, -2], [0, 0, 1]]
    )


# --- the tracker ---------------------------------------------------------------------


def test_tracking_through_a_homography_matches_the_registered_run() -> None:
    sc = crossing()
    h = camera()
    big = render_rgb(sc.rgb, h)
    assert big.shape == (120, 480, 640, 3)
    gt = sc.to_mot()
    _, registered = fluxpy.track_video(sc.ir, sc.rgb)
    frames, warped = fluxpy.track_video(sc.ir, big, homography=h)
    assert frames[0].labels.shape == (240, 320)
    a = mot.score_mot(registered.mot_rows(), gt)
    b = mot.score_mot(warped.mot_rows(), gt)
    assert a["mota"] > 0.9, a
    assert abs(a["mota"] - b["mota"]) <= 0.01, (a, b)
    # The same with the homography estimated from 8 hand-picked (noisy) pairs.
    rng = np.random.default_rng(3)
    rgb_pts = rng.uniform([40, 40], [600, 440], size=(8, 2))
    est, rms, _ = fluxpy.estimate_homography(
        rgb_pts, project(h, rgb_pts) + rng.normal(0, 0.3, (8, 2))
    )
    assert rms < 0.5
    _, estimated = fluxpy.track_video(sc.ir, big, homography=est)
    c = mot.score_mot(estimated.mot_rows(), gt)
    assert abs(a["mota"] - c["mota"]) <= 0.02, (a, c)
    # Without the homography the sizes must agree.
    with pytest.raises(fluxpy.ShapeError, match="480x640"):
        fluxpy.Tracker().update(sc.ir[0], big[0])
    t = fluxpy.Tracker(homography=h)
    np.testing.assert_array_equal(t.homography, h)
    assert "homography" in t.config_toml()


def test_a_roi_keeps_objects_inside_and_tracks_them_as_before() -> None:
    sc = synth.scene("traffic", n_frames=120, seed=2)
    half = 160
    roi = np.zeros((240, 320), np.uint8)
    roi[:, :half] = 255  # CDnet's ROI.bmp convention: nonzero is watched
    free, _ = fluxpy.track_video(sc.ir, sc.rgb)
    watched, _ = fluxpy.track_video(sc.ir, sc.rgb, roi=roi)
    outside = sum(o.bbox[0] >= half for f in free for o in f.objects)
    assert outside > 20, "the scene must have objects outside the region"
    for f in watched:
        assert not f.motion_mask[:, half:].any() and not f.labels[:, half:].any()
        for o in f.objects:
            x, _, w, _ = o.bbox
            assert x + w / 2 < half, o
    matched = total = 0
    for a, b in zip(free, watched):
        for o in a.objects:
            x, y, w, hh = o.bbox
            if x + w + 12 > half:
                continue
            total += 1
            ious = mot.box_iou(
                np.array([[x, y, w, hh]]), np.array([p.bbox for p in b.objects]).reshape(-1, 4)
            )
            matched += bool(ious.size and ious.max() > 0.8)
    assert total > 50 and matched >= 0.95 * total, (matched, total)


def _border_video(outside: bool, n: int = 40) -> np.ndarray:
    """Textured noisy frames with a square moving inside the left half and, with `outside`,
    a bright block moving fast just right of column 80."""
    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0:120, 0:160]
    texture = 60 + 15 * ((xx // 6 + yy // 9) % 3)
    video = np.empty((n, 120, 160), np.uint8)
    for t in range(n):
        f = texture + rng.integers(-3, 4, texture.shape)
        f[40:60, 10 + t : 26 + t] = 190
        if outside and t > 0:
            x0 = 81 + (3 * t) % 12
            f[20:100, x0 : x0 + 12] = 250
        video[t] = np.clip(f, 0, 255)
    return video


def test_motion_just_outside_the_roi_does_not_change_the_mask_inside() -> None:
    roi = np.zeros((120, 160), bool)
    roi[:, :80] = True
    quiet, busy = _border_video(False), _border_video(True)

    def masks(video: np.ndarray, **kw: object) -> list[np.ndarray]:
        frames, _ = fluxpy.track_video(video, **kw)
        return [f.motion_mask & roi for f in frames]

    a, b = masks(quiet, roi=roi), masks(busy, roi=roi)
    assert any(m.any() for m in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    # Masking the result afterwards would not do: without the region the block's motion
    # reaches across the border through the spatial windows.
    c, d = masks(quiet), masks(busy)
    assert sum(int((x != y).sum()) for x, y in zip(c, d)) > 100


def test_bad_regions_are_errors() -> None:
    with pytest.raises(fluxpy.ShapeError, match="watches no pixel"):
        fluxpy.Tracker(roi=np.zeros((120, 160)))
    with pytest.raises(fluxpy.ShapeError, match=r"roi must have shape \(H, W\)"):
        fluxpy.Tracker(roi=np.ones((120, 160, 3)))
    t = fluxpy.Tracker(roi=np.ones((60, 80), bool))
    with pytest.raises(fluxpy.ShapeError, match="60x80.*120x160"):
        t.update(np.zeros((120, 160), np.uint8))
    assert t.frames_in == 0
    assert t.roi is not None and t.roi.shape == (60, 80) and t.roi.dtype == bool
