"""CDnet 2014 (changedetection.net) change-detection scoring.

A CDnet video folder holds ``input/inNNNNNN.jpg`` frames, ``groundtruth/gtNNNNNN.png`` label
images, ``temporalROI.txt`` (first and last scored frame, 1-based, inclusive) and ``ROI.bmp``
(the scored area, nonzero = scored). Ground-truth labels:

==========  =====  =======================================
label       value  scoring
==========  =====  =======================================
static        0    negative
shadow       50    negative (hard shadow counts as background)
outside ROI  85    ignored
unknown     170    ignored (motion boundary)
moving      255    positive
==========  =====  =======================================

Scores are accumulated as TP/FP/FN/TN over all scored pixels of all scored frames, then the
CDnet measures (recall, specificity, FPR, FNR, PWC, precision, F-measure) are computed from
the totals, as in Goyette et al. 2012 / Wang et al. 2014.

Frame numbers are 1-based as in the file names; predictions passed to :func:`score_sequence`
are indexed by the 0-based frame index (index ``i`` is file number ``i + 1``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from PIL import Image

__all__ = [
    "CDNET_MOVING",
    "CDNET_OUTSIDE_ROI",
    "CDNET_SHADOW",
    "CDNET_STATIC",
    "CDNET_UNKNOWN",
    "CdnetSequence",
    "MaskScores",
    "load_cdnet",
    "read_groundtruth",
    "score_frame",
    "score_sequence",
]

CDNET_STATIC = 0
CDNET_SHADOW = 50
CDNET_OUTSIDE_ROI = 85
CDNET_UNKNOWN = 170
CDNET_MOVING = 255

_LABELS = (CDNET_STATIC, CDNET_SHADOW, CDNET_OUTSIDE_ROI, CDNET_UNKNOWN, CDNET_MOVING)


def _ratio(num: int, den: int) -> float:
    return num / den if den > 0 else float("nan")


@dataclass
class MaskScores:
    """Confusion counts of a binary motion mask against CDnet ground truth.

    Ratios whose denominator is zero are ``nan``, except :attr:`f_measure`, which is 0 when it
    is undefined.

    Attributes
    ----------
    tp, fp, fn, tn : int
        True positives, false positives, false negatives, true negatives (pixels).
    """

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0

    @property
    def total(self) -> int:
        """Number of scored pixels, ``tp + fp + fn + tn``."""
        return self.tp + self.fp + self.fn + self.tn

    @property
    def recall(self) -> float:
        """``tp / (tp + fn)``."""
        return _ratio(self.tp, self.tp + self.fn)

    @property
    def specificity(self) -> float:
        """``tn / (tn + fp)``."""
        return _ratio(self.tn, self.tn + self.fp)

    @property
    def fpr(self) -> float:
        """False positive rate ``fp / (fp + tn)``."""
        return _ratio(self.fp, self.fp + self.tn)

    @property
    def fnr(self) -> float:
        """False negative rate ``fn / (tp + fn)``."""
        return _ratio(self.fn, self.tp + self.fn)

    @property
    def pwc(self) -> float:
        """Percentage of wrong classifications ``100 (fn + fp) / total``."""
        return _ratio(100 * (self.fn + self.fp), self.total)

    @property
    def precision(self) -> float:
        """``tp / (tp + fp)``."""
        return _ratio(self.tp, self.tp + self.fp)

    @property
    def f_measure(self) -> float:
        """``2 P R / (P + R)``; 0 when precision or recall is undefined or both are 0."""
        p, r = self.precision, self.recall
        if np.isnan(p) or np.isnan(r) or p + r == 0:
            return 0.0
        return 2.0 * p * r / (p + r)

    def as_dict(self) -> dict[str, float]:
        """Counts and measures as a plain dict (counts as int, measures as float)."""
        return {
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "tn": self.tn,
            "recall": self.recall,
            "specificity": self.specificity,
            "fpr": self.fpr,
            "fnr": self.fnr,
            "pwc": self.pwc,
            "precision": self.precision,
            "f_measure": self.f_measure,
        }

    def __add__(self, other: MaskScores) -> MaskScores:
        if not isinstance(other, MaskScores):
            return NotImplemented
        return MaskScores(
            self.tp + other.tp, self.fp + other.fp, self.fn + other.fn, self.tn + other.tn
        )

    def __radd__(self, other: Any) -> MaskScores:
        # Lets ``sum(list_of_scores)`` start from the integer 0.
        if isinstance(other, int) and not isinstance(other, bool) and other == 0:
            return MaskScores(self.tp, self.fp, self.fn, self.tn)
        return NotImplemented


def score_frame(pred: np.ndarray, gt: np.ndarray, roi: np.ndarray | None = None) -> MaskScores:
    """Score one predicted mask against one CDnet ground-truth frame.

    Pixels labelled 85 (outside ROI) or 170 (unknown) and pixels outside `roi` are ignored;
    255 is positive; 0 and 50 are negative.

    Parameters
    ----------
    pred : numpy.ndarray
        Shape (H, W), bool (a numeric array is read as ``pred != 0``): predicted motion.
    gt : numpy.ndarray
        Shape (H, W), uint8 CDnet labels (0, 50, 85, 170, 255).
    roi : numpy.ndarray or None
        Shape (H, W), bool, True where scored; None scores the whole frame.

    Returns
    -------
    MaskScores
        The confusion counts of this frame.

    Raises
    ------
    ValueError
        If the shapes differ or `gt` holds a value that is not a CDnet label.
    """
    pred = np.asarray(pred)
    gt = np.asarray(gt)
    if pred.ndim != 2 or pred.shape != gt.shape:
        raise ValueError(
            f"pred and gt must be 2-D arrays of the same shape, got {pred.shape} and {gt.shape}"
        )
    if pred.dtype != np.bool_:
        pred = pred != 0
    bad = ~np.isin(gt, _LABELS)
    if np.any(bad):
        values = np.unique(gt[bad])[:8].tolist()
        raise ValueError(f"gt holds values that are not CDnet labels {_LABELS}: {values}")
    pos = gt == CDNET_MOVING
    neg = (gt == CDNET_STATIC) | (gt == CDNET_SHADOW)
    if roi is not None:
        roi = np.asarray(roi)
        if roi.shape != gt.shape:
            raise ValueError(f"roi must have the shape of gt {gt.shape}, got {roi.shape}")
        roi = roi.astype(bool, copy=False)
        pos &= roi
        neg &= roi
    return MaskScores(
        tp=int(np.count_nonzero(pos & pred)),
        fp=int(np.count_nonzero(neg & pred)),
        fn=int(np.count_nonzero(pos & ~pred)),
        tn=int(np.count_nonzero(neg & ~pred)),
    )


class CdnetSequence(NamedTuple):
    """A CDnet video folder, as found by :func:`load_cdnet`.

    Attributes
    ----------
    folder : pathlib.Path
        The video folder.
    input_paths : list of pathlib.Path
        ``input/inNNNNNN.jpg``, sorted by frame number.
    gt_paths : list of pathlib.Path
        ``groundtruth/gtNNNNNN.png``, sorted by frame number.
    temporal_roi : tuple of int
        ``(first, last)`` scored frame numbers, 1-based, inclusive.
    roi : numpy.ndarray
        Shape (H, W), bool: True where pixels are scored (``ROI.bmp`` nonzero).
    """

    folder: Path
    input_paths: list[Path]
    gt_paths: list[Path]
    temporal_roi: tuple[int, int]
    roi: np.ndarray

    def input_path(self, frame: int) -> Path:
        """Path of input frame number `frame` (1-based)."""
        return self.folder / "input" / f"in{int(frame):06d}.jpg"

    def gt_path(self, frame: int) -> Path:
        """Path of ground-truth frame number `frame` (1-based)."""
        return self.folder / "groundtruth" / f"gt{int(frame):06d}.png"

    @property
    def scored_frames(self) -> range:
        """Frame numbers (1-based) of the temporal ROI."""
        first, last = self.temporal_roi
        return range(first, last + 1)


_FRAME_RE = {"in": re.compile(r"^in(\d+)\.jpg$"), "gt": re.compile(r"^gt(\d+)\.png$")}


def _numbered(directory: Path, prefix: str) -> list[Path]:
    if not directory.is_dir():
        raise FileNotFoundError(f"CDnet folder is missing {directory}")
    pattern = _FRAME_RE[prefix]
    found = []
    for path in directory.iterdir():
        match = pattern.match(path.name)
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        ext = "jpg" if prefix == "in" else "png"
        raise FileNotFoundError(f"no {prefix}NNNNNN.{ext} files in {directory}")
    found.sort()
    return [path for _, path in found]


def _read_temporal_roi(path: Path) -> tuple[int, int]:
    if not path.is_file():
        raise FileNotFoundError(f"CDnet folder is missing {path}")
    fields = path.read_text().split()
    try:
        first, last = (int(v) for v in fields[:2])
    except ValueError:
        raise ValueError(f"{path}: expected two integers 'first last', got {fields[:2]}") from None
    if len(fields) < 2 or first < 1 or last < first:
        raise ValueError(f"{path}: expected 1 <= first <= last, got {fields[:2]}")
    return first, last


def _read_roi(path: Path) -> np.ndarray:
    if not path.is_file():
        raise FileNotFoundError(f"CDnet folder is missing {path}")
    with Image.open(path) as img:
        # Palette images (CDnet's ROI.bmp is one) must go through their palette; alpha is
        # not part of the mask.
        if img.mode in ("P", "PA", "RGBA", "CMYK", "YCbCr", "LAB", "HSV"):
            img = img.convert("RGB")
        elif img.mode == "LA":
            img = img.convert("L")
        arr = np.asarray(img)
    if arr.ndim == 3:
        return np.any(arr != 0, axis=2)
    return arr != 0


def read_groundtruth(path: str | Path) -> np.ndarray:
    """Read one CDnet ground-truth image.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``gtNNNNNN.png`` file (gray, palette or RGB; read with PIL).

    Returns
    -------
    numpy.ndarray
        Shape (H, W), uint8 labels.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"ground-truth file not found: {path}")
    with Image.open(path) as img:
        if img.mode != "L":
            img = img.convert("L")
        return np.asarray(img, dtype=np.uint8).copy()


def load_cdnet(folder: str | Path) -> CdnetSequence:
    """Find the files of a CDnet video folder and read its ROIs.

    Parameters
    ----------
    folder : str or pathlib.Path
        Folder holding ``input/``, ``groundtruth/``, ``temporalROI.txt`` and ``ROI.bmp``.

    Returns
    -------
    CdnetSequence
        Paths (sorted by frame number), temporal ROI and spatial ROI (shape (H, W), bool).

    Raises
    ------
    FileNotFoundError
        If the folder or one of its parts is missing (the message names the path).
    ValueError
        If ``temporalROI.txt`` is malformed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"CDnet folder not found: {folder}")
    return CdnetSequence(
        folder=folder,
        input_paths=_numbered(folder / "input", "in"),
        gt_paths=_numbered(folder / "groundtruth", "gt"),
        temporal_roi=_read_temporal_roi(folder / "temporalROI.txt"),
        roi=_read_roi(folder / "ROI.bmp"),
    )


def score_sequence(
    pred_masks: Mapping[int, np.ndarray] | Sequence[np.ndarray] | np.ndarray,
    folder: str | Path | CdnetSequence,
) -> MaskScores:
    """Score predicted masks over the temporal ROI of a CDnet video.

    Parameters
    ----------
    pred_masks : mapping, sequence or numpy.ndarray
        Predicted masks indexed by the **0-based** frame index: ``pred_masks[i]`` (shape (H, W),
        bool) is the prediction for file number ``i + 1`` (``inNNNNNN.jpg`` with
        ``NNNNNN = i + 1``). A dict may hold only the frames of the temporal ROI; a sequence or
        a (T, H, W) array must reach at least the last scored frame.
    folder : str, pathlib.Path or CdnetSequence
        The CDnet video folder (or its already loaded description).

    Returns
    -------
    MaskScores
        Counts accumulated over all frames ``first .. last`` of ``temporalROI.txt`` and the
        pixels of ``ROI.bmp``.

    Raises
    ------
    FileNotFoundError
        If the folder, its parts or a ground-truth file of a scored frame is missing.
    ValueError
        If a prediction for a scored frame is missing or has the wrong shape.
    """
    seq = folder if isinstance(folder, CdnetSequence) else load_cdnet(folder)
    total = MaskScores()
    for frame in seq.scored_frames:
        index = frame - 1
        try:
            pred = pred_masks[index]
        except (KeyError, IndexError):
            raise ValueError(
                f"no prediction for frame {frame} (0-based index {index}); the temporal ROI of "
                f"{seq.folder} is frames {seq.temporal_roi[0]}..{seq.temporal_roi[1]}"
            ) from None
        gt = read_groundtruth(seq.gt_path(frame))
        try:
            total += score_frame(pred, gt, seq.roi)
        except ValueError as err:
            raise ValueError(f"frame {frame} (0-based index {index}): {err}") from None
    return total
