"""Soak test: many frames through FluxTensor and the Tracker, with the process's resident
memory and Python's allocated blocks sampled, and the slope of each printed (bytes and
blocks per 1000 frames). A flat slope means nothing accumulates per frame. Not run in CI.

    python bench/soak.py [--frames 1000000] [--size 64x48] [--what flux,tracker]
                         [--samples 20]

The Tracker keeps its trajectories and correspondence graph until ``finish()`` (by design,
for the offline revision), so its slope measures that history; FluxTensor's must be flat.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time

import numpy as np

import fluxpy


def rss_bytes() -> int:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096
    except OSError:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def frames(n: int, h: int, w: int):
    """A bright square walking across a noisy background, forever varied."""
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 6, size=(16, h, w), dtype=np.uint8)
    for t in range(n):
        f = 40 + noise[t % 16]
        x = (2 * t) % max(w - 8, 1)
        y = (t // max(w // 2, 1)) % max(h - 8, 1)
        f[y : y + 8, x : x + 8] = 200
        yield f


def slope(xs: list[float], ys: list[float]) -> float:
    if len(xs) < 2:
        return float("nan")
    return float(np.polyfit(np.asarray(xs), np.asarray(ys), 1)[0])


def soak(what: str, n: int, h: int, w: int, samples: int) -> None:
    every = max(n // samples, 1)
    xs: list[float] = []
    rss: list[float] = []
    blocks: list[float] = []
    t0 = time.perf_counter()
    if what == "flux":
        obj = fluxpy.FluxTensor()

        def step(f):
            obj.push(f)
    else:
        obj = fluxpy.Tracker()

        def step(f):
            obj.update(f, None)

    for t, f in enumerate(frames(n, h, w)):
        step(f)
        if (t + 1) % every == 0:
            gc.collect()
            xs.append(t + 1)
            rss.append(rss_bytes())
            blocks.append(sys.getallocatedblocks())
            print(
                f"  {what}: {t + 1:>9} frames  rss {rss[-1] / 2**20:8.1f} MiB  "
                f"blocks {blocks[-1]:>9}",
                flush=True,
            )
    elapsed = time.perf_counter() - t0
    # The first samples include warm-up (pools, caches): fit the later half.
    half = len(xs) // 2
    print(
        f"{what}: {n} frames of {w}x{h} in {elapsed:.1f} s; slope over the last "
        f"{len(xs) - half} samples: {1000 * slope(xs[half:], rss[half:]):.1f} bytes and "
        f"{1000 * slope(xs[half:], blocks[half:]):.2f} Python blocks per 1000 frames"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--size", default="64x48")
    ap.add_argument("--what", default="flux,tracker")
    ap.add_argument("--samples", type=int, default=20)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    if args.frames < 1 or w < 1 or h < 1:
        print("error: --frames and --size must be positive", file=sys.stderr)
        return 2
    for what in args.what.split(","):
        if what not in ("flux", "tracker"):
            print(f"error: unknown --what {what!r}; use flux, tracker", file=sys.stderr)
            return 2
        soak(what, args.frames, h, w, args.samples)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
