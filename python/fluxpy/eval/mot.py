"""MOTChallenge files and multi-object tracking scores (CLEAR MOT and identity measures).

Rows are handled as float64 arrays of shape (N, 9) with the MOTChallenge columns
:data:`MOT_COLUMNS`: ``frame, id, bb_left, bb_top, bb_width, bb_height, conf, class,
visibility`` (frames 1-based, boxes in pixels, top-left corner and size). Files with 6 columns
(no ``conf, class, visibility``), 7 columns (no ``class, visibility``) and the 10-column
MOT15 layout (``..., conf, x, y, z`` world coordinates, which are dropped) are read too; the
missing fields become ``conf = 1``, ``class = -1``, ``visibility = -1``.

The scores are computed by py-motmetrics (an optional dependency, ``pip install motmetrics``)
from a distance matrix built here, ``1 - IoU`` of the boxes, with pairs whose IoU is below the
threshold marked as not matchable (NaN). No class filtering or "ignore" handling is done: every
row of the ground truth is an object and every row of the prediction a hypothesis.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, Union

import numpy as np

from .._errors import ConfigError, FormatError, ShapeError

__all__ = [
    "MOT_COLUMNS",
    "MOT_METRICS",
    "as_mot_rows",
    "box_iou",
    "read_mot",
    "score_mot",
    "write_mot",
]

MOT_COLUMNS: tuple[str, ...] = (
    "frame",
    "id",
    "bb_left",
    "bb_top",
    "bb_width",
    "bb_height",
    "conf",
    "class",
    "visibility",
)
"""Column names of the (N, 9) row arrays."""

MOT_METRICS: tuple[str, ...] = (
    "mota",
    "motp",
    "idf1",
    "idp",
    "idr",
    "num_switches",
    "num_false_positives",
    "num_misses",
    "mostly_tracked",
    "partially_tracked",
    "mostly_lost",
    "num_fragmentations",
    "precision",
    "recall",
    "num_matches",
    "num_frames",
    "num_objects",
    "num_unique_objects",
    "num_predictions",
)
"""Keys of the dict returned by :func:`score_mot`, in order."""

_COUNTS = {name for name in MOT_METRICS if name.startswith("num_")} | {
    "mostly_tracked",
    "partially_tracked",
    "mostly_lost",
}

PathLike = Union[str, Path]
_SPLIT = re.compile(r"[,\s]+")


def as_mot_rows(rows: Any, what: str = "rows") -> np.ndarray:
    """Validate MOTChallenge rows and bring them to 9 columns.

    Parameters
    ----------
    rows : array_like
        Shape (N, 6), (N, 7), (N, 9) or (N, 10) (see the module docstring); a pandas
        DataFrame of those columns works too. An empty sequence is zero rows.
    what : str
        How to name the rows in error messages.

    Returns
    -------
    numpy.ndarray
        Shape (N, 9), float64, a new array.

    Raises
    ------
    ShapeError
        If `rows` has another number of columns.
    FormatError
        If a frame or id is not an integer, a box value is not finite or a size is negative.
    """
    return _as_rows(rows, what, lambda i: f"{what}: row {i}")


def _as_rows(rows: Any, what: str, where: Callable[[int], str]) -> np.ndarray:
    try:
        arr = np.array(rows, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise FormatError(f"{what}: not a numeric (N, k) table: {err}") from None
    if arr.size == 0:
        return np.zeros((0, 9), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] not in (6, 7, 9, 10):
        raise ShapeError(
            f"{what}: rows must have shape (N, 6), (N, 7), (N, 9) or "
            f"(N, 10) (MOTChallenge columns), got {arr.shape}"
        )
    out = np.empty((arr.shape[0], 9), dtype=np.float64)
    out[:, 6] = 1.0
    out[:, 7:] = -1.0
    k = 9 if arr.shape[1] == 9 else min(arr.shape[1], 7)  # MOT15: drop the world x, y, z
    out[:, :k] = arr[:, :k]
    checks = (
        (~np.all(np.isfinite(out[:, :6]), axis=1), "a non-finite frame, id or box"),
        (np.any(out[:, :2] != np.round(out[:, :2]), axis=1), "a frame or id that is not integral"),
        (np.any(out[:, 4:6] < 0, axis=1), "a negative box size"),
    )
    for bad, problem in checks:
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise FormatError(f"{where(i)} has {problem}: {arr[i].tolist()}")
    return out


def read_mot(path: PathLike) -> np.ndarray:
    """Read a MOTChallenge text file (``gt.txt`` or a tracker's result file).

    Fields may be separated by commas or white space; blank lines and lines starting with
    ``#`` are skipped.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    numpy.ndarray
        Shape (N, 9), float64, columns :data:`MOT_COLUMNS`, in file order.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    FormatError
        If a line is not numeric, lines have different numbers of fields, or a value is out of
        range (the message names the file and line).
    ShapeError
        If the lines do not have 6, 7, 9 or 10 fields.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"MOT file not found: {path}")
    rows: list[list[float]] = []
    linenos: list[int] = []
    n_fields = None
    first_line = 0
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            fields = _SPLIT.split(text.strip(","))
            if n_fields is None:
                n_fields, first_line = len(fields), lineno
            elif len(fields) != n_fields:
                raise FormatError(
                    f"{path}:{lineno}: {len(fields)} fields, but line {first_line} has {n_fields}"
                )
            try:
                rows.append([float(v) for v in fields])
                linenos.append(lineno)
            except ValueError:
                raise FormatError(f"{path}:{lineno}: not numeric: {text!r}") from None
    if n_fields is not None and n_fields not in (6, 7, 9, 10):
        raise ShapeError(
            f"{path}: lines have {n_fields} fields; MOTChallenge files have 6, 7, 9 or 10"
        )
    return _as_rows(rows, str(path), lambda i: f"{path}:{linenos[i]}")


def _fmt(v: float) -> str:
    if v.is_integer() and abs(v) < 2**53:
        return str(int(v))
    return repr(float(v))


def write_mot(path: PathLike, rows: Any) -> None:
    """Write rows as a MOTChallenge text file (9 comma-separated columns).

    Integral values are written without a decimal point, others with the shortest text that
    reads back to the same float, so :func:`read_mot` returns the same array.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write; its folder must exist.
    rows : array_like
        Shape (N, 6), (N, 7), (N, 9) or (N, 10) (see :func:`as_mot_rows`).

    Raises
    ------
    ShapeError, FormatError
        If `rows` are not valid MOTChallenge rows.
    """
    arr = as_mot_rows(rows)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        for row in arr:
            f.write(",".join(_fmt(float(v)) for v in row) + "\n")


def box_iou(a: Any, b: Any) -> np.ndarray:
    """Intersection over union of every pair of boxes.

    Parameters
    ----------
    a : array_like
        Shape (N, 4): ``x, y, w, h`` (top-left corner and size, pixels).
    b : array_like
        Shape (M, 4), same layout.

    Returns
    -------
    numpy.ndarray
        Shape (N, M), float64 in [0, 1]; 0 where the union is empty.

    Raises
    ------
    ShapeError
        If an input is not (K, 4).
    """
    a, b = _boxes(a, "a"), _boxes(b, "b")
    ax0, ay0 = a[:, 0:1], a[:, 1:2]
    ax1, ay1 = ax0 + a[:, 2:3], ay0 + a[:, 3:4]
    bx0, by0 = b[:, 0], b[:, 1]
    bx1, by1 = bx0 + b[:, 2], by0 + b[:, 3]
    iw = np.clip(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0.0, None)
    ih = np.clip(np.minimum(ay1, by1) - np.maximum(ay0, by0), 0.0, None)
    inter = iw * ih
    union = a[:, 2:3] * a[:, 3:4] + b[:, 2] * b[:, 3] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return iou


def _boxes(x: Any, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.size == 0:
        arr = arr.reshape(0, 4)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ShapeError(f"box_iou: {name} must have shape (K, 4) (x, y, w, h), got {arr.shape}")
    return arr


def _load(rows: Any, what: str) -> np.ndarray:
    if isinstance(rows, (str, Path)):
        return read_mot(rows)
    return as_mot_rows(rows, what=what)


def _check_unique_ids(arr: np.ndarray, what: str) -> None:
    if arr.shape[0] == 0:
        return
    keys = arr[:, :2]
    uniq, counts = np.unique(keys, axis=0, return_counts=True)
    if np.any(counts > 1):
        frame, tid = uniq[np.flatnonzero(counts > 1)[0]]
        raise FormatError(f"{what}: id {int(tid)} appears more than once in frame {int(frame)}")


def score_mot(pred_rows: Any, gt_rows: Any, iou_threshold: float = 0.5) -> dict[str, float | int]:
    """CLEAR MOT and identity scores of a tracker's output against ground truth.

    Computed with py-motmetrics: per frame, ``MOTAccumulator.update`` gets the ground-truth
    ids, the predicted ids and the distance ``1 - IoU`` (NaN, i.e. never matched, where
    ``IoU < iou_threshold``); ``metrics.create().compute`` then gives the scores. Frames are
    the union of the frames present in either input (a frame with no row anywhere is not
    counted).

    Parameters
    ----------
    pred_rows : array_like, str or pathlib.Path
        The tracker's rows, shape (N, 6..10) (see :func:`as_mot_rows`), or a MOT file.
    gt_rows : array_like, str or pathlib.Path
        Ground-truth rows or file, same layout.
    iou_threshold : float
        Smallest IoU of a match, in (0, 1].

    Returns
    -------
    dict
        Keys :data:`MOT_METRICS`. ``mota``; ``motp`` is the **mean IoU of the matched pairs**
        (``1 -`` motmetrics' mean distance; higher is better, NaN without matches); ``idf1``,
        ``idp``, ``idr``; ``precision``, ``recall`` (detection level); counts as int:
        ``num_switches``, ``num_false_positives``, ``num_misses``, ``mostly_tracked``,
        ``partially_tracked``, ``mostly_lost``, ``num_fragmentations``, ``num_matches``,
        ``num_frames``, ``num_objects`` (ground-truth boxes), ``num_unique_objects``
        (ground-truth ids), ``num_predictions`` (predicted boxes).

    Raises
    ------
    ImportError
        If py-motmetrics is not installed.
    ConfigError
        If `iou_threshold` is out of range.
    FormatError, ShapeError
        If the rows are malformed or an id occurs twice in one frame.
    """
    thr = float(iou_threshold)
    if not 0.0 < thr <= 1.0:
        raise ConfigError(f"iou_threshold must be in (0, 1], got {iou_threshold!r}")
    pred = _load(pred_rows, "pred_rows")
    gt = _load(gt_rows, "gt_rows")
    _check_unique_ids(pred, "pred_rows")
    _check_unique_ids(gt, "gt_rows")
    try:
        import motmetrics as mm
    except ImportError as err:
        raise ImportError(
            "score_mot needs py-motmetrics, an optional dependency of fluxpy.eval: "
            "pip install motmetrics"
        ) from err

    frames = np.union1d(gt[:, 0], pred[:, 0]).astype(np.int64)
    acc = mm.MOTAccumulator(auto_id=False)
    gt_frame, pred_frame = gt[:, 0].astype(np.int64), pred[:, 0].astype(np.int64)
    with warnings.catch_warnings():
        # motmetrics 1.4 uses pandas idioms that newer pandas versions warn about.
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        for frame in frames:
            g = gt[gt_frame == frame]
            p = pred[pred_frame == frame]
            dist = 1.0 - box_iou(g[:, 2:6], p[:, 2:6])
            dist[dist > 1.0 - thr] = np.nan
            acc.update(
                g[:, 1].astype(np.int64).tolist(),
                p[:, 1].astype(np.int64).tolist(),
                dist,
                frameid=int(frame),
            )
        names = [m for m in MOT_METRICS if m != "num_predictions"]
        summary = mm.metrics.create().compute(acc, metrics=names, name="scores")
    out: dict[str, float | int] = {}
    for name in MOT_METRICS:
        if name == "num_predictions":
            out[name] = int(pred.shape[0])
            continue
        value = float(summary.loc["scores", name])
        if name == "motp":
            value = 1.0 - value if not math.isnan(value) else value
        out[name] = int(round(value)) if name in _COUNTS and not math.isnan(value) else value
    return out
