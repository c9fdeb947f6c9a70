"""The main job on a built-in synthetic scene: ``python -m fluxpy demo``.

Generates a registered IR + RGB scene with ground truth (:mod:`fluxpy.synth`), runs the whole
pipeline (:class:`fluxpy.Tracker`: flux tensor motion detection on IR, fused-edge active
contours and shape split, correspondence-graph tracking with Kalman + watershed group
resolution; paper defaults), scores the motion masks FGM and the object masks FGR against the
ground truth the way CDnet does and the tracks the MOTChallenge way, runs the MOG2 baselines
(MOG2 on RGB and IR; MOG2 + connected components + an IoU tracker) in the same harness when
OpenCV is installed, and writes a report: a contact sheet, track overlays (Fig. 11), the
tracks as MOTChallenge text and a short HTML page. Prints where the report is.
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
from .tracking import FrameResult, TrackingResult, track_video
from .viz import _grey_to_rgb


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


@dataclass(frozen=True)
class TrackingRun:
    """The Tracker's output on the scene and the tracking scores, with the baseline's."""

    frames: list[FrameResult]
    result: TrackingResult
    fps: float
    scores: dict
    baseline: dict | None
    baseline_fps: float | None


def run_tracker(scene: synth.SynthScene) -> TrackingRun:
    """The whole pipeline on IR + RGB, and MOG2 + CC + IoU tracker when OpenCV is there."""
    from .eval import mot

    start = time.perf_counter()
    frames, result = track_video(scene.ir, scene.rgb)
    fps = len(scene.ir) / (time.perf_counter() - start)
    gt = scene.to_mot()
    scores = baseline = baseline_fps = None
    try:
        scores = mot.score_mot(result.mot_rows(), gt)
        from .eval import baselines

        start = time.perf_counter()
        rows = baselines.iou_tracker(
            baselines.connected_components_boxes(baselines.mog2_masks(scene.rgb))
        )
        baseline_fps = len(scene.ir) / (time.perf_counter() - start)
        baseline = mot.score_mot(rows, gt)
    except ImportError as e:  # motmetrics, OpenCV, SciPy: anchors, not dependencies
        print(f"note: tracking scores or baseline skipped ({e})", file=sys.stderr)
    return TrackingRun(frames, result, fps, scores or {}, baseline, baseline_fps)


def run_methods(scene: synth.SynthScene, tracking: TrackingRun | None = None) -> list[MethodResult]:
    """Flux tensor on IR, the refined masks FGR (when `tracking` is given), and MOG2 on RGB
    and IR when OpenCV is available."""
    start = time.perf_counter()
    _, fgm = flux_video(scene.ir)
    fps = len(scene.ir) / (time.perf_counter() - start)
    results = [MethodResult("flux tensor on IR", fgm, score_masks(fgm, scene.cdnet), fps)]
    if tracking is not None:
        fgr = np.stack([f.regions > 0 for f in tracking.frames])
        results.append(
            MethodResult("FGR (whole pipeline)", fgr, score_masks(fgr, scene.cdnet), tracking.fps)
        )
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


def _overlays(out: Path, scene: synth.SynthScene, tracking: TrackingRun) -> list[str]:
    """Writes overlays/NNNNNN.png for every frame; returns the names of a few for the page."""
    from PIL import Image

    from .viz import track_overlay

    (out / "overlays").mkdir(parents=True, exist_ok=True)
    trails: dict[int, list[tuple[float, float]]] = {}
    for f in tracking.frames:
        for o in f.objects:
            trails.setdefault(o.id, []).append(o.centroid)
            del trails[o.id][:-40]
        img = track_overlay(scene.rgb[f.index], f.labels, f.objects, trails)
        Image.fromarray(img).save(out / "overlays" / f"{f.index + 1:06d}.png")
    t = len(tracking.frames)
    picks = np.linspace(min(8, t - 1), t - 1, num=min(4, t)).astype(int)
    return [f"overlays/{i + 1:06d}.png" for i in picks]


def _tracking_html(tracking: TrackingRun) -> str:
    def cells(s: dict) -> str:
        keys = ("mota", "idf1", "num_switches", "num_false_positives", "num_misses")
        return "".join(
            f"<td>{s[k]:.3f}</td>" if isinstance(s[k], float) else f"<td>{s[k]}</td>" for k in keys
        )

    rows = []
    if tracking.scores:
        rows.append(
            f"<tr><td>fluxpy Tracker (IR + RGB)</td>{cells(tracking.scores)}"
            f"<td>{tracking.fps:.0f}</td></tr>"
        )
    if tracking.baseline is not None:
        rows.append(
            f"<tr><td>MOG2 (RGB) + connected components + IoU tracker</td>"
            f"{cells(tracking.baseline)}<td>{tracking.baseline_fps:.0f}</td></tr>"
        )
    events = ", ".join(
        f"{k} of {'+'.join(map(str, ids))} at frame {f + 1}" for f, k, ids in tracking.result.events
    )
    return f"""<h2>Tracking</h2>
<p>{len(tracking.result.observations)} objects kept, {len(tracking.result.pruned)} short
tracks dropped by the segment filter. Events: {html.escape(events) or "none"}.
Tracks: <a href="tracks.txt">tracks.txt</a> (MOTChallenge), scored against the ground truth
(a match needs IoU &ge; 0.5).</p>
<table><tr><th>method</th><th>MOTA</th><th>IDF1</th><th>ID switches</th><th>FP</th>
<th>FN</th><th>fps</th></tr>
{"".join(rows)}
</table>
"""


def write_report(
    out: Path,
    scene_name: str,
    scene: synth.SynthScene,
    trace: np.ndarray,
    results: list[MethodResult],
    tracking: TrackingRun | None = None,
) -> Path:
    """Writes ir/, rgb/, motion/, gt_masks/, contact_sheet.png, report.html and, with
    `tracking`, masks/ (FGR), overlays/ and tracks.txt into `out`."""
    from PIL import Image

    track_part = ""
    if tracking is not None:
        (out / "masks").mkdir(parents=True, exist_ok=True)
        for f in tracking.frames:
            Image.fromarray((f.regions > 0).astype(np.uint8) * 255).save(
                out / "masks" / f"{f.index + 1:06d}.png"
            )
        tracking.result.to_mot(out / "tracks.txt")
        shots = _overlays(out, scene, tracking)
        track_part = _tracking_html(tracking) + "".join(
            f'<img src="{name}" style="width:49%">' for name in shots
        )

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
filling and removal of regions under 20 pixels. FGR: the motion blobs refined by geodesic
active contours on the fused IR + RGB edge map and split by shape (Sections III-V). MOG2:
OpenCV with the paper's MoG settings as far as MOG2 allows, followed by the same
post-processing.</p>
{track_part}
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
        tracking = run_tracker(scene)
        results = run_methods(scene, tracking)
        report = write_report(args.out, args.scene, scene, trace, results, tracking)
    except (FluxError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for r in results:
        print(
            f"{r.name:>20}: F-measure {r.scores.f_measure:.3f} (recall {r.scores.recall:.3f}, "
            f"precision {r.scores.precision:.3f})"
        )
    if tracking.scores:
        s = tracking.scores
        print(
            f"{'tracking':>20}: MOTA {s['mota']:.3f}, IDF1 {s['idf1']:.3f}, "
            f"{s['num_switches']} id switches, {len(tracking.result.observations)} objects"
        )
    print(f"report: {report.resolve()}")
    return 0
