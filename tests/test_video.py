"""Video files in and out: fluxpy.frames, track_video on paths, viz.overlay_video.

The videos are written by the real ffmpeg program (never a mock) and read back with PyAV;
tests skip, saying why, where either is missing.
"""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import fluxpy
from fluxpy import synth, viz
from fluxpy.eval import cdnet, mot

HAVE_FFMPEG = shutil.which("ffmpeg") is not None and shutil.which("ffprobe") is not None
needs_ffmpeg = pytest.mark.skipif(
    not HAVE_FFMPEG, reason="ffmpeg and ffprobe are not on PATH (apt-get install ffmpeg)"
)


@pytest.fixture
def av():
    """PyAV, or a skip saying how to install it."""
    return pytest.importorskip("av", reason="PyAV is not installed (pip install fluxpy[video])")


def ffmpeg_encode(frames: np.ndarray, path: Path, pix_fmt: str, codec: list[str], fps: int = 30):
    """Pipes raw frames into the ffmpeg program."""
    t, h, w = frames.shape[:3]
    cmd = ["ffmpeg", "-hide_banner", "-v", "error", "-y", "-f", "rawvideo"]
    cmd += ["-pix_fmt", pix_fmt, "-s", f"{w}x{h}", "-framerate", str(fps), "-i", "-"]
    subprocess.run([*cmd, *codec, str(path)], input=frames.tobytes(), check=True)


H264 = ["-c:v", "libx264", "-crf", "18", "-pix_fmt", "yuv420p"]


def ffprobe(path: Path) -> dict[str, str]:
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
         "stream=width,height,nb_read_frames,avg_frame_rate", "-of", "default=nw=1", str(path)],
        capture_output=True, text=True, check=True,
    ).stdout
    return dict(line.split("=", 1) for line in out.split())


@pytest.fixture(scope="module")
def crossing():
    return synth.scene("crossing", n_frames=90, size=(240, 320))


def write_pngs(frames: np.ndarray, folder: Path) -> None:
    folder.mkdir()
    for k, f in enumerate(frames):
        Image.fromarray(f).save(folder / f"frame{k + 1}.png")


@needs_ffmpeg
def test_h264_videos_track_like_the_arrays(av, crossing, tmp_path):
    ir, rgb = tmp_path / "ir.mp4", tmp_path / "rgb.mkv"
    ffmpeg_encode(crossing.ir, ir, "gray", H264)
    ffmpeg_encode(crossing.rgb, rgb, "rgb24", H264)
    gt = crossing.to_mot()
    # The flux tensors' own masks, whose windows average the compression's changes away.
    flux_masks = {"background_match_sigmas": 0.0}
    _, from_arrays = fluxpy.track_video(crossing.ir, crossing.rgb, motion=flux_masks)
    frames, from_videos = fluxpy.track_video(ir, rgb, motion=flux_masks)
    assert [f.index for f in frames] == list(range(90))
    a = mot.score_mot(from_arrays.mot_rows(), gt)["mota"]
    b = mot.score_mot(from_videos.mot_rows(), gt)["mota"]
    assert a > 0.8
    assert abs(a - b) <= 0.01, (a, b)
    # The defaults judge each pixel against the background, which H.264 changes beside
    # moving objects: there they tighten less, and the tracks are no worse than without.
    _, tightened = fluxpy.track_video(ir, rgb)
    c = mot.score_mot(tightened.mot_rows(), gt)["mota"]
    assert c >= b - 0.005, (b, c)


@needs_ffmpeg
def test_h264_flicker_on_static_edges_stays_out_of_the_tracks(av, tmp_path):
    # H.264 flickers on the shadows scene's dark pole for tens of frames; the visible
    # detector's threshold, looking at its trace away from the objects, keeps most of it
    # out (MOTA 0.86 before, 0.96 after).
    scene = synth.scene("shadows", n_frames=90, size=(240, 320), seed=0)
    ir, rgb = tmp_path / "ir.mp4", tmp_path / "rgb.mp4"
    ffmpeg_encode(scene.ir, ir, "gray", H264)
    ffmpeg_encode(scene.rgb, rgb, "rgb24", H264)
    gt = scene.to_mot()
    _, from_arrays = fluxpy.track_video(scene.ir, scene.rgb)
    _, from_videos = fluxpy.track_video(ir, rgb)
    a = mot.score_mot(from_arrays.mot_rows(), gt)["mota"]
    b = mot.score_mot(from_videos.mot_rows(), gt)["mota"]
    assert a > 0.99
    assert b >= a - 0.06, (a, b)


# At crf 23 H.264 drops the IR noise: most of the frame is frozen and the rest flickers as
# blocks are refreshed. The noise estimate falls tenfold; the IR threshold, also following
# the tail of its trace away from the objects, keeps the refreshes out (MOTA -4.8 fused and
# -6.7 IR alone before, 0.87 and 0.86 after: whole blocks of the frame were tracked).
FROZEN = ["-c:v", "libx264", "-crf", "23", "-pix_fmt", "yuv420p"]
# A recorder starts a new group of pictures every second: the intra-coded frame changes the
# coding noise of the whole frame at once, and the P-frames after it carry several times
# the noise of those before. The threshold follows the trace away from the objects up
# within a few frames (MOTA 0.24 fused and 0.26 IR alone before, 0.84 and 0.79 after: the
# level rose by a factor 2 in 16 frames whatever the evidence, and most of the frame was
# motion for tens of frames after a keyframe).
KEYFRAMES = ["-c:v", "libx264", "-crf", "23", "-g", "30", "-pix_fmt", "yuv420p"]


@pytest.mark.parametrize("motion", ["fused", "ir"])
@pytest.mark.parametrize(
    ("codec", "least"), [(FROZEN, 0.8), (KEYFRAMES, 0.7)], ids=["frozen", "keyframes"]
)
@needs_ffmpeg
def test_a_recorder_s_compression_leaves_the_objects_tracked(
    av, crossing, tmp_path, motion, codec, least
):
    ir, rgb = tmp_path / "ir.mp4", tmp_path / "rgb.mp4"
    ffmpeg_encode(crossing.ir, ir, "gray", codec)
    ffmpeg_encode(crossing.rgb, rgb, "rgb24", codec)
    _, result = fluxpy.track_video(ir, rgb, motion={"source": motion})
    mota = mot.score_mot(result.mot_rows(), crossing.to_mot())["mota"]
    assert mota > least, mota


@needs_ffmpeg
def test_frames_of_folders_and_videos(av, crossing, tmp_path):
    folder = tmp_path / "ir"
    write_pngs(crossing.ir[:12], folder)
    # Natural order: frame2 before frame10.
    got = list(fluxpy.frames(folder))
    assert len(got) == 12
    for k, f in enumerate(got):
        assert f.dtype == np.uint8 and f.shape == (240, 320)
        np.testing.assert_array_equal(f, crossing.ir[k])
    colour = tmp_path / "rgb"
    write_pngs(crossing.rgb[:3], colour)
    assert [f.shape for f in fluxpy.frames(colour)] == [(240, 320, 3)] * 3
    # H.264 keeps the IR within a few grey levels; YUV video is colour unless grey=True.
    video = tmp_path / "ir.mkv"
    ffmpeg_encode(crossing.ir[:12], video, "gray", H264, fps=25)
    assert fluxpy.frame_rate(video) == 25.0
    assert fluxpy.frame_rate(folder) is None
    rgb_frames = list(fluxpy.frames(video))
    assert rgb_frames[0].shape == (240, 320, 3) and rgb_frames[0].dtype == np.uint8
    grey = np.stack(list(fluxpy.frames(video, grey=True)))
    assert grey.shape == (12, 240, 320) and grey.dtype == np.uint8
    # crf 18 smooths the sensor noise away (a few levels) but keeps the levels: no offset
    # nor scaling from the YUV range.
    err = grey.astype(int) - crossing.ir[:12].astype(int)
    assert np.abs(err).mean() < 3.0, np.abs(err).mean()
    assert abs(err.mean()) < 0.5, err.mean()


@needs_ffmpeg
def test_ffv1_gray16_gives_16_bit_frames(av, tmp_path):
    rng = np.random.default_rng(3)
    frames = rng.integers(0, 65536, (5, 48, 64), dtype=np.uint16).astype("<u2")
    video = tmp_path / "ir16.mkv"
    ffmpeg_encode(frames, video, "gray16le", ["-c:v", "ffv1", "-pix_fmt", "gray16le"])
    got = np.stack(list(fluxpy.frames(video)))
    assert got.dtype == np.uint16
    np.testing.assert_array_equal(got, frames)  # FFV1 is lossless


@needs_ffmpeg
def test_a_truncated_video_gives_its_frames_with_a_warning(av, crossing, tmp_path):
    whole = tmp_path / "whole.mp4"
    # moov atom first, so that a cut file still opens.
    ffmpeg_encode(crossing.ir[:20], whole, "gray", [*H264, "-movflags", "+faststart"])
    data = whole.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) * 6 // 10])
    with pytest.warns(RuntimeWarning, match="cut.mp4 is truncated or damaged"):
        got = list(fluxpy.frames(cut, grey=True))
    assert 1 <= len(got) < 20


@needs_ffmpeg
def test_bad_inputs_raise_flux_errors(av, tmp_path):
    with pytest.raises(FileNotFoundError, match="input not found"):
        list(fluxpy.frames(tmp_path / "nope.mp4"))
    junk = tmp_path / "junk.mp4"
    junk.write_text("not a video\n")
    with pytest.raises(fluxpy.FormatError, match="cannot read the video .*junk.mp4"):
        list(fluxpy.frames(junk))
    sound = tmp_path / "sound.mka"
    subprocess.run(
        ["ffmpeg", "-v", "error", "-y", "-f", "lavfi", "-i", "sine=duration=0.5", str(sound)],
        check=True,
    )
    with pytest.raises(fluxpy.FormatError, match="sound.mka holds no video stream"):
        list(fluxpy.frames(sound))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(fluxpy.FormatError, match="no images in"):
        list(fluxpy.frames(empty))
    # IR and RGB of different lengths.
    ir = tmp_path / "ir"
    write_pngs(np.zeros((4, 48, 64), np.uint8), ir)
    with pytest.raises(fluxpy.ShapeError, match="rgb ends after 3 frames"):
        fluxpy.track_video(ir, _colour_folder(tmp_path, 3))


def _colour_folder(tmp_path: Path, n: int) -> Path:
    folder = tmp_path / "rgb"
    write_pngs(np.zeros((n, 48, 64, 3), np.uint8), folder)
    return folder


def test_missing_pyav_says_how_to_install_it(tmp_path, monkeypatch):
    video = tmp_path / "x.mp4"
    video.write_bytes(b"\0" * 16)
    monkeypatch.setitem(sys.modules, "av", None)  # import av now raises ImportError
    with pytest.raises(fluxpy.MissingDependencyError, match=r"pip install fluxpy\[video\]") as e:
        list(fluxpy.frames(video))
    assert isinstance(e.value, ImportError) and isinstance(e.value, fluxpy.FluxError)


# Real recordings through a recorder's H.264 (crf 23, a keyframe every second). The IR
# detector's noise sigma comes from its threshold's level, which on such video follows the
# codec's refreshes of frozen blocks; a pixel of still ground strays less from its
# background, and the smear the flux tensor's windows leave around a moving object, which
# the tightening removes, more. The tightening's IR limit is now the spread of still
# ground's IR (before: the OTCBVS walker covered by one id in 0.933 of the frames, CDnet
# FGR F 0.756; after 0.960 and 0.847; MOG2 with post-processing 0.832 on the same video).
@needs_ffmpeg
def test_a_recorded_thermal_and_colour_walk_keeps_its_walker(av, shared_data, tmp_path):
    folder = shared_data / "otcbvs03_person1"
    with open(folder / "gt_boxes.csv", newline="") as f:
        rows = list(csv.DictReader(f))

    def read(key: str, mode: str) -> np.ndarray:
        return np.stack([np.asarray(Image.open(folder / r[key]).convert(mode)) for r in rows])

    ir, rgb = tmp_path / "ir.mp4", tmp_path / "rgb.mp4"
    ffmpeg_encode(read("ir_file", "L"), ir, "gray", KEYFRAMES)
    ffmpeg_encode(read("rgb_file", "RGB"), rgb, "rgb24", KEYFRAMES)
    _, result = fluxpy.track_video(ir, rgb)
    pred = result.mot_rows()
    ids = []
    for t, r in enumerate(rows):
        here = pred[pred[:, 0] == t + 1]
        gt = np.array([[float(r[k]) for k in ("x", "y", "w", "h")]])
        iou = mot.box_iou(gt, here[:, 2:6])[0] if len(here) else np.zeros(1)
        ids.append(int(here[np.argmax(iou), 1]) if iou.max() >= 0.5 else None)
    n_main = max(Counter(i for i in ids if i is not None).values(), default=0)
    assert n_main >= 0.945 * len(rows), n_main / len(rows)


@needs_ffmpeg
def test_recorded_highway_cars_keep_tight_masks(av, shared_data, tmp_path):
    # A visible camera only: the colour video's luma stands in for the IR, as a user with
    # one camera runs the Tracker.
    seq = cdnet.load_cdnet(shared_data / "cdnet_highway_1_900")
    colour = np.stack([np.asarray(Image.open(p).convert("RGB")) for p in seq.input_paths])
    video = tmp_path / "highway.mp4"
    ffmpeg_encode(colour, video, "rgb24", KEYFRAMES)
    tracker = fluxpy.Tracker(roi=seq.roi)
    results = []
    for rgb in fluxpy.frames(video):
        results.append(tracker.update(np.asarray(Image.fromarray(rgb).convert("L")), rgb))
    results = [r for r in results if r is not None] + list(tracker.finish().frames)
    assert len(results) == len(seq.input_paths)
    regions = [r.regions > 0 for r in sorted(results, key=lambda r: r.index)]
    scores = cdnet.score_sequence(regions, seq)
    assert scores.f_measure >= 0.82, scores


@needs_ffmpeg
def test_overlay_video_writes_every_frame_at_the_rate(av, tmp_path):
    sc = synth.scene("crossing", n_frames=24, size=(121, 161))  # odd: padded to even
    frames, _ = fluxpy.track_video(sc.ir, sc.rgb)
    out = tmp_path / "overlay.mp4"
    assert viz.overlay_video(out, sc.rgb, frames, fps=12.5) == 24
    info = ffprobe(out)
    assert (info["width"], info["height"], info["nb_read_frames"]) == ("162", "122", "24")
    assert info["avg_frame_rate"] == "25/2"
    # The first picture is track_overlay's, through a lossy codec.
    first = next(fluxpy.frames(out))[:121, :161].astype(int)
    want = viz.track_overlay(sc.rgb[0], frames[0].labels, frames[0].objects, scale=1)
    assert np.abs(first - want.astype(int)).mean() < 4
    # Too few frames: an error, nothing published, no temporary file left.
    bad = tmp_path / "bad.mp4"
    with pytest.raises(fluxpy.ShapeError, match="frames ends after 10 frames"):
        viz.overlay_video(bad, sc.rgb[:10], frames)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["overlay.mp4"]


def test_tracker_fps_scales_the_time_like_settings():
    base = fluxpy.Tracker().config["track"]
    assert fluxpy.Tracker(fps=30).config["track"] == base
    fast = fluxpy.Tracker(fps=60).config["track"]
    assert (fast["max_coast"], fast["min_duration"]) == (2 * base["max_coast"], 16)
    assert fast["accel_sigma"] == pytest.approx(base["accel_sigma"] / 4)
    with pytest.raises(fluxpy.ConfigError, match="fps must be"):
        fluxpy.Tracker(fps=0)
