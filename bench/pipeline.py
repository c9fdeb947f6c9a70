"""Speed of the whole streaming Tracker against the MOG2 + IoU-tracker baseline, same frames.

Runs, in one process, on generated IR + RGB scenes with 3-4 moving objects (crossing,
shadows, traffic) at 320x240, 640x480 and 1920x1080 (--sizes):

* fluxpy.Tracker() with its defaults, frame by frame through ``update`` and ``finish``
  (numpy in and out, results copied to Python objects, as a user sees it): total fps and the
  fps of each stage (motion detection, segmentation, tracking) from ``stage_seconds``;
* the baseline: OpenCV's MOG2 (the paper's settings, colour input) + connected components +
  fluxpy.eval.baselines.iou_tracker (SORT-like, constant-velocity prediction), timed over the
  same frames.

Each is run --repeat times, method after method, and the best run is kept (the machine is
shared and noisy). The issue's targets: at least 300 fps for the whole pipeline at 320x240 on
2 cores, and faster than the baseline.

    python bench/pipeline.py [--frames 120] [--repeat 3] [--threads 0] [--json out.json]
                             [--sizes 320x240,640x480,1920x1080] [--scenes crossing,...]
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time

# numpy's OpenBLAS threads spin after use and would steal the 2 cores from the pipeline.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import fluxpy  # noqa: E402
from fluxpy import synth  # noqa: E402
from fluxpy.eval import baselines, mot  # noqa: E402

TARGET_FPS = 300.0


def run_tracker(sc: synth.SynthScene) -> tuple[float, dict[str, float], dict]:
    tracker = fluxpy.Tracker()
    t0 = time.perf_counter()
    for t in range(sc.n_frames):
        tracker.update(sc.ir[t], sc.rgb[t])
    result = tracker.finish()
    total = time.perf_counter() - t0
    stages = tracker.stage_seconds
    return total, stages, mot.score_mot(result.mot_rows(), sc.to_mot())


def run_baseline(sc: synth.SynthScene) -> tuple[float, dict]:
    t0 = time.perf_counter()
    masks = baselines.mog2_masks(sc.rgb)
    rows = baselines.iou_tracker(baselines.connected_components_boxes(masks))
    total = time.perf_counter() - t0
    return total, mot.score_mot(rows, sc.to_mot())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=0, help="fluxpy threads (0 = one per core)")
    ap.add_argument("--scenes", default="crossing,shadows,traffic")
    ap.add_argument("--sizes", default="320x240,640x480,1920x1080", help="WxH,...")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args()
    fluxpy.set_num_threads(args.threads)
    out = []
    print(
        f"fluxpy {fluxpy.__version__}, {fluxpy.get_num_threads()} threads, {os.cpu_count()} cores"
    )
    header = (
        f"{'scene':10s} {'size':8s} {'Tracker':>8s} {'motion':>8s} {'segment':>8s} "
        f"{'track':>8s} {'baseline':>9s} {'vs base':>8s} {'vs 300':>7s} {'MOTA':>6s} {'base':>6s}"
    )
    print(header)
    sizes = [tuple(int(v) for v in s.split("x"))[::-1] for s in args.sizes.split(",")]
    for size in sizes:
        for name in args.scenes.split(","):
            sc = synth.scene(name, n_frames=args.frames, size=size)
            best_t, best_stages, best_b = float("inf"), None, float("inf")
            score = base_score = None
            run_tracker(synth.scene(name, n_frames=10, size=size))  # warm-up
            for _ in range(args.repeat):
                t, stages, score = run_tracker(sc)
                if t < best_t:
                    best_t, best_stages = t, stages
                b, base_score = run_baseline(sc)
                best_b = min(best_b, b)
            n = sc.n_frames
            fps = n / best_t
            stage_fps = {k: n / max(v, 1e-12) for k, v in best_stages.items()}
            base_fps = n / best_b
            line = (
                f"{name:10s} {size[1]}x{size[0]:<4d} {fps:8.0f} {stage_fps['motion']:8.0f} "
                f"{stage_fps['segment']:8.0f} {stage_fps['track']:8.0f} {base_fps:9.0f} "
                f"{fps / base_fps:7.1f}x {fps / TARGET_FPS:6.2f}x {score['mota']:6.3f} "
                f"{base_score['mota']:6.3f}"
            )
            print(line)
            out.append(
                dict(
                    scene=name,
                    size=[size[1], size[0]],
                    frames=n,
                    tracker_fps=fps,
                    stage_fps=stage_fps,
                    baseline_fps=base_fps,
                    ratio_to_baseline=fps / base_fps,
                    ratio_to_target=fps / TARGET_FPS,
                    mota=score["mota"],
                    baseline_mota=base_score["mota"],
                )
            )
    print(
        "Tracker: whole pipeline per frame (update + finish, numpy in and out); motion/segment/"
        "track: each stage alone; baseline: MOG2 + CC + IoU tracker; vs 300: the issue's target."
    )
    # The GIL is released inside update(): two trackers on two Python threads, each with one
    # worker thread (set_num_threads gives each Python thread its own pool), against the same
    # two runs one after the other.
    fluxpy.set_num_threads(1)
    pair = [
        synth.scene("crossing", n_frames=args.frames),
        synth.scene("shadows", n_frames=args.frames),
    ]
    t0 = time.perf_counter()
    for sc in pair:
        run_tracker(sc)
    sequential = time.perf_counter() - t0
    threads = [threading.Thread(target=run_tracker, args=(sc,)) for sc in pair]
    t0 = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    parallel = time.perf_counter() - t0
    fluxpy.set_num_threads(args.threads)
    print(
        f"two trackers, 1 worker each: one after the other {sequential:.2f} s, on two Python "
        f"threads {parallel:.2f} s ({sequential / parallel:.2f}x)"
    )
    out.append(dict(two_trackers_sequential_s=sequential, two_trackers_threads_s=parallel))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
