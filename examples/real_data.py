"""The flux tensor detector on the shared real recordings, beside OpenCV's MOG2.

1. CDnet 2014 baseline/highway (frames 1-900, grey): CDnet scores (Recall, Precision,
   F-measure, PWC over the temporal ROI 470-900 and ROI.bmp) of
   - fluxpy's FluxTensor mask FGM (the paper's T = 4, and the default automatic threshold),
   - MOG2 raw (shadow label 127 counted as background),
   - MOG2 followed by the same post-processing as FGM (closing, hole filling, minimum area).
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


def run_cdnet(folder: Path) -> dict:
    seq = cdnet.load_cdnet(folder)
    frames = [read_grey(p) for p in seq.input_paths]
    results = {}
    for name, (masks, fps) in {
        "flux tensor (grey), paper T=4": flux_masks(frames, preset="paper"),
        "flux tensor (grey), auto T (default)": flux_masks(frames),
        # Not the paper's IR defaults: a smaller window and a higher T suit fast cars in
        # compressed colour video (chosen on this very sequence, so not an independent score).
        "flux, n_as=5 n_at=3 T=64": flux_masks(frames, n_as=5, n_at=3, threshold=64.0),
        "MOG2 (grey)": mog2_masks(frames, postprocess=False),
        "MOG2 + FGM post-processing": mog2_masks(frames, postprocess=True),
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
    print(f"{'method':>28} {'Recall':>7} {'Precision':>9} {'F':>6} {'PWC':>6} {'fps':>8}")
    for k, v in out["cdnet_highway"].items():
        print(
            f"{k:>28} {v['recall']:>7.3f} {v['precision']:>9.3f} {v['f_measure']:>6.3f} "
            f"{v['pwc']:>6.2f} {v['fps']:>8.1f}"
        )
    print("\nOTCBVS 03 person1 IR, labelled person (223 frames)")
    print(f"{'method':>28} {'found':>6} {'box cover':>9} {'mask %img':>9} {'fps':>8}")
    for k, v in out["otcbvs03_person1_ir"].items():
        print(
            f"{k:>28} {v['frames_found']:>6.3f} {v['mean_box_coverage']:>9.3f} "
            f"{100 * v['mask_fraction_of_image']:>9.2f} {v['fps']:>8.1f}"
        )
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
