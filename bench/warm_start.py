"""Warm-started contours against contours started from the motion blobs, same frames.

For each generated scene and size, runs fluxpy.Tracker twice per repeat, alternating (so that
the machine's drifting speed falls on both alike): with the defaults (every contour starts
at its motion blob's boundary) and with ``segment.stage.warm_start = true`` (a blob holding
objects tracked for a few frames starts a margin outside their Kalman predictions; see
docs/design.md). Reports, per run pair:

* the segmentation stage's fps (``stage_seconds``; median over the repeats) and the ratio
  warm / blob start of each repeat, as a range;
* MOTA and IDF1 against the scene's ground truth (fluxpy.eval.mot);
* F of FGR: the frames' regions > 0 against the ground-truth object pixels (CDnet code 255),
  the boundary ring (170) ignored.

    python bench/warm_start.py [--frames 120] [--repeat 3] [--scenes crossing,...]
                               [--sizes 320x240,640x480] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

# numpy's OpenBLAS threads spin after use and would steal the 2 cores from fluxpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import fluxpy  # noqa: E402
from fluxpy import synth  # noqa: E402
from fluxpy.eval import mot  # noqa: E402

SCENES = "crossing,side_by_side,shadows,camouflage,traffic,noisy,cold,stop_and_go"


def run(sc: synth.SynthScene, warm: bool) -> dict[str, float]:
    tracker = fluxpy.Tracker(segment={"stage": {"warm_start": warm}})
    regions: dict[int, np.ndarray] = {}
    for t in range(sc.n_frames):
        r = tracker.update(sc.ir[t], sc.rgb[t])
        if r is not None:
            regions[r.index] = r.regions > 0
    result = tracker.finish()
    for r in result.frames:
        regions[r.index] = r.regions > 0
    tp = fp = fn = 0
    for t, fg in regions.items():
        truth = sc.cdnet[t]
        care = truth != 170
        obj = truth == 255
        tp += int(np.sum(fg & obj & care))
        fp += int(np.sum(fg & ~obj & care))
        fn += int(np.sum(~fg & obj & care))
    score = mot.score_mot(result.mot_rows(), sc.to_mot())
    return dict(
        segment_s=tracker.stage_seconds["segment"],
        mota=score["mota"],
        idf1=score["idf1"],
        fgr_f=2 * tp / max(2 * tp + fp + fn, 1),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenes", default=SCENES)
    ap.add_argument("--sizes", default="320x240,640x480", help="WxH,...")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args()
    print(
        f"fluxpy {fluxpy.__version__}, {fluxpy.get_num_threads()} threads, {os.cpu_count()} cores"
    )
    print(
        f"{'scene':13s} {'size':8s} {'seg fps':>8s} {'warm':>6s} {'warm/blob':>10s} "
        f"{'MOTA':>6s} {'warm':>6s} {'IDF1':>6s} {'warm':>6s} {'FGR F':>6s} {'warm':>6s}"
    )
    rows = []
    for size_text in args.sizes.split(","):
        w, h = (int(v) for v in size_text.split("x"))
        for name in args.scenes.split(","):
            sc = synth.scene(name, n_frames=args.frames, size=(h, w))
            runs: dict[bool, list[dict[str, float]]] = {False: [], True: []}
            for _ in range(args.repeat):
                for warm in (False, True):
                    runs[warm].append(run(sc, warm))
            ratios = [b["segment_s"] / a["segment_s"] for a, b in zip(runs[True], runs[False])]
            fps = {
                k: args.frames / statistics.median(r["segment_s"] for r in v)
                for k, v in runs.items()
            }
            blob, warm = runs[False][0], runs[True][0]
            print(
                f"{name:13s} {size_text:8s} {fps[False]:8.0f} {fps[True]:6.0f} "
                f"{min(ratios):4.2f}-{max(ratios):4.2f} {blob['mota']:6.3f} {warm['mota']:6.3f} "
                f"{blob['idf1']:6.3f} {warm['idf1']:6.3f} "
                f"{blob['fgr_f']:6.3f} {warm['fgr_f']:6.3f}",
                flush=True,
            )
            rows.append(
                dict(scene=name, size=size_text, blob=runs[False], warm=runs[True], ratios=ratios)
            )
    print(
        "seg fps: the segmentation stage alone (median of the repeats); warm/blob: its speed "
        "ratio in each repeat, warm-started over blob-started, least-most; the scores are "
        "deterministic (first repeat)."
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
