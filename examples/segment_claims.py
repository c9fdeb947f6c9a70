"""The segmentation claims of Sections III-V on the generated scenes, with ground truth.

Prints, per scene: the F-measure of the motion masks FGM and of the refined masks FGR; the
ablation of the edge indicators (IR only, RGB only, fused min, tensor fusion; Fig. 10); the
colour edge functions (Beltrami, Cumani, Harris, Shi-Tomasi; Fig. 2); how many frames in which
two people share one motion blob end with them in two regions (Fig. 7); and shadow pixels in
FGM and FGR.

    python examples/segment_claims.py [--scenes crossing,side_by_side,...]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import ndimage

import fluxpy
from fluxpy import synth
from fluxpy.eval.cdnet import score_frame

SCENES = ["crossing", "side_by_side", "shadows", "camouflage", "traffic"]
VARIANTS = {
    "IR only": dict(fusion="ir"),
    "RGB only": dict(fusion="rgb"),
    "fused (min)": dict(),
    "tensor": dict(fusion="tensor"),
    "Cumani": dict(color_edge="cumani"),
    "Harris k=0.5": dict(color_edge="harris"),
    "Shi-Tomasi": dict(color_edge="shi_tomasi"),
}


def scores(masks: np.ndarray, cdnet: np.ndarray) -> tuple[float, float, float]:
    """(F, precision, recall) over the whole sequence, CDnet rules."""
    tp = fp = fn = 0
    for m, g in zip(masks, cdnet):
        s = score_frame(m, g)
        tp, fp, fn = tp + s.tp, fp + s.fp, fn + s.fn
    p, r = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
    return 2 * p * r / max(p + r, 1e-12), p, r


def separated(scene: synth.SynthScene, fgm: np.ndarray, labels: np.ndarray) -> tuple[int, int]:
    """Frames where objects 1 and 2 share a motion blob, and those where FGR parts them."""
    merged = parted = 0
    for t in range(len(fgm)):
        gt = scene.labels[t]
        if not ((gt == 1).any() and (gt == 2).any()):
            continue
        blobs = ndimage.label(fgm[t], np.ones((3, 3)))[0]

        def dominant(lab: np.ndarray, i: int, gt: np.ndarray = gt) -> int:
            v = lab[gt == i]
            v = v[v > 0]
            return int(np.bincount(v).argmax()) if v.size else 0

        if dominant(blobs, 1) == 0 or dominant(blobs, 1) != dominant(blobs, 2):
            continue
        merged += 1
        a, b = dominant(labels[t], 1), dominant(labels[t], 2)
        parted += a > 0 and b > 0 and a != b
    return merged, parted


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args()
    print(f"{'scene':13s} {'FGM F':>6s} " + " ".join(f"{k:>13s}" for k in VARIANTS))
    for name in args.scenes.split(","):
        s = synth.scene(name)
        _, fgm = fluxpy.flux_video(s.ir)
        cells, default = [], None
        for cfg in VARIANTS.values():
            seg = fluxpy.Segmenter(**cfg)
            labels = np.stack([seg.segment(s.ir[t], s.rgb[t], fgm[t]) for t in range(len(fgm))])
            f, _, r = scores(labels > 0, s.cdnet)
            cells.append(f"F{f:.3f}/R{r:.3f}")
            if not cfg:
                default = labels
        print(f"{name:13s} {scores(fgm, s.cdnet)[0]:6.3f} " + " ".join(f"{c:>13s}" for c in cells))
        assert default is not None
        merged, parted = separated(s, fgm, default)
        shadow = s.cdnet == 50
        fgr = default > 0
        print(
            f"{'':13s} people 1+2 in one blob: {merged} frames, parted in FGR: {parted}; "
            f"shadow px FGM {int((fgm & shadow).sum())}, FGR {int((fgr & shadow).sum())} "
            f"({100 * (fgr & shadow).sum() / max(fgr.sum(), 1):.2f}% of FGR)"
        )


if __name__ == "__main__":
    main()
