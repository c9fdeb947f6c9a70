"""Frames from folders of images or video files, and videos written from frames.

Video files are read and written with PyAV (the ``av`` package, the optional extra
``pip install fluxpy[video]``); folders of images need only Pillow.

>>> import fluxpy
>>> for f in fluxpy.frames("ir.mp4", grey=True):  # doctest: +SKIP
...     print(f.dtype, f.shape)
uint8 (240, 320)
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterable, Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any, Union

import numpy as np
import numpy.typing as npt

from ._errors import FormatError, MissingDependencyError, ShapeError

__all__ = [
    "IMAGE_EXTENSIONS",
    "frame_rate",
    "frames",
    "write_video",
]

PathLike = Union[str, "os.PathLike[str]"]

#: File extensions read as images in a folder (compared case-insensitively), as the CLI.
IMAGE_EXTENSIONS: tuple[str, ...] = (".png", ".bmp", ".jpg", ".jpeg", ".tif", ".tiff")


def _av() -> Any:
    """The ``av`` module, or :class:`MissingDependencyError` saying how to install it."""
    try:
        import av
    except ImportError as e:
        raise MissingDependencyError(
            "reading and writing video files needs PyAV: pip install fluxpy[video] "
            "(or pip install av)"
        ) from e
    return av


def _natural_key(name: str) -> list[Any]:
    """Sort key of the CLI's natural order: digit runs by value, other text case-folded."""
    tokens = re.findall(r"\d+|\D+", name)
    return [(0, int(t), -len(t)) if t.isdigit() else (1, t.casefold()) for t in tokens]


def _images(folder: Path) -> list[Path]:
    files = [
        p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS
    ]
    if not files:
        raise FormatError(
            f"no images in {folder}: expected files ending in {', '.join(IMAGE_EXTENSIONS)}"
        )
    return sorted(files, key=lambda p: (_natural_key(p.name), p.name))


def _luma(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luma of uint8 RGB, rounded (the weights ``fluxtrack`` uses for images)."""
    y = rgb.astype(np.float32) @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    return np.clip(np.rint(y), 0, 255).astype(np.uint8)


def _read_image(path: Path, grey: bool) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as img:
        if img.mode in ("I;16", "I;16L", "I;16B", "I"):
            return np.asarray(img).astype(np.uint16)
        arr = np.asarray(img if img.mode in ("L", "RGB") else img.convert("RGB")).copy()
    return _luma(arr) if grey and arr.ndim == 3 else arr


def _is_deep_grey(pix_fmt: str) -> bool:
    """Grey formats of more than 8 bits (``gray10le``, ``gray16le`` ...), read as uint16."""
    return pix_fmt.startswith("gray") and pix_fmt not in ("gray", "gray8") and "f32" not in pix_fmt


def _video_frames(path: Path, grey: bool) -> Iterator[np.ndarray]:
    av = _av()
    try:
        container = av.open(str(path))
    except av.FFmpegError as e:
        raise FormatError(f"cannot read the video {path}: {e}") from e
    with container:
        if not container.streams.video:
            raise FormatError(f"{path} holds no video stream")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        pix_fmt = stream.codec_context.pix_fmt or ""
        if _is_deep_grey(pix_fmt):
            fmt = "gray16le"
        elif grey or pix_fmt in ("gray", "gray8"):
            # The luma plane, as ``fluxtrack`` reads colour video as grey.
            fmt = "gray"
        else:
            fmt = "rgb24"
        n = 0
        try:
            for frame in container.decode(stream):
                n += 1
                yield frame.to_ndarray(format=fmt)
        except av.FFmpegError as e:
            if n == 0:
                raise FormatError(f"cannot read the video {path}: {e}") from e
            warnings.warn(
                f"{path} is truncated or damaged: the {n} frames that could be read were "
                f"returned ({e})",
                RuntimeWarning,
                stacklevel=3,
            )
        if n == 0:
            raise FormatError(f"cannot read the video {path}: its video stream holds no frame")
        if stream.frames and n < stream.frames:
            warnings.warn(
                f"{path} is truncated or damaged: {n} of the {stream.frames} frames its "
                "header announces could be read",
                RuntimeWarning,
                stacklevel=3,
            )


def frames(path: PathLike, grey: bool = False) -> Iterator[npt.NDArray[Any]]:
    """The frames of a folder of images or of a video file, one at a time.

    Parameters
    ----------
    path : str or os.PathLike
        A folder (its ``.png``, ``.bmp``, ``.jpg``, ``.jpeg``, ``.tif``, ``.tiff`` files in
        natural order of their names, as ``fluxtrack`` reads them) or a video file (mp4,
        mkv, avi, mov ..., decoded with PyAV).
    grey : bool, default False
        Colour frames as grey ones: a video's luma plane (as ``fluxtrack`` reads it), an
        image's Rec. 709 luma. For IR given as colour (an H.264 file is stored as YUV).

    Yields
    ------
    numpy.ndarray
        uint8 (H, W) for grey frames, uint8 (H, W, 3) RGB for colour ones (video stored as
        YUV, such as H.264, is colour unless `grey`), uint16 (H, W) for 16-bit grey images
        and for video in a grey format of more than 8 bits (such as FFV1 ``gray16le``).

    Raises
    ------
    FileNotFoundError
        If `path` does not exist.
    FormatError
        For a folder without images, a file that is not a readable video, or a video
        without video stream.
    MissingDependencyError
        For a video when PyAV is not installed (``pip install fluxpy[video]``).

    Warns
    -----
    RuntimeWarning
        For a truncated or damaged video: the frames that could be read are yielded.
    """
    p = Path(path)
    if p.is_dir():
        for f in _images(p):
            yield _read_image(f, grey)
        return
    if not p.exists():
        raise FileNotFoundError(f"input not found: {p}")
    if p.suffix.lower() in IMAGE_EXTENSIONS:
        raise FormatError(f"{p} is one image, not a folder of images nor a video file")
    yield from _video_frames(p, grey)


def frame_rate(path: PathLike) -> float | None:
    """The frame rate of a video file (frames per second), ``None`` for a folder or a video
    that gives none.

    Raises
    ------
    FileNotFoundError, FormatError, MissingDependencyError
        As :func:`frames`.
    """
    p = Path(path)
    if p.is_dir():
        return None
    if not p.exists():
        raise FileNotFoundError(f"input not found: {p}")
    av = _av()
    try:
        with av.open(str(p)) as container:
            if not container.streams.video:
                raise FormatError(f"{p} holds no video stream")
            rate = container.streams.video[0].average_rate
    except av.FFmpegError as e:
        raise FormatError(f"cannot read the video {p}: {e}") from e
    return float(rate) if rate else None


def write_video(
    path: PathLike, frames: Iterable[npt.ArrayLike], fps: float = 30.0, crf: int = 18
) -> int:
    """Writes RGB (or grey) uint8 frames as an H.264 video (``yuv420p``), as
    ``fluxtrack track --overlay-video`` does.

    Odd sizes are padded by a black column or row (yuv420p needs even ones). The video is
    written to a temporary sibling and renamed into place once complete, so that a failed
    write leaves nothing at `path`.

    Parameters
    ----------
    path : str or os.PathLike
        The output file; the container follows its extension (``.mp4``, ``.mkv``,
        ``.mov``, ``.avi``).
    frames : iterable of ndarray of uint8, shape (H, W, 3) or (H, W)
        The frames, all of one shape.
    fps : float
        Frames per second.
    crf : int
        x264's constant rate factor (0 lossless, 18 visually lossless, 23 its default).

    Returns
    -------
    int
        Frames written.

    Raises
    ------
    ShapeError
        For a frame that is not (H, W, 3) or (H, W) uint8, or of another shape than the
        first.
    MissingDependencyError
        When PyAV is not installed.
    """
    av = _av()
    out = Path(path)
    containers = {".mp4": "mp4", ".m4v": "mp4", ".mov": "mov", ".mkv": "matroska", ".avi": "avi"}
    container_format = containers.get(out.suffix.lower())
    if container_format is None:
        raise FormatError(
            f"cannot tell the container of {out} from its name: use .mp4, .mkv, .mov or .avi"
        )
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps}")
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    n = 0
    try:
        with av.open(str(tmp), "w", format=container_format) as container:
            stream = container.add_stream(
                "libx264", rate=Fraction(fps).limit_denominator(1001)
            )
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(int(crf))}
            shape: tuple[int, ...] | None = None
            for f in frames:
                arr = np.asarray(f)
                if arr.dtype != np.uint8 or arr.ndim not in (2, 3) or (
                    arr.ndim == 3 and arr.shape[2] != 3
                ):
                    raise ShapeError(
                        f"frame {n} must be uint8 (H, W, 3) or (H, W), got {arr.dtype} "
                        f"{arr.shape}"
                    )
                if arr.ndim == 2:
                    arr = np.repeat(arr[..., None], 3, axis=2)
                if shape is None:
                    shape = arr.shape
                    stream.height = shape[0] + shape[0] % 2
                    stream.width = shape[1] + shape[1] % 2
                elif arr.shape != shape:
                    raise ShapeError(f"frame {n} has shape {arr.shape}, the first {shape}")
                if arr.shape[0] % 2 or arr.shape[1] % 2:
                    padded = np.zeros((stream.height, stream.width, 3), np.uint8)
                    padded[: arr.shape[0], : arr.shape[1]] = arr
                    arr = padded
                frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(arr), format="rgb24")
                for packet in stream.encode(frame):
                    container.mux(packet)
                n += 1
            if n:
                for packet in stream.encode():
                    container.mux(packet)
        if n == 0:
            raise ShapeError("no frames to write")
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return n
