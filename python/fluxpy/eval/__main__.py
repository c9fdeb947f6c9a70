"""Command line of fluxpy.eval.

``python -m fluxpy.eval masks PRED_DIR GT_DIR [--roi ROI.png] [--temporal-roi FIRST LAST]
[--json OUT.json]``
    CDnet scores of a folder of predicted masks (see :mod:`fluxpy.eval.masks`).
``python -m fluxpy.eval mot PRED.txt GT.txt [--iou 0.5] [--json OUT.json]``
    MOTA, MOTP, IDF1, ... of a MOTChallenge result file (see :mod:`fluxpy.eval.mot`).

Both print a table; ``--json`` also writes the numbers (NaN as ``null``). Errors are printed as
``error: ...`` and exit with status 1 (argparse usage errors exit with status 2).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._errors import FluxError

__all__ = ["main"]

_MASK_ROWS = (
    ("tp", "TP"),
    ("fp", "FP"),
    ("fn", "FN"),
    ("tn", "TN"),
    ("recall", "Recall"),
    ("specificity", "Specificity"),
    ("fpr", "FPR"),
    ("fnr", "FNR"),
    ("pwc", "PWC (%)"),
    ("precision", "Precision"),
    ("f_measure", "F-measure"),
)

_MOT_ROWS = (
    ("mota", "MOTA"),
    ("motp", "MOTP (mean IoU)"),
    ("idf1", "IDF1"),
    ("idp", "IDP"),
    ("idr", "IDR"),
    ("precision", "Precision"),
    ("recall", "Recall"),
    ("num_switches", "ID switches"),
    ("num_false_positives", "False positives"),
    ("num_misses", "Misses"),
    ("num_fragmentations", "Fragmentations"),
    ("mostly_tracked", "Mostly tracked"),
    ("partially_tracked", "Partially tracked"),
    ("mostly_lost", "Mostly lost"),
    ("num_matches", "Matches"),
    ("num_frames", "Frames"),
    ("num_objects", "GT boxes"),
    ("num_unique_objects", "GT ids"),
    ("num_predictions", "Predicted boxes"),
)


def _value(v: float | int) -> str:
    if isinstance(v, int):
        return str(v)
    return "nan" if math.isnan(v) else f"{v:.4f}"


def _table(rows: Sequence[tuple[str, str]], values: dict[str, Any]) -> str:
    width = max(len(label) for _, label in rows)
    texts = [_value(values[key]) for key, _ in rows]
    vwidth = max(len(t) for t in texts)
    return "\n".join(f"  {label:<{width}}  {t:>{vwidth}}" for (_, label), t in zip(rows, texts))


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def _write_json(path: str, payload: dict[str, Any]) -> None:
    Path(path).write_text(json.dumps(_jsonable(payload), indent=2, allow_nan=False) + "\n")


def _cmd_masks(args: argparse.Namespace) -> None:
    from . import masks

    pairs = masks.pair_mask_folders(
        args.pred_dir, args.gt_dir, roi=args.roi, temporal_roi=args.temporal_roi
    )
    scores = masks.score_mask_pairs(pairs)
    frames = pairs.frames
    span = f"{len(frames)} frames ({frames[0]}..{frames[-1]})"
    if pairs.roi is None:
        area = "whole frame"
    else:
        area = f"ROI {int(pairs.roi.sum())} of {pairs.roi.size} px"
    print(f"masks: {args.pred_dir} vs {args.gt_dir}")
    print(f"  {pairs.layout} layout, matched by {pairs.matched_by}, {span}, {area}")
    print(_table(_MASK_ROWS, scores.as_dict()))
    if args.json:
        _write_json(
            args.json,
            {
                "command": "masks",
                "pred_dir": str(args.pred_dir),
                "gt_dir": str(args.gt_dir),
                "layout": pairs.layout,
                "matched_by": pairs.matched_by,
                "frames": len(frames),
                "first_frame": frames[0],
                "last_frame": frames[-1],
                "temporal_roi": pairs.temporal_roi,
                "roi_pixels": None if pairs.roi is None else int(pairs.roi.sum()),
                "scores": scores.as_dict(),
            },
        )


def _cmd_mot(args: argparse.Namespace) -> None:
    from . import mot

    pred = mot.read_mot(args.pred)
    gt = mot.read_mot(args.gt)
    scores = mot.score_mot(pred, gt, iou_threshold=args.iou)
    print(f"mot: {args.pred} vs {args.gt} (match: IoU >= {args.iou:g})")
    print(_table(_MOT_ROWS, scores))
    if args.json:
        _write_json(
            args.json,
            {
                "command": "mot",
                "pred": str(args.pred),
                "gt": str(args.gt),
                "iou_threshold": args.iou,
                "motp_definition": "mean IoU of matched pairs (1 - motmetrics' mean distance)",
                "scores": scores,
            },
        )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m fluxpy.eval``."""
    parser = argparse.ArgumentParser(
        prog="python -m fluxpy.eval",
        description="Score motion masks (CDnet measures) or tracks (MOTChallenge measures).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="{masks,mot}")
    p = sub.add_parser(
        "masks",
        help="CDnet scores of a folder of predicted masks",
        description="CDnet scores (TP/FP/FN/TN, recall, precision, F-measure, PWC, ...) of a "
        "folder of predicted 0/255 masks against CDnet-coded ground truth: a CDnet video "
        "folder (its temporalROI.txt and ROI.bmp are used), a `fluxtrack synth` folder "
        "(gt_masks/) or a folder of label images. Files are paired by the number their "
        "name ends with, or in sorted order.",
    )
    p.add_argument("pred_dir", metavar="PRED_DIR", help="folder of predicted masks")
    p.add_argument("gt_dir", metavar="GT_DIR", help="ground-truth folder")
    p.add_argument("--roi", metavar="IMAGE", help="scored area (nonzero), replaces ROI.bmp")
    p.add_argument(
        "--temporal-roi",
        nargs=2,
        type=int,
        metavar=("FIRST", "LAST"),
        help="scored frame numbers, inclusive; replaces temporalROI.txt",
    )
    p.add_argument("--json", metavar="OUT.json", help="also write the scores as JSON")
    p.set_defaults(func=_cmd_masks)

    p = sub.add_parser(
        "mot",
        help="MOTA, MOTP, IDF1, ... of a MOTChallenge result file",
        description="CLEAR MOT and identity scores (py-motmetrics) of a MOTChallenge result "
        "file against a ground-truth file (frame, id, bb_left, bb_top, bb_width, bb_height, "
        "...). MOTP is reported as the mean IoU of the matched boxes.",
    )
    p.add_argument("pred", metavar="PRED.txt", help="tracker output")
    p.add_argument("gt", metavar="GT.txt", help="ground truth")
    p.add_argument("--iou", type=float, default=0.5, help="smallest IoU of a match (0.5)")
    p.add_argument("--json", metavar="OUT.json", help="also write the scores as JSON")
    p.set_defaults(func=_cmd_mot)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0, or 1 after an error)."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (FluxError, OSError, ValueError, ImportError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
