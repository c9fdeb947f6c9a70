"""Speed and accuracy of the motion-constrained segmentation against its anchors, on the same data.

Runs, in one process, on the same frames of a generated scene and from the same initial masks
(the flux tensor's motion mask, fluxpy.flux_video):

* fluxpy.Segmenter() with its defaults (fused IR + RGB edges, geodesic active contour on a
  narrow band, shape-based splitting);
* the same on the IR frame alone (fusion="ir", no RGB): the input the anchors see, so the
  like-for-like comparison of the contours;
* SimpleITK's GeodesicActiveContourLevelSetImageFilter (200 iterations on the whole frame,
  shrinking, from the signed distance of the motion mask, curvature and advection scaling 1),
  twice, on two edge potentials of the IR frame: exp(-|grad|/3), the very function of
  fluxpy's g_IR, and ITK's usual Sigmoid of the gradient magnitude (--sitk-sigmoid);
* scikit-image's morphological_geodesic_active_contour (100 iterations, balloon=-1, on
  inverse_gaussian_gradient of the IR frame); it is slow, so it runs on fewer frames.

Each is timed from (frame, motion mask) to its output mask, edge maps and initial level set
included: one warm-up call, then, frame by frame and method after method (so that the load of
a shared machine falls on all alike), the best of --repeat calls; median over frames. Dice is
of the foreground (fluxpy: labels > 0) against the ground truth labels > 0, mean over frames;
the main column ignores the pixels CDnet codes 170 (the ring along object boundaries,
"unknown" in CDnet), 'Dice all' counts every pixel. The issue's targets: fluxpy >= 20x faster than
SimpleITK at equal or better Dice, and under 2 ms per 320x240 frame.

    python bench/segment.py [--scene crossing] [--frames 20] [--skimage-frames 4]
                            [--threads 0] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

# numpy's OpenBLAS threads spin after use and would steal the 2 cores from the segmenters.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import fluxpy  # noqa: E402

# fluxpy's IR edge indicator g_IR = exp(-|grad(G_sigma * I)| / contrast) with its defaults,
# read from fluxpy so that they cannot drift apart: the exp anchor gets the very same function.
_DEFAULTS = fluxpy.Segmenter().config
EDGE_SIGMA = float(_DEFAULTS["sigma"])
IR_CONTRAST = float(_DEFAULTS["ir_contrast"])


def missing(package: str, pip_name: str) -> SystemExit:
    return SystemExit(
        f"bench/segment.py needs {package} as an anchor: pip install {pip_name} "
        "(both anchors are in fluxpy's 'bench' extra)"
    )


def count_blobs(mask: np.ndarray) -> int:
    """8-connected components of a motion mask."""
    try:
        from scipy import ndimage
    except ImportError:
        raise missing("SciPy", "scipy") from None
    return int(ndimage.label(mask, structure=np.ones((3, 3), bool))[1])


def pick_frames(fgm: np.ndarray, n: int) -> tuple[list[int], bool]:
    """About n frame indices spread over the sequence, among those whose motion mask has 3-5
    blobs; falls back to the frames with any motion if there are fewer than n of those."""
    counts = [count_blobs(m) for m in fgm]
    wanted = [t for t, c in enumerate(counts) if 3 <= c <= 5]
    three_to_five = len(wanted) >= n
    if not three_to_five:
        wanted = [t for t, c in enumerate(counts) if c > 0]
    if not wanted:
        raise SystemExit("the motion mask is empty on every frame: nothing to segment")
    picks = np.linspace(0, len(wanted) - 1, min(n, len(wanted))).round().astype(int)
    return sorted({wanted[i] for i in picks}), three_to_five


def dice(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None) -> float:
    if valid is not None:
        pred, gt = pred[valid], gt[valid]
    denom = int(pred.sum()) + int(gt.sum())
    return 1.0 if denom == 0 else 2.0 * int(np.count_nonzero(pred & gt)) / denom


def time_interleaved(
    runners: dict, frames: dict, repeat: int
) -> tuple[dict[str, list[np.ndarray]], dict[str, list[float]]]:
    """Masks and best-of-`repeat` ms per frame of each `runners[name](t)` on `frames[name]`.

    Every runner is called once to warm up, then the frames are visited in order and each
    method runs on the frame in turn, so that the load of a shared machine hits all of them
    alike rather than whichever happened to run during a busy spell.
    """
    masks: dict = {name: [] for name in runners}
    ms: dict = {name: [] for name in runners}
    for name, run in runners.items():
        run(frames[name][0])
    for t in sorted(set().union(*frames.values())):
        for name, run in runners.items():
            if t not in frames[name]:
                continue
            best = float("inf")
            for _ in range(repeat):
                start = time.perf_counter()
                out = run(t)
                best = min(best, time.perf_counter() - start)
            masks[name].append(out)
            ms[name].append(1e3 * best)
    return masks, ms


def fluxpy_runner(scene, fgm: np.ndarray, stats: dict, ir_only: bool = False):
    """fluxpy's Segmenter with its defaults; `ir_only`: on the IR frame alone (fusion 'ir',
    no RGB given), the input the anchors see."""
    seg = fluxpy.Segmenter(fusion="ir") if ir_only else fluxpy.Segmenter()

    def run(t: int) -> np.ndarray:
        labels = seg.segment(scene.ir[t], None if ir_only else scene.rgb[t], fgm[t])
        stats[t] = dict(seg.last_stats)
        return labels > 0

    return run


def sitk_runner(
    scene, fgm: np.ndarray, iterations: int, feature: str, sigmoid: tuple[float, float], stats
):
    try:
        import SimpleITK as sitk
    except ImportError:
        raise missing("SimpleITK", "SimpleITK") from None

    def run(t: int) -> np.ndarray:
        ir = sitk.GetImageFromArray(scene.ir[t].astype(np.float32))
        grad = sitk.GradientMagnitudeRecursiveGaussian(ir, sigma=EDGE_SIGMA)
        if feature == "exp":
            # exp(-|grad(G_1 * I)| / s_IR): the very function of fluxpy's g_IR.
            g = sitk.Exp(grad * (-1.0 / IR_CONTRAST))
        else:
            # ITK's usual edge potential, 1 / (1 + exp(-(|grad| - beta) / alpha)), alpha < 0.
            alpha, beta = sigmoid
            g = sitk.Sigmoid(grad, alpha=alpha, beta=beta, outputMaximum=1.0, outputMinimum=0.0)
        mask = sitk.GetImageFromArray(fgm[t].astype(np.uint8))
        phi0 = sitk.SignedMaurerDistanceMap(
            mask, insideIsPositive=False, squaredDistance=False, useImageSpacing=True
        )
        gac = sitk.GeodesicActiveContourLevelSetImageFilter()
        # ITK's speed is (propagation g + curvature g K) |grad phi| + advection grad g . grad phi
        # with phi < 0 inside and ReverseExpansionDirection off, so a positive propagation
        # scaling expands the contour: -1 shrinks it from the motion blob onto the object,
        # like fluxpy's c = +1 (measured: +1 grows the blobs over a large part of the frame).
        gac.SetPropagationScaling(-1.0)
        gac.SetCurvatureScaling(1.0)
        gac.SetAdvectionScaling(1.0)
        gac.SetNumberOfIterations(iterations)  # MaximumRMSError stays at ITK's default 0.02
        phi = gac.Execute(sitk.Cast(phi0, sitk.sitkFloat32), sitk.Cast(g, sitk.sitkFloat32))
        stats[t] = {"iterations": gac.GetElapsedIterations(), "rms_change": gac.GetRMSChange()}
        return sitk.GetArrayFromImage(phi) < 0

    return run


def sitk_setup(threads: int) -> str:
    try:
        import SimpleITK as sitk
    except ImportError:
        raise missing("SimpleITK", "SimpleITK") from None
    sitk.ProcessObject.SetGlobalDefaultNumberOfThreads(threads)
    return sitk.Version.VersionString()


def skimage_runner(scene, fgm: np.ndarray, iterations: int, image: str, threshold):
    try:
        import skimage
        from skimage.color import rgb2gray
        from skimage.segmentation import (
            inverse_gaussian_gradient,
            morphological_geodesic_active_contour,
        )
    except ImportError:
        raise missing("scikit-image", "scikit-image") from None

    def run(t: int) -> np.ndarray:
        # inverse_gaussian_gradient = 1 / sqrt(1 + alpha |grad(G_sigma * I)|), I in [0, 1]; its
        # default sigma=5 blurs away 10-pixel-wide people, so it gets fluxpy's sigma; alpha is
        # its default 100. The balloon acts only where that is above `threshold` (default
        # 'auto': the 40th percentile of the whole frame).
        if image == "ir":
            grey = scene.ir[t].astype(np.float64) / 255.0
        else:
            grey = rgb2gray(scene.rgb[t])
        g = inverse_gaussian_gradient(grey, alpha=100.0, sigma=EDGE_SIGMA)
        out = morphological_geodesic_active_contour(
            g,
            iterations,
            init_level_set=fgm[t].astype(np.int8),
            smoothing=1,
            balloon=-1,
            threshold=threshold,
        )
        return out.astype(bool)

    return run, skimage.__version__


def summarise(name: str, frames: list[int], masks, ms, gt, valid) -> dict:
    d = [dice(m, gt[t], valid[t]) for t, m in zip(frames, masks)]
    d_all = [dice(m, gt[t]) for t, m in zip(frames, masks)]
    return {
        "method": name,
        "frames": frames,
        "ms_median": statistics.median(ms) if ms else None,
        "ms_per_frame": ms,
        "dice": float(np.mean(d)),
        "dice_all_pixels": float(np.mean(d_all)),
        "dice_per_frame": d,
    }


def verdict(flux: dict, anchor: dict) -> dict:
    ratio = anchor["ms_median"] / flux["ms_median"]
    return {
        "anchor": anchor["method"],
        "ratio": ratio,
        "dice_fluxpy": flux["dice"],
        "dice_anchor": anchor["dice"],
        "met": bool(ratio >= 20.0 and flux["dice"] >= anchor["dice"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--scene", default="crossing", choices=fluxpy.synth.SCENES)
    parser.add_argument("--size", default="320x240", help="frame size WxH")
    parser.add_argument("--n-frames", type=int, default=120, help="length of the scene")
    parser.add_argument("--seed", type=int, default=0, help="scene seed")
    parser.add_argument("--frames", type=int, default=20, help="frames measured")
    parser.add_argument(
        "--skimage-frames", type=int, default=4, help="of those, frames for scikit-image (slow)"
    )
    parser.add_argument("--repeat", type=int, default=3, help="calls per frame; best is kept")
    parser.add_argument("--threads", type=int, default=0, help="fluxpy threads (0 = all cores)")
    parser.add_argument("--sitk-threads", type=int, default=2, help="SimpleITK threads")
    parser.add_argument("--sitk-iterations", type=int, default=200)
    # Sigmoid(-0.5, 3): a soft step at 3 grey levels per pixel (the
    # smoothed IR gradient is ~2 inside people, ~12 on their outline). It was the best of
    # (-1, 5), (-2, 10), (-1, 10) and (-0.5, 3) tried on 'crossing': the strong anchor.
    parser.add_argument(
        "--sitk-sigmoid",
        default="-0.5,3",
        help="ALPHA,BETA of the Sigmoid edge potential of the second SimpleITK run",
    )
    parser.add_argument("--skimage-iterations", type=int, default=100)
    parser.add_argument(
        "--skimage-image",
        choices=("ir", "grey"),
        default="ir",
        help="image whose inverse_gaussian_gradient scikit-image segments (grey = of RGB)",
    )
    # 'auto' (scikit-image's default) leaves most of the blob's background below threshold, so
    # the balloon stalls there; 0.78 (between g on outlines, ~0.4, and off them, ~0.76) gave
    # Dice 0.97 instead of 0.90 on three 'crossing' frames, but is tuned on them.
    parser.add_argument(
        "--skimage-threshold", default="auto", help="'auto' or a number (balloon threshold)"
    )
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args()
    if args.frames < 1 or args.repeat < 1 or args.skimage_frames < 0:
        parser.error("--frames and --repeat must be >= 1, --skimage-frames >= 0")
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
        sig_alpha, sig_beta = (float(v) for v in args.sitk_sigmoid.split(","))
        sk_threshold = "auto" if args.skimage_threshold == "auto" else float(args.skimage_threshold)
    except ValueError as e:
        parser.error(f"--size WxH, --sitk-sigmoid ALPHA,BETA, --skimage-threshold: {e}")

    fluxpy.set_num_threads(args.threads)
    scene = fluxpy.synth.scene(args.scene, n_frames=args.n_frames, size=(h, w), seed=args.seed)
    _, fgm = fluxpy.flux_video(scene.ir)
    gt = scene.labels > 0
    valid = scene.cdnet != fluxpy.synth.CDNET_BOUNDARY
    frames, three_to_five = pick_frames(fgm, args.frames)
    step = max(1, len(frames) // max(args.skimage_frames, 1))
    sk_frames = frames[::step][: args.skimage_frames]
    blobs = [count_blobs(fgm[t]) for t in frames]
    print(
        f"scene {args.scene!r} {w}x{h}, {len(frames)} frames "
        f"({'3-5' if three_to_five else 'too few with 3-5, so any'} motion blobs: "
        f"{min(blobs)}-{max(blobs)}): {frames}; scikit-image on {sk_frames}"
    )

    sitk_version = sitk_setup(args.sitk_threads)
    stats: dict = {"fluxpy": {}, "fluxpy_ir": {}, "sitk_exp": {}, "sitk_sigmoid": {}}
    sigmoid = (sig_alpha, sig_beta)
    runners = {
        "fluxpy": fluxpy_runner(scene, fgm, stats["fluxpy"]),
        "fluxpy_ir": fluxpy_runner(scene, fgm, stats["fluxpy_ir"], ir_only=True),
        "sitk_exp": sitk_runner(
            scene, fgm, args.sitk_iterations, "exp", sigmoid, stats["sitk_exp"]
        ),
        "sitk_sigmoid": sitk_runner(
            scene, fgm, args.sitk_iterations, "sigmoid", sigmoid, stats["sitk_sigmoid"]
        ),
    }
    names = {
        "fluxpy": "fluxpy.Segmenter",
        "fluxpy_ir": "fluxpy.Segmenter, IR only",
        "sitk_exp": f"SimpleITK GAC, exp(-|grad|/{IR_CONTRAST:g})",
        "sitk_sigmoid": f"SimpleITK GAC, Sigmoid({sig_alpha:g}, {sig_beta:g})",
    }
    which = {name: frames for name in runners}
    sk_version = None
    if sk_frames:
        runners["skimage"], sk_version = skimage_runner(
            scene, fgm, args.skimage_iterations, args.skimage_image, sk_threshold
        )
        which["skimage"] = sk_frames
        names["skimage"] = f"scikit-image MGAC ({args.skimage_image})"
    masks, ms = time_interleaved(runners, which, args.repeat)
    print(
        f"fluxpy {fluxpy.__version__} threads={fluxpy.get_num_threads()}; "
        f"SimpleITK {sitk_version} threads={args.sitk_threads}; "
        f"scikit-image {sk_version} (1 thread). ms: best of {args.repeat} call(s) per frame, "
        "median over frames. Dice: mean over frames, CDnet 170 (boundary) pixels ignored; "
        "'Dice all' counts them"
    )

    start = summarise("motion mask (start)", frames, [fgm[t] for t in frames], [], gt, valid)
    rows = {"motion_mask": start}
    for key in runners:
        rows[key] = summarise(names[key], which[key], masks[key], ms[key], gt, valid)
        if key in stats:
            rows[key]["stats"] = [stats[key][t] for t in which[key]]
    flux = rows["fluxpy"]
    for key in runners:
        if key not in ("fluxpy", "fluxpy_ir"):
            rows[key]["ratio_vs_fluxpy"] = rows[key]["ms_median"] / flux["ms_median"]

    width = max(len(r["method"]) for r in rows.values())
    print(
        f"{'method':<{width}} {'frames':>6} {'ms/frame':>9} {'x fluxpy':>9} {'Dice':>6} "
        f"{'Dice all':>8}"
    )
    for r in rows.values():
        cell = "-" if r["ms_median"] is None else f"{r['ms_median']:.2f}"
        ratio = f"{r['ratio_vs_fluxpy']:.1f}" if "ratio_vs_fluxpy" in r else "-"
        print(
            f"{r['method']:<{width}} {len(r['frames']):>6} {cell:>9} {ratio:>9} "
            f"{r['dice']:>6.3f} {r['dice_all_pixels']:>8.3f}"
        )
    if sk_frames:
        idx = [frames.index(t) for t in sk_frames]
        same = {
            key: float(np.mean([r["dice_per_frame"][i] for i in idx]))
            for key, r in rows.items()
            if key != "skimage"
        }
        same["skimage"] = rows["skimage"]["dice"]
        print(
            f"Dice on the {len(sk_frames)} scikit-image frames: "
            + ", ".join(f"{rows[k]['method']} {v:.3f}" for k, v in same.items())
        )
    its = {k: [s["iterations"] for s in rows[k]["stats"]] for k in stats}
    print(
        f"iterations, median: fluxpy {statistics.median(its['fluxpy']):.0f} (all regions; "
        f"IR only {statistics.median(its['fluxpy_ir']):.0f}), "
        f"SimpleITK {statistics.median(its['sitk_exp']):.0f} and "
        f"{statistics.median(its['sitk_sigmoid']):.0f}; fluxpy splits "
        f"{sum(s['splits'] for s in rows['fluxpy']['stats'])}"
    )

    per_320x240 = flux["ms_median"] * (320 * 240) / (w * h)
    targets = [verdict(flux, rows[k]) for k in ("sitk_exp", "sitk_sigmoid")]
    # The anchors segment the IR frame alone: fluxpy on the same input is the like-for-like
    # comparison (the default also fuses the colour edges, which stop the contour on the
    # colour edges of cast shadows at the feet as well).
    targets_ir = [verdict(rows["fluxpy_ir"], rows[k]) for k in ("sitk_exp", "sitk_sigmoid")]
    for v, who in [(v, "fluxpy") for v in targets] + [(v, "fluxpy IR only") for v in targets_ir]:
        print(
            f"target {who} >= 20x {v['anchor']} at equal or better Dice: "
            f"{'met' if v['met'] else 'NOT met'} ({v['ratio']:.1f}x, Dice "
            f"{v['dice_fluxpy']:.3f} vs {v['dice_anchor']:.3f})"
        )
    under = per_320x240 < 2.0
    size_note = "" if (w, h) == (320, 240) else f", {per_320x240:.2f} ms scaled to 320x240"
    print(
        f"target fluxpy < 2 ms per 320x240 frame: {'met' if under else 'NOT met'} "
        f"({flux['ms_median']:.2f} ms{size_note})"
    )
    if args.json:
        result = {
            "scene": args.scene,
            "size": f"{w}x{h}",
            "seed": args.seed,
            "repeat": args.repeat,
            "fluxpy_threads": fluxpy.get_num_threads(),
            "sitk_threads": args.sitk_threads,
            "versions": {
                "fluxpy": fluxpy.__version__,
                "SimpleITK": sitk_version,
                "scikit-image": sk_version,
            },
            "dice_ignores_cdnet_170": True,
            "rows": rows,
            "targets_vs_sitk": targets,
            "targets_vs_sitk_ir_only": targets_ir,
            "target_under_2ms": bool(under),
            "fluxpy_ms_per_320x240": per_320x240,
        }
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
