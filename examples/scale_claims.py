"""The object scale (#17 item 4): the same defaults from 160x120 to 1920x1080.

Renders each generated scene at each frame size (the generator scales the objects' sizes
and speeds with the frame height) and runs fluxpy's Tracker with the defaults, whose
``object_scale="auto"`` follows the frame size, and with ``object_scale=1`` (the values of
the 320x240 reference used as pixels, as before the option existed), in the same process;
prints MOTA, IDF1 and id switches of both, and each run's mean MOTA. At 320x240 the two are
the same run.

    python examples/scale_claims.py [--scenes crossing,...] [--sizes 160x120,...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import fluxpy
from fluxpy import synth
from fluxpy.eval import mot

SIZES = "160x120,320x240,640x480,1280x720,1920x1080"


def score(sc: synth.SynthScene, **config: object) -> dict:
    _, result = fluxpy.track_video(sc.ir, sc.rgb, **config)
    return mot.score_mot(result.mot_rows(), sc.to_mot())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(synth.SCENES))
    ap.add_argument("--sizes", default=SIZES, help="WxH,...")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    fluxpy.set_num_threads(0)
    sizes = [tuple(int(v) for v in wh.split("x")) for wh in args.sizes.split(",")]
    scenes = args.scenes.split(",")
    print("MOTA / IDF1 / id switches; auto = the defaults, 1 = object_scale=1")
    print(f"  {'scene':13s} {'size':>9s} {'scale':>5s} {'auto':>17s} {'1':>17s}")
    means: dict[tuple[int, int], tuple[list[float], list[float]]] = {}
    for w, h in sizes:
        t0 = time.perf_counter()
        for name in scenes:
            sc = synth.scene(name, n_frames=args.frames, size=(h, w), seed=args.seed)
            scale = float(np.sqrt(w * h / (320 * 240)))
            auto = score(sc)
            fixed = auto if (w, h) == (320, 240) else score(sc, object_scale=1)
            a, f = means.setdefault((w, h), ([], []))
            a.append(auto["mota"])
            f.append(fixed["mota"])
            print(f"  {name:13s} {w:4d}x{h:<4d} {scale:5.2f} {cell(auto):>17s} {cell(fixed):>17s}")
        print(f"  ({w}x{h}: {time.perf_counter() - t0:.0f} s)")
    print("mean MOTA over the scenes")
    for (w, h), (a, f) in means.items():
        print(f"  {w:4d}x{h:<4d} auto {np.mean(a):.3f}  1 {np.mean(f):.3f}  (min {min(a):.3f})")


def cell(s: dict) -> str:
    return f"{s['mota']:.3f} {s['idf1']:.3f} {s['num_switches']:d}"


if __name__ == "__main__":
    main()
