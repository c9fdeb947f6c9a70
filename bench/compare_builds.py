"""Old build against new build: runs a benchmark script under two Python environments in
alternation and prints each run's headline ratios side by side.

Each environment has its own fluxpy installed (e.g. a virtualenv with the previous
commit's wheel). The runs alternate old, new, old, new, ... so a slow spell of the machine
hits both alike; the numbers compared are the ratios each script measures against its
anchors in the same run (x MOG2, x baseline, x SimpleITK), which drift less than fps.

    python bench/compare_builds.py --old /path/old/bin/python --new /path/new/bin/python \
        [--bench motion|pipeline|segment] [--runs 3] [-- extra args for the bench script]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def headline(bench: str, data) -> dict[str, float]:
    """The ratios a benchmark's JSON reports, by a readable key."""
    if bench == "motion":
        return {f"{r['size']} x MOG2": r["ratio_vs_mog2"] for r in data}
    if bench == "pipeline":
        return {
            f"{r['scene']} {r['size'][0]}x{r['size'][1]} x baseline": r["ratio_to_baseline"]
            for r in data
            if "scene" in r
        }
    if bench == "segment":
        out = {f"x {t['anchor']}": t["ratio"] for t in data["targets_vs_sitk"]}
        out["ms per 320x240"] = data["fluxpy_ms_per_320x240"]
        return out
    raise ValueError(f"unknown benchmark {bench!r}")


def run_once(python: str, bench: str, extra: list[str]) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        cmd = [python, str(HERE / f"{bench}.py"), "--json", str(out), *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"error: {' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
        return headline(bench, json.loads(out.read_text()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="Python with the old fluxpy")
    ap.add_argument("--new", required=True, help="Python with the new fluxpy")
    ap.add_argument("--bench", default="pipeline", choices=["motion", "pipeline", "segment"])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("extra", nargs="*", help="arguments passed to the benchmark (after --)")
    args = ap.parse_args()
    results: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
    for i in range(args.runs):
        for which, python in (("old", args.old), ("new", args.new)):
            print(f"run {i + 1}/{args.runs}: {which} ...", file=sys.stderr, flush=True)
            results[which].append(run_once(python, args.bench, args.extra))
    keys = list(results["new"][0])
    print(f"bench/{args.bench}.py, {args.runs} alternating runs per build")
    print(f"{'metric':>36} {'old (min-max)':>16} {'new (min-max)':>16}  per run old/new")
    for k in keys:
        old = [r[k] for r in results["old"]]
        new = [r[k] for r in results["new"]]
        pairs = " ".join(f"{o:.2f}/{n:.2f}" for o, n in zip(old, new))
        print(
            f"{k:>36} {min(old):>7.2f}-{max(old):<8.2f} {min(new):>7.2f}-{max(new):<8.2f}  {pairs}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
