"""The main job on a built-in synthetic scene: ``python -m fluxpy demo``.

Generates a registered IR + RGB scene with ground truth (:mod:`fluxpy.synth`), runs the
pipeline as far as it exists (the flux tensor motion detector on IR, paper defaults), scores
the motion masks against the ground truth the way CDnet does, runs the MOG2 baselines on RGB
and on IR in the same harness when OpenCV is installed, and writes a report: a PNG contact
sheet and a short HTML page. Prints where the report is.
"""

from __future__ import annotations

import argparse
import html
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import flux_video, synth
from ._errors import FluxError
from .eval import cdnet


@dataclass(frozen=True)
class MethodResult:
    """Masks of one method and their scores against the ground truth."""

    name: str
    masks: np.ndarray
    scores: cdnet.MaskScores
    fps: float


def score_masks(masks: np.ndarray, gt: np.ndarray) -> cdnet.MaskScores:
    """CDnet scores of (T, H, W) bool masks against (T, H, W) CDnet-coded ground truth."""
    total = cdnet.MaskScores()
    for m, g in zip(masks, gt):
        total = total + cdnet.score_frame(m, g)
    return total


def run_methods(scene: synth.SynthScene) -> list[MethodResult]:
    """Flux tensor on IR, and MOG2 on RGB and IR when OpenCV is available."""
    start = time.perf_counter()
    _, fgm = flux_video(scene.ir)
    fps = len(scene.ir) / (time.perf_counter() - start)
    results = [MethodResult("flux tensor on IR", fgm, score_masks(fgm, scene.cdnet), fps)]
    try:
        from .eval import baselines

        for name, frames in (("MOG2 on RGB", scene.rgb), ("MOG2 on IR", scene.ir)):
            start = time.perf_counter()
            masks = baselines.mog2_masks(frames)
            fps = len(frames) / (time.perf_counter() - start)
            results.append(MethodResult(name, masks, score_masks(masks, scene.cdnet), fps))
    except ImportError as e:  # OpenCV is an anchor for comparisons, not a dependency
        print(f"note: MOG2 baselines skipped ({e})", file=sys.stderr)
    return results


def _grey_to_rgb(a: np.ndarray) -> np.ndarray:
    return np.repeat(a[..., None], 3, axis=2)


def contact_sheet(
    scene: synth.SynthScene, trace: np.ndarray, results: list[MethodResult], n_rows: int = 6
) -> np.ndarray:
    """(rows * H, cols * W, 3) uint8: per sampled frame IR, RGB, trace, each mask, GT."""
    t = len(scene.ir)
    picks = np.linspace(min(8, t - 1), t - 1, num=min(n_rows, t)).astype(int)
    # log scale of the trace, normalised over the whole sequence
    scale = np.log1p(max(float(trace.max()), 1e-6))
    rows = []
    for i in picks:
        tiles = [
            _grey_to_rgb(scene.ir[i]),
            scene.rgb[i],
            _grey_to_rgb((255 * np.log1p(np.maximum(trace[i], 0)) / scale).astype(np.uint8)),
        ]
        tiles += [_grey_to_rgb(r.masks[i].astype(np.uint8) * 255) for r in results]
        gt = scene.cdnet[i]
        tiles.append(_grey_to_rgb(gt))
        row = np.concatenate(
            [np.pad(x, ((2, 2), (2, 2), (0, 0)), constant_values=90) for x in tiles], axis=1
        )
        rows.append(row)
    return np.concatenate(rows, axis=0)


def write_report(
    out: Path,
    scene_name: str,
    scene: synth.SynthScene,
    trace: np.ndarray,
    results: list[MethodResult],
) -> Path:
    """Writes ir/, rgb/, motion/, contact_sheet.png and report.html into `out`."""
    from PIL import Image

    for sub, frames in (
        ("ir", scene.ir),
        ("rgb", scene.rgb),
        ("motion", results[0].masks.astype(np.uint8) * 255),
        ("gt_masks", scene.cdnet),
    ):
        (out / sub).mkdir(parents=True, exist_ok=True)
        for i, f in enumerate(frames):
            Image.fromarray(f).save(out / sub / f"{i + 1:06d}.png")
    Image.fromarray(contact_sheet(scene, trace, results)).save(out / "contact_sheet.png")
    cols = ["IR", "RGB", "trace(J_F), log scale"] + [r.name for r in results] + ["ground truth"]
    rows = "\n".join(
        f"<tr><td>{html.escape(r.name)}</td><td>{r.scores.recall:.3f}</td>"
        f"<td>{r.scores.precision:.3f}</td><td>{r.scores.f_measure:.3f}</td>"
        f"<td>{r.scores.pwc:.2f}</td><td>{r.fps:.0f}</td></tr>"
        for r in results
    )
    t, h, w = scene.ir.shape
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>fluxtrack demo: {html.escape(scene_name)}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #aaa;padding:4px 10px}}</style>
</head><body>
<h1>fluxtrack demo: scene "{html.escape(scene_name)}"</h1>
<p>{t} frames of {w}x{h}, registered IR + RGB, generated with ground truth.
Motion masks scored against the ground truth with the CDnet rules (boundary band 170
ignored, cast shadows 50 counted as background), over all frames.</p>
<table><tr><th>method</th><th>Recall</th><th>Precision</th><th>F-measure</th><th>PWC</th>
<th>fps</th></tr>
{rows}
</table>
<p>Flux tensor: paper defaults (n_ds=5, n_dt=5, W=9, n_at=7, T=4), FGM after closing, hole
filling and removal of regions under 20 pixels. MOG2: OpenCV with the paper's MoG settings
as far as MOG2 allows, followed by the same post-processing. The motion mask FGM is the
coarse stage: the segmentation stage will tighten it.</p>
<p>Columns of the contact sheet: {html.escape(", ".join(cols))}.</p>
<img src="contact_sheet.png" style="max-width:100%">
</body></html>
"""
    report = out / "report.html"
    report.write_text(page)
    return report


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m fluxpy demo``."""
    parser = argparse.ArgumentParser(
        prog="python -m fluxpy demo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scene", default="crossing", help=f"one of {', '.join(synth.SCENES)}")
    parser.add_argument("--out", type=Path, default=Path("fluxpy_demo"))
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--size", default="320x240", help="WxH")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        print(f"error: --size must be WxH, got {args.size!r}", file=sys.stderr)
        return 1
    try:
        scene = synth.scene(args.scene, n_frames=args.frames, size=(h, w), seed=args.seed)
        trace, _ = flux_video(scene.ir)
        results = run_methods(scene)
        report = write_report(args.out, args.scene, scene, trace, results)
    except (FluxError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for r in results:
        print(
            f"{r.name:>20}: F-measure {r.scores.f_measure:.3f} (recall {r.scores.recall:.3f}, "
            f"precision {r.scores.precision:.3f})"
        )
    print(f"report: {report.resolve()}")
    return 0
