"""fluxpy.eval: mask folders, MOT scores, baselines (MOG2, components, IoU tracker), the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import fluxpy
from fluxpy.eval import baselines, cdnet, masks, mot
from fluxpy.eval.__main__ import main

# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def save_png(path: Path, arr: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(arr, dtype=np.uint8)).save(path)


def synth_gt(n: int = 4, size: tuple[int, int] = (24, 32)) -> np.ndarray:
    """(n, H, W) CDnet-coded labels: a square object with a 170 boundary band and a shadow."""
    h, w = size
    gt = np.zeros((n, h, w), np.uint8)
    for t in range(n):
        x0 = 3 + 2 * t
        gt[t, 5:15, x0 : x0 + 10] = 170
        gt[t, 6:14, x0 + 1 : x0 + 9] = 255
        gt[t, 16:20, x0 : x0 + 10] = 50
    return gt


def write_synth_layout(root: Path, gt: np.ndarray) -> Path:
    """The generator's layout: ROOT/gt_masks/000001.png ..."""
    for t, g in enumerate(gt, start=1):
        save_png(root / "gt_masks" / f"{t:06d}.png", g)
    return root


def write_preds(folder: Path, preds: np.ndarray, name: str = "{:06d}.png", start: int = 1) -> Path:
    for t, p in enumerate(preds, start=start):
        save_png(folder / name.format(t), np.where(p, 255, 0))
    return folder


def mot_rows(tracks: dict[int, list[tuple[int, float, float, float, float]]]) -> np.ndarray:
    """{id: [(frame, x, y, w, h), ...]} -> (N, 9) MOT rows."""
    rows = [[f, i, x, y, w, h, 1, 1, 1] for i, boxes in tracks.items() for f, x, y, w, h in boxes]
    return np.array(sorted(rows), dtype=np.float64)


def two_walkers(n: int = 6) -> np.ndarray:
    return mot_rows(
        {
            1: [(f, 10 + 3 * f, 20, 10, 20) for f in range(1, n + 1)],
            2: [(f, 100 - 3 * f, 60, 10, 20) for f in range(1, n + 1)],
        }
    )


# --------------------------------------------------------------------------------------------
# masks
# --------------------------------------------------------------------------------------------


def test_mask_folders_perfect_empty_and_ignored_codes(tmp_path: Path) -> None:
    gt = synth_gt()
    root = write_synth_layout(tmp_path / "scene", gt)
    perfect = write_preds(tmp_path / "out" / "motion", gt == 255)
    s = masks.score_mask_folders(perfect, root)
    assert s.fp == s.fn == 0 and s.tp == int((gt == 255).sum())
    assert s.tn == int(((gt == 0) | (gt == 50)).sum())
    assert s.f_measure == 1.0 and s.recall == 1.0 and s.precision == 1.0 and s.pwc == 0.0

    # The 170 band is ignored; the 50 shadow counts as background.
    band = write_preds(tmp_path / "band", gt >= 170)
    assert masks.score_mask_folders(band, root).f_measure == 1.0
    shadow = write_preds(tmp_path / "shadow", (gt == 255) | (gt == 50))
    assert masks.score_mask_folders(shadow, root).fp == int((gt == 50).sum())

    empty = write_preds(tmp_path / "empty", np.zeros_like(gt, bool))
    s = masks.score_mask_folders(empty, root)
    assert s.tp == s.fp == 0 and s.fn == int((gt == 255).sum())
    assert s.recall == 0.0 and s.f_measure == 0.0

    # Same counts as cdnet.score_frame, frame by frame.
    rng = np.random.default_rng(0)
    noisy = rng.random(gt.shape) < 0.3
    s = masks.score_mask_folders(write_preds(tmp_path / "noisy", noisy), root)
    assert s == sum(cdnet.score_frame(p, g) for p, g in zip(noisy, gt))


def test_mask_folders_rois_numbering_and_formats(tmp_path: Path) -> None:
    gt = synth_gt(n=6)
    root = write_synth_layout(tmp_path / "scene", gt)
    rng = np.random.default_rng(1)
    pred = rng.random(gt.shape) < 0.5
    folder = write_preds(tmp_path / "pred", pred, name="in{:06d}.png")
    roi = np.zeros(gt.shape[1:], bool)
    roi[:, :16] = True
    pairs = masks.pair_mask_folders(folder, root, roi=roi, temporal_roi=(2, 4))
    assert pairs.layout == "synth" and pairs.matched_by == "number" and pairs.frames == [2, 3, 4]
    expected = sum(cdnet.score_frame(pred[i], gt[i], roi) for i in (1, 2, 3))
    assert masks.score_mask_pairs(pairs) == expected

    # GT_DIR may also be the label folder itself; bool (mode "1") and 0/1 predictions work.
    (tmp_path / "bool").mkdir()
    for t, p in enumerate(pred, start=1):
        Image.fromarray(p).save(tmp_path / "bool" / f"{t}.png")  # mode "1"
        save_png(tmp_path / "ones" / f"frame_{t:03d}.png", p.astype(np.uint8))
    total = sum(cdnet.score_frame(p, g) for p, g in zip(pred, gt))
    assert masks.score_mask_folders(tmp_path / "bool", root / "gt_masks") == total
    assert masks.score_mask_folders(tmp_path / "ones", root) == total

    # Names without numbers: paired in sorted order.
    for t, p in enumerate(pred):
        save_png(tmp_path / "named" / f"mask_{'abcdef'[t]}.png", np.where(p, 255, 0))
    pairs = masks.pair_mask_folders(tmp_path / "named", root)
    assert pairs.matched_by == "order"
    assert masks.score_mask_pairs(pairs) == total


def test_mask_folder_errors_name_the_files(tmp_path: Path) -> None:
    gt = synth_gt(n=4)
    root = write_synth_layout(tmp_path / "scene", gt)
    ok = write_preds(tmp_path / "ok", gt == 255)
    with pytest.raises(FileNotFoundError, match="prediction folder not found"):
        masks.score_mask_folders(tmp_path / "nope", root)
    with pytest.raises(FileNotFoundError, match="ground-truth folder not found"):
        masks.score_mask_folders(ok, tmp_path / "nope")
    (tmp_path / "void").mkdir()
    with pytest.raises(FileNotFoundError, match="no prediction mask files"):
        masks.score_mask_folders(tmp_path / "void", root)

    short = write_preds(tmp_path / "short", (gt == 255)[:3])
    with pytest.raises(
        fluxpy.ShapeError,
        match=r"short has no prediction for 1 scored frame: 4 \(gt_masks/000004\.png\)$",
    ):
        masks.score_mask_folders(short, root)
    zero_based = write_preds(tmp_path / "zero", gt == 255, start=0)
    with pytest.raises(fluxpy.ShapeError, match=r"frame: 4 .*ground truth's minus 1: 0-based"):
        masks.score_mask_folders(zero_based, root)
    extra = write_preds(tmp_path / "extra", np.concatenate([gt == 255, gt[:1] == 255]))
    with pytest.raises(
        fluxpy.ShapeError, match=r"no ground truth for 1 prediction in .*extra: 000005\.png$"
    ):
        masks.score_mask_folders(extra, root)
    for t in range(3):
        save_png(tmp_path / "unnamed" / f"m{'abc'[t]}.png", np.zeros(gt.shape[1:]))
    with pytest.raises(fluxpy.ShapeError, match=r"3 predictions .* 4 ground-truth.*000004\.png"):
        masks.score_mask_folders(tmp_path / "unnamed", root)

    big = write_preds(tmp_path / "big", np.zeros((4, 24, 33), bool))
    with pytest.raises(fluxpy.ShapeError, match=r"big/000001\.png is 33x24 .*000001\.png is 32x24"):
        masks.score_mask_folders(big, root)
    with pytest.raises(fluxpy.ShapeError, match="ROI is 5x5"):
        masks.score_mask_folders(ok, root, roi=np.ones((5, 5)))
    grey = write_preds(tmp_path / "grey", gt == 255)
    save_png(grey / "000002.png", np.full(gt.shape[1:], 127))
    with pytest.raises(fluxpy.FormatError, match=r"000002\.png is not binary.*127"):
        masks.score_mask_folders(grey, root)
    dup = write_preds(tmp_path / "dup", gt == 255)
    save_png(dup / "in000001.png", np.zeros(gt.shape[1:]))
    with pytest.raises(fluxpy.FormatError, match="frame number 1"):
        masks.score_mask_folders(dup, root)
    with pytest.raises(fluxpy.ConfigError, match="temporal_roi"):
        masks.score_mask_folders(ok, root, temporal_roi=(3, 2))
    with pytest.raises(fluxpy.ShapeError, match="no ground-truth frame"):
        masks.score_mask_folders(ok, root, temporal_roi=(10, 20))
    bad_gt = write_synth_layout(tmp_path / "badgt", np.full((4, 24, 32), 7, np.uint8))
    with pytest.raises(fluxpy.FormatError, match="not CDnet labels"):
        masks.score_mask_folders(ok, bad_gt)


def cdnet_predictions(seq: cdnet.CdnetSequence, frames: range, folder: Path) -> np.ndarray:
    """Predictions made from the ground truth (moving, plus the 170 band), named like inputs."""
    preds = []
    for f in frames:
        p = cdnet.read_groundtruth(seq.gt_path(f)) >= 170
        p[:8, :8] = True  # a few false positives
        save_png(folder / f"in{f:06d}.png", np.where(p, 255, 0))
        preds.append(p)
    return np.stack(preds)


def test_masks_on_the_shared_cdnet_sequence(shared_data: Path, tmp_path: Path, capsys) -> None:
    folder = shared_data / "cdnet_highway_1_900"
    seq = cdnet.load_cdnet(folder)
    frames = range(seq.temporal_roi[0], seq.temporal_roi[0] + 12)
    preds = cdnet_predictions(seq, frames, tmp_path / "pred")

    pairs = masks.pair_mask_folders(tmp_path / "pred", folder, temporal_roi=(frames[0], frames[-1]))
    assert pairs.layout == "cdnet" and pairs.frames == list(frames)
    assert np.array_equal(pairs.roi, seq.roi)
    sub = seq._replace(temporal_roi=(frames[0], frames[-1]))
    expected = cdnet.score_sequence({f - 1: p for f, p in zip(frames, preds)}, sub)
    assert masks.score_mask_pairs(pairs) == expected
    assert expected.fn == 0 and expected.fp > 0

    out_json = tmp_path / "scores.json"
    argv = ["masks", str(tmp_path / "pred"), str(folder), "--temporal-roi", "470", "481"]
    assert main([*argv, "--json", str(out_json)]) == 0
    out = capsys.readouterr().out
    assert "cdnet layout, matched by number, 12 frames (470..481)" in out
    assert f"F-measure  {expected.f_measure:10.4f}".split() == out.splitlines()[-1].split()
    data = json.loads(out_json.read_text())
    assert data["frames"] == 12 and data["scores"]["fp"] == expected.fp
    assert data["scores"]["f_measure"] == pytest.approx(expected.f_measure)

    # Without --temporal-roi, temporalROI.txt (470..900) is used: most predictions are missing.
    assert main(["masks", str(tmp_path / "pred"), str(folder)]) == 1
    err = capsys.readouterr().err
    assert "has no prediction for 419 scored frames of the temporal ROI 470..900" in err
    assert err.startswith("error: ") and "482 (groundtruth/gt000482.png)" in err
    assert "(419 in all)" in err and "Traceback" not in err


# --------------------------------------------------------------------------------------------
# MOT
# --------------------------------------------------------------------------------------------


def test_mot_perfect_empty_and_switch() -> None:
    gt = two_walkers()
    s = mot.score_mot(gt.copy(), gt)
    assert s["mota"] == 1.0 and s["idf1"] == 1.0 and s["idp"] == 1.0 and s["idr"] == 1.0
    assert s["motp"] == pytest.approx(1.0)  # mean IoU of the matches
    assert s["num_switches"] == s["num_false_positives"] == s["num_misses"] == 0
    assert s["mostly_tracked"] == 2 and s["mostly_lost"] == 0
    assert s["num_frames"] == 6 and s["num_objects"] == 12 and s["num_unique_objects"] == 2
    assert list(s) == list(mot.MOT_METRICS)
    assert all(isinstance(s[k], int) for k in ("num_switches", "num_misses", "mostly_tracked"))

    s = mot.score_mot(np.zeros((0, 9)), gt)
    assert s["num_misses"] == 12 and s["num_false_positives"] == 0
    assert s["mota"] == 0.0 and s["idf1"] == 0.0 and s["mostly_lost"] == 2

    # The two predicted ids swap from frame 4 on: both objects change hypothesis once.
    swapped = gt.copy()
    late = swapped[:, 0] >= 4
    swapped[late, 1] = 3 - swapped[late, 1]
    s = mot.score_mot(swapped, gt)
    assert s["num_switches"] == 2 and s["num_misses"] == s["num_false_positives"] == 0
    assert s["mota"] == pytest.approx(1 - 2 / 12)
    assert s["idf1"] == pytest.approx(0.5)

    # Boxes shifted to IoU 1/3 are no match at 0.5, a match at 0.3; MOTP is their mean IoU.
    shifted = gt.copy()
    shifted[:, 2] += 5  # 10 px wide: overlap 5, union 15
    s = mot.score_mot(shifted, gt)
    assert s["num_misses"] == 12 and s["num_false_positives"] == 12
    s = mot.score_mot(shifted, gt, iou_threshold=0.3)
    assert s["mota"] == 1.0 and s["motp"] == pytest.approx(1 / 3)


def test_mot_read_write_round_trip(tmp_path: Path) -> None:
    rows = two_walkers()
    rows[0, 2] = 12.345678901234
    rows[1, 6] = 0.25
    path = tmp_path / "gt.txt"
    mot.write_mot(path, rows)
    assert path.read_text().splitlines()[0].startswith("1,1,12.345678901234,20,10,20,1,1,1")
    back = mot.read_mot(path)
    assert back.shape == (12, 9) and np.array_equal(back, rows)

    path.write_text("1,1,10,20,5,6\n\n# comment\n2,1,11,20,5,6\n")
    six = mot.read_mot(path)
    assert np.array_equal(six[:, 6:], [[1, -1, -1], [1, -1, -1]])
    path.write_text("1 3 10 20 5 6 0.9 -1 -1 -1\n")  # MOT15 (world coordinates), spaces
    assert mot.read_mot(path).tolist() == [[1, 3, 10, 20, 5, 6, 0.9, -1, -1]]
    path.write_text("")
    assert mot.read_mot(path).shape == (0, 9)
    assert mot.as_mot_rows([]).shape == (0, 9)


def test_mot_bad_inputs(tmp_path: Path) -> None:
    path = tmp_path / "bad.txt"
    with pytest.raises(FileNotFoundError, match="MOT file not found"):
        mot.read_mot(path)
    path.write_text("1,1,10,20,5,6,1,1,1\n2,1,10,20,5,6\n")
    with pytest.raises(fluxpy.FormatError, match=r"bad\.txt:2: 6 fields, but line 1 has 9"):
        mot.read_mot(path)
    path.write_text("1,1,10,20,5,6,1,1,1\n2,1,ten,20,5,6,1,1,1\n")
    with pytest.raises(fluxpy.FormatError, match=r"bad\.txt:2: not numeric"):
        mot.read_mot(path)
    path.write_text("1,1,10,20,5,6,1,1\n")
    with pytest.raises(fluxpy.ShapeError, match="8 fields"):
        mot.read_mot(path)
    path.write_text("1,1,10,20,5,6\n1.5,1,10,20,5,6\n")
    with pytest.raises(fluxpy.FormatError, match=r"bad\.txt:2 has a frame or id"):
        mot.read_mot(path)
    with pytest.raises(fluxpy.FormatError, match="negative box size"):
        mot.as_mot_rows([[1, 1, 0, 0, -3, 4]])
    with pytest.raises(fluxpy.ShapeError, match=r"\(N, 6\)"):
        mot.as_mot_rows(np.zeros((3, 4)))
    gt = two_walkers()
    with pytest.raises(fluxpy.FormatError, match="id 1 appears more than once in frame 1"):
        mot.score_mot(np.vstack([gt, gt[:1]]), gt)
    with pytest.raises(fluxpy.ConfigError, match="iou_threshold"):
        mot.score_mot(gt, gt, iou_threshold=0.0)
    assert issubclass(fluxpy.FormatError, (fluxpy.FluxError, ValueError))


def test_box_iou() -> None:
    iou = mot.box_iou([[0, 0, 10, 10], [0, 0, 0, 0]], [[5, 0, 10, 10], [20, 20, 2, 2]])
    assert iou == pytest.approx(np.array([[50 / 150, 0], [0, 0]]))
    assert mot.box_iou([], [[0, 0, 1, 1]]).shape == (0, 1)


def test_mot_cli(tmp_path: Path, capsys) -> None:
    gt = two_walkers()
    mot.write_mot(tmp_path / "gt.txt", gt)
    mot.write_mot(tmp_path / "pred.txt", gt[gt[:, 1] == 1])
    out_json = tmp_path / "mot.json"
    argv = ["mot", str(tmp_path / "pred.txt"), str(tmp_path / "gt.txt"), "--iou", "0.5"]
    assert main([*argv, "--json", str(out_json)]) == 0
    out = capsys.readouterr().out
    assert "(match: IoU >= 0.5)" in out
    lines = {line.rsplit(None, 1)[0].strip(): line.split()[-1] for line in out.splitlines()[1:]}
    assert lines["MOTA"] == "0.5000" and lines["Misses"] == "6" and lines["ID switches"] == "0"
    assert lines["MOTP (mean IoU)"] == "1.0000" and lines["Mostly lost"] == "1"
    data = json.loads(out_json.read_text())
    assert data["scores"]["num_misses"] == 6 and "mean IoU" in data["motp_definition"]

    # An empty result: no hypotheses, so IDP and precision are undefined: null in JSON.
    (tmp_path / "empty.txt").write_text("")
    argv = ["mot", str(tmp_path / "empty.txt"), str(tmp_path / "gt.txt"), "--json", str(out_json)]
    assert main(argv) == 0
    assert "nan" in capsys.readouterr().out
    data = json.loads(out_json.read_text())
    assert data["scores"]["idp"] is None and data["scores"]["num_misses"] == 12

    assert main(["mot", str(tmp_path / "missing.txt"), str(tmp_path / "gt.txt")]) == 1
    assert capsys.readouterr().err.startswith("error: MOT file not found")

    # The real entry point, in a fresh interpreter.
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fluxpy.eval",
            "mot",
            str(tmp_path / "gt.txt"),
            str(tmp_path / "gt.txt"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert "IDF1" in proc.stdout and "1.0000" in proc.stdout
    (tmp_path / "junk.txt").write_text("a,b,c\n")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fluxpy.eval",
            "mot",
            str(tmp_path / "junk.txt"),
            str(tmp_path / "gt.txt"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (
        proc.returncode == 1
        and proc.stderr.startswith("error: ")
        and "Traceback" not in proc.stderr
    )


def test_importing_eval_loads_no_optional_dependency() -> None:
    code = (
        "import sys, fluxpy.eval as e\n"
        "e.masks, e.mot, e.baselines, e.cdnet\n"
        "import fluxpy.eval.__main__\n"
        "print(sorted(m for m in ('cv2', 'scipy', 'motmetrics', 'pandas') if m in sys.modules))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


# --------------------------------------------------------------------------------------------
# baselines
# --------------------------------------------------------------------------------------------


def square_video(n: int = 30, enter: int = 8, size: tuple[int, int] = (48, 64)) -> np.ndarray:
    """(n, H, W) uint8: textured static background with mild noise; from frame `enter` a bright
    12x12 square moves right by 2 px / frame."""
    h, w = size
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:h, 0:w]
    background = 60 + 20 * np.sin(xx / 5.0) * np.cos(yy / 7.0)
    video = background + rng.normal(0, 1.0, (n, h, w))
    for t in range(enter, n):
        x0 = 2 * (t - enter)
        video[t, 18:30, x0 : x0 + 12] += 120
    return np.clip(np.round(video), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("colour", [False, True])
def test_mog2_finds_a_moving_square(colour: bool) -> None:
    pytest.importorskip("cv2")
    video = square_video()
    frames = np.stack([video, video // 2, video // 3], axis=-1) if colour else video
    m = baselines.mog2_masks(frames)
    assert m.dtype == np.bool_ and m.shape == video.shape
    assert m[0].all()  # the model is empty before the first frame
    for t in range(12, 30):
        x0 = 2 * (t - 8)
        square = np.zeros(m.shape[1:], bool)
        square[18:30, x0 : x0 + 12] = True
        near = np.zeros_like(square)
        near[14:34, max(x0 - 6, 0) : x0 + 16] = True
        assert m[t][square].mean() > 0.9, t
        assert m[t][~near].mean() < 0.01, t
    raw = baselines.mog2_masks(frames, paper_settings=False, postprocess=False)
    assert raw.shape == video.shape and raw.dtype == np.bool_


def test_mog2_uses_the_paper_settings() -> None:
    cv2 = pytest.importorskip("cv2")
    video = square_video(n=16)
    rgb = np.stack([video, video // 2, 255 - video], axis=-1)

    def by_hand(frames: np.ndarray, gen: float) -> np.ndarray:
        mog = cv2.createBackgroundSubtractorMOG2(history=50, varThreshold=4.0, detectShadows=False)
        mog.setNMixtures(4)
        mog.setVarThresholdGen(gen)
        mog.setBackgroundRatio(0.7)
        mog.setComplexityReductionThreshold(0.0)
        return np.stack(
            [mog.apply(np.ascontiguousarray(f), learningRate=0.02) != 0 for f in frames]
        )

    assert np.array_equal(baselines.mog2_masks(video, postprocess=False), by_hand(video, 4.0))
    bgr = rgb[..., ::-1]
    assert np.array_equal(baselines.mog2_masks(rgb, postprocess=False), by_hand(bgr, 4.0))
    got = baselines.mog2_masks(video, postprocess=False, overrides={"varThresholdGen": 9.0})
    assert np.array_equal(got, by_hand(video, 9.0))
    with pytest.raises(fluxpy.ConfigError, match=r"unknown MOG2 settings \['K'\]"):
        baselines.mog2_masks(video, overrides={"K": 4})
    post = baselines.mog2_masks(video)
    assert all(
        np.array_equal(p, baselines.postprocess_mask(r)) for p, r in zip(post, by_hand(video, 4))
    )


def test_mog2_bad_inputs() -> None:
    pytest.importorskip("cv2")
    with pytest.raises(fluxpy.ShapeError, match=r"\(T, H, W\) .* \(T, H, W, 3\)"):
        baselines.mog2_masks(np.zeros((4, 8, 8, 2), np.uint8))
    with pytest.raises(fluxpy.ShapeError, match="no pixels"):
        baselines.mog2_masks(np.zeros((4, 0, 8), np.uint8))
    with pytest.raises(fluxpy.DtypeError, match="uint16"):
        baselines.mog2_masks(np.zeros((4, 8, 8), np.uint16))
    with pytest.raises(fluxpy.NonFiniteError):
        baselines.mog2_masks(np.full((2, 8, 8), np.nan, np.float32))


def test_postprocessing_is_the_detector_default() -> None:
    config = fluxpy.FluxTensor().config
    for key, value in baselines.FGM_POSTPROCESS.items():
        assert config[key] == value
    m = np.zeros((20, 20), bool)
    m[4:12, 4:12] = True
    m[7, 7] = False  # a hole
    m[16, 16] = True  # a speck under 20 px
    out = baselines.postprocess_mask(m)
    assert out[7, 7] and not out[16, 16] and out[4:12, 4:12].all()


def test_connected_components_boxes() -> None:
    m = np.zeros((3, 20, 30), bool)
    m[1, 2:7, 3:9] = True  # 30 px
    m[1, 10, 20] = m[1, 11, 21] = True  # diagonal neighbours: one 8-connected blob of 2 px
    boxes = baselines.connected_components_boxes(m, min_area=0)
    assert boxes == [[], [(3, 2, 6, 5), (20, 10, 2, 2)], []]
    assert baselines.connected_components_boxes(m[1]) == [(3, 2, 6, 5)]  # min_area 20
    with pytest.raises(fluxpy.ConfigError, match="min_area"):
        baselines.connected_components_boxes(m, min_area=-1)
    with pytest.raises(fluxpy.ShapeError):
        baselines.connected_components_boxes(np.zeros(5))


def test_iou_tracker_ids() -> None:
    # One box at constant velocity: one id for the whole run.
    boxes = [[(5 + 4 * t, 10, 10, 12)] for t in range(15)]
    rows = baselines.iou_tracker(boxes)
    assert rows.shape == (15, 9) and set(rows[:, 1]) == {1}
    assert rows[:, 0].tolist() == list(range(1, 16))
    assert np.array_equal(rows[:, 2:6], np.array([b[0] for b in boxes], float))

    # Two separated boxes: two ids, each kept.
    boxes = [[(5 + 2 * t, 10, 10, 12), (60 - 2 * t, 40, 10, 12)] for t in range(10)]
    rows = baselines.iou_tracker(boxes)
    assert set(rows[:, 1]) == {1, 2}
    for tid, y in ((1, 10), (2, 40)):
        assert set(rows[rows[:, 1] == tid, 3]) == {y}

    # The velocity carries a track over a gap (up to max_age frames): the box is 12 px further
    # on after 3 frames, no overlap with its last box, but matched by the predicted position.
    boxes = [[(5 + 4 * t, 10, 10, 12)] if t not in (5, 6) else [] for t in range(12)]
    assert set(baselines.iou_tracker(boxes, max_age=3)[:, 1]) == {1}
    boxes = [[(5 + 4 * t, 10, 10, 12)] if not 4 < t < 9 else [] for t in range(12)]
    assert set(baselines.iou_tracker(boxes, max_age=3)[:, 1]) == {1, 2}  # gap of 4 > max_age

    # Tracker output scores perfectly against its own ground truth.
    gt = baselines.iou_tracker([[(5 + 2 * t, 10, 10, 12)] for t in range(8)])
    assert mot.score_mot(gt, gt)["idf1"] == 1.0

    assert baselines.iou_tracker([[], []]).shape == (0, 9)
    with pytest.raises(fluxpy.ConfigError, match="max_age"):
        baselines.iou_tracker([], max_age=-1)
    with pytest.raises(fluxpy.ConfigError, match="iou_threshold"):
        baselines.iou_tracker([], iou_threshold=1.5)
    with pytest.raises(fluxpy.ShapeError, match="frame 1"):
        baselines.iou_tracker([[(0, 0, 2, 2)], [(0, 0, 2)]])


def test_mog2_boxes_tracker_pipeline() -> None:
    pytest.importorskip("cv2")
    m = baselines.mog2_masks(square_video())
    rows = baselines.iou_tracker(baselines.connected_components_boxes(m[12:]))
    # After warm-up: the square is one blob and keeps one id.
    assert set(rows[:, 1]) == {1} and rows.shape[0] == 18
