"""Speed of the flux tensor motion detector against its anchors, on the same frames.

Runs, in one process and on the same generated grey frames, fluxpy's streaming FluxTensor,
OpenCV's createBackgroundSubtractorMOG2 (grey input, OpenCV's default thread count) and the
NumPy reference (fluxpy.reference.flux_trace) at 320x240, 640x480 and 1920x1080, and prints
fps and the ratios. The detectors alternate in rounds, so that a busy spell of a shared
machine hits both alike; each one's fps is its best round. The issue's targets: >= 5x MOG2
and >= 20x the NumPy reference.

    python bench/motion.py [--seconds 4] [--rounds 5] [--sizes 320x240,640x480,1920x1080]
                           [--threads 0] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

# numpy's OpenBLAS threads spin after use and would steal the 2 cores from both detectors.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import fluxpy  # noqa: E402
from fluxpy import reference  # noqa: E402


def generated_frames(n: int, width: int, height: int, seed: int = 0) -> np.ndarray:
    """A textured static scene, sensor noise and a few moving person-sized blobs (uint8)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    background = 90 + 25 * np.sin(xx / 13.0) * np.cos(yy / 17.0) + 10 * np.sin(xx / 3.1 + yy / 5.3)
    bw, bh = max(width // 26, 3), max(height // 8, 6)
    frames = np.empty((n, height, width), np.uint8)
    for t in range(n):
        f = background + rng.normal(0, 2.0, background.shape)
        for k in range(4):
            x0 = int((k * width / 4 + (k + 1) * 1.5 * t) % (width - bw))
            y0 = int(height * (0.2 + 0.18 * k))
            f[y0 : y0 + bh, x0 : x0 + bw] += 50 if k % 2 else -45
        frames[t] = np.clip(f, 0, 255)
    return frames


def time_loop(step, frames: np.ndarray, seconds: float, warmup: int = 10) -> float:
    """fps of `step(frame)` over the frames, cycled until `seconds` have passed."""
    for i in range(warmup):
        step(frames[i % len(frames)])
    n, start = 0, time.perf_counter()
    while True:
        step(frames[n % len(frames)])
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds and n >= 10:
            return n / elapsed


def bench_size(width: int, height: int, seconds: float, rounds: int) -> dict:
    import cv2

    frames = generated_frames(48, width, height)
    ft = fluxpy.FluxTensor()
    mog2 = cv2.createBackgroundSubtractorMOG2()
    # Alternating rounds, so that a busy spell of a shared machine hits both detectors alike;
    # each detector's best round is its fps (the least disturbed), and the per-round ratios
    # show the spread.
    flux_rounds, mog2_rounds = [], []
    for _ in range(rounds):
        flux_rounds.append(time_loop(ft.push, frames, seconds / rounds))
        mog2_rounds.append(time_loop(mog2.apply, frames, seconds / rounds))
    flux_fps, mog2_fps = max(flux_rounds), max(mog2_rounds)
    round_ratios = sorted(f / m for f, m in zip(flux_rounds, mog2_rounds))

    # The reference works on whole videos; time one call over a short clip.
    n_ref = 24 if width * height <= 640 * 480 else 12
    start = time.perf_counter()
    reference.flux_trace(frames[:n_ref])
    ref_fps = n_ref / (time.perf_counter() - start)
    return {
        "size": f"{width}x{height}",
        "fluxpy_fps": flux_fps,
        "mog2_fps": mog2_fps,
        "reference_fps": ref_fps,
        "ratio_vs_mog2": flux_fps / mog2_fps,
        "ratio_vs_mog2_per_round": round_ratios,
        "ratio_vs_reference": flux_fps / ref_fps,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument(
        "--seconds", type=float, default=4.0, help="time per detector and size, all rounds"
    )
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds per size")
    parser.add_argument("--sizes", default="320x240,640x480,1920x1080")
    parser.add_argument("--threads", type=int, default=0, help="fluxpy threads (0 = all cores)")
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args()
    import cv2

    fluxpy.set_num_threads(args.threads)
    print(
        f"fluxpy {fluxpy.__version__} threads={fluxpy.get_num_threads()}; "
        f"OpenCV {cv2.__version__} threads={cv2.getNumThreads()}"
    )
    header = (
        f"{'size':>10} {'fluxpy fps':>11} {'MOG2 fps':>9} {'NumPy ref fps':>14} "
        f"{'x MOG2':>7} {'x ref':>7}  x MOG2 per round (min-median-max)"
    )
    print(header)
    rows = []
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.lower().split("x"))
        r = bench_size(w, h, args.seconds, max(args.rounds, 1))
        rows.append(r)
        rr = r["ratio_vs_mog2_per_round"]
        print(
            f"{r['size']:>10} {r['fluxpy_fps']:>11.1f} {r['mog2_fps']:>9.1f} "
            f"{r['reference_fps']:>14.2f} {r['ratio_vs_mog2']:>7.2f} "
            f"{r['ratio_vs_reference']:>7.1f}  "
            f"{rr[0]:.2f}-{rr[len(rr) // 2]:.2f}-{rr[-1]:.2f}",
            flush=True,
        )
    print("targets: x MOG2 >= 5, x ref >= 20")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
