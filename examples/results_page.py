"""Writes docs/results.md: the output of every results script, run now, on this machine.

Runs each script below in a fresh process, in order, and writes its printed tables under a
heading that names the command, with the commit, the date and the machine on top. The page
is never edited by hand: rerun this script to refresh it (about 15 minutes on 2 cores; add
--bench for the speed benchmarks, about 10 more).

    python examples/results_page.py [--out docs/results.md] [--bench]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCORES = [
    ("The paper's motion claim (Fig. 6): F-measure of motion masks", ["examples/motion_claim.py"]),
    (
        "Segmentation: FGR against FGM, fusion and colour-edge ablations",
        ["examples/segment_claims.py"],
    ),
    ("Tracking on the generated scenes (MOTChallenge scores)", ["examples/track_claims.py"]),
    ("One set of defaults from 160x120 to 1920x1080 (object scale)", ["examples/scale_claims.py"]),
    ("Real recordings (../shared/data)", ["examples/real_data.py"]),
    ("H.264 videos against the exact frames", ["examples/video_claims.py"]),
    (
        "H.264 at a recorder's compression (crf 23)",
        ["examples/video_claims.py", "--crf", "23", "--seeds", "0"],
    ),
    (
        "H.264 with a keyframe every second (crf 23, a recorder's group of pictures)",
        ["examples/video_claims.py", "--crf", "23", "--gop", "30", "--seeds", "0"],
    ),
]
BENCHES = [
    ("Detector speed against MOG2 and the NumPy reference", ["bench/motion.py"]),
    ("Pipeline speed against MOG2 + IoU tracker", ["bench/pipeline.py"]),
    ("Segmentation speed against SimpleITK and scikit-image", ["bench/segment.py"]),
]


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_section(title: str, argv: list[str]) -> str:
    cmd = [sys.executable, *argv]
    print(f"results_page: {' '.join(argv)} ...", file=sys.stderr, flush=True)
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    shown = "python " + " ".join(argv)
    if proc.returncode != 0:
        raise SystemExit(
            f"error: `{shown}` failed with exit code {proc.returncode}:\n{proc.stderr[-2000:]}"
        )
    return f"## {title}\n\n`{shown}`\n\n```\n{proc.stdout.rstrip()}\n```\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    ap.add_argument("--bench", action="store_true", help="also run the speed benchmarks")
    args = ap.parse_args()
    sections = SCORES + (BENCHES if args.bench else [])
    body = [run_section(title, argv) for title, argv in sections]
    head = (
        "# Results\n\n"
        "Written by `python examples/results_page.py"
        + (" --bench" if args.bench else "")
        + "`; do not edit by hand, rerun it. "
        f"Commit {git_commit()}, {datetime.date.today().isoformat()}, "
        f"{os.cpu_count()} cores ({cpu_model()}). Each section is the output of the named "
        "script; the scripts' docstrings say what they run and how they score.\n"
    )
    tmp = args.out.with_suffix(".md.partial")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    tmp.write_text(head + "\n" + "\n".join(body))
    os.replace(tmp, args.out)
    print(f"results_page: wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
