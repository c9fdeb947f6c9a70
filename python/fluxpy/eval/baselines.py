"""Baselines the project compares against, in the same harness as the flux tensor detector.

* :func:`mog2_masks`: OpenCV's MOG2 background subtraction (Zivkovic 2004/2006), set up as
  closely as MOG2 allows to the mixture of Gaussians of the paper's Fig. 6 comparison
  (Stauffer & Grimson with K = 4, match threshold 2.0, background portion 70 %, learning rate
  0.02), followed by the post-processing of the flux tensor motion mask ``FG_M``.
* :func:`connected_components_boxes`: 8-connected blobs of a mask as boxes.
* :func:`iou_tracker`: a SORT-like IoU tracker (constant-velocity prediction, Hungarian
  matching), the tracking baseline.

OpenCV and SciPy are imported inside the functions that need them: importing this module
needs NumPy only.

Mapping of the paper's MoG settings to MOG2 (``paper_settings=True``)
--------------------------------------------------------------------
==============================  ===========================================================
paper (Stauffer-Grimson MoG)    MOG2
==============================  ===========================================================
K = 4 distributions             ``setNMixtures(4)``
match threshold 2.0 std         ``setVarThreshold(4.0)`` (2.0 ** 2, squared Mahalanobis
                                distance of the background test) **and**
                                ``setVarThresholdGen(4.0)`` (the test that decides whether a
                                sample matches, i.e. updates, an existing component; OpenCV's
                                default is 9 = 3 std). Stauffer-Grimson use one match test for
                                both, so both get 2.0 std.
background portion T = 70 %     ``setBackgroundRatio(0.7)``: the most weighted components
                                whose weights sum to 0.7 are the background.
learning rate alpha = 0.02      ``apply(frame, learningRate=0.02)``; ``setHistory(50)`` (=
                                1 / 0.02) is only used by OpenCV when no rate is passed.
(none)                          ``detectShadows=False``: the paper's MoG has no shadow
                                detector, and the mask must be binary.
(new component replaces the     ``setComplexityReductionThreshold(0.0)``: switches off MOG2's
least probable one)             Dirichlet-prior pruning of weak components, which
                                Stauffer-Grimson do not have; components are then only
                                replaced when all K are in use and none matches.
==============================  ===========================================================

Both Stauffer-Grimson (their eq. 8) and MOG2 keep one variance per component that tracks the
squared colour distance summed over the channels, and test that squared distance against
``threshold**2`` times the variance, so on RGB the 2.0 applies to the same quantity in both. With
``varThreshold == varThresholdGen`` the first component (in MOG2's order) that matches is also
the one whose background status decides the pixel, as in Stauffer-Grimson.

:data:`PAPER_MOG2` lists these settings; ``mog2_masks(..., overrides={...})`` changes any of
them (e.g. ``{"varThresholdGen": 9.0, "complexityReductionThreshold": 0.05}`` restores OpenCV's
defaults for the two choices made here beyond the paper's four numbers).

What MOG2 cannot express: it orders components by weight, not by ``weight / sigma``; it
updates mean and variance with ``alpha / weight`` instead of ``alpha * N(x | mu, sigma)``; the
initial variance of a new component is OpenCV's ``varInit = 15`` (std ~3.9 grey levels) and
variances are clamped to ``[varMin, varMax] = [4, 75]`` (kept at OpenCV's defaults); the first
frame initialises one component per pixel with weight 1 (``learningRate`` applies from the
second frame), and the mask of the first frame is all foreground. RGB frames use one
isotropic variance per component over the three channels, as in Stauffer-Grimson's
``sigma**2 I`` covariance. ``paper_settings=False`` uses OpenCV's defaults instead (K = 5,
varThreshold 16, varThresholdGen 9, background ratio 0.9, history 500 with its automatic
learning rate), still without shadow detection.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .._errors import ConfigError, DtypeError, NonFiniteError, ShapeError
from .mot import box_iou

__all__ = [
    "FGM_POSTPROCESS",
    "PAPER_MOG",
    "PAPER_MOG2",
    "connected_components_boxes",
    "iou_tracker",
    "mog2_masks",
    "postprocess_mask",
]

PAPER_MOG: dict[str, float] = {
    "n_mixtures": 4,
    "match_threshold": 2.0,
    "background_ratio": 0.7,
    "learning_rate": 0.02,
}
"""The MoG parameters of the paper's Section VII (Fig. 6)."""

PAPER_MOG2: dict[str, float] = {
    "nMixtures": PAPER_MOG["n_mixtures"],
    "varThreshold": PAPER_MOG["match_threshold"] ** 2,
    "varThresholdGen": PAPER_MOG["match_threshold"] ** 2,
    "backgroundRatio": PAPER_MOG["background_ratio"],
    "complexityReductionThreshold": 0.0,
    "history": round(1.0 / PAPER_MOG["learning_rate"]),
    "learningRate": PAPER_MOG["learning_rate"],
}
"""The MOG2 settings of ``paper_settings=True`` (OpenCV names; see the module docstring)."""

_MOG2_SETTINGS = frozenset(PAPER_MOG2) | {"varInit", "varMin", "varMax"}

FGM_POSTPROCESS: dict[str, Any] = {"closing_radius": 2, "fill_holes": True, "min_area": 20}
"""Post-processing of the flux tensor mask with the detector's defaults (``FluxTensor()``)."""

Box = tuple[int, int, int, int]


def _cv2() -> Any:
    try:
        import cv2
    except ImportError as err:
        raise ImportError(
            "mog2_masks needs OpenCV (an anchor for comparisons, not a fluxpy dependency): "
            "pip install opencv-python-headless"
        ) from err
    return cv2


def _ndimage() -> Any:
    try:
        from scipy import ndimage
    except ImportError as err:
        raise ImportError(
            "the baselines need SciPy for morphology and connected components: pip install scipy"
        ) from err
    return ndimage


def postprocess_mask(mask: np.ndarray) -> np.ndarray:
    """The flux tensor mask post-processing, applied to a binary mask.

    Closing with a 5x5 square (radius 2), hole filling, removal of 8-connected components
    under 20 pixels: :func:`fluxpy.reference.flux_mask` with :data:`FGM_POSTPROCESS` on the
    0/1 mask (threshold 0.5).

    Parameters
    ----------
    mask : numpy.ndarray
        Shape (H, W), bool or 0/nonzero.

    Returns
    -------
    numpy.ndarray
        Shape (H, W), bool.

    Raises
    ------
    ShapeError
        If `mask` is not 2-D.
    ImportError
        If SciPy is not installed.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ShapeError(f"mask must be a 2-D array (H, W), got shape {mask.shape}")
    _ndimage()
    from .. import reference

    return reference.flux_mask((mask != 0).astype(np.uint8), threshold=0.5, **FGM_POSTPROCESS)


def _frames_for_opencv(frames: Any) -> tuple[np.ndarray, bool]:
    arr = np.asarray(frames)
    if arr.ndim == 4 and arr.shape[-1] == 1:
        arr = arr[..., 0]
    if not (arr.ndim == 3 or (arr.ndim == 4 and arr.shape[-1] == 3)):
        raise ShapeError(
            f"frames must have shape (T, H, W) (grey/IR) or (T, H, W, 3) (RGB), got {arr.shape}"
        )
    if arr.shape[1] == 0 or arr.shape[2] == 0:
        raise ShapeError(f"frames have no pixels: shape {arr.shape}")
    if arr.dtype == np.uint8:
        pass
    elif arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)):
            raise NonFiniteError("frames must be finite (no NaN or infinity)")
        arr = arr.astype(np.float32, copy=False)
    else:
        raise DtypeError(
            f"frames must be uint8 or float (grey levels 0..255), got {arr.dtype}; MOG2's "
            "variance limits are in 8-bit grey levels"
        )
    return arr, arr.ndim == 4


def mog2_masks(
    frames: Any,
    paper_settings: bool = True,
    postprocess: bool = True,
    *,
    overrides: Mapping[str, float] | None = None,
) -> np.ndarray:
    """OpenCV MOG2 background subtraction over a video, as in the paper's MoG comparison.

    See the module docstring for how the paper's settings map to MOG2 (:data:`PAPER_MOG2`).
    Frames are fed in order to one ``cv2.createBackgroundSubtractorMOG2(detectShadows=False)``;
    nothing is dropped for warm-up: the first mask is all foreground, and whatever the first
    frame holds (e.g. a moving object) stays a "ghost" until the model has learned the
    revealed background.

    Parameters
    ----------
    frames : array_like
        Shape (T, H, W) grey or IR frames, or (T, H, W, 3) **RGB** frames (converted to BGR for
        OpenCV), uint8, or float with grey levels 0..255.
    paper_settings : bool
        True: :data:`PAPER_MOG2` (the paper's K = 4, 2.0 std, 70 %, alpha = 0.02). False:
        OpenCV's defaults (with its automatic learning rate).
    postprocess : bool
        Apply :func:`postprocess_mask` (the flux mask's closing, hole filling, min area) to
        every frame.
    overrides : mapping or None
        MOG2 settings replacing those chosen by `paper_settings`, by the names of
        :data:`PAPER_MOG2` (``{"varThresholdGen": 9.0}`` calls ``setVarThresholdGen(9.0)``;
        ``learningRate`` is passed to ``apply``, negative = OpenCV's automatic rate). Also
        accepted: ``varInit``, ``varMin``, ``varMax``.

    Returns
    -------
    numpy.ndarray
        Shape (T, H, W), bool: foreground.

    Raises
    ------
    ImportError
        If OpenCV (or, with `postprocess`, SciPy) is not installed.
    ShapeError, DtypeError, NonFiniteError
        If `frames` has the wrong shape, dtype or holds NaN.
    ConfigError
        If `overrides` names an unknown setting.
    """
    arr, rgb = _frames_for_opencv(frames)
    settings: dict[str, float] = dict(PAPER_MOG2) if paper_settings else {"learningRate": -1.0}
    unknown = sorted(set(overrides or {}) - _MOG2_SETTINGS)
    if unknown:
        raise ConfigError(
            f"unknown MOG2 settings {unknown}; known: {', '.join(sorted(_MOG2_SETTINGS))}"
        )
    settings.update(overrides or {})
    cv2 = _cv2()
    if postprocess:
        _ndimage()
    mog = cv2.createBackgroundSubtractorMOG2(detectShadows=False)
    rate = float(settings.pop("learningRate", -1.0))
    for name, value in settings.items():
        setter = getattr(mog, "set" + name[0].upper() + name[1:])
        setter(int(value) if name in ("nMixtures", "history") else float(value))
    out = np.zeros(arr.shape[:3], dtype=bool)
    for t in range(arr.shape[0]):
        frame = arr[t]
        if rgb:
            frame = np.ascontiguousarray(frame[..., ::-1])  # RGB -> BGR
        else:
            frame = np.ascontiguousarray(frame)
        fg = mog.apply(frame, learningRate=rate)
        out[t] = fg != 0
        if postprocess:
            out[t] = postprocess_mask(out[t])
    return out


def connected_components_boxes(mask: Any, min_area: int = 20) -> list[Box] | list[list[Box]]:
    """Bounding boxes of the 8-connected foreground components of a mask.

    Parameters
    ----------
    mask : array_like
        Shape (H, W) one mask, or (T, H, W) a video of masks; bool or 0/nonzero.
    min_area : int
        Smallest component kept, in pixels (``>= 0``; the detector's default is 20).

    Returns
    -------
    list
        For (H, W): ``[(x, y, w, h), ...]`` (ints, top-left column and row, width, height), in
        label (raster) order. For (T, H, W): one such list per frame.

    Raises
    ------
    ShapeError
        If `mask` is not 2-D or 3-D.
    ConfigError
        If `min_area` is not an integer ``>= 0``.
    ImportError
        If SciPy is not installed.
    """
    if not isinstance(min_area, (int, np.integer)) or isinstance(min_area, bool) or min_area < 0:
        raise ConfigError(f"min_area must be an integer >= 0, got {min_area!r}")
    arr = np.asarray(mask)
    if arr.ndim == 3:
        return [_boxes_2d(m, int(min_area)) for m in arr]
    if arr.ndim != 2:
        raise ShapeError(f"mask must have shape (H, W) or (T, H, W), got {arr.shape}")
    return _boxes_2d(arr, int(min_area))


def _boxes_2d(mask: np.ndarray, min_area: int) -> list[Box]:
    ndimage = _ndimage()
    labels, n = ndimage.label(mask != 0, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return []
    areas = np.bincount(labels.ravel(), minlength=n + 1)
    boxes = []
    for i, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None or areas[i] < min_area:
            continue
        rows, cols = sl
        boxes.append((cols.start, rows.start, cols.stop - cols.start, rows.stop - rows.start))
    return boxes


class _Track:
    """One track of :func:`iou_tracker`: last box, centre velocity, misses."""

    def __init__(self, track_id: int, box: np.ndarray, frame: int) -> None:
        self.id = track_id
        self.box = box  # x, y, w, h of the last matched detection
        self.frame = frame  # frame index of that detection
        self.velocity = np.zeros(2)  # centre velocity, pixels / frame
        self.updates = 0
        self.misses = 0

    def predict(self, frame: int) -> np.ndarray:
        shift = self.velocity * (frame - self.frame)
        return np.array([self.box[0] + shift[0], self.box[1] + shift[1], self.box[2], self.box[3]])

    def update(self, box: np.ndarray, frame: int) -> None:
        gap = frame - self.frame
        centre_old = self.box[:2] + self.box[2:] / 2.0
        centre_new = box[:2] + box[2:] / 2.0
        measured = (centre_new - centre_old) / gap
        # First step: the measured velocity; later: an even blend with the previous estimate.
        self.velocity = measured if self.updates == 0 else 0.5 * (self.velocity + measured)
        self.updates += 1
        self.box, self.frame, self.misses = box, frame, 0


def iou_tracker(
    boxes_per_frame: Iterable[Sequence[Sequence[float]]],
    iou_threshold: float = 0.3,
    max_age: int = 3,
) -> np.ndarray:
    """SORT-like tracking of per-frame boxes by IoU with a constant-velocity prediction.

    For each frame: every live track predicts its box (last matched box moved by its centre
    velocity times the frames since then, same size); predicted boxes and detections are
    matched by the Hungarian algorithm on IoU (``scipy.optimize.linear_sum_assignment``),
    keeping pairs with ``IoU >= iou_threshold``; a matched track takes the detection's box and
    updates its velocity (the measured centre displacement per frame, blended 1:1 with the
    previous estimate after the first update); an unmatched detection starts a track with a new
    id (1, 2, ...); a track unmatched for more than `max_age` consecutive frames ends (as in
    SORT, a track can bridge a gap of up to `max_age` frames).

    Parameters
    ----------
    boxes_per_frame : iterable of sequences of (x, y, w, h)
        Detections of frame ``0, 1, ...`` (e.g. :func:`connected_components_boxes` of a
        (T, H, W) mask video); pixels, top-left corner and size.
    iou_threshold : float
        Smallest IoU of a match, in (0, 1].
    max_age : int
        Missed frames a track survives, ``>= 0``.

    Returns
    -------
    numpy.ndarray
        Shape (N, 9), float64 MOTChallenge rows (see :mod:`fluxpy.eval.mot`): ``frame`` (1-based,
        frame index + 1), ``id``, the detection's box, ``conf = 1``, ``class = -1``,
        ``visibility = -1``; one row per detection, sorted by frame then id.

    Raises
    ------
    ConfigError
        If `iou_threshold` or `max_age` is out of range.
    ShapeError
        If a frame's boxes are not (K, 4) or a box has a negative size.
    ImportError
        If SciPy is not installed.
    """
    thr = float(iou_threshold)
    if not 0.0 < thr <= 1.0:
        raise ConfigError(f"iou_threshold must be in (0, 1], got {iou_threshold!r}")
    if not isinstance(max_age, (int, np.integer)) or isinstance(max_age, bool) or max_age < 0:
        raise ConfigError(f"max_age must be an integer >= 0, got {max_age!r}")
    try:
        from scipy.optimize import linear_sum_assignment
    except ImportError as err:
        raise ImportError(
            "iou_tracker needs SciPy (Hungarian matching): pip install scipy"
        ) from err

    tracks: list[_Track] = []
    next_id = 1
    rows: list[list[float]] = []
    for t, boxes in enumerate(boxes_per_frame):
        dets = np.asarray(boxes, dtype=np.float64)
        if dets.size == 0:
            dets = dets.reshape(0, 4)
        if dets.ndim != 2 or dets.shape[1] != 4:
            raise ShapeError(
                f"frame {t}: boxes must have shape (K, 4) (x, y, w, h), got {dets.shape}"
            )
        if not np.all(np.isfinite(dets)) or np.any(dets[:, 2:] < 0):
            raise ShapeError(f"frame {t}: boxes must be finite with sizes >= 0, got {dets}")
        matched_det = np.zeros(len(dets), dtype=bool)
        matched_track = np.zeros(len(tracks), dtype=bool)
        if tracks and len(dets):
            predicted = np.stack([tr.predict(t) for tr in tracks])
            iou = box_iou(predicted, dets)
            for i, j in zip(*linear_sum_assignment(-iou)):
                if iou[i, j] >= thr:
                    tracks[i].update(dets[j], t)
                    matched_track[i] = matched_det[j] = True
                    rows.append([t + 1, tracks[i].id, *dets[j], 1.0, -1.0, -1.0])
        survivors = []
        for tr, hit in zip(tracks, matched_track):
            if not hit:
                tr.misses += 1
            if tr.misses <= max_age:
                survivors.append(tr)
        tracks = survivors
        for j in np.flatnonzero(~matched_det):
            tracks.append(_Track(next_id, dets[j].copy(), t))
            rows.append([t + 1, next_id, *dets[j], 1.0, -1.0, -1.0])
            next_id += 1
    if not rows:
        return np.zeros((0, 9), dtype=np.float64)
    out = np.array(rows, dtype=np.float64)
    return out[np.lexsort((out[:, 1], out[:, 0]))]
