"""Pictures of the segmentation stage, drawn with NumPy and Pillow only.

The renderings of the paper's Figures 7-10:

- :func:`edge_panel`: the edge indicator functions g_IR, g_RGB and g_F side by side (Fig. 9),
- :func:`contour_overlay`: motion blob outlines FGM (green) and refined region outlines FGR
  (red) on the frame (Figs. 7 and 10), or the Fig. 8 (right) rendering with g_F in the blue
  channel,
- :func:`segmentation_figure`: one captioned sheet of a frame's whole segmentation,
- :func:`contours`, :func:`label_colors` and :func:`tile_sheet`, the building blocks,
- :func:`overlay_video`: the tracking overlays of a run (:func:`track_overlay` per frame,
  with trails) as an H.264 video, as ``fluxtrack track --overlay-video`` writes them.

Every picture is a mode "RGB" :class:`PIL.Image.Image`; tiles are framed the way the demo's
contact sheet frames them (2 pixels of grey 90).

>>> import numpy as np
>>> from fluxpy import viz
>>> mask = np.zeros((6, 6), bool)
>>> mask[1:5, 1:5] = True
>>> viz.contours(mask).astype(int)[1:5, 1:5]
array([[1, 1, 1, 1],
       [1, 0, 0, 1],
       [1, 0, 0, 1],
       [1, 1, 1, 1]])
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from ._errors import ConfigError, DtypeError, NonFiniteError, ShapeError

__all__ = [
    "FGM_COLOR",
    "FGR_COLOR",
    "contour_overlay",
    "contours",
    "edge_panel",
    "label_colors",
    "overlay_video",
    "segmentation_figure",
    "tile_sheet",
    "track_overlay",
]

#: Outline colour of the motion blobs FGM (the paper's green).
FGM_COLOR: tuple[int, int, int] = (0, 255, 0)
#: Outline colour of the refined regions FGR (the paper's red).
FGR_COLOR: tuple[int, int, int] = (255, 0, 0)

_PAD = 2  # frame around each tile, as in the demo's contact sheet
_PAD_GREY = 90
_TEXT = (255, 255, 255)


# --------------------------------------------------------------------------------------------
# validation and conversions


def _grey_to_rgb(a: np.ndarray) -> np.ndarray:
    """(H, W) to (H, W, 3): the grey value in every channel."""
    return np.repeat(a[..., None], 3, axis=2)


def _plane(name: str, a: npt.ArrayLike) -> np.ndarray:
    """`a` as a non-empty 2-D array, or ShapeError."""
    arr = np.asarray(a)
    if arr.ndim != 2 or arr.size == 0:
        raise ShapeError(f"{name} must be a non-empty (M, N) array, got shape {arr.shape}")
    return arr


def _same_shape(name: str, arr: np.ndarray, shape: tuple[int, ...], ref: str) -> None:
    if arr.shape[:2] != shape:
        raise ShapeError(
            f"{name} has shape {arr.shape[:2]} but {ref} is {shape}: all inputs must show the "
            "same (M, N) frame"
        )


def _labels(name: str, a: npt.ArrayLike) -> np.ndarray:
    """A bool mask or an integer label image, (M, N)."""
    arr = _plane(name, a)
    if arr.dtype != np.bool_ and not np.issubdtype(arr.dtype, np.integer):
        raise DtypeError(f"{name} must be a bool mask or an integer label image, got {arr.dtype}")
    return arr


def _indicator(name: str, a: npt.ArrayLike) -> np.ndarray:
    """An edge indicator, float (M, N) in [0, 1] (values outside are clipped)."""
    arr = _plane(name, a)
    if not np.issubdtype(arr.dtype, np.floating):
        raise DtypeError(f"{name} must be a float (M, N) array in [0, 1], got {arr.dtype}")
    if not np.isfinite(arr).all():
        raise NonFiniteError(f"{name} holds NaN or an infinity")
    return np.clip(arr, 0.0, 1.0)


def _indicator_u8(g: np.ndarray) -> np.ndarray:
    return np.round(g * 255.0).astype(np.uint8)


def _grey_u8(name: str, a: npt.ArrayLike) -> np.ndarray:
    """A grey (M, N) frame for display: uint8 as is, bool as 0/255, others stretched."""
    arr = _plane(name, a)
    if arr.dtype == np.uint8:
        return arr
    if arr.dtype == np.bool_:
        return arr.astype(np.uint8) * 255
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise DtypeError(f"{name} must be a numeric (M, N) frame, got {arr.dtype}")
    f = arr.astype(np.float64)
    if not np.isfinite(f).all():
        raise NonFiniteError(f"{name} holds NaN or an infinity")
    lo, hi = float(f.min()), float(f.max())
    if hi <= lo:
        return np.zeros(arr.shape, np.uint8)
    return np.round(255.0 * (f - lo) / (hi - lo)).astype(np.uint8)


def _colour_u8(name: str, a: npt.ArrayLike) -> np.ndarray:
    """A uint8 (M, N, 3) colour frame, or a grey (M, N) one repeated into three channels."""
    arr = np.asarray(a)
    if arr.ndim == 2:
        return _grey_to_rgb(_grey_u8(name, arr))
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.size == 0:
        raise ShapeError(
            f"{name} must be a uint8 (M, N, 3) RGB frame or an (M, N) grey one, "
            f"got shape {arr.shape}"
        )
    if arr.dtype != np.uint8:
        raise DtypeError(f"{name} must be uint8, got {arr.dtype}")
    return arr


def _luma(rgb: np.ndarray) -> np.ndarray:
    """uint8 (M, N) grey of a uint8 (M, N, 3) frame (ITU-R BT.601 weights)."""
    y = rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    return np.clip(np.round(y), 0, 255).astype(np.uint8)


def _upscale(a: np.ndarray, scale: int) -> np.ndarray:
    """Nearest-neighbour upscaling of an (M, N, ...) array by an integer factor."""
    if scale == 1:
        return a
    return np.repeat(np.repeat(a, scale, axis=0), scale, axis=1)


def _check_scale(scale: int) -> int:
    if isinstance(scale, bool) or not isinstance(scale, (int, np.integer)) or scale < 1:
        raise ConfigError(f"scale must be an integer >= 1, got {scale!r}")
    return int(scale)


# --------------------------------------------------------------------------------------------
# captioned sheets


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)  # Pillow >= 10.1
    except TypeError:  # older Pillow: the fixed bitmap font
        return ImageFont.load_default()


def _fit(draw: ImageDraw.ImageDraw, text: str, font, width: int) -> str:
    """`text`, shortened from the end until it fits `width` pixels."""
    while text and draw.textlength(text, font=font) > width:
        text = text[:-1]
    return text


def _sheet(rows: Sequence[Sequence[tuple[np.ndarray | None, str]]], scale: int) -> Image.Image:
    """Tiles (uint8 (M, N, 3), or None for an empty tile) in a grid, each captioned below."""
    shape = next(t.shape[:2] for row in rows for t, _ in row if t is not None)
    h, w = shape[0] * scale, shape[1] * scale
    font = _font(min(10 + 3 * scale, 24))
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    top, bottom = probe.textbbox((0, 0), "Ag_(|", font=font)[1::2]
    cap = bottom - top + 2 * _PAD + 2
    cell_w, cell_h = w + 2 * _PAD, h + 2 * _PAD + cap
    n_cols = max(len(row) for row in rows)
    sheet = Image.new("RGB", (n_cols * cell_w, len(rows) * cell_h), (_PAD_GREY,) * 3)
    draw = ImageDraw.Draw(sheet)
    for r, row in enumerate(rows):
        for c, (tile, caption) in enumerate(row):
            x0, y0 = c * cell_w + _PAD, r * cell_h + _PAD
            if tile is not None:
                sheet.paste(Image.fromarray(_upscale(tile, scale)), (x0, y0))
            else:
                draw.rectangle((x0, y0, x0 + w - 1, y0 + h - 1), fill=(40, 40, 40))
            text = _fit(draw, caption, font, w)
            tx = x0 + (w - draw.textlength(text, font=font)) / 2
            draw.text((tx, y0 + h + _PAD + 1 - top), text, fill=_TEXT, font=font)
    return sheet


def tile_sheet(
    rows: Sequence[Sequence[tuple[npt.ArrayLike | Image.Image | None, str]]],
    scale: int = 1,
) -> Image.Image:
    """Captioned tiles in a grid, framed like the demo's contact sheet.

    Parameters
    ----------
    rows : sequence of sequences of (tile, caption)
        Each tile a uint8 (M, N, 3) RGB array, a uint8 (M, N) grey one, a PIL image of
        N x M pixels, or None (an empty dark tile). Every tile has the same (M, N); rows may
        be shorter than the longest one. Captions too wide for a tile are cut.
    scale : int, optional
        Nearest-neighbour upscaling factor of the tiles.

    Returns
    -------
    PIL.Image.Image
        Mode "RGB", columns * (N * scale + 4) pixels wide.

    Raises
    ------
    ShapeError
        No tile, or tiles of different (M, N), or a tile that is not (M, N) / (M, N, 3).
    DtypeError
        An array tile is not uint8.
    ConfigError
        `scale` < 1.
    """
    scale = _check_scale(scale)
    grid: list[list[tuple[np.ndarray | None, str]]] = []
    shape: tuple[int, ...] | None = None
    first = ""
    for r, row in enumerate(rows):
        out_row = []
        for c, (tile, caption) in enumerate(row):
            arr = None
            if tile is not None:
                name = f"tile ({r}, {c})"
                if isinstance(tile, Image.Image):
                    tile = np.asarray(tile.convert("RGB"))
                arr = _colour_u8(name, tile)
                if shape is None:
                    shape, first = arr.shape[:2], name
                _same_shape(name, arr, shape, first)
            out_row.append((arr, str(caption)))
        grid.append(out_row)
    if shape is None:
        raise ShapeError("tile_sheet needs at least one tile")
    return _sheet(grid, scale)


# --------------------------------------------------------------------------------------------
# public API


def contours(mask: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Inner boundary pixels of a mask or of a label image.

    A pixel is a contour pixel when it is not background (``False`` / label 0) and one of its
    4-neighbours has another value (another label, or the background). Adjacent regions of a
    label image therefore each get their own outline, on their own side of the border.
    Outside the image counts as background, so a region touching the frame edge is closed
    along that edge.

    Parameters
    ----------
    mask : array_like of bool or int, shape (M, N)
        A bool mask (FGM) or an integer label image (FGR, 0 background).

    Returns
    -------
    numpy.ndarray of bool, shape (M, N)
        True on the contour pixels.

    Raises
    ------
    ShapeError
        `mask` is not a non-empty 2-D array.
    DtypeError
        `mask` is neither bool nor integer.
    """
    lab = _labels("mask", mask)
    if lab.dtype == np.bool_:
        lab = lab.view(np.uint8)
    p = np.pad(lab, 1, mode="constant", constant_values=0)
    c = p[1:-1, 1:-1]
    edge = (p[:-2, 1:-1] != c) | (p[2:, 1:-1] != c) | (p[1:-1, :-2] != c) | (p[1:-1, 2:] != c)
    return edge & (c != 0)


def _palette(values: np.ndarray) -> np.ndarray:
    """uint8 (K, 3) colours of label values (K,): hues by golden-ratio steps, 0 black."""
    v = values.astype(np.float64)
    hue = (0.12 + v * 0.618033988749895) % 1.0
    sat = np.where(values % 2 == 0, 0.55, 0.9)
    val = np.where((values // 2) % 2 == 0, 1.0, 0.8)
    i = np.floor(hue * 6.0).astype(np.int64) % 6
    f = hue * 6.0 - np.floor(hue * 6.0)
    p, q, t = val * (1 - sat), val * (1 - sat * f), val * (1 - sat * (1 - f))
    table = np.stack(
        [
            np.choose(i, [val, q, p, p, t, val]),
            np.choose(i, [t, val, val, q, p, p]),
            np.choose(i, [p, p, t, val, val, q]),
        ],
        axis=-1,
    )
    out = np.round(255.0 * table).astype(np.uint8)
    out[values == 0] = 0
    return out


def label_colors(labels: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    """Distinct colours per label.

    Label ``l`` always gets the same colour (its hue steps by the golden ratio, its
    saturation and brightness alternate), so neighbouring labels differ and the colours do
    not depend on which other labels are present. Label 0 (background) is black.

    Parameters
    ----------
    labels : array_like of bool or int, shape (M, N)
        A label image (FGR), or a bool mask.

    Returns
    -------
    numpy.ndarray of uint8, shape (M, N, 3)
        RGB colours.

    Raises
    ------
    ShapeError
        `labels` is not a non-empty 2-D array.
    DtypeError
        `labels` is neither bool nor integer.
    """
    lab = _labels("labels", labels)
    if lab.dtype == np.bool_:
        lab = lab.astype(np.uint8)
    values, inverse = np.unique(lab, return_inverse=True)
    return _palette(values)[inverse.reshape(lab.shape)]


def edge_panel(
    g_ir: npt.ArrayLike,
    g_rgb: npt.ArrayLike,
    g_f: npt.ArrayLike,
    labels: Sequence[str] = ("g_IR", "g_RGB", "g_F"),
    *,
    scale: int = 1,
) -> Image.Image:
    """The three edge indicator functions side by side, captioned (the paper's Fig. 9).

    Grey levels: 0 (black) is a strong edge, 1 (white) no edge.

    Parameters
    ----------
    g_ir, g_rgb, g_f : array_like of float, shape (M, N)
        g_IR, g_RGB and the fused g_F, in [0, 1] (as :func:`fluxpy.edge_indicators`
        returns them); values outside are clipped.
    labels : sequence of 3 str, optional
        The captions.
    scale : int, optional
        Nearest-neighbour upscaling factor of the tiles.

    Returns
    -------
    PIL.Image.Image
        Mode "RGB", 3 (N * scale + 4) pixels wide.

    Raises
    ------
    ShapeError
        An input is not 2-D, or the three shapes differ.
    DtypeError
        An input is not a float array.
    NonFiniteError
        An input holds NaN or an infinity.
    ConfigError
        `labels` does not hold 3 captions, or `scale` < 1.
    """
    scale = _check_scale(scale)
    labels = list(labels) if not isinstance(labels, str) else [labels]
    if len(labels) != 3:
        raise ConfigError(f"labels must hold 3 captions, got {len(labels)}")
    gs = [_indicator(n, g) for n, g in (("g_ir", g_ir), ("g_rgb", g_rgb), ("g_f", g_f))]
    for name, g in zip(("g_rgb", "g_f"), gs[1:]):
        _same_shape(name, g, gs[0].shape, "g_ir")
    tiles = [(_grey_to_rgb(_indicator_u8(g)), str(text)) for g, text in zip(gs, labels)]
    return _sheet([tiles], scale)


def _overlay(
    base: np.ndarray,
    fgm: np.ndarray | None,
    fgr: np.ndarray | None,
) -> np.ndarray:
    out = base.copy()
    if fgm is not None:
        out[contours(fgm)] = FGM_COLOR
    if fgr is not None:  # drawn last: where both outlines meet, the refined one shows
        out[contours(fgr)] = FGR_COLOR
    return out


def _overlay_array(
    rgb: npt.ArrayLike | None,
    fgm: npt.ArrayLike | None,
    fgr: npt.ArrayLike | None,
    g_f: npt.ArrayLike | None,
    ir: npt.ArrayLike | None,
) -> np.ndarray:
    fgm_a = None if fgm is None else _labels("fgm", fgm)
    fgr_a = None if fgr is None else _labels("fgr", fgr)
    g_a = None if g_f is None else _indicator("g_f", g_f)
    if rgb is not None:
        frame, ref = _colour_u8("rgb", rgb), "rgb"
    elif ir is not None:
        frame, ref = _grey_to_rgb(_grey_u8("ir", ir)), "ir"
    else:
        first = next(
            ((n, a) for n, a in (("fgm", fgm_a), ("fgr", fgr_a), ("g_f", g_a)) if a is not None),
            None,
        )
        if first is None:
            raise ShapeError("nothing to draw: give a frame (rgb or ir) or a mask")
        ref = first[0]
        frame = np.zeros(first[1].shape + (3,), np.uint8)
    if rgb is not None and ir is not None:
        _same_shape("ir", _plane("ir", ir), frame.shape[:2], "rgb")
    for name, a in (("fgm", fgm_a), ("fgr", fgr_a), ("g_f", g_a)):
        if a is not None:
            _same_shape(name, a, frame.shape[:2], ref)
    if g_a is not None:
        grey = _luma(frame)
        frame = np.stack([grey, grey, _indicator_u8(g_a)], axis=-1)
    return _overlay(frame, fgm_a, fgr_a)


def contour_overlay(
    rgb: npt.ArrayLike | None,
    fgm: npt.ArrayLike | None = None,
    fgr: npt.ArrayLike | None = None,
    g_f: npt.ArrayLike | None = None,
    *,
    ir: npt.ArrayLike | None = None,
) -> Image.Image:
    """Motion blob and refined region outlines on the frame (the paper's Figs. 7, 8, 10).

    The outlines (:func:`contours`, 1 pixel wide) of the motion blobs FGM are drawn in
    green, those of the refined regions FGR in red, each region of FGR its own outline; red
    is drawn over green. With `g_f` the background is the paper's Fig. 8 (right) rendering:
    red and green channels the grey frame, blue channel the fused edge stopping function
    g_F (edges, where g_F is low, show yellow on a blue-grey image).

    Parameters
    ----------
    rgb : array_like of uint8, shape (M, N, 3) or (M, N), or None
        The colour frame in RGB order, or a grey frame. None: use `ir` as a grey frame (or a
        black one when `ir` is None too).
    fgm : array_like of bool or int, shape (M, N), optional
        The motion mask FGM.
    fgr : array_like of int, shape (M, N), optional
        The refined labels FGR (uint32, 0 background), as :meth:`fluxpy.Segmenter.segment`
        returns them.
    g_f : array_like of float, shape (M, N), optional
        The fused edge indicator g_F in [0, 1]; selects the Fig. 8 rendering.
    ir : array_like, shape (M, N), optional
        The IR frame, the grey background when `rgb` is None (uint8 shown as is, other
        dtypes stretched to their range).

    Returns
    -------
    PIL.Image.Image
        Mode "RGB", N x M pixels.

    Raises
    ------
    ShapeError
        An input has the wrong number of dimensions, or the shapes differ, or nothing was
        given to draw.
    DtypeError
        `rgb` is not uint8, a mask is neither bool nor integer, or `g_f` is not float.
    NonFiniteError
        `g_f` (or a float `ir`) holds NaN or an infinity.
    """
    return Image.fromarray(_overlay_array(rgb, fgm, fgr, g_f, ir))


def segmentation_figure(
    ir: npt.ArrayLike,
    rgb: npt.ArrayLike | None,
    fgm: npt.ArrayLike,
    fgr: npt.ArrayLike,
    g_ir: npt.ArrayLike,
    g_rgb: npt.ArrayLike | None,
    g_f: npt.ArrayLike,
    scale: int = 2,
) -> Image.Image:
    """One captioned sheet of the segmentation of a frame.

    Rows: (IR, RGB, FGM filled in green over RGB), (g_IR, g_RGB, g_F in grey, black = strong
    edge), (contours before refinement = FGM in green on RGB, contours after = FGR in red on
    RGB, FGR labels in distinct colours (:func:`label_colors`)). Every tile is upscaled by
    `scale` with nearest neighbour, so the 1-pixel outlines become `scale` pixels wide.

    Parameters
    ----------
    ir : array_like, shape (M, N)
        The IR frame (uint8 shown as is, other dtypes stretched to their range).
    rgb : array_like of uint8, shape (M, N, 3), or None
        The colour frame, RGB order. None: the overlays use `ir` as grey, the RGB tile is
        left empty.
    fgm : array_like of bool, shape (M, N)
        The motion mask FGM.
    fgr : array_like of int, shape (M, N)
        The refined labels FGR (0 background).
    g_ir, g_rgb, g_f : array_like of float, shape (M, N)
        The edge indicators in [0, 1]; `g_rgb` may be None (its tile is left empty).
    scale : int, optional
        Nearest-neighbour upscaling factor.

    Returns
    -------
    PIL.Image.Image
        Mode "RGB", 3 (N * scale + 4) pixels wide and 3 (M * scale + 4 + caption) high.

    Raises
    ------
    ShapeError
        An input has the wrong number of dimensions, or the shapes differ.
    DtypeError
        An input has an unsupported dtype.
    NonFiniteError
        A float input holds NaN or an infinity.
    ConfigError
        `scale` < 1.
    """
    scale = _check_scale(scale)
    ir_u8 = _grey_u8("ir", ir)
    shape = ir_u8.shape
    fgm_a = _labels("fgm", fgm)
    fgr_a = _labels("fgr", fgr)
    rgb_a = None if rgb is None else _colour_u8("rgb", rgb)
    gs = {"g_ir": _indicator("g_ir", g_ir), "g_f": _indicator("g_f", g_f)}
    if g_rgb is not None:
        gs["g_rgb"] = _indicator("g_rgb", g_rgb)
    for name, a in [("rgb", rgb_a), ("fgm", fgm_a), ("fgr", fgr_a), *gs.items()]:
        if a is not None:
            _same_shape(name, a, shape, "ir")
    base = rgb_a if rgb_a is not None else _grey_to_rgb(ir_u8)
    on = "RGB" if rgb_a is not None else "IR"
    fgm_on = fgm_a != 0
    tint = base.copy()
    tint[fgm_on] = (tint[fgm_on] // 2 + np.array(FGM_COLOR, np.uint8) // 2).astype(np.uint8)
    n_blobs = _count_blobs(fgm_on)
    n_regions = int(np.count_nonzero(np.unique(fgr_a)))
    g_rgb_tile = _grey_to_rgb(_indicator_u8(gs["g_rgb"])) if "g_rgb" in gs else None
    rows = [
        [
            (_grey_to_rgb(ir_u8), "IR"),
            (rgb_a, "RGB" if rgb_a is not None else "RGB: none"),
            (tint, f"FGM on {on}"),
        ],
        [
            (_grey_to_rgb(_indicator_u8(gs["g_ir"])), "g_IR"),
            (g_rgb_tile, "g_RGB" if g_rgb_tile is not None else "g_RGB: none"),
            (_grey_to_rgb(_indicator_u8(gs["g_f"])), "g_F"),
        ],
        [
            (_overlay(base, fgm_a, None), f"before: FGM ({_plural(n_blobs, 'blob')})"),
            (_overlay(base, None, fgr_a), f"after: FGR ({_plural(n_regions, 'region')})"),
            (label_colors(fgr_a), "FGR labels"),
        ],
    ]
    return _sheet(rows, scale)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _count_blobs(mask: np.ndarray) -> int:
    """Number of 8-connected components of a bool (M, N) mask (union-find over runs)."""
    parent: list[int] = []

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    prev: list[tuple[int, int, int]] = []  # (start, stop, run id) of the previous row
    for row in mask:
        padded = np.concatenate(([False], row, [False]))
        d = np.flatnonzero(np.diff(padded.astype(np.int8)))
        cur = []
        for s, e in zip(d[::2].tolist(), d[1::2].tolist()):
            rid = len(parent)
            parent.append(rid)
            for ps, pe, pid in prev:
                if ps <= e and pe >= s:  # 8-connected: runs overlap or touch diagonally
                    ra, rb = find(rid), find(pid)
                    if ra != rb:
                        parent[ra] = rb
            cur.append((s, e, rid))
        prev = cur
    return sum(1 for i in range(len(parent)) if find(i) == i)


def track_overlay(
    frame: npt.ArrayLike,
    labels: npt.ArrayLike,
    objects: Sequence[Any],
    trails: dict[int, Sequence[tuple[float, float]]] | None = None,
    scale: int = 2,
) -> npt.NDArray[np.uint8]:
    """The paper's Fig. 11 picture: outlines, ids and trails of the tracked objects.

    Parameters
    ----------
    frame : array_like, shape (M, N, 3) or (M, N)
        The colour frame (or the IR frame) to draw on.
    labels : array_like of int, shape (M, N)
        Object ids per pixel (:attr:`fluxpy.FrameResult.labels`).
    objects : sequence of TrackedObject
        The frame's objects (:attr:`fluxpy.FrameResult.objects`): each gets its id written
        above its box, in its colour; members of a merged group get a ``*`` after the id.
    trails : dict of int to sequence of (x, y), optional
        Past centroids per id, drawn as a line in the id's colour.
    scale : int
        Nearest-neighbour upscaling before drawing (text needs a few pixels).

    Returns
    -------
    numpy.ndarray of uint8, shape (M * scale, N * scale, 3)
    """
    img = _colour_u8("frame", frame)
    lab = _labels("labels", labels)
    _same_shape("labels", lab, img.shape[:2], "frame")
    scale = _check_scale(scale)
    edge = contours(lab)
    colours = label_colors(lab)
    img = img.copy()
    img[edge] = colours[edge]
    out = Image.fromarray(_upscale(img, scale))
    draw = ImageDraw.Draw(out)
    font = _font(max(8, 5 * scale))
    for o in objects:
        colour = tuple(int(c) for c in label_colors(np.array([[o.id]]))[0, 0])
        if trails and o.id in trails and len(trails[o.id]) > 1:
            pts = [((x + 0.5) * scale, (y + 0.5) * scale) for x, y in trails[o.id]]
            draw.line(pts, fill=colour, width=max(1, scale // 2))
        x, y, _, _ = o.bbox
        text = f"{o.id}{'*' if o.in_group else ''}"
        draw.text((x * scale, max(0, y * scale - 6 * scale)), text, fill=colour, font=font)
    return np.asarray(out)


def overlay_video(
    path: str | os.PathLike[str],
    frames: Iterable[npt.ArrayLike] | str | os.PathLike[str],
    results: Sequence[Any],
    fps: float = 30.0,
    scale: int = 1,
    trail: int = 40,
) -> int:
    """Writes the tracking overlays of a run as an H.264 video (needs PyAV).

    Each frame is :func:`track_overlay` of the frame and its result, with the trail of
    the last `trail` centroids of every object (as ``fluxtrack track --overlay-video``,
    which draws them with its own small font); the video is written by
    :func:`fluxpy.video.write_video` (``yuv420p``, odd sizes padded, renamed into place
    once complete).

    Parameters
    ----------
    path : str or os.PathLike
        The output video (``.mp4``, ``.mkv``, ``.mov`` or ``.avi``).
    frames : iterable of array_like, or str or os.PathLike
        The frames to draw on (colour or IR), or a folder or video file read with
        :func:`fluxpy.frames`.
    results : sequence of FrameResult
        One result per frame, in order (the first list :func:`fluxpy.track_video`
        returns).
    fps : float
        Frames per second of the video.
    scale : int
        Upscaling before drawing (see :func:`track_overlay`).
    trail : int
        Centroids kept per object for its trail.

    Returns
    -------
    int
        Frames written.

    Raises
    ------
    ShapeError
        When `frames` ends before `results`, or for frames of mixed shapes.
    MissingDependencyError
        When PyAV is not installed (``pip install fluxpy[video]``).
    """
    from .video import frames as read_frames
    from .video import write_video

    source = (
        read_frames(frames) if isinstance(frames, (str, os.PathLike)) else iter(frames)
    )
    trails: dict[int, deque[tuple[float, float]]] = {}

    def pictures() -> Iterator[np.ndarray]:
        for k, r in enumerate(results):
            frame = next(source, None)
            if frame is None:
                raise ShapeError(f"frames ends after {k} frames, before the {len(results)} results")
            for o in r.objects:
                trails.setdefault(o.id, deque(maxlen=trail)).append(o.centroid)
            shown = {i: list(t) for i, t in trails.items()}
            yield track_overlay(frame, r.labels, r.objects, shown, scale=scale)

    return write_video(path, pictures(), fps=fps)
