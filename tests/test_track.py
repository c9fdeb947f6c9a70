"""The streaming Tracker (Section VI): stream contract, tracking scores on the generated
scenes and on OTCBVS, events, configuration, bad input, threads."""

from __future__ import annotations

import csv
import threading
from collections import Counter
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import fluxpy
from fluxpy import synth
from fluxpy.eval import baselines, mot
from fluxpy.tracking import frames_to_mot


@cache
def scene(name: str, n_frames: int = 120, seed: int = 0) -> synth.SynthScene:
    return synth.scene(name, n_frames=n_frames, seed=seed)


@cache
def tracked(name: str, seed: int = 0) -> tuple[list[fluxpy.FrameResult], fluxpy.TrackingResult]:
    sc = scene(name, seed=seed)
    return fluxpy.track_video(sc.ir, sc.rgb)


# --- stream contract -------------------------------------------------------------------


def test_one_result_per_frame_in_order_with_the_stated_latency() -> None:
    sc = scene("crossing", 30)
    tracker = fluxpy.Tracker()
    assert tracker.latency == 5
    streamed = []
    for t in range(30):
        r = tracker.update(sc.ir[t], sc.rgb[t])
        if t < tracker.latency:
            assert r is None
        else:
            assert r is not None and r.index == t - tracker.latency
            streamed.append(r)
        assert tracker.frames_in == t + 1
    result = tracker.finish()
    frames = streamed + result.frames
    assert [f.index for f in frames] == list(range(30))
    assert len(result.frames) == tracker.latency or tracker.frames_in == 0
    f = frames[10]
    assert f.motion_mask.dtype == np.bool_ and f.motion_mask.shape == (240, 320)
    assert f.labels.dtype == np.uint32 and f.regions.dtype == np.uint32
    # Every reported object is the set of pixels carrying its id.
    for o in f.objects:
        ys, xs = np.nonzero(f.labels == o.id)
        assert len(ys) == o.area
        assert o.bbox == (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
        assert o.centroid == pytest.approx((xs.mean(), ys.mean()))
        assert f.motion_mask[ys, xs].all(), "objects lie inside the motion mask"
    # After finish the tracker takes a new stream, ids from 1 again.
    assert tracker.frames_in == 0
    again = fluxpy.track_video(sc.ir[:20], sc.rgb[:20])[0]
    assert min(o.id for f in again for o in f.objects) == 1


def test_stream_equals_track_video_and_ir_only_works() -> None:
    sc = scene("crossing", 40)
    frames, result = fluxpy.track_video(sc.ir, sc.rgb)
    frames2, result2 = fluxpy.track_video(sc.ir, sc.rgb)
    assert all(np.array_equal(a.labels, b.labels) for a, b in zip(frames, frames2))
    assert result.events == result2.events
    ir_frames, ir_result = fluxpy.track_video(sc.ir)
    assert len(ir_frames) == 40 and ir_result.observations


# --- scores on the generated scenes ----------------------------------------------------


@pytest.mark.parametrize("name", ["crossing", "side_by_side"])
def test_mota_and_idf1_at_least_090_and_at_most_one_switch(name: str) -> None:
    _, result = tracked(name)
    s = mot.score_mot(result.mot_rows(), scene(name).to_mot())
    assert s["mota"] >= 0.90, s
    assert s["idf1"] >= 0.90, s
    assert s["num_switches"] <= 1, s


def _ids_matching(result: fluxpy.TrackingResult, sc: synth.SynthScene, gt_id: int) -> Counter:
    """The track ids whose box has IoU >= 0.5 with object `gt_id`'s, counted over frames
    (None where no box does)."""
    pred, gt = result.mot_rows(), sc.to_mot()
    ids: Counter = Counter()
    for g in gt[gt[:, 1] == gt_id]:
        rows = pred[pred[:, 0] == g[0]]
        ious = mot.box_iou(g[None, 2:6], rows[:, 2:6])[0] if len(rows) else np.zeros(0)
        best = int(np.argmax(ious)) if len(ious) else -1
        ids[int(rows[best, 1]) if best >= 0 and ious[best] >= 0.5 else None] += 1
    return ids


def test_traffic_vehicles_stay_one_object_each_at_320x240() -> None:
    # The van's uniform middle shows no motion (its front and rear do): the pieces join.
    sc = scene("traffic")
    _, result = tracked("traffic")
    s = mot.score_mot(result.mot_rows(), sc.to_mot())
    assert s["mota"] >= 0.90 and s["idf1"] >= 0.90, s
    assert s["num_switches"] == 0, s
    assert len(set(result.mot_rows()[:, 1].tolist())) == 4


def test_traffic_at_640x480_keeps_the_cars_whole() -> None:
    # At 640x480 the cars and the pedestrian keep one id each; the van's contour still
    # collapses onto its windows and wheels in some frames (MOTA was -0.37 before the join).
    sc = synth.scene("traffic", n_frames=120, size=(480, 640))
    _, result = fluxpy.track_video(sc.ir, sc.rgb)
    s = mot.score_mot(result.mot_rows(), sc.to_mot())
    assert s["mota"] >= 0.5, s
    for gt_id in (1, 2, 4):
        ids = _ids_matching(result, sc, gt_id)
        assert len([i for i in ids if i is not None]) == 1, (gt_id, ids)


@pytest.mark.parametrize("name", ["noisy", "camouflage"])
def test_small_frames_are_tracked_at_their_object_scale(name: str) -> None:
    # 160x120, a common thermal sensor size: people about 6 x 18 pixels. The edges'
    # smoothing of the 320x240 reference blurs them away (MOTA 0.12 and 0.69 at
    # object_scale=1 on the CLI's runs, docs/design.md).
    sc = synth.scene(name, n_frames=120, size=(120, 160))
    t = fluxpy.Tracker()
    assert t.object_scale is None
    frames = [t.update(sc.ir[i], sc.rgb[i]) for i in range(3)]
    assert t.object_scale == 0.5 and all(f is None for f in frames)
    _, auto = fluxpy.track_video(sc.ir, sc.rgb)
    _, fixed = fluxpy.track_video(sc.ir, sc.rgb, object_scale=1)
    s_auto = mot.score_mot(auto.mot_rows(), sc.to_mot())
    s_fixed = mot.score_mot(fixed.mot_rows(), sc.to_mot())
    assert s_auto["mota"] >= 0.90 and s_auto["idf1"] >= 0.90, s_auto
    assert s_auto["num_switches"] == 0, s_auto
    assert s_fixed["mota"] < s_auto["mota"] - 0.2, (s_fixed, s_auto)


def test_object_scale_round_trips_and_the_paper_keeps_1() -> None:
    t = fluxpy.Tracker(object_scale=2.5)
    assert t.config["object_scale"] == 2.5 and t.object_scale == 2.5
    assert fluxpy.Tracker(**t.config).config == t.config
    assert fluxpy.Tracker().config["object_scale"] == "auto"
    assert fluxpy.Tracker(preset="paper").object_scale == 1.0


@pytest.mark.parametrize("size", [(240, 320), (480, 640)])
def test_the_cold_walker_with_a_torso_at_ground_temperature_has_one_id(
    size: tuple[int, int],
) -> None:
    # Head and legs are two motion blobs; the red shirt between them is not background.
    sc = synth.scene("cold", n_frames=120, size=size)
    _, result = fluxpy.track_video(sc.ir, sc.rgb)
    ids = _ids_matching(result, sc, 1)
    matched = {i: n for i, n in ids.items() if i is not None}
    assert len(matched) == 1, ids
    assert sum(matched.values()) >= 0.9 * sum(ids.values()), ids


@pytest.mark.parametrize("name", ["crossing", "side_by_side"])
def test_beats_the_mog2_connected_components_iou_tracker_baseline(name: str) -> None:
    sc = scene(name)
    _, result = tracked(name)
    ours = mot.score_mot(result.mot_rows(), sc.to_mot())
    rows = baselines.iou_tracker(baselines.connected_components_boxes(baselines.mog2_masks(sc.rgb)))
    theirs = mot.score_mot(rows, sc.to_mot())
    assert ours["mota"] > theirs["mota"] + 0.2, (ours, theirs)
    assert ours["idf1"] > theirs["idf1"] + 0.2, (ours, theirs)


def test_crossing_is_resolved_by_the_cluster_analysis() -> None:
    frames, result = tracked("crossing")
    kinds = [(k, ids) for _, k, ids in result.events]
    merges = [ids for k, ids in kinds if k == "merge"]
    splits = [ids for k, ids in kinds if k == "split"]
    assert len(merges) == 1 and splits == merges, result.events
    pair = merges[0]
    in_group = [f.index for f in frames if any(o.in_group for o in f.objects)]
    assert in_group, "the two are a merged group for a while"
    # Without Alg. 4 (members share the group's pixels) the boxes are wrong in the merge.
    sc = scene("crossing")
    _, plain = fluxpy.track_video(sc.ir, sc.rgb, track={"cluster_analysis": False})
    with_alg4 = mot.score_mot(result.mot_rows(), sc.to_mot())
    without = mot.score_mot(plain.mot_rows(), sc.to_mot())
    assert with_alg4["mota"] > without["mota"] + 0.05, (with_alg4, without)
    # The members keep their ids after the split: each id's centroid keeps moving the
    # way it moved before the merge.
    for i in pair:
        traj = result.trajectories[i]
        before = traj[traj[:, 0] < in_group[0]]
        after = traj[traj[:, 0] > in_group[-1]]
        v0 = np.sign(before[-1, 1] - before[0, 1])
        v1 = np.sign(after[-1, 1] - after[0, 1])
        assert v0 == v1 != 0


def test_side_by_side_pair_is_two_ids_from_the_first_frame_after_finish() -> None:
    frames, result = tracked("side_by_side")
    # (Ids are not renumbered: a track dropped as too short leaves a gap.)
    assert len(result.observations) == 2
    for obs in result.observations.values():
        assert obs[0, 0] == 0
    # Online the pair was one object until it split; finish() revised that.
    assert len(frames[10].objects) == 1
    online = mot.score_mot(frames_to_mot(frames), scene("side_by_side").to_mot())
    final = mot.score_mot(result.mot_rows(), scene("side_by_side").to_mot())
    assert final["mota"] > online["mota"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_side_by_side_pair_seen_apart_for_a_moment_is_two_ids_from_the_start(seed: int) -> None:
    # At 640x480 the pair's masks part for a few frames, touch again, then part for good:
    # the backward pass over the group goes on across the frames they were apart.
    sc = synth.scene("side_by_side", n_frames=120, size=(480, 640), seed=seed)
    _, result = fluxpy.track_video(sc.ir, sc.rgb)
    assert len(result.observations) == 2
    for obs in result.observations.values():
        assert obs[0, 0] <= 1
    s = mot.score_mot(result.mot_rows(), sc.to_mot())
    assert s["num_switches"] == 0 and s["mota"] >= 0.95, s


def test_a_walker_hidden_behind_another_is_reported_whole() -> None:
    # When the crossing walkers overlap, the one behind shows only its head for a frame;
    # its box is its template's at its predicted position, not the head's.
    sc = scene("crossing")
    gt = sc.to_mot()

    def worst_group_iou(**config: object) -> float:
        frames, _ = fluxpy.track_video(sc.ir, sc.rgb, **config)
        ious = [
            float(mot.box_iou([o.bbox], gt[gt[:, 0] == r.index + 1][:, 2:6]).max())
            for r in frames
            for o in r.objects
            if o.in_group
        ]
        assert len(ious) > 10
        return min(ious)

    assert worst_group_iou() >= 0.4
    # With the flux tensor's wider masks, the head alone is what the walker behind shows.
    wide = {"background_match_sigmas": 0.0}
    assert worst_group_iou(motion=wide) >= 0.4
    assert worst_group_iou(motion=wide, track={"hidden_box_fraction": 0.0}) < 0.4


def test_to_mot_writes_what_mot_rows_holds(tmp_path: Path) -> None:
    _, result = tracked("crossing")
    path = tmp_path / "tracks.txt"
    result.to_mot(path)
    back = mot.read_mot(path)
    assert np.array_equal(back, result.mot_rows())
    assert set(back[:, 1].astype(int)) == set(result.observations)
    for i, traj in result.trajectories.items():
        assert traj.shape[1] == 3 and np.all(np.diff(traj[:, 0]) > 0), i


# --- real data -------------------------------------------------------------------------


def test_otcbvs_person_is_covered_and_keeps_one_id(shared_data: Path) -> None:
    folder = shared_data / "otcbvs03_person1"
    with open(folder / "gt_boxes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    tracker = fluxpy.Tracker()
    for r in rows:
        with Image.open(folder / r["ir_file"]) as im:
            ir = np.asarray(im.convert("L"))
        with Image.open(folder / r["rgb_file"]) as im:
            rgb = np.asarray(im.convert("RGB"))
        tracker.update(ir, rgb)
    result = tracker.finish()
    pred = result.mot_rows()
    best_ids = []
    for t, r in enumerate(rows):
        gt = np.array([[float(r[k]) for k in ("x", "y", "w", "h")]])
        here = pred[pred[:, 0] == t + 1]
        if len(here) == 0:
            best_ids.append(None)
            continue
        iou = mot.box_iou(gt, here[:, 2:6])[0]
        best_ids.append(int(here[np.argmax(iou), 1]) if iou.max() >= 0.5 else None)
    covered = [i for i in best_ids if i is not None]
    assert len(covered) >= 0.95 * len(rows)
    _, n_main = Counter(covered).most_common(1)[0]
    assert n_main >= 0.90 * len(rows)


# --- configuration ---------------------------------------------------------------------


def test_config_round_trips_and_toml_loads(tmp_path: Path) -> None:
    t = fluxpy.Tracker(flux={"threshold": 6.0}, segment={"c": 2.0}, track={"max_coast": 4})
    cfg = t.config
    assert cfg["flux"]["threshold"] == 6.0
    assert cfg["segment"]["contour"]["c"] == 2.0
    assert cfg["track"]["max_coast"] == 4
    assert fluxpy.Tracker(**cfg).config == cfg
    path = tmp_path / "tracker.toml"
    path.write_text(t.config_toml())
    assert fluxpy.Tracker.from_toml(path).config == cfg
    assert fluxpy.Tracker().config["track"]["min_support_overlap"] == 0.1


@pytest.mark.parametrize(
    "config, needle",
    [
        ({"trak": {}}, "trak"),
        ({"track": {"max_coats": 3}}, "max_coats"),
        ({"track": {"gate": -1.0}}, "gate"),
        ({"track": {"max_coast": "many"}}, "max_coast"),
        ({"flux": {"n_ds": 4}}, "n_ds"),
        ({"segment": {"colour_edge": "x"}}, "colour_edge"),
        ({"track": 3}, "track"),
        ({"object_scale": 0}, "object_scale"),
        ({"object_scale": "big"}, "object_scale"),
        ({"object_scale": [1]}, "object_scale"),
        ({"object_scale": True}, "object_scale"),
    ],
)
def test_bad_config_is_a_config_error_naming_the_option(config: dict, needle: str) -> None:
    with pytest.raises(fluxpy.ConfigError, match=needle):
        fluxpy.Tracker(**config)


def test_from_toml_errors(tmp_path: Path) -> None:
    with pytest.raises(fluxpy.FormatError, match="cannot read"):
        fluxpy.Tracker.from_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[track]\nmax_coats = 3\n")
    with pytest.raises(fluxpy.ConfigError, match="bad.toml.*max_coats|max_coats"):
        fluxpy.Tracker.from_toml(bad)


# --- bad input -------------------------------------------------------------------------


def test_bad_frames_raise_specific_errors_and_the_tracker_stays_usable() -> None:
    sc = scene("crossing", 12)
    t = fluxpy.Tracker()
    t.update(sc.ir[0], sc.rgb[0])
    with pytest.raises(fluxpy.ModalityError, match="no RGB frame"):
        t.update(sc.ir[1])
    with pytest.raises(fluxpy.ShapeError, match="registered"):
        t.update(sc.ir[1], sc.rgb[1][:, :-1])
    with pytest.raises(fluxpy.ShapeError, match=r"\(H, W, 3\)"):
        t.update(sc.ir[1], sc.rgb[1][..., :2])
    with pytest.raises(fluxpy.ShapeError):
        t.update(sc.ir[1][:-2], sc.rgb[1][:-2])
    with pytest.raises(fluxpy.DtypeError):
        t.update(sc.ir[1].astype(np.uint16), sc.rgb[1])
    nan = sc.ir[1].astype(np.float32)
    nan[3, 4] = np.nan
    with pytest.raises(fluxpy.NonFiniteError):
        t.update(nan, sc.rgb[1])
    with pytest.raises(fluxpy.ShapeError):
        t.update(np.zeros((0, 0), np.uint8))
    assert t.frames_in == 1
    for k in range(1, 12):
        t.update(sc.ir[k], sc.rgb[k])
    assert len(t.finish().frames) == 5
    t2 = fluxpy.Tracker()
    t2.update(sc.ir[0])
    with pytest.raises(fluxpy.ModalityError, match="has an RGB frame"):
        t2.update(sc.ir[1], sc.rgb[1])
    assert issubclass(fluxpy.ModalityError, ValueError)
    with pytest.raises(fluxpy.ShapeError):
        fluxpy.track_video(sc.ir[0])


# --- threads ---------------------------------------------------------------------------


@pytest.mark.parametrize("workers", [0, 1])
def test_two_trackers_on_two_threads_match_sequential_runs(workers: int) -> None:
    # workers=1: each Python thread gets its own one-worker pool (no queueing on one pool).
    fluxpy.set_num_threads(workers)
    a, b = scene("crossing", 40), scene("side_by_side", 40)
    want = [fluxpy.track_video(s.ir, s.rgb)[1].mot_rows() for s in (a, b)]
    got: list[np.ndarray | None] = [None, None]

    def work(k: int, s: synth.SynthScene) -> None:
        got[k] = fluxpy.track_video(s.ir, s.rgb)[1].mot_rows()

    threads = [threading.Thread(target=work, args=(k, s)) for k, s in enumerate((a, b))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    fluxpy.set_num_threads(0)
    for w, g in zip(want, got):
        assert g is not None and np.array_equal(w, g)


# --- bounded history (keep_history=False) ----------------------------------------------


def _run_modes(
    ir: np.ndarray, rgb: np.ndarray | None, **config: object
) -> tuple[
    list[fluxpy.FrameResult], fluxpy.TrackingResult, list[fluxpy.FrameResult], fluxpy.TrackingResult
]:
    """Both modes over the same frames: the default's frames and result, the bounded one's
    frames and result, checking on the way that the bounded tracker stays small."""
    out = []
    for keep in (True, False):
        t = fluxpy.Tracker(keep_history=keep, **config)
        assert t.keep_history is keep
        frames = []
        for k in range(len(ir)):
            r = t.update(ir[k], None if rgb is None else rgb[k])
            if r is not None:
                frames.append(r)
        result = t.finish()
        out += [frames + result.frames, result]
    return out[0], out[1], out[2], out[3]


def _gathered(frames: list[fluxpy.FrameResult], result: fluxpy.TrackingResult):
    """What a bounded run handed out: per id the observations of all its pieces, the events
    and the pruned ids, sorted."""
    obs: dict[int, list[np.ndarray]] = {}
    events: list[fluxpy.Event] = []
    pruned: list[int] = []
    for part in [f.ended for f in frames] + [result]:
        for k, v in part.observations.items():
            obs.setdefault(k, []).append(v)
        events += part.events
        pruned += part.pruned
    return {k: np.concatenate(v) for k, v in obs.items()}, sorted(events), sorted(pruned)


@pytest.mark.parametrize("name", ["crossing", "side_by_side", "traffic"])
def test_keep_history_false_hands_out_what_finish_returns_by_default(name: str) -> None:
    sc = scene(name)
    frames, result, bframes, bresult = _run_modes(sc.ir, sc.rgb)
    # The same objects online in both modes.
    assert [[o for o in f.objects] for f in frames] == [[o for o in f.objects] for f in bframes]
    assert all(not f.ended.observations and not f.ended.events for f in frames)
    obs, events, pruned = _gathered(bframes, bresult)
    assert sorted(obs) == sorted(result.observations)
    for k, v in result.observations.items():
        assert np.array_equal(obs[k], v), f"id {k}"
    assert events == sorted(result.events)
    assert pruned == sorted(result.pruned)
    if name == "side_by_side":
        # The revision of the pair that entered as one region happened in both modes.
        starts = sorted(int(v[0, 0]) for v in obs.values())
        assert starts[:2] == [starts[0], starts[0]], starts


def test_keep_history_false_hands_out_everything_while_streaming() -> None:
    # Every object stops at once: the scene, then its background alone (nothing moves).
    n, pad = 120, 140
    sc = scene("crossing", n)
    bg = synth.scene("crossing", n_frames=n + pad, objects=False)
    ir = np.concatenate([sc.ir, bg.ir[n:]])
    rgb = np.concatenate([sc.rgb, bg.rgb[n:]])
    track = {"revise_window": 100}
    frames, result, bframes, bresult = _run_modes(ir, rgb, track=track)
    horizon = fluxpy.Tracker(keep_history=False, track=track).history_horizon
    assert horizon == 100 + 15 + 10 + 1
    assert bresult.observations == {} and bresult.events == [] and bresult.pruned == []
    obs, events, _ = _gathered(bframes, bresult)
    assert sorted(obs) == sorted(result.observations) and len(obs) >= 3
    for k, v in result.observations.items():
        assert np.array_equal(obs[k], v)
    assert events == sorted(result.events)
    # Each handed out within the horizon after its last frame, with its last events.
    for f in bframes:
        for k, v in f.ended.observations.items():
            assert 0 < f.index - v[-1, 0] <= horizon, k
    t = fluxpy.Tracker(keep_history=False, track=track)
    for k in range(len(ir)):
        t.update(ir[k], rgb[k])
    held = t.retained()
    assert held["open_tracks"] == held["ended_tracks"] == held["observations"] == 0
    assert held["events"] == 0 and held["graph_nodes"] <= 2 * horizon


def _walkers(n: int, h: int = 60, w: int = 80):
    """Warm blocks crossing on three lanes, two in opposite directions on overlapping rows;
    the middle one stops half way for 40 frames (the flux tensor loses it)."""
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 6, size=(8, h, w), dtype=np.uint8)
    lanes = [(4, 110, 0, 1), (24, 150, 40, 1), (30, 130, 0, -1)]
    for t in range(n):
        f = 40 + noise[t % 8]
        for k, (y, period, stop, d) in enumerate(lanes):
            age = (t + 37 * k) % period
            walked = age if age < w // 2 else max(w // 2, age - stop)
            x = walked - 6 if d > 0 else w - walked
            if -6 < x < w:
                f[y : y + 14, max(x, 0) : max(x + 6, 0)] = 200
        yield f


def test_keep_history_false_memory_stays_bounded_over_a_long_stream() -> None:
    track = {"revise_window": 60}
    t = fluxpy.Tracker(keep_history=False, track=track)
    default = fluxpy.Tracker(track=track)
    h = t.history_horizon
    held, out = [], 0
    for k, f in enumerate(_walkers(3000)):
        r = t.update(f)
        if k < 1500:
            default.update(f)
        if r is not None:
            out += len(r.ended.observations)
            held.append(t.retained())
    # The default keeps every observation; the bounded one what is in view and recent.
    assert default.retained()["observations"] > 2500
    late = held[len(held) // 2 :]
    assert max(r["graph_nodes"] for r in late) <= 4 * 2 * h
    assert max(r["open_tracks"] + r["ended_tracks"] for r in late) <= 10
    assert max(r["observations"] for r in late) <= 10 * h
    assert max(r["events"] for r in late) <= 40
    assert out >= 3000 // 150, out
