"""Figures 8-10 of the paper, redrawn on generated scenes.

For a few frames of the "crossing" and "side_by_side" scenes: the flux tensor motion mask
FGM on IR, the fused segmentation FGR (:class:`fluxpy.Segmenter`, paper defaults), and

- ``<scene>_<frame>_segmentation.png``: the whole segmentation of the frame on one sheet,
- ``<scene>_<frame>_fig8.png``: Fig. 8 (right): red and green channels the grey frame, blue
  channel g_F, red contour FGR (green: the FGM blob it started from),
- ``<scene>_<frame>_fig9.png``: Fig. 9: the edge indicators g_IR, g_RGB, g_F,
- ``<scene>_<frame>_fig10.png``: Fig. 10: per motion blob (one row each), (a) the blob of
  the IR flux tensor, its refinement using (b) only visible, (c) only infrared and (d) the
  fusion of both edge indicators.

    python examples/segment_figures.py [--out segment_figures/] [--frames 30,62,80]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image

import fluxpy
from fluxpy import synth, viz

SCENES = ("crossing", "side_by_side")
CROP = (56, 48)  # (height, width) of the Fig. 10 window around a blob, at 320 x 240
FUSIONS = (("rgb", "(b) visible only"), ("ir", "(c) IR only"), ("min", "(d) fused"))


def _window(blob: np.ndarray, size: tuple[int, int]) -> tuple[slice, slice]:
    """A window of `size` centred on the blob's bounding box, inside the frame."""
    ys, xs = np.nonzero(blob)
    out = []
    for coords, n, extent in ((ys, size[0], blob.shape[0]), (xs, size[1], blob.shape[1])):
        start = min(max((int(coords.min()) + int(coords.max()) + 1 - n) // 2, 0), extent - n)
        out.append(slice(start, start + n))
    return out[0], out[1]


def fig10(ir: np.ndarray, rgb: np.ndarray, fgm: np.ndarray) -> Image.Image | None:
    """One row per FGM blob: the blob, then its refinement per edge indicator choice."""
    blobs = fluxpy.Segmenter(active_contours=False, split=False).segment(ir, rgb, fgm)
    masks = [(int(k), blobs == k) for k in np.unique(blobs)[1:]]
    if not masks:
        return None
    # one window size for every blob (tiles of a sheet share their size)
    size = list(CROP)
    for _, blob in masks:
        ys, xs = np.nonzero(blob)
        size[0] = max(size[0], int(ys.max() - ys.min()) + 9)
        size[1] = max(size[1], int(xs.max() - xs.min()) + 9)
    size = [min(n, extent) for n, extent in zip(size, blobs.shape)]
    rows = []
    for k, blob in masks:
        win = _window(blob, (size[0], size[1]))
        row = [(viz.contour_overlay(rgb[win], fgm=blob[win]), f"(a) FGM blob {k}")]
        for fusion, caption in FUSIONS:
            fgr = fluxpy.Segmenter(fusion=fusion).segment(ir, rgb, blob)
            row.append((viz.contour_overlay(rgb[win], blob[win], fgr[win]), caption))
        rows.append(row)
    return viz.tile_sheet(rows, scale=4)


def save_frame(
    out: Path, scene_name: str, scene: synth.SynthScene, fgm: np.ndarray, i: int
) -> list[Path]:
    """Writes the four pictures of frame `i`; returns their paths."""
    ir, rgb = scene.ir[i], scene.rgb[i]
    fgr = fluxpy.Segmenter().segment(ir, rgb, fgm[i])
    g_ir, g_rgb, g_f = fluxpy.edge_indicators(ir, rgb)
    stem = out / f"{scene_name}_{i:03d}"
    h, w = ir.shape
    pictures = {
        "segmentation": viz.segmentation_figure(ir, rgb, fgm[i], fgr, g_ir, g_rgb, g_f),
        "fig8": viz.contour_overlay(rgb, fgm[i], fgr, g_f).resize((2 * w, 2 * h), Image.NEAREST),
        "fig9": viz.edge_panel(g_ir, g_rgb, g_f, scale=2),
        "fig10": fig10(ir, rgb, fgm[i]),
    }
    paths = []
    for kind, picture in pictures.items():
        if picture is None:
            continue
        path = Path(f"{stem}_{kind}.png")
        picture.save(path)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("segment_figures"))
    parser.add_argument(
        "--frames",
        default="30,62,80",
        help="comma-separated 0-based frame numbers (default 30,62,80)",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        frames = sorted({int(v) for v in args.frames.split(",")})
    except ValueError:
        print(
            f"error: --frames must be comma-separated integers, got {args.frames!r}",
            file=sys.stderr,
        )
        return 1
    if not frames or frames[0] < 0:
        print("error: --frames must be >= 0", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    for name in SCENES:
        scene = synth.scene(name, n_frames=frames[-1] + 8, seed=args.seed)
        _, fgm = fluxpy.flux_video(scene.ir)
        for i in frames:
            for path in save_frame(args.out, name, scene, fgm, i):
                print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
