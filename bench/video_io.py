"""What decoding video costs the CLI: `fluxtrack track` on H.264 files against PNG folders.

Generates a scene with ``fluxtrack synth`` (crossing, 320x240 by default), encodes its IR
and RGB frames as H.264 (crf 18, yuv420p) with the ffmpeg program, then runs

    fluxtrack track --ir ir/     --rgb rgb/     --out ...   (PNG folders)
    fluxtrack track --ir ir.mp4  --rgb rgb.mp4  --out ...   (video files, decoded by ffmpeg)

and the PNG folders of the videos' decoded frames (the pixels the video run sees: the coding
changes them, and with them the work of the contours), alternately, --repeat times each,
and prints every wall time, the ratios video / PNG and video / decoded PNG of each round,
and their range and median; also the CPU time of each run (user + system, of fluxtrack and
the ffmpeg processes it starts), which a busy machine disturbs less. The issue's target:
decoding adds under 10 % to the wall time at 320x240 (a ratio below 1.10); video / decoded
PNG is the cost of decoding alone. The machine is shared and noisy: read the range.

    python bench/video_io.py [--fluxtrack target/release/fluxtrack] [--frames 200]
        [--size 320x240] [--repeat 5] [--threads 0]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET = 1.10


def encode(frames: Path, video: Path) -> None:
    subprocess.run(
        [
            "ffmpeg",
            "-hide_banner",
            "-v",
            "error",
            "-y",
            "-framerate",
            "30",
            "-i",
            str(frames / "%06d.png"),
            "-c:v",
            "libx264",
            "-crf",
            "18",
            "-pix_fmt",
            "yuv420p",
            str(video),
        ],
        check=True,
    )


def decode(video: Path, frames: Path, pix_fmt: str) -> None:
    """The video's frames as PNGs, converted as `fluxtrack track` converts them."""
    frames.mkdir()
    subprocess.run(
        [
            "ffmpeg",
            "-hide_banner",
            "-v",
            "error",
            "-i",
            str(video),
            "-pix_fmt",
            pix_fmt,
            "-start_number",
            "1",
            str(frames / "%06d.png"),
        ],
        check=True,
    )


def cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one run (the CPU of its children, ffmpeg, included)."""
    c0, t0 = cpu(), time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0, cpu() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fluxtrack", default="target/release/fluxtrack")
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--scene", default="crossing")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args()
    if shutil.which("ffmpeg") is None:
        print("ffmpeg is not on PATH (apt-get install ffmpeg)", file=sys.stderr)
        return 2
    exe = str(Path(args.fluxtrack).resolve())
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        scene = d / "scene"
        subprocess.run(
            [
                exe,
                "synth",
                args.scene,
                "--out",
                str(scene),
                "--frames",
                str(args.frames),
                "--size",
                args.size,
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        encode(scene / "ir", d / "ir.mp4")
        encode(scene / "rgb", d / "rgb.mp4")
        decode(d / "ir.mp4", d / "decoded_ir", "gray")
        decode(d / "rgb.mp4", d / "decoded_rgb", "rgb24")
        common = ["--threads", str(args.threads)]

        def track(ir: Path, rgb: Path, out: str) -> list[str]:
            return [
                exe,
                "track",
                "--ir",
                str(ir),
                "--rgb",
                str(rgb),
                "--out",
                str(d / out),
                *common,
            ]

        runs = {
            "PNG": track(scene / "ir", scene / "rgb", "png"),
            "decoded PNG": track(d / "decoded_ir", d / "decoded_rgb", "decoded"),
            "video": track(d / "ir.mp4", d / "rgb.mp4", "video"),
        }
        for cmd in runs.values():
            run(cmd)  # warm the page cache and the binary
        names = list(runs)
        ratios: dict[str, list[tuple[float, float]]] = {"PNG": [], "decoded PNG": []}
        for k in range(args.repeat):
            # Rotating the order, so that drift favours none of them.
            order = names[k % 3 :] + names[: k % 3]
            t = {name: run(runs[name]) for name in order}
            v = t["video"]
            for anchor in ratios:
                ratios[anchor].append((v[0] / t[anchor][0], v[1] / t[anchor][1]))
            print(
                f"run {k + 1}: "
                + ", ".join(f"{n} {t[n][0]:.3f} s ({t[n][1]:.2f} s CPU)" for n in names)
                + "; video / PNG "
                + f"{ratios['PNG'][-1][0]:.3f}, video / decoded PNG "
                + f"{ratios['decoded PNG'][-1][0]:.3f} (wall)"
            )
    for anchor, rs in ratios.items():
        for i, what in enumerate(("wall", "CPU")):
            r = [x[i] for x in rs]
            print(
                f"{args.frames} frames of {args.size}: video / {anchor} {what} time "
                f"{min(r):.3f}..{max(r):.3f} (median {statistics.median(r):.3f}); "
                f"target < {TARGET:.2f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
