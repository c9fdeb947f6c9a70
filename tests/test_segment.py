"""Segmentation stage (Sections III-V): Rust vs the NumPy reference, behaviour on the
generated scenes with ground truth, and bad input."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy import ndimage

import fluxpy
from fluxpy import reference as ref
from fluxpy import synth
from fluxpy.eval.cdnet import score_frame

# Edge indicators are in (0, 1]; the Rust computes in f32, the reference in f64.
EDGE_TOL = 5e-5
STEP_TOL = 1e-4

COLOR_EDGES = ["beltrami", "cumani", "harris", "shi_tomasi"]
FUSIONS = ["min", "ir", "rgb", "tensor"]


@functools.cache
def _scene(name: str) -> tuple[synth.SynthScene, np.ndarray]:
    s = synth.scene(name)
    _, fgm = fluxpy.flux_video(s.ir)
    return s, fgm


def _segment_video(name: str, **config: object) -> np.ndarray:
    s, fgm = _scene(name)
    seg = fluxpy.Segmenter(**config)
    return np.stack([seg.segment(s.ir[t], s.rgb[t], fgm[t]) for t in range(len(fgm))])


def _f_measure(masks: np.ndarray, cdnet: np.ndarray) -> tuple[float, float, float]:
    tp = fp = fn = 0
    for m, g in zip(masks, cdnet):
        sc = score_frame(m, g)
        tp, fp, fn = tp + sc.tp, fp + sc.fp, fn + sc.fn
    p = tp / max(tp + fp, 1)
    r = tp / max(tp + fn, 1)
    return 2 * p * r / max(p + r, 1e-12), p, r


# ---------------------------------------------------------------- agreement with reference


@pytest.mark.parametrize("fusion", FUSIONS)
@pytest.mark.parametrize("color_edge", COLOR_EDGES)
def test_edge_indicators_match_reference(fusion: str, color_edge: str) -> None:
    s, _ = _scene("crossing")
    ir, rgb = s.ir[40], s.rgb[40]
    got = fluxpy.edge_indicators(ir, rgb, fusion=fusion, color_edge=color_edge)
    want = ref.edge_indicators(ir, rgb, fusion=fusion, color_edge=color_edge)
    for name, a, b in zip(("g_ir", "g_rgb", "g_f"), got, want):
        assert a.dtype == np.float32 and a.shape == ir.shape
        np.testing.assert_allclose(a, b, atol=EDGE_TOL, err_msg=name)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_edge_indicators_match_reference_for_every_dtype(dtype: type) -> None:
    rng = np.random.default_rng(3)
    ir = (rng.random((37, 53)) * 200).astype(dtype)
    rgb = (rng.random((37, 53, 3)) * 200).astype(dtype)
    kw = dict(sigma=1.5, ir_contrast=40.0, rgb_contrast=60.0, harris_k=0.04)
    got = fluxpy.edge_indicators(ir, rgb, color_edge="harris", **kw)
    want = ref.edge_indicators(ir, rgb, color_edge="harris", **kw)
    for a, b in zip(got, want):
        np.testing.assert_allclose(a, b, atol=EDGE_TOL)
    # Without colour: g_RGB is 1 and g_F = g_IR.
    g_ir, g_rgb, g_f = fluxpy.edge_indicators(ir, sigma=0.0)
    np.testing.assert_allclose(g_ir, ref.g_ir(ir, sigma=0.0), atol=EDGE_TOL)
    assert np.all(g_rgb == 1.0) and np.array_equal(g_f, g_ir)


def test_signed_distance_matches_reference() -> None:
    rng = np.random.default_rng(5)
    for density in (0.02, 0.3, 0.9):
        mask = rng.random((41, 29)) < density
        np.testing.assert_allclose(
            fluxpy.signed_distance(mask), ref.signed_distance(mask), atol=1e-4
        )
    s, fgm = _scene("side_by_side")
    np.testing.assert_allclose(
        fluxpy.signed_distance(fgm[30]), ref.signed_distance(fgm[30]), atol=1e-4
    )


def test_levelset_step_matches_reference() -> None:
    rng = np.random.default_rng(7)
    phi = rng.normal(size=(31, 45)).astype(np.float32) * 3
    g = rng.random((31, 45)).astype(np.float32)
    for c, dt in ((1.0, 0.25), (2.5, 0.1), (-1.0, 0.2)):
        np.testing.assert_allclose(
            fluxpy.levelset_step(phi, g, c, dt), ref.levelset_step(phi, g, c, dt), atol=STEP_TOL
        )
    # On a real start: the signed distance of a motion blob and the fused g of its frame.
    s, fgm = _scene("crossing")
    phi = ref.signed_distance(fgm[60])
    g_f = ref.edge_indicators(s.ir[60], s.rgb[60])[2]
    np.testing.assert_allclose(
        fluxpy.levelset_step(phi, g_f), ref.levelset_step(phi, g_f, 1.0, 0.25), atol=STEP_TOL
    )


def _bridge(c2: int, width: int = 1) -> np.ndarray:
    yy, xx = np.mgrid[:60, :100]
    return (
        ((yy - 30) ** 2 + (xx - 20) ** 2 <= 14**2)
        | ((yy - 30) ** 2 + (xx - c2) ** 2 <= 14**2)
        | ((np.abs(yy - 30) <= width // 2) & (xx > 20) & (xx < c2))
    )


@pytest.mark.parametrize("c2", [60, 61, 62, 63, 64, 67, 71])
def test_shape_split_matches_reference_on_bridges(c2: int) -> None:
    # Two disks: Algorithm 2 cuts them, the upright-parts check (our addition) keeps them.
    region = _bridge(c2, width=3)
    got = fluxpy.shape_split(region, min_part_aspect=0.0)
    want = ref.shape_split(region, min_part_aspect=0.0)
    assert got.dtype == np.uint32
    np.testing.assert_array_equal(got, want)
    assert got.max() == 2
    np.testing.assert_array_equal(fluxpy.shape_split(region), ref.shape_split(region))
    assert fluxpy.shape_split(region).max() == 1


def test_shape_split_matches_reference_on_segmented_regions() -> None:
    # Every region the segmenter produced on a scene, split with several settings.
    labels = _segment_video("crossing", split=False)[::6]
    checked = 0
    for lab in labels:
        for i in range(1, int(lab.max()) + 1):
            region = lab == i
            for r1, r2, aspect in ((2, 1, 1.5), (3, 2, 0.0), (2, 3, 1.0)):
                kw = dict(se1_radius=r1, se2_radius=r2, min_part_area=20, min_part_aspect=aspect)
                np.testing.assert_array_equal(
                    fluxpy.shape_split(region, **kw), ref.shape_split(region, **kw)
                )
                checked += 1
    assert checked > 50


# ---------------------------------------------------------------- behaviour on the scenes


@pytest.mark.parametrize("name", ["crossing", "side_by_side", "shadows", "camouflage", "traffic"])
def test_refined_masks_beat_motion_masks(name: str) -> None:
    s, fgm = _scene(name)
    fgr = _segment_video(name) > 0
    f_fgm = _f_measure(fgm, s.cdnet)[0]
    f_fgr = _f_measure(fgr, s.cdnet)[0]
    assert f_fgr > f_fgm + 0.1, (f_fgr, f_fgm)
    # Motion-constrained: FGR never leaves FGM.
    assert not np.any(fgr & ~fgm)


@pytest.mark.parametrize("name", ["crossing", "side_by_side", "shadows"])
def test_people_are_outlined_tightly(name: str) -> None:
    s, _ = _scene(name)
    f, p, r = _f_measure(_segment_video(name) > 0, s.cdnet)
    assert f > 0.95 and p > 0.9 and r > 0.95, (f, p, r)


@pytest.mark.parametrize("name", ["crossing", "side_by_side", "shadows", "traffic"])
def test_fusion_gives_the_most_complete_masks(name: str) -> None:
    # Fig. 10: fused edges recover more of the objects than either sensor alone. Where the
    # IR outline alone is already nearly complete (people with a strong thermal signature:
    # recall 0.996-1.0 on crossing and side_by_side) fusion can only tie with it; where IR
    # contrast is partial (shadows, traffic) it must add to both.
    s, _ = _scene(name)
    recall = {
        fusion: _f_measure(_segment_video(name, fusion=fusion) > 0, s.cdnet)[2]
        for fusion in ("ir", "rgb", "min")
    }
    assert recall["min"] > recall["rgb"], recall
    if recall["ir"] > 0.99:
        assert recall["min"] > recall["ir"] - 0.001, recall
    else:
        assert recall["min"] > recall["ir"] + 0.01, recall


def test_shi_tomasi_misses_edges_that_beltrami_finds() -> None:
    # Fig. 2: Shi-Tomasi responds to corners only, unsuitable as an edge stopping function.
    # On the colour image alone (the comparison of Fig. 2) it stops no contour at all; fused
    # with IR it still leaves the masks worse than the Beltrami metric does.
    s, _ = _scene("shadows")
    f = {
        (fusion, ce): _f_measure(
            _segment_video("shadows", color_edge=ce, fusion=fusion) > 0, s.cdnet
        )[0]
        for fusion in ("rgb", "min")
        for ce in ("beltrami", "cumani", "shi_tomasi")
    }
    assert f["rgb", "beltrami"] > f["rgb", "shi_tomasi"] + 0.5, f
    assert f["min", "beltrami"] > f["min", "shi_tomasi"] + 0.05, f
    for fusion in ("rgb", "min"):
        assert abs(f[fusion, "beltrami"] - f[fusion, "cumani"]) < 0.02, f


@pytest.mark.parametrize("name", ["crossing", "side_by_side", "shadows", "traffic"])
def test_shadows_do_not_become_objects(name: str) -> None:
    s, fgm = _scene(name)
    labels = _segment_video(name)
    shadow = s.cdnet == 50
    fgr = labels > 0
    # Far fewer shadow pixels than in the motion blobs (a vehicle's shadow touches its body
    # along its whole length, so some of its rim pixels remain: 1.0% of the traffic scene's
    # object pixels, against 0.03-0.2% in the people scenes) ...
    assert (fgr & shadow).sum() < 0.1 * max((fgm & shadow).sum(), 1)
    if name != "traffic":
        assert (fgr & shadow).sum() < 0.005 * fgr.sum()
    # ... and no region is mostly shadow.
    for t in range(len(labels)):
        for i in range(1, int(labels[t].max()) + 1):
            region = labels[t] == i
            assert (region & shadow[t]).sum() < 0.5 * region.sum(), (t, i)


def test_shape_split_separates_people_joined_by_a_neck() -> None:
    # Fig. 3 / Fig. 7: two people-sized ellipses touching along a short neck.
    yy, xx = np.mgrid[:80, :80]
    a = ((xx - 27) / 7.0) ** 2 + ((yy - 40) / 18.0) ** 2 <= 1
    b = ((xx - 41) / 7.0) ** 2 + ((yy - 44) / 18.0) ** 2 <= 1
    region = a | b
    assert ndimage.label(region, np.ones((3, 3)))[1] == 1
    parts = fluxpy.shape_split(region)
    assert parts.max() == 2
    assert np.bincount(parts[a & ~b])[1:].argmax() != np.bincount(parts[b & ~a])[1:].argmax()


def test_segmenter_without_colour_and_stats() -> None:
    s, fgm = _scene("crossing")
    seg = fluxpy.Segmenter()
    labels = seg.segment(s.ir[50], None, fgm[50])
    assert labels.dtype == np.uint32 and labels.shape == s.ir[50].shape
    stats = seg.last_stats
    assert stats["regions"] == labels.max() >= 1
    assert stats["blobs"] == ndimage.label(fgm[50], np.ones((3, 3)))[1]
    assert stats["iterations"] > 0
    # uint8 0/255 masks (from disk) are accepted and mean the same.
    again = seg.segment(s.ir[50], None, fgm[50].astype(np.uint8) * 255)
    np.testing.assert_array_equal(labels, again)


def test_segmenter_config_round_trips() -> None:
    seg = fluxpy.Segmenter(c=2.0, fusion="tensor", color_edge="cumani", split=False)
    cfg = seg.config
    assert cfg["c"] == 2.0 and cfg["fusion"] == "tensor" and cfg["color_edge"] == "cumani"
    assert cfg["split"] is False
    again = fluxpy.Segmenter(**cfg)
    assert again.config == cfg
    assert fluxpy.Segmenter().config["fusion"] == "min"


def test_segmenter_without_contours_is_the_filled_motion_mask() -> None:
    s, fgm = _scene("crossing")
    seg = fluxpy.Segmenter(active_contours=False, split=False, min_area=1)
    labels = seg.segment(s.ir[50], s.rgb[50], fgm[50])
    np.testing.assert_array_equal(labels > 0, ndimage.binary_fill_holes(fgm[50]))


# ---------------------------------------------------------------- bad input


def test_bad_inputs_raise_specific_errors() -> None:
    s, fgm = _scene("crossing")
    ir, rgb, m = s.ir[10], s.rgb[10], fgm[10]
    seg = fluxpy.Segmenter()
    with pytest.raises(fluxpy.ShapeError, match="colour frame is 120x320 but the IR frame"):
        seg.segment(ir, rgb[:120], m)
    with pytest.raises(ValueError, match="motion mask is 240x100"):
        seg.segment(ir, rgb, m[:, :100])
    with pytest.raises(fluxpy.ShapeError, match=r"rgb must have shape \(H, W, 3\)"):
        seg.segment(ir, rgb[..., 0], m)
    with pytest.raises(fluxpy.ShapeError, match=r"rgb must have shape \(H, W, 3\)"):
        seg.segment(ir, np.zeros((240, 320, 4), np.uint8), m)
    with pytest.raises(fluxpy.ShapeError, match=r"ir must have shape \(H, W\)"):
        seg.segment(rgb, rgb, m)
    with pytest.raises(fluxpy.DtypeError, match="motion_mask must be a bool or uint8"):
        seg.segment(ir, rgb, m.astype(np.float32))
    with pytest.raises(fluxpy.DtypeError, match="uint8, uint16 or float32"):
        seg.segment(ir.astype(np.int32), rgb, m)
    bad = ir.astype(np.float32)
    bad[5, 7] = np.nan
    with pytest.raises(fluxpy.NonFiniteError, match="row 5, column 7"):
        seg.segment(bad, None, m)
    with pytest.raises(fluxpy.ShapeError, match="empty frame"):
        seg.segment(np.zeros((0, 5), np.uint8), None, np.zeros((0, 5), bool))
    # Still usable.
    assert seg.segment(ir, rgb, m).max() >= 1


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (dict(c=0.0), "c must be in"),
        (dict(c=float("nan")), "c must be in"),
        (dict(sigma=-1.0), "sigma must be in"),
        (dict(ir_contrast=0.0), "ir_contrast must be"),
        (dict(band=1.0), "band must be in"),
        (dict(max_iterations=0), "max_iterations must be"),
        (dict(se1_radius=0), "se1_radius must be"),
        (dict(color_edge="sobel"), "unknown color_edge"),
        (dict(fusion="max"), "unknown fusion"),
        (dict(colour_edge="beltrami"), 'unknown option "colour_edge"; the options are: sigma'),
    ],
)
def test_bad_config_raises_config_error(config: dict, message: str) -> None:
    with pytest.raises(fluxpy.ConfigError, match=message):
        fluxpy.Segmenter(**config)


def test_edge_indicators_bad_input() -> None:
    with pytest.raises(fluxpy.ShapeError, match="colour frame is 10x12"):
        fluxpy.edge_indicators(np.zeros((10, 11), np.uint8), np.zeros((10, 12, 3), np.uint8))
    with pytest.raises(fluxpy.ConfigError, match="unknown fusion"):
        fluxpy.edge_indicators(np.zeros((10, 11), np.uint8), fusion="sum")
    with pytest.raises(fluxpy.ShapeError, match="same shape"):
        fluxpy.levelset_step(np.zeros((4, 5), np.float32), np.zeros((5, 4), np.float32))
