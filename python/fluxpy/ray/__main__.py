"""``python -m fluxpy.ray track SEQ... --out OUT``: sequences tracked on Ray, one task each.

Each SEQ is a folder holding ``ir/`` and optionally ``rgb/`` (the layout ``fluxtrack synth``
writes), an IR folder alone, or a video file; its results go to ``OUT/<SEQ's name>/``,
exactly as ``fluxtrack track`` writes them. Arguments after ``--`` go to every
``fluxtrack track`` run as they are (``-- --overlays --preset paper``). Prints one progress
bar over all sequences (tqdm's when installed, plain lines otherwise) on stderr and a table
on stdout; exits with 1 when a sequence failed, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from .._errors import FluxError
from .archive import SequenceSummary, track_sequences

USAGE_EXAMPLES = """examples:
  python -m fluxpy.ray track archive/cam1_0800 archive/cam2_0800 --out results
  python -m fluxpy.ray track archive/* --out results --address auto -- --overlays
"""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m fluxpy.ray",
        description="Tracks recorded sequences on Ray, one task per sequence.",
        epilog=USAGE_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser(
        "track",
        help="fluxtrack track on each sequence, as Ray tasks",
        description="Runs fluxtrack track on each SEQ as a Ray task; results in OUT/<name>/. "
        "Arguments after -- go to every fluxtrack track run.",
    )
    t.add_argument("sequences", nargs="+", metavar="SEQ", help="sequence folder or video")
    t.add_argument("--out", "-o", required=True, metavar="OUT", help="output folder")
    t.add_argument(
        "--address",
        metavar="auto|HOST:PORT",
        help="Ray cluster to run on (default: start a local Ray on this machine)",
    )
    t.add_argument("--config", metavar="F.toml", help="settings for every sequence")
    t.add_argument(
        "--num-cpus", type=float, default=1, metavar="N", help="CPUs per task (default 1)"
    )
    t.add_argument(
        "--max-retries",
        type=int,
        default=3,
        metavar="N",
        help="retries of a task whose worker died (default 3)",
    )
    return p


class _Progress:
    """One bar over all sequences: tqdm's when it is installed, plain lines otherwise."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.frames = 0
        self.start = time.perf_counter()
        try:
            from tqdm import tqdm
        except ImportError:
            self.bar: Any = None
            print(f"tracking {total} sequences on Ray ...", file=sys.stderr, flush=True)
        else:
            self.bar = tqdm(total=total, unit="seq", desc="track", file=sys.stderr)

    def __call__(self, s: SequenceSummary, done: int, total: int) -> None:
        self.frames += s.frames
        rate = self.frames / max(time.perf_counter() - self.start, 1e-9)
        status = "ok" if s.ok else f"error: {s.error}"
        if self.bar is not None:
            self.bar.set_postfix_str(f"{rate:.0f} frames/s")
            self.bar.update(1)
            if not s.ok:
                self.bar.write(f"{s.name}: {status}", file=sys.stderr)
        else:
            width = len(str(total))
            print(
                f"[{done:>{width}}/{total}] {s.name}: {s.frames} frames, {status} "
                f"({rate:.0f} frames/s over all)",
                file=sys.stderr,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def table(summaries: Sequence[SequenceSummary]) -> str:
    """The final table: one row per sequence and a total."""
    head = ("sequence", "frames", "fps", "objects", "events", "status")
    rows = []
    for s in summaries:
        rows.append(
            (
                s.name,
                str(s.frames),
                f"{s.fps:.1f}" if s.ok else "-",
                str(s.objects) if s.ok else "-",
                str(sum(s.events.values())) if s.ok else "-",
                "ok" if s.ok else f"error: {s.error}",
            )
        )
    ok = [s for s in summaries if s.ok]
    rows.append(
        (
            "total",
            str(sum(s.frames for s in summaries)),
            "",
            str(sum(s.objects for s in ok)),
            str(sum(sum(s.events.values()) for s in ok)),
            f"{len(ok)}/{len(summaries)} ok",
        )
    )
    widths = [max(len(r[k]) for r in [head, *rows]) for k in range(len(head) - 1)]

    def line(r: Sequence[str]) -> str:
        cells = [r[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(r[1:-1], widths[1:])]
        return "  ".join([*cells, r[-1]])

    return "\n".join([line(head), *(line(r) for r in rows)])


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    passed: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, passed = argv[:cut], argv[cut + 1 :]
    args = _parser().parse_args(argv)
    progress = _Progress(len(args.sequences))
    start = time.perf_counter()
    try:
        summaries = track_sequences(
            args.sequences,
            args.out,
            address=args.address,
            config=args.config,
            args=passed,
            num_cpus=args.num_cpus,
            max_retries=args.max_retries,
            progress=progress,
        )
    except FluxError as e:
        progress.close()
        print(f"error: {e}", file=sys.stderr)
        return 2
    progress.close()
    wall = time.perf_counter() - start
    print(table(summaries))
    frames = sum(s.frames for s in summaries)
    print(f"{frames} frames in {wall:.2f} s: {frames / max(wall, 1e-9):.1f} frames/s over all")
    return 0 if all(s.ok for s in summaries) else 1


if __name__ == "__main__":
    sys.exit(main())
