"""Scale-out on Ray: archives of recorded sequences as Ray tasks, live streams as Ray actors.

Needs Ray (``pip install fluxpy[ray]``); the rest of fluxpy never imports it.

- :func:`track_sequences` runs one Ray task per recorded sequence, each writing
  ``OUT/<name>/`` exactly as ``fluxtrack track`` does (the command's own code, in the
  worker process), published atomically; a worker killed mid-sequence is retried and the
  output is still complete and identical. ``python -m fluxpy.ray track SEQ... --out OUT``
  is its command line.
- :class:`StreamTracker` is a Ray actor holding one ``fluxpy.Tracker(keep_history=False)``
  (``.update.remote(ir, rgb)`` gives the local Tracker's :class:`~fluxpy.FrameResult`);
  :func:`track_streams` runs N camera sources through N actors concurrently, frames
  through Ray's object store, results in order per camera; a dead actor is reported for
  its stream and the others go on.

>>> from fluxpy.ray import track_sequences  # doctest: +SKIP
>>> for s in track_sequences(["archive/cam1_0800", "archive/cam2_0800"], "results"):
...     print(s.name, s.frames, s.fps, s.objects, s.error)  # doctest: +SKIP

See docs/scale-out.md.
"""

from __future__ import annotations

try:
    import ray as _ray  # noqa: F401
except ImportError as e:  # pragma: no cover - exercised in a subprocess by the tests
    raise ImportError(
        "fluxpy.ray needs Ray, which is not installed: pip install fluxpy[ray] "
        "(or pip install 'ray>=2.9')",
        name="ray",
    ) from e

from .archive import SequenceSpec, SequenceSummary, resolve_sequence, track_sequences
from .streams import StreamResult, StreamTracker, track_streams

__all__ = [
    "SequenceSpec",
    "SequenceSummary",
    "StreamResult",
    "StreamTracker",
    "resolve_sequence",
    "track_sequences",
    "track_streams",
]
