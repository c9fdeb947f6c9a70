"""The paper's motion-detection claim (Section VII, Fig. 6), reproduced.

The flux tensor on IR should beat MoG on RGB under moving cast shadows and cloud shadows,
and be less noisy than MoG on IR. F-measures (CDnet rules) of
- MOG2 on RGB, MOG2 on IR (OpenCV, the paper's MoG settings, then FGM's post-processing),
- the flux tensor on IR (paper defaults),
on the generated "shadows" scene (and every other scene), and on the shared CDnet
baseline/highway sequence (colour only: MOG2 on RGB and grey, flux on grey).

    python examples/motion_claim.py [--frames 150] [--data ../shared/data] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image

import fluxpy
from fluxpy import synth
from fluxpy.demo import score_masks
from fluxpy.eval import baselines, cdnet

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def synthetic(frames: int, seed: int) -> dict:
    out = {}
    for name in synth.SCENES:
        scene = synth.scene(name, n_frames=frames, seed=seed)
        _, flux = fluxpy.flux_video(scene.ir)
        out[name] = {
            "MOG2 on RGB": score_masks(baselines.mog2_masks(scene.rgb), scene.cdnet).f_measure,
            "MOG2 on IR": score_masks(baselines.mog2_masks(scene.ir), scene.cdnet).f_measure,
            "flux on IR": score_masks(flux, scene.cdnet).f_measure,
        }
    return out


def highway(folder: Path) -> dict:
    seq = cdnet.load_cdnet(folder)
    rgb = []
    for p in seq.input_paths:
        with Image.open(p) as im:
            rgb.append(np.asarray(im.convert("RGB")))
    rgb_arr = np.stack(rgb)
    grey = np.stack([np.asarray(Image.fromarray(f).convert("L")) for f in rgb])
    _, flux = fluxpy.flux_video(grey)
    return {
        "MOG2 on RGB": cdnet.score_sequence(baselines.mog2_masks(rgb_arr), seq).f_measure,
        "MOG2 on grey": cdnet.score_sequence(baselines.mog2_masks(grey), seq).f_measure,
        "flux on grey": cdnet.score_sequence(flux, seq).f_measure,
    }


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    result = {"synthetic": synthetic(args.frames, args.seed)}
    if (args.data / "cdnet_highway_1_900").is_dir():
        result["cdnet_highway"] = highway(args.data / "cdnet_highway_1_900")
    print(f"{'sequence':>16} {'MOG2 RGB':>9} {'MOG2 IR/grey':>13} {'flux IR/grey':>13}")
    for name, r in result["synthetic"].items():
        print(
            f"{name:>16} {r['MOG2 on RGB']:>9.3f} {r['MOG2 on IR']:>13.3f} {r['flux on IR']:>13.3f}"
        )
    if "cdnet_highway" in result:
        r = result["cdnet_highway"]
        print(
            f"{'CDnet highway':>16} {r['MOG2 on RGB']:>9.3f} {r['MOG2 on grey']:>13.3f} "
            f"{r['flux on grey']:>13.3f}"
        )
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
