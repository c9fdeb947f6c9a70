"""Detection on the sensor a user has (issue 17): the automatic threshold, motion from IR
and visible frames, the paper preset, 16-bit copies of 8-bit sequences."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import fluxpy
from fluxpy import synth
from fluxpy.eval import mot


@cache
def scene(name: str, n_frames: int = 120, seed: int = 0) -> synth.SynthScene:
    return synth.scene(name, n_frames=n_frames, seed=seed)


def scores(result: fluxpy.TrackingResult, sc: synth.SynthScene) -> dict:
    return mot.score_mot(result.mot_rows(), sc.to_mot())


def temporal_noise(sc: synth.SynthScene) -> float:
    """The IR noise sigma measured on pixels no object ever covers: the standard deviation
    of frame-to-frame differences over sqrt(2)."""
    ever = (sc.labels != 0).any(axis=0) | sc.hot_spots
    d = np.diff(sc.ir.astype(np.float64), axis=0)[:, ~ever]
    return float(d.std() / np.sqrt(2.0))


@pytest.mark.parametrize("name", ["crossing", "noisy"])
def test_the_noise_estimate_is_the_sensors_noise(name: str) -> None:
    sc = scene(name, n_frames=40)
    frames = []
    det = fluxpy.FluxTensor()
    for f in sc.ir:
        r = det.push(f)
        if r is not None:
            frames.append(r)
    frames += det.flush()
    truth = temporal_noise(sc)
    est = np.array([f.noise_sigma for f in frames[10:]])
    # Fixed-pattern noise does not change in time, so it is not in `truth` either.
    assert np.all(np.abs(est / truth - 1) < 0.25), (truth, est.min(), est.max())
    thresholds = np.array([f.threshold for f in frames])
    assert np.all(np.isfinite(thresholds)) and np.all(thresholds > 0)


def test_a_fixed_threshold_is_kept_and_the_paper_preset_is_t4() -> None:
    sc = scene("crossing", n_frames=20)
    for det, want in [
        (fluxpy.FluxTensor(threshold=6.0), 6.0),
        (fluxpy.FluxTensor(preset="paper"), 4.0),
    ]:
        out = [det.push(f) for f in sc.ir] + det.flush()
        got = {r.threshold for r in out if r is not None}
        assert got == {want}
    assert fluxpy.FluxTensor(preset="paper").config["threshold"] == 4.0
    assert fluxpy.FluxTensor().config["threshold"] == "auto"


@pytest.mark.parametrize(
    "frames",
    [
        np.full((30, 48, 64), 117, np.uint8),  # a dead sensor
        np.concatenate([np.zeros((6, 48, 64), np.uint16), np.full((24, 48, 64), 900, np.uint16)]),
        np.zeros((30, 48, 64), np.float32),
    ],
    ids=["constant", "zeros-then-step", "float-zeros"],
)
def test_streams_without_noise_give_a_finite_threshold_and_no_motion(frames: np.ndarray) -> None:
    videos = [frames]
    if frames.dtype != np.float32:
        # A static hot pixel. (Noiseless float input gets T = 0, so the rounding residue
        # around a large static value would count as motion: not covered.)
        hot = frames.copy()
        hot[:, 10, 20] = np.iinfo(hot.dtype).max
        videos.append(hot)
    for video in videos:
        det = fluxpy.FluxTensor()
        out = [det.push(f) for f in video] + det.flush()
        out = [r for r in out if r is not None]
        assert len(out) == len(video)
        for r in out[len(out) // 2 :]:
            # Integer input has a floor of one quantisation step; noiseless float input
            # may get T = 0 (any change then moves), never NaN.
            assert np.isfinite(r.threshold) and r.threshold >= 0
            if video.dtype != np.float32:
                assert r.threshold > 0
            assert np.isfinite(r.noise_sigma)
            assert not r.mask.any()


def test_a_16_bit_copy_gives_the_same_tracks() -> None:
    sc = scene("crossing")
    counts = (1000 + 200 * sc.ir.astype(np.uint32)).astype(np.uint16)
    frames8, res8 = fluxpy.track_video(sc.ir, sc.rgb)
    frames16, res16 = fluxpy.track_video(counts, sc.rgb)
    s8, s16 = scores(res8, sc), scores(res16, sc)
    assert abs(s8["mota"] - s16["mota"]) <= 0.005, (s8, s16)
    t8 = np.array([f.threshold for f in frames8])
    t16 = np.array([f.threshold for f in frames16])
    # T scales with the square of the gain.
    assert np.allclose(t16 / t8, 200.0**2, rtol=0.05)


def test_visible_motion_finds_the_people_ir_misses() -> None:
    sc = scene("cold")
    _, fused = fluxpy.track_video(sc.ir, sc.rgb)
    _, ir_only = fluxpy.track_video(sc.ir, sc.rgb, motion="ir")
    _, paper = fluxpy.track_video(sc.ir, sc.rgb, preset="paper")
    s_fused, s_ir, s_paper = scores(fused, sc), scores(ir_only, sc), scores(paper, sc)
    assert s_fused["mota"] >= 0.9 and s_fused["idf1"] >= 0.9, s_fused
    assert s_fused["mota"] > s_ir["mota"] + 0.1, (s_fused, s_ir)
    assert s_fused["mota"] > s_paper["mota"] + 0.5, (s_fused, s_paper)


@pytest.mark.parametrize("seed", [0, 1])
def test_people_on_a_noisy_ir_sensor_are_tracked(seed: int) -> None:
    # IR noise of sigma 8 hides the walkers from the IR flux: the colour frames find them,
    # the IR agreement keeps their dark trousers, the ground beside them stands in where
    # the background has not been seen (they are in view at frame 0), and the visible
    # outline's one-pixel margin lets the contours stop on it (issue targets: 0.95).
    sc = scene("noisy", seed=seed)
    _, res = fluxpy.track_video(sc.ir, sc.rgb)
    s = scores(res, sc)
    assert s["mota"] >= 0.95 and s["idf1"] >= 0.95 and s["num_switches"] == 0, s


def test_shadows_stay_out_of_the_fused_motion_mask() -> None:
    sc = scene("shadows")
    fused, res = fluxpy.track_video(sc.ir, sc.rgb)
    ir_only, _ = fluxpy.track_video(sc.ir, sc.rgb, motion="ir")
    shadow = sc.cdnet == synth.CDNET_SHADOW
    m_fused = np.stack([f.motion_mask for f in fused])
    m_ir = np.stack([f.motion_mask for f in ir_only])
    assert m_fused[shadow].mean() <= m_ir[shadow].mean() + 0.02
    s = scores(res, sc)
    assert s["mota"] >= 0.95 and s["idf1"] >= 0.95, s


def test_motion_names_and_sections_are_checked() -> None:
    assert fluxpy.Tracker(motion="ir").config["motion"]["source"] == "ir"
    assert fluxpy.Tracker(motion={"source": "rgb"}).config["motion"]["source"] == "rgb"
    assert fluxpy.Tracker(preset="paper").config["motion"]["source"] == "ir"
    with pytest.raises(fluxpy.ConfigError, match="ir, rgb, fused"):
        fluxpy.Tracker(motion="both")
    with pytest.raises(fluxpy.ConfigError, match="rgb_scale"):
        fluxpy.Tracker(motion={"rgb_scale": 9})
    t = fluxpy.Tracker(motion="rgb")
    sc = scene("crossing", n_frames=8)
    with pytest.raises(fluxpy.FluxError, match="rgb"):
        t.update(sc.ir[0])


def regions_matching_people(frames: list[fluxpy.FrameResult], sc: synth.SynthScene) -> float:
    """Fraction of ground-truth boxes that a region of FGR covers with IoU >= 0.5."""
    gt = sc.to_mot()
    found = total = 0
    for r in frames:
        labels = r.regions
        boxes = []
        for k in range(1, int(labels.max()) + 1):
            ys, xs = np.nonzero(labels == k)
            if len(ys):
                boxes.append((xs.min(), ys.min(), xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()))
        for row in gt[gt[:, 0] == r.index + 1]:
            gx, gy, gw, gh = row[2:6]
            total += 1
            for bx, by, bw, bh in boxes:
                iw = max(0.0, min(gx + gw, bx + bw) - max(gx, bx))
                ih = max(0.0, min(gy + gh, by + bh) - max(gy, by))
                if iw * ih / (gw * gh + bw * bh - iw * ih) >= 0.5:
                    found += 1
                    break
    return found / total


def tracked_frames(sc: synth.SynthScene, n: int, **kw) -> list:
    tracker = fluxpy.Tracker(**kw)
    frames = [r for t in range(n) if (r := tracker.update(sc.ir[t], sc.rgb[t]))]
    return frames + tracker.finish().frames


def test_the_ir_hold_keeps_people_whose_ir_edges_drown_in_noise() -> None:
    # The noisy scene's heads and legs differ from the IR background, though their edges
    # are lost in the noise: held there, the contours stop on them. The motion mask's IR
    # agreement is off in both, so that it misses the dark legs, as a detector without it
    # does: what the hold recovers is then the hold's alone.
    sc = scene("noisy", n_frames=60)
    no_agreement = {"ir_agreement_sigmas": 0.0}
    found = {
        k: regions_matching_people(
            tracked_frames(sc, 60, motion=no_agreement, segment={"stage": {"ir_hold_sigmas": k}}),
            sc,
        )
        for k in (0.0, 3.0)
    }
    assert found[3.0] > found[0.0] + 0.2, found
    assert fluxpy.Tracker().config["segment"]["stage"]["ir_hold_sigmas"] == 3.0
    assert fluxpy.Tracker(preset="paper").config["segment"]["stage"]["ir_hold_sigmas"] == 0.0


def test_the_ir_hold_makes_no_objects_of_its_own() -> None:
    # Behind a walker the background model has learnt the dark halo around them; the ground,
    # back at its level, then differs from it with the walker's sign, and the trailing motion
    # blob would hold an island there. Regions the hold alone made are dropped, so every
    # object a frame reports is a walker (side_by_side's pair is one object until it splits).
    for name in ("side_by_side", "crossing"):
        sc = scene(name)
        gt = sc.to_mot()
        frames = tracked_frames(sc, 120, segment={"stage": {"ir_hold_sigmas": 3.0}})
        for r in frames:
            boxes = gt[gt[:, 0] == r.index + 1][:, 2:6]
            for o in r.objects:
                iou = float(mot.box_iou([o.bbox], boxes).max())
                assert iou >= 0.3, (name, r.index, o.id, o.bbox, iou)


def test_the_ir_hold_leaves_clear_outlines_as_tight() -> None:
    # Where the IR edges are clear the hold stops at the half-contrast outline, not a pixel
    # beyond: the regions are as precise as without it.
    sc = scene("crossing", n_frames=60)
    precision = {}
    for k in (0.0, 3.0):
        tp = fp = 0
        for r in tracked_frames(sc, 60, segment={"stage": {"ir_hold_sigmas": k}}):
            fg, truth = r.regions > 0, sc.cdnet[r.index]
            tp += int(np.sum(fg & (truth == 255)))
            fp += int(np.sum(fg & (truth == 0)))
        precision[k] = tp / max(tp + fp, 1)
    assert precision[3.0] > precision[0.0] - 0.01, precision


def test_the_background_hold_keeps_people_whose_ir_edges_drown_in_noise() -> None:
    # On the noisy scene the contours eat the heads, whose outline shows only weakly in
    # colour; held by the colour background they stop on them.
    sc = scene("noisy", n_frames=60)
    found = {}
    for hold in (False, True):
        # The IR hold and the motion mask's IR agreement off in both: this is the colour
        # background's own effect where the motion mask misses the dark legs.
        stage = {"background_hold": hold, "ir_hold_sigmas": 0.0}
        tracker = fluxpy.Tracker(motion={"ir_agreement_sigmas": 0.0}, segment={"stage": stage})
        frames = [r for t in range(60) if (r := tracker.update(sc.ir[t], sc.rgb[t]))]
        frames += tracker.finish().frames
        found[hold] = regions_matching_people(frames, sc)
    assert found[True] > found[False] + 0.25, found
