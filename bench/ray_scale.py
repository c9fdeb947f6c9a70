"""Throughput of fluxpy.ray.track_sequences on 1 and 2 workers against the plain CLI.

Generates --sequences scenes (the layout ``fluxtrack synth`` writes: ir/ and rgb/ PNGs) and
runs, alternating, --repeat times each:

* ``cli``: the ``fluxtrack track`` command on one sequence after another (one process at a
  time, --threads 0: all cores), the single-machine way;
* ``cli-1t``: the same with --threads 1 (what one Ray worker runs);
* ``ray-1``: track_sequences with one task at a time (one worker, 1 thread);
* ``ray-2``: track_sequences with two tasks at a time (two workers, 1 thread each).

One local Ray session serves both Ray runs (a custom resource "slot" limits the tasks at a
time), started once and warmed up; its start-up time is printed apart. Throughput is frames
over the wall time of the whole batch; the per-task overhead is the batch's wall time on one
worker minus the sum of the tasks' own ``fluxtrack track`` times, per sequence (scheduling,
argument and result transfer, staging and publishing). Ranges are min..max over the runs.
The machine may be shared: each run prints the load average after it (above the core
count, other processes took cores from the run); rerun when the ranges are wide.

    python bench/ray_scale.py [--sequences 8] [--frames 100] [--size 320x240] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from fluxpy import synth  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("crossing", "side_by_side", "shadows", "traffic", "camouflage", "noisy", "cold")


def write_sequence(folder: Path, name: str, n: int, size: tuple[int, int], seed: int) -> None:
    s = synth.scene(name, n_frames=n, size=size, seed=seed)
    for sub in ("ir", "rgb"):
        (folder / sub).mkdir(parents=True)
    for t in range(n):
        Image.fromarray(s.ir[t]).save(folder / "ir" / f"{t + 1:06d}.png", compress_level=1)
        Image.fromarray(s.rgb[t]).save(folder / "rgb" / f"{t + 1:06d}.png", compress_level=1)


def fluxtrack_binary() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for profile in ("release", "debug"):
        exe = target / profile / "fluxtrack"
        if exe.is_file():
            return exe
    found = shutil.which("fluxtrack")
    if not found:
        raise SystemExit("build the command first: cargo build --release -p fluxtrack")
    return Path(found)


def run_cli(exe: Path, seqs: list[Path], out: Path, threads: int) -> float:
    t0 = time.perf_counter()
    for s in seqs:
        subprocess.run(
            [
                str(exe),
                "track",
                "--ir",
                str(s / "ir"),
                "--rgb",
                str(s / "rgb"),
                "--out",
                str(out / s.name),
                "--threads",
                str(threads),
            ],
            check=True,
            capture_output=True,
        )
    return time.perf_counter() - t0


def run_ray(seqs: list[Path], out: Path, slots: int) -> tuple[float, float, float]:
    """(wall time of the batch, sum of the tasks' own fluxtrack track times, the tasks' CPU
    time over their wall time)."""
    from fluxpy.ray import track_sequences

    t0 = time.perf_counter()
    summaries = track_sequences(seqs, out, options={"resources": {"slot": 2 / slots}})
    wall = time.perf_counter() - t0
    bad = [s for s in summaries if not s.ok]
    if bad:
        raise SystemExit(f"{bad[0].name}: {bad[0].error}")
    busy = sum(s.cpu_seconds for s in summaries) / sum(s.task_seconds for s in summaries)
    return wall, sum(s.wall_seconds for s in summaries), busy


def run_streams(cams: dict[str, list], actors: dict | None, batch: int = 4) -> float:
    """Frames/s of the cameras through the StreamTracker ``actors`` (started and warmed up
    before: their start-up is not counted), or (None) through one local Tracker per camera,
    one camera after another."""
    import fluxpy
    from fluxpy.ray import track_streams

    frames = sum(len(v) for v in cams.values())
    t0 = time.perf_counter()
    if actors is None:
        for v in cams.values():
            t = fluxpy.Tracker(keep_history=False)
            for ir, rgb in v:
                t.update(ir, rgb)
            t.finish()
    else:
        res = track_streams(cams, actors=actors, batch=batch, keep_frames=False)
        bad = [r for r in res.values() if not r.ok]
        if bad:
            raise SystemExit(f"{bad[0].name}: {bad[0].error}")
    return frames / (time.perf_counter() - t0)


def span(v: list[float], fmt: str = "{:.1f}") -> str:
    return f"{fmt.format(min(v))}..{fmt.format(max(v))}" if len(v) > 1 else fmt.format(v[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=8)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--size", default="320x240", help="WxH")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--streams", type=int, default=2, help="cameras for the actor measurement (0: none)"
    )
    ap.add_argument("--batch", type=int, default=4, help="frames per actor call")
    ap.add_argument("--json", type=Path, help="also write the measurements here")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    exe = fluxtrack_binary()
    work = Path(tempfile.mkdtemp(prefix="ray_scale_"))
    try:
        seqs = []
        for k in range(args.sequences):
            folder = work / "in" / f"seq{k:02d}"
            write_sequence(folder, SCENES[k % len(SCENES)], args.frames, (h, w), seed=k)
            seqs.append(folder)
        frames = args.sequences * args.frames

        import ray

        t0 = time.perf_counter()
        ray.init(
            num_cpus=os.cpu_count(),
            resources={"slot": 2},
            include_dashboard=False,
            log_to_driver=False,
        )
        startup = time.perf_counter() - t0
        # Warm-up: workers started, fluxpy imported in each.
        run_ray(seqs[:2], work / "warm", 2)

        runs: dict[str, list[float]] = {"cli": [], "cli-1t": [], "ray-1": [], "ray-2": []}
        overhead: list[float] = []
        cpu_share: dict[str, list[float]] = {"ray-1": [], "ray-2": []}
        for r in range(args.repeat):
            for method in runs:
                out = work / f"out-{method}-{r}"
                if method == "cli":
                    wall = run_cli(exe, seqs, out, 0)
                elif method == "cli-1t":
                    wall = run_cli(exe, seqs, out, 1)
                else:
                    wall, inside, busy = run_ray(seqs, out, int(method[-1]))
                    cpu_share[method].append(busy)
                    if method == "ray-1":
                        overhead.append((wall - inside) / args.sequences)
                runs[method].append(frames / wall)
                shutil.rmtree(out)
                load = os.getloadavg()[0]
                print(
                    f"run {r + 1} {method:7s} {frames / wall:7.1f} frames/s "
                    f"(load average {load:.1f} after)",
                    flush=True,
                )
        streams: dict[str, list[float]] = {"local": [], "actors": []}
        if args.streams:
            from fluxpy.ray import StreamTracker
            from fluxpy.ray.streams import folder_frames

            cams = {s.name: list(folder_frames(s)) for s in seqs[: args.streams]}
            t0 = time.perf_counter()
            actors = {name: StreamTracker.remote() for name in cams}
            ray.get([a.latency.remote() for a in actors.values()])
            actor_startup = time.perf_counter() - t0
            run_streams(cams, actors)  # warm-up
            for r in range(args.repeat):
                streams["local"].append(run_streams(cams, None))
                streams["actors"].append(run_streams(cams, actors, args.batch))
                print(
                    f"run {r + 1} streams local {streams['local'][-1]:.1f}, actors "
                    f"{streams['actors'][-1]:.1f} frames/s",
                    flush=True,
                )
        ray.shutdown()

        ratio = [a / b for a, b in zip(runs["ray-2"], runs["ray-1"])]
        vs_cli = [a / b for a, b in zip(runs["ray-2"], runs["cli"])]
        print(
            f"\n{args.sequences} sequences of {args.frames} frames at {w}x{h}, "
            f"{os.cpu_count()} cores, {args.repeat} runs each (min..max)"
        )
        for method, v in runs.items():
            print(f"  {method:7s} {span(v)} frames/s")
        print(f"  ray-2 / ray-1: {span(ratio, '{:.2f}')}x (target >= 1.7)")
        print(f"  ray-2 / cli:   {span(vs_cli, '{:.2f}')}x")
        print(f"  overhead per sequence (1 worker): {span(overhead, '{:.3f}')} s (target < 0.5)")
        print(f"  local Ray start-up (once): {startup:.2f} s")
        print(
            "  CPU time of a task over its wall time (1: never waited): "
            f"1 worker {span(cpu_share['ray-1'], '{:.2f}')}, "
            f"2 workers {span(cpu_share['ray-2'], '{:.2f}')}"
        )
        if args.streams:
            print(
                f"  {args.streams} streams: local Trackers one after another "
                f"{span(streams['local'])} frames/s, {args.streams} StreamTracker actors "
                f"(batches of {args.batch}) "
                f"{span(streams['actors'])} frames/s (their start-up, once: "
                f"{actor_startup:.2f} s)"
            )
        if args.json:
            args.json.write_text(
                json.dumps(
                    {
                        "fps": runs,
                        "ratio_2_over_1": ratio,
                        "ray2_over_cli": vs_cli,
                        "overhead_s": overhead,
                        "startup_s": startup,
                        "cpu_share": cpu_share,
                        "streams_fps": streams,
                        "median_fps": {k: float(np.median(v)) for k, v in runs.items()},
                    },
                    indent=2,
                )
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
