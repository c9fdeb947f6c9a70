"""fluxpy.viz: contours, overlays and the segmentation figures (NumPy + Pillow only)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import fluxpy
from fluxpy import viz
from fluxpy._errors import ShapeError

RED = np.array(viz.FGR_COLOR, np.uint8)
GREEN = np.array(viz.FGM_COLOR, np.uint8)


def _square(shape: tuple[int, int] = (20, 24), top: int = 5, left: int = 6, size: int = 8):
    mask = np.zeros(shape, bool)
    mask[top : top + size, left : left + size] = True
    return mask


def _grey_frame(shape: tuple[int, int] = (20, 24)) -> np.ndarray:
    """A grey uint8 (M, N, 3) frame: no pixel is pure red or pure green."""
    rng = np.random.default_rng(0)
    v = rng.integers(40, 200, shape, dtype=np.uint8)
    return np.repeat(v[..., None], 3, axis=2)


def test_contours_of_a_filled_square_is_its_border_ring() -> None:
    mask = _square()
    ring = mask.copy()
    ring[6:12, 7:13] = False  # the interior, one pixel in from each side
    c = viz.contours(mask)
    assert c.dtype == np.bool_ and c.shape == mask.shape
    np.testing.assert_array_equal(c, ring)
    assert c.sum() == 4 * 8 - 4


def test_contours_close_regions_at_the_frame_edge() -> None:
    mask = np.zeros((6, 6), bool)
    mask[:3, :3] = True
    c = viz.contours(mask)
    assert c[0, 0] and c[0, 1] and c[1, 0]
    assert not c[1, 1]


def test_contours_of_two_touching_labels_separate_them() -> None:
    labels = np.zeros((12, 16), np.uint32)
    labels[2:10, 2:8] = 1
    labels[2:10, 8:14] = 2  # touches label 1 along column 7 | 8
    c = viz.contours(labels)
    # each label has its own closed outline, on its own side of the shared border
    assert c[2:10, 7].all() and c[2:10, 8].all()
    for lab in (1, 2):
        own = c & (labels == lab)
        alone = viz.contours(labels == lab)
        np.testing.assert_array_equal(own, alone)
    assert not c[labels == 0].any()
    # the bool union would have no border between them
    assert not viz.contours(labels > 0)[4, 7] and not viz.contours(labels > 0)[4, 8]


def test_contours_reject_bad_input() -> None:
    with pytest.raises(ShapeError):
        viz.contours(np.zeros((3, 4, 2), bool))
    with pytest.raises(fluxpy.DtypeError):
        viz.contours(np.zeros((3, 4), np.float32))


def test_overlay_size_mode_and_colours() -> None:
    frame = _grey_frame()
    fgm = _square(top=3, left=3, size=12)
    fgr = np.zeros(frame.shape[:2], np.uint32)
    fgr[5:11, 5:9] = 1
    fgr[5:11, 9:13] = 2
    img = viz.contour_overlay(frame, fgm, fgr)
    assert isinstance(img, Image.Image)
    assert img.mode == "RGB" and img.size == (24, 20)
    out = np.asarray(img)
    red = (out == RED).all(axis=2)
    green = (out == GREEN).all(axis=2)
    np.testing.assert_array_equal(red, viz.contours(fgr))
    np.testing.assert_array_equal(green, viz.contours(fgm) & ~viz.contours(fgr))
    untouched = ~(red | green)
    np.testing.assert_array_equal(out[untouched], frame[untouched])


def test_overlay_fig8_rendering_puts_g_f_in_blue() -> None:
    frame = _grey_frame()
    fgr = _square().astype(np.uint32)
    g_f = np.linspace(0, 1, frame.shape[0] * frame.shape[1], dtype=np.float32)
    g_f = g_f.reshape(frame.shape[:2])
    out = np.asarray(viz.contour_overlay(frame, fgr=fgr, g_f=g_f))
    off = ~viz.contours(fgr)
    np.testing.assert_array_equal(out[..., 0][off], frame[..., 0][off])
    np.testing.assert_array_equal(out[..., 1][off], frame[..., 1][off])
    np.testing.assert_array_equal(out[..., 2][off], np.round(255 * g_f).astype(np.uint8)[off])
    assert (out[viz.contours(fgr)] == RED).all()


def test_overlay_without_rgb_uses_the_ir_frame() -> None:
    ir = _grey_frame()[..., 0]
    fgm = _square()
    out = np.asarray(viz.contour_overlay(None, fgm, ir=ir))
    off = ~viz.contours(fgm)
    np.testing.assert_array_equal(out[off], np.repeat(ir[..., None], 3, axis=2)[off])
    # a grey (M, N) frame in place of rgb works the same
    np.testing.assert_array_equal(np.asarray(viz.contour_overlay(ir, fgm)), out)


def test_shape_mismatch_raises_shape_error() -> None:
    frame = _grey_frame()
    g = np.ones((20, 24), np.float32)
    with pytest.raises(ShapeError, match=r"fgm has shape \(20, 25\)"):
        viz.contour_overlay(frame, np.zeros((20, 25), bool))
    with pytest.raises(ShapeError, match="fgr"):
        viz.contour_overlay(frame, fgr=np.zeros((21, 24), np.uint32))
    with pytest.raises(ShapeError, match="g_f"):
        viz.contour_overlay(frame, g_f=np.ones((2, 2), np.float32))
    with pytest.raises(ShapeError, match="rgb"):
        viz.contour_overlay(np.zeros((20, 24, 4), np.uint8))
    with pytest.raises(ShapeError, match="g_rgb"):
        viz.edge_panel(g, np.ones((20, 23), np.float32), g)
    with pytest.raises(ShapeError, match="rgb"):
        viz.segmentation_figure(frame[..., 0], frame[:10], _square(), _square(), g, g, g)


def test_label_colors_are_distinct_and_deterministic() -> None:
    labels = np.arange(12 * 10, dtype=np.uint32).reshape(12, 10) % 40
    colours = viz.label_colors(labels)
    assert colours.dtype == np.uint8 and colours.shape == (12, 10, 3)
    assert (colours[labels == 0] == 0).all()
    palette = {tuple(colours[labels == lab][0]) for lab in range(1, 40)}
    assert len(palette) == 39 and (0, 0, 0) not in palette
    # a label's colour does not depend on the other labels present
    np.testing.assert_array_equal(
        viz.label_colors(np.where(labels == 7, 7, 0)),
        np.where((labels == 7)[..., None], colours, 0),
    )


def test_edge_panel_size_and_grey_levels() -> None:
    g = np.zeros((10, 12), np.float32)
    g[:, 6:] = 1.0
    img = viz.edge_panel(g, g, g, labels=("a", "b", "c"), scale=2)
    assert img.mode == "RGB"
    assert img.size[0] == 3 * (12 * 2 + 4)
    out = np.asarray(img)
    tile = out[2 : 2 + 20, 2 : 2 + 24]
    assert (tile[:, :12] == 0).all() and (tile[:, 12:] == 255).all()


def test_segmentation_figure_on_a_generated_scene() -> None:
    s = fluxpy.synth.scene("side_by_side", n_frames=20)
    _, fgm = fluxpy.flux_video(s.ir)
    fgr = fluxpy.Segmenter().segment(s.ir[10], s.rgb[10], fgm[10])
    g_ir, g_rgb, g_f = fluxpy.edge_indicators(s.ir[10], s.rgb[10])
    h, w = s.ir.shape[1:]
    img = viz.segmentation_figure(s.ir[10], s.rgb[10], fgm[10], fgr, g_ir, g_rgb, g_f, scale=2)
    assert img.mode == "RGB"
    assert img.size[0] == 3 * (2 * w + 4)
    cell_h = img.size[1] / 3
    assert cell_h == int(cell_h) and 2 * h + 4 < cell_h < 2 * h + 4 + 40  # + one caption
    # the "after" tile (row 3, column 2) shows the FGR outlines in red, 2 x 2 per pixel
    out = np.asarray(img)
    y0, x0 = 2 * int(cell_h) + 2, (2 * w + 4) + 2
    tile = out[y0 : y0 + 2 * h : 2, x0 : x0 + 2 * w : 2]
    assert not (s.rgb[10] == RED).all(axis=2).any()  # so red can only be the outlines
    np.testing.assert_array_equal((tile == RED).all(axis=2), viz.contours(fgr))
    # without RGB the overlays use IR and the figure keeps its layout
    img2 = viz.segmentation_figure(s.ir[10], None, fgm[10], fgr, g_ir, None, g_f, scale=1)
    assert img2.size[0] == 3 * (w + 4)


def test_track_overlay_draws_outlines_in_the_id_colours() -> None:
    from fluxpy.tracking import TrackedObject

    frame = np.full((40, 50, 3), 30, np.uint8)
    labels = np.zeros((40, 50), np.uint32)
    labels[10:30, 5:15] = 3
    labels[12:32, 30:40] = 7
    objects = [
        TrackedObject(3, (5, 10, 10, 20), (9.5, 19.5), 200, False),
        TrackedObject(7, (30, 12, 10, 20), (34.5, 21.5), 200, True),
    ]
    img = viz.track_overlay(frame, labels, objects, {3: [(9.5, 19.5), (12.0, 19.5)]}, scale=2)
    assert img.shape == (80, 100, 3) and img.dtype == np.uint8
    colours = viz.label_colors(np.array([[3, 7]]))[0]
    # The outline pixel at (row 20, col 5) of id 3, upscaled by 2.
    assert tuple(img[40, 10]) == tuple(colours[0])
    assert tuple(img[44, 60]) == tuple(colours[1])
    # The inside of a region keeps the frame.
    assert tuple(img[28, 16]) == (30, 30, 30)
    with pytest.raises(fluxpy.ShapeError):
        viz.track_overlay(frame, labels[:-1], objects)
