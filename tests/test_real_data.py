"""The detector on the shared real recordings (skipped where ../shared/data is absent)."""

from __future__ import annotations

import ast
import csv
from pathlib import Path

import numpy as np
from PIL import Image

import fluxpy
from fluxpy.eval import cdnet


def grey(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("L"))


def test_otcbvs_ir_person_is_found_in_every_frame(shared_data: Path) -> None:
    folder = shared_data / "otcbvs03_person1"
    with open(folder / "gt_boxes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    video = np.stack([grey(folder / r["ir_file"]) for r in rows])
    _, masks = fluxpy.flux_video(video)
    covered = []
    for r, m in zip(rows, masks):
        x, y, w, h = (int(round(float(r[k]))) for k in ("x", "y", "w", "h"))
        covered.append(m[max(y, 0) : y + h, max(x, 0) : x + w].mean())
    covered = np.array(covered)
    # The walking person is inside a motion blob in (nearly) every frame, and the mask is a
    # small part of the image (static hot spots such as lamps and windows are not motion).
    assert (covered >= 0.25).mean() >= 0.95
    assert masks.mean() < 0.05


def test_cdnet_highway_cars_are_found(shared_data: Path) -> None:
    seq = cdnet.load_cdnet(shared_data / "cdnet_highway_1_900")
    first, last = seq.temporal_roi
    # A clip around the start of the scored range is enough: the detector needs no warm-up.
    frames = list(range(first, first + 120))
    video = np.stack([grey(seq.input_path(f)) for f in frames])
    _, masks = fluxpy.flux_video(video)
    total = cdnet.MaskScores()
    for f, m in zip(frames, masks):
        total = total + cdnet.score_frame(m, cdnet.read_groundtruth(seq.gt_path(f)), seq.roi)
    # Every moving car is found; the blobs are wider than the cars (the 9x9x7 window smears
    # fast objects), but far better than chance: moving pixels are ~0.3% of the scored area.
    prevalence = (total.tp + total.fn) / total.total
    assert total.recall > 0.95
    assert total.precision > 20 * prevalence


def test_cdnet_highway_object_masks_are_tight(shared_data: Path) -> None:
    # The target: FGR F-measure >= 0.92 over the scored frames, with the Tracker's
    # defaults on the colour video (its grey as IR) and the sequence's ROI as its region.
    seq = cdnet.load_cdnet(shared_data / "cdnet_highway_1_900")
    tracker = fluxpy.Tracker(roi=seq.roi)
    results = []
    for path in seq.input_paths:
        with Image.open(path) as im:
            rgb = np.asarray(im.convert("RGB"))
            ir = np.asarray(im.convert("L"))
        results.append(tracker.update(ir, rgb))
    results = [r for r in results if r is not None] + list(tracker.finish().frames)
    assert len(results) == len(seq.input_paths)
    regions = [r.regions > 0 for r in sorted(results, key=lambda r: r.index)]
    scores = cdnet.score_sequence(regions, seq)
    assert scores.f_measure >= 0.92, scores


def test_stubs_match_the_compiled_module() -> None:
    stub = Path(fluxpy.__file__).with_name("_fluxpy.pyi")
    tree = ast.parse(stub.read_text())
    compiled = fluxpy._fluxpy
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            assert hasattr(compiled, node.name), f"{node.name} in the stub but not the module"
        if isinstance(node, ast.ClassDef):
            cls = getattr(compiled, node.name)
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and not item.name.startswith("__"):
                    assert hasattr(cls, item.name), f"{node.name}.{item.name} missing"
    assert (Path(fluxpy.__file__).with_name("py.typed")).exists()
