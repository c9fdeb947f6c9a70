"""Live streams on Ray: one actor per camera, each holding one bounded-memory Tracker.

A stream is stateful (the flux tensor's FIFO, the open tracks), so it lives in an actor:
:class:`StreamTracker` holds one ``fluxpy.Tracker(keep_history=False)`` and its
``update``/``finish`` return what the local Tracker's return (the dataclasses of
:mod:`fluxpy.tracking` pickle as they are). :func:`track_streams` feeds N sources to N
actors concurrently: each frame is put into Ray's object store once (``ray.put``, one copy
into shared memory) and the actor reads it there without a copy (a read-only numpy view,
which the Tracker takes as it is); frames go in batches (one call and one object for a few
frames), a few batches per camera in flight so that reading, tracking and gathering
overlap; results are gathered in order per camera.
"""

from __future__ import annotations

import collections
import os
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Union

import numpy as np
import numpy.typing as npt
import ray

from .._errors import ConfigError, FormatError
from ..tracking import FrameResult, Tracker, TrackingResult

__all__ = ["StreamResult", "StreamTracker", "folder_frames", "track_streams"]

Frame = tuple[npt.NDArray[Any], Optional[npt.NDArray[Any]]]
Source = Union[str, "os.PathLike[str]", Iterable[Frame]]


class _StreamTracker:
    """A Ray actor holding one ``fluxpy.Tracker(keep_history=False)``.

    Create it with ``StreamTracker.remote(threads=1, **config)`` (the :class:`fluxpy.Tracker`
    sections; ``threads``: the fluxpy worker threads of its process, one per reserved CPU);
    feed it with ``actor.update.remote(ir, rgb)`` (arrays or object refs of arrays: Ray
    resolves refs given as arguments, zero-copy on the same node), or with
    ``actor.update_many.remote(ref)`` for a list of ``(ir, rgb)`` frames put at once, and end
    the stream with ``actor.finish.remote()``. Calls from one caller run in the order they
    were made.
    """

    def __init__(self, *, threads: int = 1, **config: Any) -> None:
        from .. import set_num_threads

        set_num_threads(threads)
        self._tracker = Tracker(keep_history=False, **config)

    def update(
        self, ir: npt.NDArray[Any], rgb: npt.NDArray[Any] | None = None
    ) -> FrameResult | None:
        """:meth:`fluxpy.Tracker.update`."""
        return self._tracker.update(ir, rgb)

    def update_many(self, frames: list[Frame]) -> list[FrameResult | None]:
        """:meth:`fluxpy.Tracker.update` on each ``(ir, rgb)`` of ``frames`` in order: one
        call for several frames (a Ray call costs about a millisecond, or several on a busy
        machine; a frame of 320x240 takes 3-7 ms to track)."""
        return [self._tracker.update(ir, rgb) for ir, rgb in frames]

    def finish(self) -> TrackingResult:
        """:meth:`fluxpy.Tracker.finish`."""
        return self._tracker.finish()

    def latency(self) -> int:
        """:attr:`fluxpy.Tracker.latency`."""
        return self._tracker.latency

    def pid(self) -> int:
        """The actor's process id."""
        return os.getpid()


#: The Ray actor class of :class:`_StreamTracker` (one CPU each, not restarted: a stream's
#: state cannot be rebuilt, so a dead actor is reported for its stream).
StreamTracker = ray.remote(num_cpus=1, max_restarts=0)(_StreamTracker)


@dataclass
class StreamResult:
    """What :func:`track_streams` gathered for one camera.

    Attributes
    ----------
    name : str
        The camera's name.
    frames : list of FrameResult
        Its per-frame results in frame order (those of ``finish`` included); empty with
        ``keep_frames=False``.
    final : TrackingResult or None
        What the actor's ``finish`` returned; None when the stream failed.
    error : str or None
        Why the stream stopped early (its actor died, its source failed); None on success.
    frames_done : int
        Results received (also with ``keep_frames=False``).
    """

    name: str
    frames: list[FrameResult] = field(default_factory=list)
    final: TrackingResult | None = None
    error: str | None = None
    frames_done: int = 0

    @property
    def ok(self) -> bool:
        """Whether the whole stream was tracked."""
        return self.error is None


def _read(path: Path, rgb: bool) -> npt.NDArray[Any]:
    from PIL import Image

    with Image.open(path) as img:
        if rgb:
            return np.asarray(img.convert("RGB"))
        arr = np.asarray(img)
    if arr.ndim != 2 or arr.dtype not in (np.uint8, np.uint16):
        raise FormatError(f"{path} is not an 8- or 16-bit grey image (IR frames must be)")
    return arr


def folder_frames(path: str | os.PathLike[str]) -> Iterator[Frame]:
    """The ``(ir, rgb)`` frames of a folder in the order ``fluxtrack`` reads them: a folder
    holding ``ir/`` and optionally ``rgb/``, or an IR folder alone (``rgb`` None)."""
    from .. import _fluxpy

    root = Path(path)
    ir_dir, rgb_dir = (root / "ir", root / "rgb") if (root / "ir").is_dir() else (root, None)
    ir_files = _fluxpy.list_images(ir_dir)
    rgb_files = _fluxpy.list_images(rgb_dir) if rgb_dir is not None and rgb_dir.is_dir() else None
    if rgb_files is not None and len(rgb_files) != len(ir_files):
        raise FormatError(
            f"{ir_dir} holds {len(ir_files)} frames but {rgb_dir} holds {len(rgb_files)}"
        )
    for k, p in enumerate(ir_files):
        yield _read(Path(p), False), None if rgb_files is None else _read(Path(rgb_files[k]), True)


def _sources(sources: Mapping[str, Source] | Iterable[Source]) -> dict[str, Source]:
    if isinstance(sources, Mapping):
        return {str(k): v for k, v in sources.items()}
    named: dict[str, Source] = {}
    for k, s in enumerate(sources):
        name = Path(os.fspath(s)).name if isinstance(s, (str, os.PathLike)) else f"camera{k}"
        if name in named:
            raise ConfigError(f"two sources are named {name!r}; give them as a dict of names")
        named[name] = s
    return named


def _frames(source: Source) -> Iterator[Frame]:
    if isinstance(source, (str, os.PathLike)):
        return folder_frames(source)
    return iter(source)


def track_streams(
    sources: Mapping[str, Source] | Iterable[Source],
    *,
    config: Mapping[str, Any] | None = None,
    address: str | None = None,
    actors: Mapping[str, Any] | None = None,
    batch: int = 4,
    in_flight: int = 2,
    keep_frames: bool = True,
    on_result: Callable[[str, FrameResult], None] | None = None,
) -> dict[str, StreamResult]:
    """Runs N camera sources through N :class:`StreamTracker` actors concurrently.

    Parameters
    ----------
    sources : mapping of name to source, or iterable of sources
        Each source is a folder (``ir/`` and optionally ``rgb/``, or IR frames alone; named
        by the folder) or any iterable of ``(ir, rgb or None)`` numpy frames (a camera, a
        video reader; named ``camera<k>`` unless given as a mapping).
    config : mapping, optional
        The :class:`fluxpy.Tracker` sections for every actor.
    address : str, optional
        The Ray cluster (see :func:`fluxpy.ray.track_sequences`); None starts a local one.
    actors : mapping of name to actor handle, optional
        Actors to use for some cameras (made with ``StreamTracker.options(...).remote()``
        to place them); the others are made here, and killed at the end.
    batch : int, default 4
        Frames per actor call: a call costs about a millisecond (several on a busy machine),
        a 320x240 frame 3-7 ms of tracking, so batches keep the actors busy; but a live
        camera's frame waits for its batch to fill (``batch=1``: each frame sent as soon as
        it arrives).
    in_flight : int, default 2
        Calls (batches) per camera submitted and not yet gathered, so that reading,
        tracking and gathering overlap.
    keep_frames : bool, default True
        Keep every FrameResult in :attr:`StreamResult.frames` (False for endless streams:
        use ``on_result``).
    on_result : callable, optional
        Called as ``on_result(name, frame_result)`` for each result, in order per camera.

    Returns
    -------
    dict of str to StreamResult
        Per camera; a camera whose actor died or whose source failed has ``error`` set
        and the results it had until then, and the others go on to the end.
    """
    from .archive import ensure_ray

    if in_flight < 1 or batch < 1:
        raise ConfigError(f"batch and in_flight must be at least 1, got {batch}, {in_flight}")
    named = _sources(sources)
    ensure_ray(address)
    given = dict(actors or {})
    made = {n: StreamTracker.remote(**dict(config or {})) for n in named if n not in given}
    handles = {**given, **made}
    results = {n: StreamResult(n) for n in named}
    frames = {n: _frames(s) for n, s in named.items()}
    queues: dict[str, collections.deque[tuple[bool, Any]]] = {n: collections.deque() for n in named}
    feeding = set(named)
    active = set(named)

    def fail(name: str, e: BaseException) -> None:
        results[name].error = f"{type(e).__name__}: {e}"
        queues[name].clear()
        feeding.discard(name)
        active.discard(name)

    def deliver(name: str, r: FrameResult) -> None:
        results[name].frames_done += 1
        if keep_frames:
            results[name].frames.append(r)
        if on_result is not None:
            on_result(name, r)

    try:
        while active:
            for name in list(feeding):
                q = queues[name]
                while name in feeding and len(q) < in_flight:
                    chunk: list[Frame] = []
                    try:
                        while len(chunk) < batch:
                            ir, rgb = next(frames[name])
                            chunk.append((ir, rgb))
                    except StopIteration:
                        feeding.discard(name)
                    except Exception as e:  # a source that fails stops its stream only
                        fail(name, e)
                        break
                    if chunk:
                        # One object per batch: the actor reads the frames in place.
                        q.append((False, handles[name].update_many.remote(ray.put(chunk))))
                    if name not in feeding:
                        q.append((True, handles[name].finish.remote()))
            heads = {queues[n][0][1]: n for n in active if queues[n]}
            if not heads:
                break
            ready, _ = ray.wait(list(heads), num_returns=1)
            for ref in ready:
                name = heads[ref]
                is_finish, _ = queues[name].popleft()
                try:
                    value = ray.get(ref)
                except ray.exceptions.RayError as e:
                    fail(name, e)
                    continue
                if is_finish:
                    for r in value.frames:
                        deliver(name, r)
                    results[name].final = value
                    active.discard(name)
                else:
                    for r in value:
                        if r is not None:
                            deliver(name, r)
    finally:
        for handle in made.values():
            try:
                ray.kill(handle)
            except ray.exceptions.RayError:  # already dead: nothing to release
                pass
    return results
