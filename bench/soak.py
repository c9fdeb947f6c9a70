"""Soak test: many frames through FluxTensor and the Tracker, with the process's resident
memory and Python's allocated blocks sampled, and the slope of each printed (bytes and
blocks per 1000 frames). A flat slope means nothing accumulates per frame. Not run in CI.

    python bench/soak.py [--frames 1000000] [--size 64x48] [--what flux,tracker,live]
                         [--scene square|walkers] [--samples 20]

The Tracker keeps its trajectories and correspondence graph until ``finish()`` (by design,
for the offline revision), so its slope measures that history; FluxTensor's must be flat,
and so must ``live``'s: the Tracker with ``keep_history=False``, which hands out each
trajectory once final (it also prints what the tracker holds, ``Tracker.retained()``, the
trajectories handed out, and the growth of resident memory after the first 10^4 frames;
the target of issue #18 is under 5 MB over 10^6 frames of the 160x120 ``walkers`` scene).

    python bench/soak.py --what live --scene walkers --size 160x120 --frames 1000000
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


def walkers(n: int, h: int, w: int):
    """Warm people-sized blocks walking along four lanes of a noisy sidewalk, 3-4 in view:
    most stop half way for a while (the flux tensor then loses them and their track ends)
    and walk on; the two middle lanes overlap, so their walkers cross as merged groups."""
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 6, size=(16, h, w), dtype=np.uint8)
    bh, bw = max(h // 7, 4), max(w // 16, 3)
    # (row of the top, period, speed px/frame, stop frames, direction)
    lanes = [
        (h // 24, 230, 1.0, 0, 1),
        (h // 2 - bh * 3 // 4, 310, 2.0, 60, 1),
        (h // 2 - bh // 4, 270, 1.0, 120, -1),
        (h - bh - h // 24, 350, 1.5, 40, 1),
    ]
    for t in range(n):
        f = 40 + noise[t % 16]
        for k, (y, period, v, stop, d) in enumerate(lanes):
            age = (t + 97 * k) % period
            half = (w // 2) / v
            walked = age if age < half else max(half, age - stop)
            x = int(v * walked) - bw
            if d < 0:
                x = w - x - bw
            if -bw < x < w:
                f[y : y + bh, max(x, 0) : max(x + bw, 0)] = 200
        yield f


def slope(xs: list[float], ys: list[float]) -> float:
    if len(xs) < 2:
        return float("nan")
    return float(np.polyfit(np.asarray(xs), np.asarray(ys), 1)[0])


def soak(what: str, scene: str, n: int, h: int, w: int, samples: int) -> None:
    every = max(n // samples, 1)
    xs: list[float] = []
    rss: list[float] = []
    blocks: list[float] = []
    handed = {"trajectories": 0, "events": 0, "pruned": 0}
    t0 = time.perf_counter()
    if what == "flux":
        obj = fluxpy.FluxTensor()

        def step(f):
            obj.push(f)
    else:
        obj = fluxpy.Tracker(keep_history=what != "live")

        def step(f):
            r = obj.update(f, None)
            if r is not None:
                handed["trajectories"] += len(r.ended.observations)
                handed["events"] += len(r.ended.events)
                handed["pruned"] += len(r.ended.pruned)

    rss_10k = None
    source = walkers if scene == "walkers" else frames
    for t, f in enumerate(source(n, h, w)):
        step(f)
        if t + 1 == 10_000:
            gc.collect()
            rss_10k = rss_bytes()
        if (t + 1) % every == 0:
            gc.collect()
            xs.append(t + 1)
            rss.append(rss_bytes())
            blocks.append(sys.getallocatedblocks())
            held = ""
            if what == "live":
                r = obj.retained()
                held = (
                    f"  held: {r['open_tracks']} open + {r['ended_tracks']} ended tracks, "
                    f"{r['observations']} obs, {r['events']} events, "
                    f"{r['graph_nodes']} nodes; out: {handed['trajectories']} trajectories"
                )
            print(
                f"  {what}: {t + 1:>9} frames  rss {rss[-1] / 2**20:8.1f} MiB  "
                f"blocks {blocks[-1]:>9}{held}",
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
    if rss_10k is not None and rss:
        print(
            f"{what}: resident memory {rss_10k / 2**20:.1f} MiB after 10^4 frames, "
            f"{rss[-1] / 2**20:.1f} MiB after {n}: growth {(rss[-1] - rss_10k) / 2**20:+.2f} MiB"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--size", default="64x48")
    ap.add_argument("--what", default="flux,tracker")
    ap.add_argument("--scene", default="square", choices=("square", "walkers"))
    ap.add_argument("--samples", type=int, default=20)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    if args.frames < 1 or w < 1 or h < 1:
        print("error: --frames and --size must be positive", file=sys.stderr)
        return 2
    for what in args.what.split(","):
        if what not in ("flux", "tracker", "live"):
            print(f"error: unknown --what {what!r}; use flux, tracker, live", file=sys.stderr)
            return 2
        soak(what, args.scene, args.frames, h, w, args.samples)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
