"""What the user waits for: `fluxtrack track` over PNG folders, against its own pipeline and
against a MOG2 + connected components + IoU tracker baseline over the same folders.

Generates a scene with ``fluxtrack synth`` (crossing, 300 frames of 320x240 by default), then
alternates, --repeat times:

    fluxtrack track --ir ir/ --rgb rgb/ --out OUT      (all outputs: masks, motion, tracks,
                                                         events)
    the baseline: each RGB PNG read with cv2.imread, OpenCV's MOG2 (the paper's settings),
    the same mask post-processing, connected components, the IoU tracker
    (fluxpy.eval.baselines), every mask written as a PNG with cv2.imwrite, tracks.txt

and prints for each round: fluxtrack's overall fps (frames over its wall time, reading and
writing included), its pipeline fps (what it prints: the three stages alone), their ratio,
the baseline's fps and fluxtrack's ratio to it; then the range of both ratios. The
targets of issue #22: overall >= 90 % of the pipeline, and >= 2x the baseline. The machine
is shared and noisy: read the range, not the best round.

    python bench/cli_throughput.py [--fluxtrack target/release/fluxtrack] [--frames 300]
        [--size 320x240] [--scene crossing] [--repeat 5] [--threads 0]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def run_fluxtrack(exe: Path, seq: Path, out: Path, threads: int) -> tuple[float, float, str]:
    """Wall time, the pipeline fps it printed, and its summary."""
    if out.exists():
        shutil.rmtree(out)
    t0 = time.perf_counter()
    p = subprocess.run(
        [
            str(exe),
            "track",
            "--ir",
            str(seq / "ir"),
            "--rgb",
            str(seq / "rgb"),
            "--out",
            str(out),
            "--threads",
            str(threads),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    m = re.search(r"([0-9.]+) fps pipeline", p.stdout)
    if m is None:
        sys.exit(f"no pipeline fps in fluxtrack's summary:\n{p.stdout}")
    return wall, float(m.group(1)), p.stdout


def run_baseline(seq: Path, out: Path) -> float:
    """Wall time of MOG2 + CC + IoU tracker over the PNG folder, writing masks and tracks."""
    import cv2

    from fluxpy.eval import baselines

    if out.exists():
        shutil.rmtree(out)
    (out / "masks").mkdir(parents=True)
    t0 = time.perf_counter()
    mog2 = cv2.createBackgroundSubtractorMOG2(detectShadows=False)
    settings = dict(baselines.PAPER_MOG2)
    rate = float(settings.pop("learningRate", -1.0))
    for name, value in settings.items():
        setter = getattr(mog2, "set" + name[0].upper() + name[1:])
        setter(int(value) if name in ("nMixtures", "history") else float(value))
    boxes = []
    for p in sorted((seq / "rgb").glob("*.png")):
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        fg = mog2.apply(bgr, learningRate=rate) > 0
        mask = baselines.postprocess_mask(fg)
        boxes.append(baselines.connected_components_boxes(mask))
        if not cv2.imwrite(str(out / "masks" / p.name), mask.astype(np.uint8) * 255):
            sys.exit(f"cannot write {out / 'masks' / p.name}")
    rows = baselines.iou_tracker(boxes)
    np.savetxt(out / "tracks.txt", rows, fmt="%g", delimiter=",")
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--fluxtrack", type=Path, default=ROOT / "target/release/fluxtrack")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--scene", default="crossing")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args()
    if not args.fluxtrack.is_file():
        sys.exit(f"{args.fluxtrack} not found: cargo build --release first")
    import cv2

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        seq = tmp / "seq"
        subprocess.run(
            [
                str(args.fluxtrack),
                "synth",
                args.scene,
                "--out",
                str(seq),
                "--frames",
                str(args.frames),
                "--size",
                args.size,
            ],
            check=True,
            capture_output=True,
        )
        print(
            f"{args.scene}, {args.frames} frames of {args.size}, IR + RGB PNGs; OpenCV "
            f"{cv2.__version__} threads={cv2.getNumThreads()}"
        )
        print(
            f"{'round':>5} {'overall fps':>11} {'pipeline fps':>12} {'overall/pipeline':>16} "
            f"{'baseline fps':>12} {'fluxtrack/baseline':>18}"
        )
        own, vs = [], []
        for r in range(args.repeat):
            wall, pipeline, text = run_fluxtrack(args.fluxtrack, seq, tmp / "out", args.threads)
            base = run_baseline(seq, tmp / "base")
            overall, base_fps = args.frames / wall, args.frames / base
            own.append(overall / pipeline)
            vs.append(overall / base_fps)
            print(
                f"{r + 1:>5} {overall:>11.1f} {pipeline:>12.1f} {own[-1]:>16.2f} "
                f"{base_fps:>12.1f} {vs[-1]:>18.2f}"
            )
        print(f"overall / pipeline: {min(own):.2f}..{max(own):.2f} (target >= 0.90)")
        print(f"fluxtrack / baseline: {min(vs):.2f}..{max(vs):.2f} (target >= 2)")
        print("last fluxtrack summary:")
        print(text.rstrip())


if __name__ == "__main__":
    main()
