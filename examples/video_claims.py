"""Tracking from H.264 videos against the same scenes' exact frames (issue #20's target).

Renders each generated scene, encodes its IR and RGB frames with the ffmpeg program as
H.264 (libx264, crf 18 or --crf, yuv420p: what a camera or a recorder delivers), then runs fluxpy's
Tracker with its defaults on the exact frames and on the videos (decoded by PyAV, as
``fluxpy.track_video(path)`` does) and prints MOTA and IDF1 of both, and the difference.
The target: MOTA within 0.01 of the exact frames' run (at crf 18). At crf 23 and above
the codec also removes the sensor's noise, freezing most of the frame. ``--gop N`` starts
a group of pictures every N frames (x264 ``-g``; its default is 250, beyond these
sequences), as a recorder does every second or two.

    python examples/video_claims.py [--scenes crossing,...] [--size 320x240] [--seeds 0,1]
                                    [--crf 18] [--gop 30]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import fluxpy
from fluxpy import synth
from fluxpy.eval import mot

TARGET = 0.01


def h264(crf: int = 18, gop: int | None = None) -> list[str]:
    """libx264 at constant quality `crf`, 4:2:0, a keyframe every `gop` frames if given."""
    keyframes = ["-g", str(gop)] if gop else []
    return ["-c:v", "libx264", "-crf", str(crf), *keyframes, "-pix_fmt", "yuv420p"]


def encode(
    frames: np.ndarray, path: Path, pix_fmt: str, crf: int = 18, gop: int | None = None
) -> None:
    """Pipes raw frames into the ffmpeg program (30 fps)."""
    h, w = frames.shape[1:3]
    cmd = ["ffmpeg", "-hide_banner", "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", pix_fmt]
    cmd += ["-s", f"{w}x{h}", "-framerate", "30", "-i", "-", *h264(crf, gop), str(path)]
    subprocess.run(cmd, input=np.ascontiguousarray(frames).tobytes(), check=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(synth.SCENES))
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--crf", type=int, default=18)
    ap.add_argument("--gop", type=int, default=None, help="frames per group of pictures")
    args = ap.parse_args()
    if shutil.which("ffmpeg") is None:
        print("video_claims: ffmpeg is not on PATH (apt-get install ffmpeg)", file=sys.stderr)
        return 2
    try:
        import av  # noqa: F401
    except ImportError:
        print("video_claims: PyAV is not installed (pip install fluxpy[video])", file=sys.stderr)
        return 2
    w, h = (int(v) for v in args.size.split("x"))
    seeds = [int(s) for s in args.seeds.split(",")]
    if args.gop is not None and args.gop < 1:
        print("video_claims: --gop must be at least 1", file=sys.stderr)
        return 2
    keyframes = f", a keyframe every {args.gop} frames" if args.gop else ""
    print(
        f"H.264 (crf {args.crf}{keyframes}, yuv420p) against the exact frames, {args.size}, "
        f"{args.frames} frames, Tracker defaults; target |MOTA difference| <= {TARGET} "
        "(at crf 18)"
    )
    print(
        f"  {'scene':13s} {'seed':>4s} {'MOTA frames':>11s} {'MOTA video':>10s} {'diff':>7s} "
        f"{'IDF1 frames':>11s} {'IDF1 video':>10s}  within"
    )
    diffs = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenes.split(","):
            for seed in seeds:
                s = synth.scene(name, n_frames=args.frames, size=(h, w), seed=seed)
                ir, rgb = Path(tmp) / "ir.mp4", Path(tmp) / "rgb.mp4"
                encode(s.ir, ir, "gray", args.crf, args.gop)
                encode(s.rgb, rgb, "rgb24", args.crf, args.gop)
                gt = s.to_mot()
                _, exact = fluxpy.track_video(s.ir, s.rgb)
                _, coded = fluxpy.track_video(ir, rgb)
                a = mot.score_mot(exact.mot_rows(), gt)
                b = mot.score_mot(coded.mot_rows(), gt)
                d = b["mota"] - a["mota"]
                diffs.append(d)
                ok = "yes" if abs(d) <= TARGET else "no"
                print(
                    f"  {name:13s} {seed:4d} {a['mota']:11.3f} {b['mota']:10.3f} {d:+7.3f} "
                    f"{a['idf1']:11.3f} {b['idf1']:10.3f}  {ok}",
                    flush=True,
                )
    within = sum(abs(d) <= TARGET for d in diffs)
    print(
        f"  {within} of {len(diffs)} runs within {TARGET}; MOTA difference mean "
        f"{statistics.mean(diffs):+.3f}, worst {min(diffs):+.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
