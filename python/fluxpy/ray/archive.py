"""Archives on Ray: one task per recorded sequence, each running ``fluxtrack track``.

Each task calls :func:`fluxpy.track_folder` (the command's own Rust code, in the worker
process: byte-identical outputs, no binary to ship) into a hidden staging folder
``OUT/.<name>.ray-<pid>-<host>``, then publishes it as ``OUT/<name>`` by a rename. A task
killed at any point (its worker process, its node) leaves ``OUT/<name>`` as it was, either
absent or the complete result of an earlier run, never half-written; Ray retries it
(``max_retries``), and the new attempt first removes what earlier attempts of the same
sequence left. Only one attempt of a task runs at a time, and only the tasks of sequence
``<name>`` touch ``OUT/.<name>.ray-*``, so nothing another task is writing is ever removed,
on any node of a cluster sharing ``OUT``.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import socket
import time
from collections.abc import Iterable, Mapping
from collections.abc import Sequence as Seq
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Union

import ray

from .._errors import ConfigError, FluxError
from ..folder import PathLike, track_argv

__all__ = ["SequenceSpec", "SequenceSummary", "resolve_sequence", "track_sequences"]

SequenceLike = Union[str, "os.PathLike[str]", "SequenceSpec", Mapping[str, Any]]


@dataclass(frozen=True)
class SequenceSpec:
    """One recorded sequence: its inputs and the name of its output folder.

    Attributes
    ----------
    name : str
        Its results go to ``OUT/<name>/``.
    ir : str
        The IR input (``fluxtrack track --ir``): a folder of frames, or a video file once
        ``fluxtrack track`` reads them (passed through as it is).
    rgb : str or None
        The registered colour frames (``--rgb``).
    args : tuple of str
        Further ``fluxtrack track`` arguments for this sequence only (a homography, a
        region of interest, ``--overlays`` ...), passed through as they are.
    """

    name: str
    ir: str
    rgb: str | None = None
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class SequenceSummary:
    """What one sequence's task did.

    Attributes
    ----------
    name : str
        The sequence's name.
    out : str
        ``OUT/<name>``, where its results are (when ``error`` is None).
    frames : int
        Frames tracked (0 on an error).
    fps : float
        Frames per second of the task's ``fluxtrack track`` run (reading and writing
        included).
    objects : int
        Objects kept by the trajectory filter.
    events : dict of str to int
        Events per kind (``appearance``, ``disappearance``, ``merge``, ``split``, ``stop``,
        ``start``).
    error : str or None
        Why the sequence failed (bad input, a worker that died more often than
        ``max_retries``); None on success.
    wall_seconds : float
        Wall time of the ``fluxtrack track`` run in the task.
    task_seconds : float
        Wall time of the whole task in the worker (staging, run, publish).
    cpu_seconds : float
        CPU time (user + system, every thread) the worker process spent on the task: well
        under ``task_seconds`` times its threads when it waited (for the disk, or for cores
        that other processes held).
    node : str
        Host name of the worker that published it.
    pid : int
        Process id of that worker.
    details : dict
        Everything :func:`fluxpy.track_folder` returned (stage times, threshold range ...).
    """

    name: str
    out: str
    frames: int = 0
    fps: float = 0.0
    objects: int = 0
    events: dict[str, int] = field(default_factory=dict)
    error: str | None = None
    wall_seconds: float = 0.0
    task_seconds: float = 0.0
    cpu_seconds: float = 0.0
    node: str = ""
    pid: int = 0
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the sequence was tracked and published."""
        return self.error is None


def resolve_sequence(seq: SequenceLike) -> SequenceSpec:
    """The :class:`SequenceSpec` of a path, a mapping or a spec, paths made absolute.

    A folder holding ``ir/`` (and optionally ``rgb/``), the layout ``fluxtrack synth``
    writes, is a dual-sensor sequence; any other folder is an IR folder alone; a file is
    passed through as the IR input (a video, once ``fluxtrack track`` reads them). The name
    is the folder's name, or the file's stem. A mapping holds the fields of
    :class:`SequenceSpec` (``ir`` required, ``name`` defaulting to the IR input's).
    """
    if isinstance(seq, SequenceSpec):
        spec = seq
    elif isinstance(seq, Mapping):
        fields = dict(seq)
        if "ir" not in fields:
            raise ConfigError(f"a sequence given as a mapping needs an 'ir' entry, got {seq!r}")
        ir = Path(os.fspath(fields.pop("ir")))
        name = str(fields.pop("name", None) or (ir.name if ir.is_dir() else ir.stem))
        rgb = fields.pop("rgb", None)
        args = tuple(str(a) for a in fields.pop("args", ()))
        if fields:
            raise ConfigError(
                f"unknown sequence entries {sorted(fields)}; use name, ir, rgb and args"
            )
        spec = SequenceSpec(name, str(ir), None if rgb is None else os.fspath(rgb), args)
    else:
        path = Path(os.fspath(seq))
        if path.is_dir() and (path / "ir").is_dir():
            rgb = path / "rgb"
            spec = SequenceSpec(path.name, str(path / "ir"), str(rgb) if rgb.is_dir() else None)
        else:
            spec = SequenceSpec(path.name if path.is_dir() else path.stem, str(path))
    if not spec.name or spec.name in (".", "..") or "/" in spec.name or "\0" in spec.name:
        raise ConfigError(f"{spec.name!r} cannot name an output folder; give the sequence a name")
    return SequenceSpec(
        spec.name,
        os.path.abspath(spec.ir),
        None if spec.rgb is None else os.path.abspath(spec.rgb),
        tuple(spec.args),
    )


def _attempt_token() -> str:
    """``<pid>-<8 hex digits of the host name>``: names this attempt's staging folders."""
    host = hashlib.sha1(socket.gethostname().encode()).hexdigest()[:8]
    return f"{os.getpid()}-{host}"


_ATTEMPT = re.compile(r"(?:old-)?\d+-[0-9a-f]{8}")


def _remove_earlier_attempts(out: Path, name: str) -> None:
    """Removes ``OUT/.<name>.ray-[old-]<pid>-<host>``: what killed attempts of this
    sequence left (only this sequence's tasks write these, one attempt at a time)."""
    prefix = f".{name}.ray-"
    for entry in out.iterdir():
        rest = entry.name[len(prefix) :] if entry.name.startswith(prefix) else None
        if rest is None or not _ATTEMPT.fullmatch(rest):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)


def _sync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _publish(staging: Path, final: Path, token: str) -> None:
    """Moves the complete ``staging`` folder to ``final``, replacing what was there."""
    _sync_dir(staging)
    if final.exists() or final.is_symlink():
        old = final.with_name(f".{final.name}.ray-old-{token}")
        os.rename(final, old)
        os.rename(staging, final)
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old)
        else:
            old.unlink()
    else:
        os.rename(staging, final)
    _sync_dir(final.parent)


def run_sequence(
    spec: Mapping[str, Any],
    out: str,
    config: str | None = None,
    threads: int = 1,
    args: Seq[str] = (),
) -> dict[str, Any]:
    """One sequence's task body (run in a Ray worker; callable directly): tracks it into a
    staging folder and publishes ``OUT/<name>``; returns the fields of a
    :class:`SequenceSummary`. Bad input is returned as ``error``, not raised (Ray would not
    retry it anyway)."""
    started, cpu = time.perf_counter(), time.process_time()
    s = SequenceSpec(**{**spec, "args": tuple(spec.get("args", ()))})
    out_dir = Path(out)
    final = out_dir / s.name
    token = _attempt_token()
    staging = out_dir / f".{s.name}.ray-{token}"
    base: dict[str, Any] = {"name": s.name, "out": str(final), "node": socket.gethostname()}
    base["pid"] = os.getpid()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        _remove_earlier_attempts(out_dir, s.name)
        argv = track_argv(
            s.ir, staging, rgb=s.rgb, config=config, threads=threads, args=[*args, *s.args]
        )
        from .. import _fluxpy

        details = _fluxpy.track_folder(argv)
        _publish(staging, final, token)
    except (FluxError, OSError) as e:
        shutil.rmtree(staging, ignore_errors=True)
        return {**base, "error": str(e), "task_seconds": time.perf_counter() - started}
    details["out"] = str(final)
    details["text"] = str(details.get("text", "")).replace(str(staging), str(final))
    return {
        **base,
        "frames": int(details["frames"]),
        "fps": float(details["fps"]),
        "objects": int(details["objects"]),
        "events": dict(details["events"]),
        "wall_seconds": float(details["wall_seconds"]),
        "task_seconds": time.perf_counter() - started,
        "cpu_seconds": time.process_time() - cpu,
        "details": details,
    }


_run_sequence_task = ray.remote(run_sequence)


def ensure_ray(address: str | None = None) -> None:
    """Connects to the Ray cluster at ``address`` (``"auto"``, ``"HOST:PORT"`` or
    ``"ray://HOST:PORT"``), or starts a local one without a dashboard when None; does
    nothing when Ray is already initialised in this process."""
    if ray.is_initialized():
        return
    if address is None:
        ray.init(include_dashboard=False)
    else:
        ray.init(address=address)


def _failure(spec: SequenceSpec, out: Path, e: BaseException) -> SequenceSummary:
    cause = getattr(e, "cause", None)
    msg = str(cause) if isinstance(cause, BaseException) else str(e)
    return SequenceSummary(spec.name, str(out / spec.name), error=f"{type(e).__name__}: {msg}")


def track_sequences(
    sequences: Iterable[SequenceLike],
    out: PathLike,
    *,
    address: str | None = None,
    config: PathLike | None = None,
    args: Seq[str] = (),
    num_cpus: float = 1,
    max_retries: int = 3,
    options: Mapping[str, Any] | None = None,
    progress: Callable[[SequenceSummary, int, int], None] | None = None,
) -> list[SequenceSummary]:
    """Tracks recorded sequences on Ray, one task per sequence, into ``OUT/<name>/``.

    Each task writes what ``fluxtrack track --ir IR [--rgb RGB] --out OUT/<name>`` writes
    (``masks/``, ``motion/``, ``tracks.txt``, ``events.json``; byte-identical), published
    atomically: ``OUT/<name>`` appears, or is replaced as a whole, only once complete.

    Parameters
    ----------
    sequences : iterable of path, mapping or SequenceSpec
        Folders holding ``ir/`` and optionally ``rgb/`` (the layout ``fluxtrack synth``
        writes), IR folders alone, video files (passed to ``fluxtrack track`` as they are),
        or mappings / :class:`SequenceSpec` with ``name``, ``ir``, ``rgb`` and per-sequence
        ``args`` (see :func:`resolve_sequence`). Names must differ. On a cluster every path
        must be readable at the same place on every node (a shared file system).
    out : path
        The output folder (created if missing); on a cluster, shared by every node.
    address : str, optional
        The Ray cluster to run on (``"auto"``, ``"HOST:PORT"``); None starts a local Ray
        on this machine. Ignored when Ray is already initialised in this process.
    config : path, optional
        A TOML file of settings for every sequence (``fluxtrack track --config``).
    args : sequence of str
        Further ``fluxtrack track`` arguments for every sequence (``["--overlays"]``).
    num_cpus : float, default 1
        CPUs each task reserves; the task runs ``fluxtrack track --threads`` with that many
        threads (at least 1), so N CPUs run N sequences at a time without oversubscription.
    max_retries : int, default 3
        Times a task is retried when its worker process dies (Ray's ``max_retries``); bad
        input is reported, not retried.
    options : mapping, optional
        Further Ray task options (``resources``, ``scheduling_strategy``, ``runtime_env``
        ...), given to ``.options()`` of every task.
    progress : callable, optional
        Called as ``progress(summary, done, total)`` as each sequence finishes.

    Returns
    -------
    list of SequenceSummary
        One per sequence, in the order given; failed sequences have ``error`` set and the
        others are complete.

    Raises
    ------
    ConfigError
        For two sequences with one name, or a name that cannot name a folder.
    """
    specs = [resolve_sequence(s) for s in sequences]
    names: dict[str, SequenceSpec] = {}
    for spec in specs:
        if spec.name in names:
            raise ConfigError(
                f"two sequences are named {spec.name!r} ({names[spec.name].ir} and {spec.ir}): "
                "their results would both go to OUT/" + spec.name + "; name them apart"
            )
        names[spec.name] = spec
    out_dir = Path(os.path.abspath(os.fspath(out)))
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg = None if config is None else os.path.abspath(os.fspath(config))
    ensure_ray(address)
    task = _run_sequence_task.options(
        **{"num_cpus": num_cpus, "max_retries": max_retries, **dict(options or {})}
    )
    threads = max(1, int(num_cpus))
    refs = {
        task.remote(asdict(spec), str(out_dir), cfg, threads, list(args)): k
        for k, spec in enumerate(specs)
    }
    results: list[SequenceSummary | None] = [None] * len(specs)
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            k = refs[ref]
            try:
                summary = SequenceSummary(**ray.get(ref))
            except ray.exceptions.RayError as e:
                summary = _failure(specs[k], out_dir, e)
            results[k] = summary
            if progress is not None:
                progress(summary, sum(r is not None for r in results), len(specs))
    return [r for r in results if r is not None]
