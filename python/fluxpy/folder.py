"""``fluxtrack track`` run in this process: the same parser, checks and writer as the command.

:func:`track_folder` calls the command's own Rust code (the ``fluxtrack`` crate's library,
linked into the extension), so the folder it writes is byte-identical to the one
``fluxtrack track`` writes for the same arguments: ``masks/``, ``motion/``, ``tracks.txt``,
``events.json`` (and ``overlays/``), each published atomically. No ``fluxtrack`` binary is
needed, and the GIL is released while it runs.

>>> import fluxpy  # doctest: +SKIP
>>> s = fluxpy.track_folder("seq/ir", "results/seq", rgb="seq/rgb")  # doctest: +SKIP
>>> s["frames"], s["objects"], s["events"]["merge"]  # doctest: +SKIP
(120, 3, 1)
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, Union

from . import _fluxpy

__all__ = ["track_folder", "track_argv"]

PathLike = Union[str, "os.PathLike[str]"]


def track_argv(
    ir: PathLike,
    out: PathLike,
    *,
    rgb: PathLike | None = None,
    config: PathLike | None = None,
    threads: int = 0,
    args: Sequence[str] = (),
) -> list[str]:
    """The ``fluxtrack track`` arguments :func:`track_folder` runs with (see there)."""
    argv = ["--ir", os.fspath(ir), "--out", os.fspath(out), "--threads", str(int(threads))]
    if rgb is not None:
        argv += ["--rgb", os.fspath(rgb)]
    if config is not None:
        argv += ["--config", os.fspath(config)]
    return argv + [str(a) for a in args]


def track_folder(
    ir: PathLike,
    out: PathLike,
    *,
    rgb: PathLike | None = None,
    config: PathLike | None = None,
    threads: int = 0,
    args: Sequence[str] = (),
) -> dict[str, Any]:
    """Runs ``fluxtrack track --ir IR --out OUT [...]`` in this process.

    Parameters
    ----------
    ir : path
        The IR input (``--ir``): a folder of frames (or whatever ``fluxtrack track --ir``
        accepts).
    out : path
        The output folder (``--out``).
    rgb : path, optional
        The registered colour frames (``--rgb``).
    config : path, optional
        A TOML file of settings (``--config``).
    threads : int, default 0
        Worker threads (``--threads``; 0: one per core).
    args : sequence of str
        Further ``fluxtrack track`` arguments, passed as they are (``["--overlays"]``,
        ``["--preset", "paper"]``, ``["--no-history"]``); every option the command has is
        accepted, parsed by the command's own parser.

    Returns
    -------
    dict
        The command's summary: ``frames``, ``wall_seconds``, ``fps`` (frames over the wall
        time, reading and writing included), ``stage_seconds`` (``motion``, ``segment``,
        ``track``), ``io_seconds`` (beside the pipeline, on threads of their own: ``read``,
        decoding the image folders, None for videos; ``write`` and ``sync``, the result
        images; ``read_wait`` and ``write_wait``, the pipeline waiting for them; ``publish``,
        after the last frame), ``objects``, ``pruned``, ``events`` (count per kind: ``appearance``,
        ``disappearance``, ``merge``, ``split``, ``stop``, ``start``), ``threshold`` and
        ``noise_sigma`` (least and largest over the frames), ``out`` and ``text`` (what
        ``fluxtrack track`` prints).

    Raises
    ------
    ConfigError
        For a bad argument (the command's usage message) or config file.
    ShapeError, FormatError, FluxError
        For frames of different sizes; undecodable or unsupported images; missing folders
        and I/O errors. Nothing is published then.

    Notes
    -----
    No signal handler is installed: Ctrl-C takes effect once the call returns. A process
    killed during the call leaves only hidden staging entries (``.NAME.partial-<pid>``) in
    ``out``; the next run into ``out`` removes them.
    """
    argv = track_argv(ir, out, rgb=rgb, config=config, threads=threads, args=args)
    return _fluxpy.track_folder(argv)
