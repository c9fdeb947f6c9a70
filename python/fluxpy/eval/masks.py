"""Score folders of predicted motion masks against CDnet-coded ground-truth masks.

Two ground-truth layouts are recognised, plus a plain folder of label images:

``cdnet``
    `gt_dir` is a CDnet video folder: ``groundtruth/gtNNNNNN.png``, ``temporalROI.txt`` and
    ``ROI.bmp`` (see :mod:`fluxpy.eval.cdnet`), or its ``groundtruth/`` folder. Its temporal
    and spatial ROIs are used unless others are given.
``synth``
    `gt_dir` is a folder written by ``fluxtrack synth``: ``gt_masks/NNNNNN.png``. The whole
    frame and every frame are scored unless ROIs are given.
``folder``
    `gt_dir` itself holds the label images.

Predictions are image files (PNG, BMP, TIFF, PGM/PBM) holding a binary mask: a bool image or
0/255 (0/1 is accepted too). Ground truth uses the CDnet codes: 0 static and 50 shadow are
negative, 85 (outside the ROI) and 170 (unknown, object boundary) are ignored, 255 is positive.

Pairing. When every file name of both folders ends in a number (``in000470.png``,
``bin000470.png``, ``000470.png``, ``gt000470.png``), files are paired by that number, so
predictions named like CDnet's inputs or like the generator's frames both work. Otherwise they
are paired in sorted name order and frame numbers are the 1-based positions. Every scored
ground-truth frame needs a prediction; a prediction whose number has no ground truth (inside
the temporal ROI, if one is used) is an error too, since it usually means a numbering offset.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple, Union

import numpy as np
from PIL import Image

from .._errors import ConfigError, FormatError, ShapeError
from . import cdnet
from .cdnet import MaskScores

__all__ = [
    "MASK_SUFFIXES",
    "MaskPairs",
    "pair_mask_folders",
    "read_mask",
    "score_mask_folders",
    "score_mask_pairs",
]

MASK_SUFFIXES: tuple[str, ...] = (".png", ".bmp", ".tif", ".tiff", ".pgm", ".pbm")
"""File name suffixes (lower case) read as masks; JPEG is lossy and is not a mask format."""

PathLike = Union[str, Path]

_NUMBER_RE = re.compile(r"(\d+)$")
_LIST_AT_MOST = 5


class MaskPairs(NamedTuple):
    """Prediction and ground-truth files matched by :func:`pair_mask_folders`.

    Attributes
    ----------
    pairs : list of (int, pathlib.Path, pathlib.Path)
        ``(frame, prediction, ground_truth)`` for every scored frame, by frame number.
    layout : str
        ``"cdnet"``, ``"synth"`` or ``"folder"`` (see the module docstring).
    matched_by : str
        ``"number"`` (trailing number of the file stem) or ``"order"`` (sorted names).
    gt_folder : pathlib.Path
        The folder the ground-truth images were read from.
    roi : numpy.ndarray or None
        Shape (H, W), bool: the scored pixels; None scores the whole frame.
    temporal_roi : tuple of int or None
        ``(first, last)`` scored frame numbers, inclusive; None scores every frame.
    """

    pairs: list[tuple[int, Path, Path]]
    layout: str
    matched_by: str
    gt_folder: Path
    roi: np.ndarray | None
    temporal_roi: tuple[int, int] | None

    @property
    def frames(self) -> list[int]:
        """Scored frame numbers."""
        return [frame for frame, _, _ in self.pairs]


def _names(paths: Sequence[Path]) -> str:
    shown = ", ".join(p.name for p in paths[:_LIST_AT_MOST])
    if len(paths) > _LIST_AT_MOST:
        shown += f", ... ({len(paths)} in all)"
    return shown


def _list_masks(folder: Path, what: str) -> list[Path]:
    if not folder.is_dir():
        raise FileNotFoundError(f"{what} folder not found: {folder}")
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MASK_SUFFIXES)
    if not files:
        raise FileNotFoundError(f"no {what} mask files ({', '.join(MASK_SUFFIXES)}) in {folder}")
    return files


def _numbers(files: list[Path], what: str) -> dict[int, Path] | None:
    """Files by the trailing number of their stem; None if some name has no number."""
    by_number: dict[int, Path] = {}
    for path in files:
        match = _NUMBER_RE.search(path.stem)
        if match is None:
            return None
        number = int(match.group(1))
        if number in by_number:
            raise FormatError(
                f"two {what} files have frame number {number}: {by_number[number].name} and "
                f"{path.name} in {path.parent}"
            )
        by_number[number] = path
    return by_number


def _check_temporal_roi(temporal_roi: Sequence[int]) -> tuple[int, int]:
    try:
        first, last = (int(v) for v in temporal_roi)
        ok = all(float(v) == int(v) for v in temporal_roi)
    except (TypeError, ValueError):
        ok = False
    if not ok or first < 1 or last < first:
        raise ConfigError(
            f"temporal_roi must be (first, last) integers with 1 <= first <= last, "
            f"got {temporal_roi!r}"
        )
    return first, last


def _gt_source(gt_dir: Path) -> tuple[str, Path]:
    """Layout and root folder of the ground truth."""
    if not gt_dir.is_dir():
        raise FileNotFoundError(f"ground-truth folder not found: {gt_dir}")
    if (gt_dir / "groundtruth").is_dir():
        return "cdnet", gt_dir
    if gt_dir.name == "groundtruth" and (gt_dir.parent / "temporalROI.txt").is_file():
        return "cdnet", gt_dir.parent
    if (gt_dir / "gt_masks").is_dir():
        return "synth", gt_dir
    return "folder", gt_dir


def pair_mask_folders(
    pred_dir: PathLike,
    gt_dir: PathLike,
    roi: np.ndarray | PathLike | None = None,
    temporal_roi: Sequence[int] | None = None,
) -> MaskPairs:
    """Find the prediction and ground-truth files to score, and the ROIs.

    Parameters
    ----------
    pred_dir : str or pathlib.Path
        Folder of predicted masks (e.g. ``OUT/motion``).
    gt_dir : str or pathlib.Path
        A CDnet video folder, a ``fluxtrack synth`` output folder, or a folder of CDnet-coded
        label images.
    roi : numpy.ndarray, str, pathlib.Path or None
        Scored pixels: a (H, W) array (nonzero = scored) or an image file of it. None uses
        ``ROI.bmp`` of a CDnet folder, and the whole frame otherwise.
    temporal_roi : (int, int) or None
        ``(first, last)`` scored frame numbers, inclusive. None uses ``temporalROI.txt`` of a
        CDnet folder, and every frame otherwise.

    Returns
    -------
    MaskPairs
        The scored ``(frame, prediction, ground_truth)`` files and the ROIs.

    Raises
    ------
    FileNotFoundError
        If a folder, a CDnet ROI file or the mask files are missing.
    ConfigError
        If `temporal_roi` is malformed.
    FormatError
        If two files of a folder have the same frame number.
    ShapeError
        If predictions are missing for scored frames, predictions have no ground truth, the
        folders hold different numbers of files (pairing by order) or no frame is scored. The
        message names the files.
    """
    pred_dir = Path(pred_dir)
    layout, gt_dir = _gt_source(Path(gt_dir))
    gt_folder = {"cdnet": gt_dir / "groundtruth", "synth": gt_dir / "gt_masks"}.get(layout, gt_dir)
    pred_files = _list_masks(pred_dir, "prediction")
    gt_files = _list_masks(gt_folder, "ground-truth")

    troi = None if temporal_roi is None else _check_temporal_roi(temporal_roi)
    if troi is None and layout == "cdnet":
        troi = cdnet._read_temporal_roi(gt_dir / "temporalROI.txt")

    roi_mask: np.ndarray | None
    if roi is None:
        roi_mask = cdnet._read_roi(gt_dir / "ROI.bmp") if layout == "cdnet" else None
    elif isinstance(roi, (str, Path)):
        roi_mask = cdnet._read_roi(Path(roi))
    else:
        roi_mask = np.asarray(roi)
        if roi_mask.ndim != 2:
            raise ShapeError(f"roi must be a 2-D array (H, W), got shape {roi_mask.shape}")
        roi_mask = roi_mask != 0

    def in_troi(frame: int) -> bool:
        return troi is None or troi[0] <= frame <= troi[1]

    pred_by_number = _numbers(pred_files, "prediction")
    gt_by_number = _numbers(gt_files, "ground-truth")
    pairs: list[tuple[int, Path, Path]] = []
    if pred_by_number is not None and gt_by_number is not None:
        matched_by = "number"
        scored = [f for f in sorted(gt_by_number) if in_troi(f)]
        missing = [f for f in scored if f not in pred_by_number]
        extra = [f for f in sorted(pred_by_number) if f not in gt_by_number and in_troi(f)]
        where = "" if troi is None else f" of the temporal ROI {troi[0]}..{troi[1]}"
        if missing:
            raise ShapeError(
                f"{pred_dir} has no prediction for {_count(len(missing), 'scored frame')}{where}: "
                + _frames(missing, gt_by_number)
                + _offset_hint(pred_by_number, scored)
            )
        if extra:
            raise ShapeError(
                f"{gt_folder} has no ground truth for {_count(len(extra), 'prediction')}{where} "
                f"in {pred_dir}: {_names([pred_by_number[f] for f in extra])}"
                + _offset_hint(pred_by_number, scored)
            )
        pairs = [(f, pred_by_number[f], gt_by_number[f]) for f in scored]
    else:
        matched_by = "order"
        if len(pred_files) != len(gt_files):
            unpaired = pred_files[len(gt_files) :] or gt_files[len(pred_files) :]
            raise ShapeError(
                f"names are not all numbered, so files are paired in sorted order, but "
                f"{pred_dir} holds {len(pred_files)} predictions and {gt_folder} "
                f"{len(gt_files)} ground-truth masks; unpaired: {_names(unpaired)}"
            )
        pairs = [
            (i + 1, p, g) for i, (p, g) in enumerate(zip(pred_files, gt_files)) if in_troi(i + 1)
        ]
    if not pairs:
        raise ShapeError(f"no ground-truth frame of {gt_folder} lies in the temporal ROI {troi}")
    return MaskPairs(pairs, layout, matched_by, gt_folder, roi_mask, troi)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _frames(frames: list[int], gt: dict[int, Path]) -> str:
    shown = ", ".join(f"{f} ({gt[f].parent.name}/{gt[f].name})" for f in frames[:_LIST_AT_MOST])
    if len(frames) > _LIST_AT_MOST:
        shown += f", ... ({len(frames)} in all)"
    return shown


def _offset_hint(pred: dict[int, Path], scored: list[int]) -> str:
    """A hint when shifting the prediction numbers would pair every scored frame."""
    if not scored:
        return ""
    shift = min(pred) - scored[0]
    if shift != 0 and set(scored) <= {f - shift for f in pred}:
        rel = f"minus {-shift}" if shift < 0 else f"plus {shift}"
        kind = "0-based" if min(pred) == 0 else "offset"
        return f" (the prediction numbers are the ground truth's {rel}: {kind} numbering?)"
    return ""


def read_mask(path: PathLike) -> np.ndarray:
    """Read a predicted binary mask.

    Parameters
    ----------
    path : str or pathlib.Path
        An image file: bool (mode ``1``), or 8/16-bit gray, palette or RGB holding 0 and 255
        (or 0 and 1) only.

    Returns
    -------
    numpy.ndarray
        Shape (H, W), bool.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    FormatError
        If the file is not an image or holds values other than 0/255 (or 0/1).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mask file not found: {path}")
    try:
        with Image.open(path) as img:
            if img.mode == "1":
                return np.asarray(img, dtype=bool).copy()
            if img.mode not in ("L", "I", "I;16", "I;16B", "I;16L"):
                img = img.convert("L")
            arr = np.asarray(img)
    except OSError as err:
        raise FormatError(f"cannot read mask {path}: {err}") from None
    if arr.ndim != 2:
        raise FormatError(f"mask {path} has shape {arr.shape}, expected (H, W)")
    hi = int(arr.max()) if arr.size else 0
    if hi not in (0, 1, 255) or np.count_nonzero((arr != 0) & (arr != hi)):
        values = np.unique(arr)[:8].tolist()
        raise FormatError(
            f"mask {path} is not binary: it holds values {values}; expected 0/255 (or 0/1)"
        )
    return arr != 0


def score_mask_pairs(pairs: MaskPairs) -> MaskScores:
    """Score the files found by :func:`pair_mask_folders`.

    Parameters
    ----------
    pairs : MaskPairs
        Files and ROIs to score.

    Returns
    -------
    MaskScores
        Counts accumulated over all pairs (see :func:`fluxpy.eval.cdnet.score_frame`).

    Raises
    ------
    ShapeError
        If a prediction, its ground truth or the ROI differ in size (the message names them).
    FormatError
        If a prediction is not binary or a ground-truth image holds a non-CDnet value.
    """
    total = MaskScores()
    for _frame, pred_path, gt_path in pairs.pairs:
        pred = read_mask(pred_path)
        gt = cdnet.read_groundtruth(gt_path)
        if pred.shape != gt.shape:
            raise ShapeError(
                f"prediction {pred_path} is {_hw(pred.shape)} but its ground truth {gt_path} "
                f"is {_hw(gt.shape)}"
            )
        if pairs.roi is not None and pairs.roi.shape != gt.shape:
            raise ShapeError(
                f"the ROI is {_hw(pairs.roi.shape)} but ground truth {gt_path} is {_hw(gt.shape)}"
            )
        try:
            total += cdnet.score_frame(pred, gt, pairs.roi)
        except ValueError as err:
            raise FormatError(f"{gt_path}: {err}") from None
    return total


def _hw(shape: tuple[int, ...]) -> str:
    return "x".join(str(v) for v in shape[::-1]) + " (W x H)"


def score_mask_folders(
    pred_dir: PathLike,
    gt_dir: PathLike,
    roi: np.ndarray | PathLike | None = None,
    temporal_roi: Sequence[int] | None = None,
) -> MaskScores:
    """Score a folder of predicted masks against CDnet-coded ground truth.

    Parameters
    ----------
    pred_dir : str or pathlib.Path
        Folder of predicted masks, one image per frame, shape (H, W): bool or 0/255.
    gt_dir : str or pathlib.Path
        A CDnet video folder (``groundtruth/``, ``temporalROI.txt``, ``ROI.bmp``), a
        ``fluxtrack synth`` folder (``gt_masks/``) or a folder of label images (H, W).
    roi : numpy.ndarray, str, pathlib.Path or None
        Scored pixels, shape (H, W), nonzero = scored, or an image file of it. None: the CDnet
        folder's ``ROI.bmp``, or the whole frame.
    temporal_roi : (int, int) or None
        ``(first, last)`` scored frame numbers, inclusive. None: the CDnet folder's
        ``temporalROI.txt``, or every frame.

    Returns
    -------
    MaskScores
        TP/FP/FN/TN over all scored pixels of all scored frames, and the CDnet measures.

    Raises
    ------
    FileNotFoundError, ConfigError, FormatError, ShapeError
        See :func:`pair_mask_folders` and :func:`score_mask_pairs`.

    Examples
    --------
    >>> scores = score_mask_folders("out/motion", "../shared/data/cdnet_highway_1_900")
    ... # doctest: +SKIP
    >>> round(scores.f_measure, 3)  # doctest: +SKIP
    """
    return score_mask_pairs(pair_mask_folders(pred_dir, gt_dir, roi, temporal_roi))
