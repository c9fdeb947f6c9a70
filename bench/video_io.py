"""What decoding video costs the CLI: `fluxtrack track` on H.264 files against PNG folders.

Generates a scene with ``fluxtrack synth`` (crossing, 320x240 by default), encodes its IR
and RGB frames as H.264 (crf 18, yuv420p) with the ffmpeg program, then runs

    fluxtrack track --ir ir/     --rgb rgb/     --out ...   (PNG folders)
    fluxtrack track --ir ir.mp4  --rgb rgb.mp4  --out ...   (video files, decoded by ffmpeg)

alternately, --repeat times each, and prints every wall time, the ratio video / PNG of
each pair, and their range and median; also the CPU time of each run (user + system, of
fluxtrack and the ffmpeg processes it starts), which a busy machine disturbs less. The
issue's target: decoding adds under 10 % to the wall time at 320x240 (a ratio below 1.10).
The machine is shared and noisy: read the range.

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
        ["ffmpeg", "-hide_banner", "-v", "error", "-y", "-framerate", "30", "-i",
         str(frames / "%06d.png"), "-c:v", "libx264", "-crf", "18", "-pix_fmt", "yuv420p",
         str(video)],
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
            [exe, "synth", args.scene, "--out", str(scene), "--frames", str(args.frames),
             "--size", args.size],
            check=True, stdout=subprocess.DEVNULL,
        )
        encode(scene / "ir", d / "ir.mp4")
        encode(scene / "rgb", d / "rgb.mp4")
        common = ["--threads", str(args.threads)]
        png = [exe, "track", "--ir", str(scene / "ir"), "--rgb", str(scene / "rgb"),
               "--out", str(d / "png"), *common]
        video = [exe, "track", "--ir", str(d / "ir.mp4"), "--rgb", str(d / "rgb.mp4"),
                 "--out", str(d / "video"), *common]
        run(png)  # warm the page cache and the binary
        run(video)
        ratios, cpu_ratios = [], []
        for k in range(args.repeat):
            # Alternating, PNG first then video first, so that drift favours neither.
            if k % 2 == 0:
                a = run(png)
                b = run(video)
            else:
                b = run(video)
                a = run(png)
            ratios.append(b[0] / a[0])
            cpu_ratios.append(b[1] / a[1])
            print(
                f"run {k + 1}: PNG {a[0]:.3f} s ({a[1]:.2f} s CPU), video {b[0]:.3f} s "
                f"({b[1]:.2f} s CPU); ratio {ratios[-1]:.3f} wall, {cpu_ratios[-1]:.3f} CPU"
            )
    for what, r in (("wall", ratios), ("CPU", cpu_ratios)):
        print(
            f"{args.frames} frames of {args.size}: video / PNG {what} time "
            f"{min(r):.3f}..{max(r):.3f} (median {statistics.median(r):.3f}); "
            f"target < {TARGET:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
