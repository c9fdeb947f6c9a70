"""fluxpy.ray on a real local Ray (no mocks): archives as tasks with outputs byte-identical to
``fluxtrack track``, a worker killed mid-sequence, live streams through actors equal to a
local Tracker frame by frame, a dead actor, read-only frames, and the ImportError without
Ray."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import fluxpy
from fluxpy import synth

ROOT = Path(__file__).resolve().parents[1]
SIZE = (120, 160)
SCENES = (("crossing", 48, 1), ("side_by_side", 48, 2), ("traffic", 40, 3))


def write_sequence(folder: Path, name: str, n: int, seed: int) -> Path:
    """A generated scene in the layout ``fluxtrack synth`` writes (ir/, rgb/ from 000001)."""
    s = synth.scene(name, n_frames=n, size=SIZE, seed=seed)
    for sub in ("ir", "rgb"):
        (folder / sub).mkdir(parents=True)
    for t in range(n):
        Image.fromarray(s.ir[t]).save(folder / "ir" / f"{t + 1:06d}.png")
        Image.fromarray(s.rgb[t]).save(folder / "rgb" / f"{t + 1:06d}.png")
    return folder


def fluxtrack_binary() -> Path | None:
    """The ``fluxtrack`` command built by cargo (``cargo test`` builds target/debug's)."""
    dirs = [Path(os.environ["CARGO_TARGET_DIR"])] if "CARGO_TARGET_DIR" in os.environ else []
    dirs.append(ROOT / "target")
    # The newest build: `cargo test` (CI) rebuilds target/debug's, an older release may lag.
    built = [d / p / "fluxtrack" for d in dirs for p in ("release", "debug")]
    built = [exe for exe in built if exe.is_file()]
    if built:
        return max(built, key=lambda exe: exe.stat().st_mtime)
    found = shutil.which("fluxtrack")
    return Path(found) if found else None


def reference(seq: Path, out: Path) -> Path:
    """``fluxtrack track --ir SEQ/ir --rgb SEQ/rgb --out OUT``, by the command when it is
    built, else by the same code in this process (fluxpy.track_folder)."""
    exe = fluxtrack_binary()
    argv = ["--ir", str(seq / "ir"), "--rgb", str(seq / "rgb"), "--out", str(out)]
    if exe is not None:
        subprocess.run([str(exe), "track", *argv], check=True, capture_output=True)
    else:
        fluxpy._fluxpy.track_folder(argv)
    return out


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` (hidden ones too) by relative path, with its bytes."""
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def assert_same_tree(got: Path, want: Path) -> None:
    a, b = tree(got), tree(want)
    assert sorted(a) == sorted(b)
    assert {"tracks.txt", "events.json"} <= set(a)
    assert sum(k.startswith("masks/") for k in a) == sum(k.startswith("motion/") for k in a) > 0
    differing = [k for k in a if a[k] != b[k]]
    assert not differing, f"{len(differing)} files differ, e.g. {differing[:3]}"


@pytest.fixture(scope="module")
def ray_session():
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install fluxpy[ray])")
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        log_to_driver=False,
        configure_logging=False,
    )
    try:
        yield ray
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("scenes")
    return {name: write_sequence(root / name, name, n, seed) for name, n, seed in SCENES}


@pytest.fixture(scope="module")
def references(scenes, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("cli")
    return {name: reference(seq, root / name) for name, seq in scenes.items()}


def test_track_sequences_match_the_cli_and_report_failures(
    ray_session, scenes, references, tmp_path
) -> None:
    from fluxpy.ray import track_sequences

    out = tmp_path / "out"
    # An earlier result is replaced as a whole.
    (out / "traffic").mkdir(parents=True)
    (out / "traffic" / "stale.txt").write_text("from an earlier run")
    bad = tmp_path / "empty_seq" / "ir"
    bad.mkdir(parents=True)
    seen: list[tuple[str, int, int]] = []
    summaries = track_sequences(
        [*scenes.values(), bad.parent],
        out,
        progress=lambda s, done, total: seen.append((s.name, done, total)),
    )
    assert [s.name for s in summaries] == [*scenes, "empty_seq"]
    assert sorted(done for _, done, _ in seen) == [1, 2, 3, 4] and {t for *_, t in seen} == {4}
    for s in summaries[:3]:
        assert s.ok, s.error
        assert_same_tree(out / s.name, references[s.name])
        n = dict((name, n) for name, n, _ in SCENES)[s.name]
        assert s.frames == n and s.fps > 0 and s.objects >= 1
        assert s.events["appearance"] >= 1 and s.out == str(out / s.name)
        assert s.details["stage_seconds"]["motion"] > 0
        io = s.details["io_seconds"]
        assert io["read"] > 0 and io["write"] > 0 and min(io.values()) >= 0
        assert 0 < s.wall_seconds <= s.task_seconds and s.cpu_seconds > 0
    failed = summaries[3]
    assert not failed.ok and "no images" in failed.error and failed.frames == 0
    assert not (out / "empty_seq").exists()
    # Nothing hidden is left: no staging folder, no replaced copy.
    assert sorted(p.name for p in out.iterdir()) == sorted(scenes)


def test_a_worker_killed_mid_sequence_is_retried(ray_session, tmp_path) -> None:
    from fluxpy.ray import track_sequences

    seq = write_sequence(tmp_path / "long", "crossing", 120, 7)
    want = reference(seq, tmp_path / "cli")
    out = tmp_path / "out"
    out.mkdir()
    killed: list[int] = []

    def kill_when_half_written() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            for staging in out.glob(".long.ray-*"):
                masks = list(staging.glob(".masks.partial-*/*.png"))
                if len(masks) >= 10:
                    pid = int(staging.name.split("-")[1])
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
            time.sleep(0.005)

    watcher = threading.Thread(target=kill_when_half_written)
    watcher.start()
    try:
        (s,) = track_sequences([seq], out, max_retries=2)
    finally:
        watcher.join()
    assert killed, "the task ended before it could be killed"
    assert s.ok, s.error
    assert s.pid != killed[0]  # published by the retried attempt
    assert_same_tree(out / "long", want)
    assert [p.name for p in out.iterdir()] == ["long"]


def local_results(frames: list[tuple[np.ndarray, np.ndarray | None]]):
    t = fluxpy.Tracker(keep_history=False)
    got = [r for ir, rgb in frames if (r := t.update(ir, rgb)) is not None]
    final = t.finish()
    return got + final.frames, final


def assert_same_frame(a: fluxpy.FrameResult, b: fluxpy.FrameResult) -> None:
    assert a.index == b.index
    for k in ("motion_mask", "labels", "regions"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert (a.objects, a.threshold, a.noise_sigma) == (b.objects, b.threshold, b.noise_sigma)
    assert_same_result(a.ended, b.ended)


def assert_same_result(a: fluxpy.TrackingResult, b: fluxpy.TrackingResult) -> None:
    assert (a.events, a.pruned, sorted(a.observations)) == (
        b.events,
        b.pruned,
        sorted(b.observations),
    )
    for k in a.observations:
        np.testing.assert_array_equal(a.observations[k], b.observations[k])
    assert len(a.frames) == len(b.frames)
    for fa, fb in zip(a.frames, b.frames):
        assert_same_frame(fa, fb)


def test_stream_actors_equal_a_local_tracker_and_a_dead_actor_is_reported(
    ray_session, scenes
) -> None:
    from fluxpy.ray import StreamTracker, track_streams
    from fluxpy.ray.streams import folder_frames

    ray = ray_session
    doomed = StreamTracker.remote()
    doomed_pid = ray.get(doomed.pid.remote())
    crossing = list(folder_frames(scenes["crossing"]))

    def dying_camera():
        for k, frame in enumerate(crossing):
            if k == 15:
                os.kill(doomed_pid, signal.SIGKILL)
            yield frame

    order: dict[str, list[int]] = {}
    results = track_streams(
        {
            "crossing": scenes["crossing"],
            "side_by_side": scenes["side_by_side"],
            "doomed": dying_camera(),
        },
        actors={"doomed": doomed},
        on_result=lambda name, r: order.setdefault(name, []).append(r.index),
    )
    for name in ("crossing", "side_by_side"):
        r = results[name]
        assert r.ok, r.error
        want_frames, want_final = local_results(list(folder_frames(scenes[name])))
        assert len(r.frames) == len(want_frames) == dict((n, k) for n, k, _ in SCENES)[name]
        for a, b in zip(r.frames, want_frames):
            assert_same_frame(a, b)
        assert_same_result(r.final, want_final)
        assert order[name] == list(range(len(want_frames)))
        # Something was tracked and handed out as it became final.
        assert sum(len(f.ended.observations) for f in r.frames) + len(r.final.observations) > 0
    # The actor alone, one frame per call, frames put into the object store.
    frames = list(folder_frames(scenes["traffic"]))
    actor = StreamTracker.remote()
    refs = [actor.update.remote(ray.put(ir), ray.put(rgb)) for ir, rgb in frames]
    got = [r for r in ray.get(refs) if r is not None]
    final = ray.get(actor.finish.remote())
    ray.kill(actor)
    want_frames, want_final = local_results(frames)
    assert len(got) + len(final.frames) == len(want_frames) == len(frames)
    for a, b in zip(got + final.frames, want_frames):
        assert_same_frame(a, b)
    assert_same_result(final, want_final)
    dead = results["doomed"]
    assert not dead.ok and "Actor" in dead.error and dead.final is None
    assert dead.frames_done < len(crossing)


def test_frames_from_the_object_store_are_read_only_and_accepted(ray_session, scenes) -> None:
    from fluxpy.ray.streams import folder_frames

    ray = ray_session
    ir, rgb = next(folder_frames(scenes["crossing"]))
    big_ir = np.ascontiguousarray(np.tile(ir, (2, 2)))  # 240 x 320: in shared memory
    big_rgb = np.ascontiguousarray(np.tile(rgb, (2, 2, 1)))
    ro_ir, ro_rgb = ray.get(ray.put(big_ir)), ray.get(ray.put(big_rgb))
    assert not ro_ir.flags.writeable and not ro_rgb.flags.writeable
    a, b = fluxpy.Tracker(), fluxpy.Tracker()
    for _ in range(12):
        ra, rb = a.update(ro_ir, ro_rgb), b.update(big_ir, big_rgb)
        assert (ra is None) == (rb is None)
        if ra is not None:
            assert_same_frame(ra, rb)
    assert not ro_ir.flags.writeable  # the Tracker left the flag as it was


def test_the_command_line_connects_to_a_running_cluster(ray_session, scenes, tmp_path) -> None:
    address = ray_session.get_runtime_context().gcs_address
    out = tmp_path / "out"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fluxpy.ray",
            "track",
            str(scenes["traffic"]),
            str(tmp_path / "missing"),
            "--out",
            str(out),
            "--address",
            address,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].split()[:3] == ["sequence", "frames", "fps"]
    assert lines[1].startswith("traffic") and lines[1].endswith("ok")
    assert lines[2].startswith("missing") and "does not exist" in lines[2]
    assert "1/2 ok" in lines[3]
    assert "[2/2]" in r.stderr or "2/2" in r.stderr
    assert (out / "traffic" / "tracks.txt").is_file()


def test_without_ray_the_import_error_says_how_to_install_it() -> None:
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "import fluxpy, fluxpy.folder\n"
        "try:\n"
        "    import fluxpy.ray\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install fluxpy[ray]" in r.stdout
    # The core package never imports ray.
    r = subprocess.run(
        [sys.executable, "-c", "import sys, fluxpy; print('ray' in sys.modules)"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert r.stdout.strip() == "False"
