"""The synthetic scene generator (fluxpy.synth): determinism, ground-truth consistency, the
modality each object shows in, and the paper's claims on it (flux finds the walkers, not
the static hot spots, and ignores the RGB-only shadows)."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest
from scipy import ndimage

import fluxpy
from fluxpy import synth

SMALL = (72, 96)
T = 40


@cache
def render(
    name: str, objects: bool = True, n: int = T, size: tuple[int, int] = SMALL, seed: int = 3
) -> synth.SynthScene:
    return synth.scene(name, n_frames=n, size=size, seed=seed, objects=objects)


def near_objects(s: synth.SynthScene, radius: int) -> np.ndarray:
    """Pixels within `radius` (chessboard) of an object pixel of the same frame."""
    st = np.ones((1, 2 * radius + 1, 2 * radius + 1), bool)
    return ndimage.binary_dilation(s.labels != 0, structure=st)


def test_scene_names() -> None:
    assert synth.SCENES == (
        "crossing",
        "side_by_side",
        "shadows",
        "camouflage",
        "traffic",
        "noisy",
        "cold",
        "stop_and_go",
    )
    assert fluxpy.synth is synth


def test_shapes_dtypes_and_a_frozen_result() -> None:
    s = render("crossing")
    t, (h, w) = T, SMALL
    assert s.ir.shape == (t, h, w) and s.ir.dtype == np.uint8
    assert s.rgb.shape == (t, h, w, 3) and s.rgb.dtype == np.uint8
    assert s.labels.shape == (t, h, w) and s.labels.dtype == np.uint32
    assert s.cdnet.shape == (t, h, w) and s.cdnet.dtype == np.uint8
    assert s.hot_spots.shape == (h, w) and s.hot_spots.dtype == np.bool_
    assert s.boxes.dtype == synth.BOX_DTYPE
    assert (s.n_frames, s.size, s.name, s.seed) == (t, (h, w), "crossing", 3)
    assert "crossing" in repr(s) and "objects=3" in repr(s)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.ir = s.ir  # type: ignore[misc]


def test_default_is_the_demo_scene_at_320x240() -> None:
    s = synth.scene(n_frames=2)
    assert s.name == "crossing" and s.size == (240, 320)


def test_deterministic_and_seeds_differ() -> None:
    a = synth.scene("traffic", n_frames=6, size=SMALL, seed=11)
    b = synth.scene("traffic", n_frames=6, size=SMALL, seed=11)
    c = synth.scene("traffic", n_frames=6, size=SMALL, seed=12)
    for field in ("ir", "rgb", "labels", "cdnet", "boxes", "hot_spots"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert (a.ir != c.ir).mean() > 0.5
    assert (a.rgb != c.rgb).mean() > 0.3
    # The seed varies noise and appearance, not the paths.
    np.testing.assert_array_equal(a.labels, c.labels)


@pytest.mark.parametrize("name", synth.SCENES)
def test_labels_and_cdnet_agree(name: str) -> None:
    s = render(name)
    fg = s.labels != 0
    assert set(np.unique(s.cdnet).tolist()) <= {0, 50, 170, 255}
    # The boundary band: pixels with a 4-neighbour on the other side of an outline.
    band = np.zeros_like(fg)
    band[:, 1:, :] |= fg[:, 1:, :] != fg[:, :-1, :]
    band[:, :-1, :] |= fg[:, :-1, :] != fg[:, 1:, :]
    band[:, :, 1:] |= fg[:, :, 1:] != fg[:, :, :-1]
    band[:, :, :-1] |= fg[:, :, :-1] != fg[:, :, 1:]
    np.testing.assert_array_equal(s.cdnet == synth.CDNET_BOUNDARY, band)
    np.testing.assert_array_equal(s.cdnet == synth.CDNET_OBJECT, fg & ~band)
    assert not np.any(fg & (s.cdnet == synth.CDNET_SHADOW)), "a shadow pixel is an object"


@pytest.mark.parametrize("name", synth.SCENES)
def test_boxes_are_the_extents_of_the_labels(name: str) -> None:
    s = render(name)
    seen = set()
    for b in s.boxes:
        t, i = int(b["frame"]), int(b["id"])
        ys, xs = np.nonzero(s.labels[t] == i)
        assert (b["x"], b["y"]) == (xs.min(), ys.min())
        assert (b["w"], b["h"]) == (xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
        assert 0 < b["visibility"] <= 1
        assert b["cls"] in (synth.PEDESTRIAN, synth.CAR)
        seen.add((t, i))
    present = {(t, int(i)) for t in range(T) for i in np.unique(s.labels[t]) if i}
    assert seen == present
    order = list(zip(s.boxes["frame"].tolist(), s.boxes["id"].tolist()))
    assert order == sorted(order)


def mean_contrast(s: synth.SynthScene, bg: synth.SynthScene, i: int) -> tuple[float, float]:
    """Mean |IR - background IR| and mean |RGB - background RGB| over object i's pixels."""
    m = s.labels == i
    d_ir = np.abs(s.ir.astype(np.int16) - bg.ir)[m].mean()
    d_rgb = np.abs(s.rgb.astype(np.int16) - bg.rgb)[m].mean()
    return float(d_ir), float(d_rgb)


@pytest.mark.parametrize("name", ["crossing", "side_by_side", "shadows", "traffic"])
def test_objects_show_in_ir_and_rgb(name: str) -> None:
    s, bg = render(name), render(name, objects=False)
    assert not bg.labels.any() and len(bg.boxes) == 0
    for i in np.unique(s.boxes["id"]):
        d_ir, d_rgb = mean_contrast(s, bg, int(i))
        m = s.labels == i
        assert d_ir > 12 and (s.ir != bg.ir)[m].mean() > 0.9, (name, i, d_ir)
        assert (s.rgb != bg.rgb).any(axis=-1)[m].mean() > 0.9, (name, i, d_rgb)


def test_camouflage_each_walker_shows_in_one_modality_only() -> None:
    s, bg = render("camouflage"), render("camouflage", objects=False)
    # Id 1: colourful but at the ambient temperature; id 2: the grass's colour, warm.
    ir1, rgb1 = mean_contrast(s, bg, 1)
    ir2, rgb2 = mean_contrast(s, bg, 2)
    assert ir1 < 5 < 40 < rgb1, (ir1, rgb1)
    assert rgb2 < 15 < ir2, (ir2, rgb2)


@pytest.mark.parametrize("name", ["crossing", "shadows", "traffic"])
def test_shadow_pixels_change_rgb_only(name: str) -> None:
    size = (120, 160)
    s, bg = render(name, size=size), render(name, objects=False, size=size)
    shadow = s.cdnet == synth.CDNET_SHADOW
    assert shadow.sum() > 50
    assert not s.labels[shadow].any()
    # Away from the objects' halos (7 reference pixels, 3.5 pixels here), the IR of a
    # shadow pixel is exactly the background's; its colour is darker.
    far = shadow & ~near_objects(s, 5)
    assert far.sum() > 20
    np.testing.assert_array_equal(s.ir[far], bg.ir[far])
    darker = s.rgb.astype(np.int16).sum(-1) < bg.rgb.astype(np.int16).sum(-1) - 30
    assert darker[shadow].mean() > 0.95


def test_cloud_shadow_darkens_much_of_the_frame_in_rgb_only() -> None:
    s, bg = render("shadows", n=100), render("crossing", objects=False, n=100)
    # Same background and noise as another scene without a cloud: the IR agrees, the
    # colour is darker over a large part of the last frame.
    np.testing.assert_array_equal(render("shadows", objects=False, n=100).ir, bg.ir)
    last = s.rgb[-1].astype(np.int16).sum(-1) < bg.rgb[-1].astype(np.int16).sum(-1) - 30
    assert last.mean() > 0.35
    assert (s.cdnet[-1][last] != synth.CDNET_SHADOW).mean() > 0.9, "the cloud is background"


def test_crossing_walkers_overlap_then_separate() -> None:
    s = render("crossing", n=100, size=(120, 160))
    b = s.boxes

    def box(t: int, i: int) -> np.void:
        (k,) = np.nonzero((b["frame"] == t) & (b["id"] == i))[0]
        return b[k]

    def overlap(p: np.void, q: np.void) -> bool:
        return bool(
            p["x"] < q["x"] + q["w"]
            and q["x"] < p["x"] + p["w"]
            and p["y"] < q["y"] + q["h"]
            and q["y"] < p["y"] + p["h"]
        )

    both = [t for t in range(100) if {1, 2} <= set(b["id"][b["frame"] == t].tolist())]
    hits = [t for t in both if overlap(box(t, 1), box(t, 2))]
    assert hits, "the walkers never overlap"
    assert 20 < hits[0] and hits[-1] < 99
    assert min(box(t, 2)["visibility"] for t in hits) < 0.6, "nobody is occluded"


def test_to_mot_rows() -> None:
    s = render("traffic")
    rows = s.to_mot()
    assert rows.shape == (len(s.boxes), 9) and rows.dtype == np.float64
    assert rows[:, 0].min() == 1 and rows[:, 0].max() == T
    np.testing.assert_array_equal(rows[:, 0], s.boxes["frame"] + 1)
    np.testing.assert_array_equal(rows[:, 2:6], np.stack([s.boxes[k] for k in "xywh"], 1))
    assert set(rows[:, 6].tolist()) == {1.0}
    assert set(rows[:, 7].tolist()) == {1.0, 3.0}
    assert np.all((rows[:, 8] > 0) & (rows[:, 8] <= 1))


def test_flux_finds_the_walkers_and_not_the_hot_spots() -> None:
    s = render("crossing", n=90, size=(120, 160))
    _, mask = fluxpy.flux_video(s.ir)
    mid = slice(20, 80)
    objects = s.labels[mid] != 0
    assert mask[mid][objects].mean() > 0.9
    # Static hot spots away from where anyone walks stay quiet in every frame.
    walked = near_objects(s, 8).any(axis=0)
    quiet = s.hot_spots & ~walked
    assert quiet.sum() > 100
    assert mask[:, quiet].mean() < 0.01


def test_flux_on_ir_ignores_the_shadows_that_flux_on_rgb_sees() -> None:
    s = render("shadows", n=90, size=(120, 160))
    shadow = s.cdnet == synth.CDNET_SHADOW
    _, ir_mask = fluxpy.flux_video(s.ir)
    grey = s.rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    _, rgb_mask = fluxpy.flux_video(grey)
    assert ir_mask[shadow].mean() < 0.25
    assert rgb_mask[shadow].mean() > 0.8
    # What the IR mask holds of the shadows is the detector's window around the walkers.
    far = shadow & ~near_objects(s, 6)
    assert far.sum() > 1000
    assert ir_mask[far].mean() < 0.02


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"name": "Crossing"}, "crossing, side_by_side, shadows, camouflage, traffic"),
        ({"name": 3}, "name must be one of"),
        ({"n_frames": 0}, "n_frames"),
        ({"n_frames": -1}, "n_frames"),
        ({"n_frames": 2.5}, "n_frames must be an integer"),
        ({"size": (47, 64)}, "too small"),
        ({"size": (48, 63)}, "too small"),
        ({"size": (48, 9000)}, "too large"),
        ({"size": 64}, "size must be (height, width)"),
        ({"size": (1, 2, 3)}, "size must be (height, width)"),
        ({"seed": -1}, "seed"),
        ({"seed": 2**64}, "seed"),
        ({"n_frames": 10**6, "size": (4096, 4096)}, "limit"),
    ],
)
def test_bad_arguments(kwargs: dict, needle: str) -> None:
    args = {"n_frames": 2, "size": SMALL, **kwargs}
    with pytest.raises(fluxpy.ConfigError) as info:
        synth.scene(**args)
    assert needle in str(info.value)
    assert isinstance(info.value, ValueError)
