"""The flux tensor detector on the shared real recordings, beside OpenCV's MOG2.

1. CDnet 2014 baseline/highway (frames 1-900, grey): CDnet scores (Recall, Precision,
   F-measure, PWC over the temporal ROI 470-900 and ROI.bmp) of
   - fluxpy's FluxTensor mask FGM (the paper's T = 4, and the default automatic threshold),
   - MOG2 raw (shadow label 127 counted as background),
   - MOG2 followed by the same post-processing as FGM (closing, hole filling, minimum area),
   - fluxpy's Tracker with its defaults on the colour frames (their grey as IR, as a user with
     only a visible camera runs it), ROI.bmp as its region: its motion mask FGM and its object
     masks FGR (the regions of the segmentation),
   - MOG2 on the colour frames, shadow detection off, then opening, closing and hole filling.
2. OTCBVS 03 person1, IR (223 frames): only one person is labelled (a box per frame), so the
   scores say whether that person is found: the share of frames in which the mask covers at
   least 25% of the labelled box, and the mean coverage of the box.

    python examples/real_data.py [--data ../shared/data] [--json out.json]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

import fluxpy
from fluxpy import reference
from fluxpy.eval import cdnet

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def read_grey(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("L"))


def flux_masks(frames: list[np.ndarray], **config) -> tuple[list[np.ndarray], float]:
    ft = fluxpy.FluxTensor(**config)
    out: list[np.ndarray] = [None] * len(frames)  # type: ignore[list-item]
    start = time.perf_counter()
    for f in frames:
        if (r := ft.push(f)) is not None:
            out[r.index] = r.mask
    for r in ft.flush():
        out[r.index] = r.mask
    return out, len(frames) / (time.perf_counter() - start)


def mog2_masks(frames: list[np.ndarray], postprocess: bool) -> tuple[list[np.ndarray], float]:
    import cv2

    mog2 = cv2.createBackgroundSubtractorMOG2()
    out, start = [], time.perf_counter()
    for f in frames:
        m = mog2.apply(f) == 255  # 127 = shadow: background for scoring
        out.append(m)
    fps = len(frames) / (time.perf_counter() - start)
    if postprocess:
        # The same post-processing as FGM, with the detector's defaults.
        cfg = fluxpy.FluxTensor().config
        out = [
            reference.flux_mask(
                m.astype(np.float32),
                threshold=0.5,
                closing_radius=cfg["closing_radius"],
                fill_holes=cfg["fill_holes"],
                min_area=cfg["min_area"],
            )
            for m in out
        ]
    return out, fps


def read_colour(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def tracker_masks(
    colour: list[np.ndarray], roi: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray], float]:
    """FGM and FGR of fluxpy's Tracker (defaults) over colour frames, their grey as IR."""
    tracker = fluxpy.Tracker(roi=roi)
    fgm: list[np.ndarray] = [None] * len(colour)  # type: ignore[list-item]
    fgr: list[np.ndarray] = [None] * len(colour)  # type: ignore[list-item]
    greys = [np.asarray(Image.fromarray(c).convert("L")) for c in colour]
    start = time.perf_counter()
    results = [tracker.update(g, c) for g, c in zip(greys, colour)]
    results = [r for r in results if r is not None] + list(tracker.finish().frames)
    fps = len(colour) / (time.perf_counter() - start)
    for r in results:
        fgm[r.index], fgr[r.index] = r.motion_mask, r.regions > 0
    return fgm, fgr, fps


def mog2_colour_masks(colour: list[np.ndarray]) -> tuple[list[np.ndarray], float]:
    """MOG2 on colour, shadow detection off, then opening, closing and hole filling."""
    import cv2

    mog2 = cv2.createBackgroundSubtractorMOG2(detectShadows=False)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    out, start = [], time.perf_counter()
    for f in colour:
        m = mog2.apply(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, kernel)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, kernel)
        # Hole filling: what the border's flood fill does not reach is inside an object.
        flood = m.copy()
        cv2.floodFill(flood, np.zeros((m.shape[0] + 2, m.shape[1] + 2), np.uint8), (0, 0), 255)
        out.append((m > 0) | (flood == 0))
    return out, len(colour) / (time.perf_counter() - start)


def run_cdnet(folder: Path) -> dict:
    seq = cdnet.load_cdnet(folder)
    frames = [read_grey(p) for p in seq.input_paths]
    colour = [read_colour(p) for p in seq.input_paths]
    fgm, fgr, tracker_fps = tracker_masks(colour, seq.roi)
    results = {}
    for name, (masks, fps) in {
        "flux tensor (grey), paper T=4": flux_masks(frames, preset="paper"),
        "flux tensor (grey), auto T (default)": flux_masks(frames),
        # Not the paper's IR defaults: a smaller window and a higher T suit fast cars in
        # compressed colour video (chosen on this very sequence, so not an independent score).
        "flux, n_as=5 n_at=3 T=64": flux_masks(frames, n_as=5, n_at=3, threshold=64.0),
        "MOG2 (grey)": mog2_masks(frames, postprocess=False),
        "MOG2 + FGM post-processing": mog2_masks(frames, postprocess=True),
        "Tracker (colour, defaults): FGM": (fgm, tracker_fps),
        "Tracker (colour, defaults): FGR": (fgr, tracker_fps),
        "MOG2 (colour) + open, close, fill": mog2_colour_masks(colour),
    }.items():
        s = cdnet.score_sequence(masks, seq)
        results[name] = {
            "recall": s.recall,
            "precision": s.precision,
            "f_measure": s.f_measure,
            "pwc": s.pwc,
            "fps": fps,
        }
    return results


def run_otcbvs(folder: Path) -> dict:
    rows = list(csv.DictReader(open(folder / "gt_boxes.csv")))
    frames = [read_grey(folder / r["ir_file"]) for r in rows]
    results = {}
    for name, (masks, fps) in {
        "flux tensor (IR), paper T=4": flux_masks(frames, preset="paper"),
        "flux tensor (IR), auto T (default)": flux_masks(frames),
        "MOG2 (IR)": mog2_masks(frames, postprocess=False),
    }.items():
        cover = []
        for r, m in zip(rows, masks):
            x, y, w, h = (int(round(float(r[k]))) for k in ("x", "y", "w", "h"))
            box = m[max(y, 0) : y + h, max(x, 0) : x + w]
            cover.append(float(box.mean()) if box.size else 0.0)
        cover_arr = np.array(cover)
        results[name] = {
            "frames_found": float((cover_arr >= 0.25).mean()),
            "mean_box_coverage": float(cover_arr.mean()),
            "mask_fraction_of_image": float(np.mean([m.mean() for m in masks])),
            "fps": fps,
        }
    return results


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if not args.data.is_dir():
        print(f"error: shared recordings not found at {args.data}", file=sys.stderr)
        return 1
    out = {
        "cdnet_highway": run_cdnet(args.data / "cdnet_highway_1_900"),
        "otcbvs03_person1_ir": run_otcbvs(args.data / "otcbvs03_person1"),
    }
    print("CDnet baseline/highway, frames 470-900, ROI.bmp")
    print(f"{'method':>38} {'Recall':>7} {'Precision':>9} {'F':>6} {'PWC':>6} {'fps':>8}")
    for k, v in out["cdnet_highway"].items():
        print(
            f"{k:>38} {v['recall']:>7.3f} {v['precision']:>9.3f} {v['f_measure']:>6.3f} "
            f"{v['pwc']:>6.2f} {v['fps']:>8.1f}"
        )
    print("\nOTCBVS 03 person1 IR, labelled person (223 frames)")
    print(f"{'method':>38} {'found':>6} {'box cover':>9} {'mask %img':>9} {'fps':>8}")
    for k, v in out["otcbvs03_person1_ir"].items():
        print(
            f"{k:>38} {v['frames_found']:>6.3f} {v['mean_box_coverage']:>9.3f} "
            f"{100 * v['mask_fraction_of_image']:>9.2f} {v['fps']:>8.1f}"
        )
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
