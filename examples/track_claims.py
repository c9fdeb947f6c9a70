"""The tracking claims of Section VI on the generated scenes, with ground truth.

Runs, per scene and frame size and in the same process: fluxpy's Tracker with the defaults
(the final trajectories of ``finish()``, and the ids as reported online), the paper preset
(IR-only motion, T = 4, none of the additions after the paper), the ablation without
cluster analysis (Alg. 4 off), and the baseline of MOG2 + connected components + a
SORT-like IoU tracker with constant-velocity prediction; prints MOTA, IDF1, id switches,
FP, FN and the events.

    python examples/track_claims.py [--scenes crossing,...] [--sizes 320x240,640x480]
"""

from __future__ import annotations

import argparse
import time

import fluxpy
from fluxpy import synth
from fluxpy.eval import baselines, mot
from fluxpy.tracking import frames_to_mot


def row(name: str, s: dict, fps: float | None = None) -> str:
    f = "" if fps is None else f"{fps:8.0f}"
    return (
        f"  {name:34s} {s['mota']:6.3f} {s['idf1']:6.3f} {s['num_switches']:4d} "
        f"{s['num_false_positives']:5d} {s['num_misses']:5d} {f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(synth.SCENES))
    ap.add_argument("--sizes", default="320x240,640x480", help="WxH,...")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    fluxpy.set_num_threads(0)
    sizes = [tuple(int(v) for v in wh.split("x")) for wh in args.sizes.split(",")]
    for name in args.scenes.split(","):
        for w, h in sizes:
            scene_table(name, (h, w), args.frames, args.seed)


def scene_table(name: str, size: tuple[int, int], n_frames: int, seed: int) -> None:
    sc = synth.scene(name, n_frames=n_frames, size=size, seed=seed)
    gt = sc.to_mot()
    n_objects = len(set(sc.boxes["id"]))
    print(f"{name} {size[1]}x{size[0]} ({sc.n_frames} frames, {n_objects} objects)")
    head = ("MOTA", "IDF1", "IDsw", "FP", "FN", "fps")
    widths = (6, 6, 4, 5, 5, 8)
    print(f"  {'method':34s} " + " ".join(f"{h:>{w}s}" for h, w in zip(head, widths)))
    t0 = time.perf_counter()
    frames, result = fluxpy.track_video(sc.ir, sc.rgb)
    fps = sc.n_frames / (time.perf_counter() - t0)
    print(row("fluxpy Tracker (finish)", mot.score_mot(result.mot_rows(), gt), fps))
    print(row("fluxpy Tracker (online ids)", mot.score_mot(frames_to_mot(frames), gt)))
    t0 = time.perf_counter()
    _, paper = fluxpy.track_video(sc.ir, sc.rgb, preset="paper")
    fps = sc.n_frames / (time.perf_counter() - t0)
    print(row("  paper preset", mot.score_mot(paper.mot_rows(), gt), fps))
    _, plain = fluxpy.track_video(
        sc.ir, sc.rgb, track={"cluster_analysis": False, "revise_window": 0}
    )
    print(row("  without Alg. 4 and revision", mot.score_mot(plain.mot_rows(), gt)))
    t0 = time.perf_counter()
    masks = baselines.mog2_masks(sc.rgb)
    rows = baselines.iou_tracker(baselines.connected_components_boxes(masks))
    fps = sc.n_frames / (time.perf_counter() - t0)
    print(row("MOG2 (RGB) + CC + IoU tracker", mot.score_mot(rows, gt), fps))
    masks = baselines.mog2_masks(sc.ir)
    rows = baselines.iou_tracker(baselines.connected_components_boxes(masks))
    print(row("MOG2 (IR) + CC + IoU tracker", mot.score_mot(rows, gt)))
    print("  events:", ", ".join(f"{k} {list(ids)}@{f}" for f, k, ids in result.events))


if __name__ == "__main__":
    main()
