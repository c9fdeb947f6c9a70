"""The streaming tracker: motion detection, segmentation and tracking in one object.

>>> import fluxpy
>>> scene = fluxpy.synth.scene("crossing", n_frames=40)
>>> tracker = fluxpy.Tracker()
>>> results = [r for t in range(40) if (r := tracker.update(scene.ir[t], scene.rgb[t]))]
>>> final = tracker.finish()
>>> [r.index for r in results + final.frames] == list(range(40))
True
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Union

import numpy as np
import numpy.typing as npt

from ._errors import ShapeError
from ._fluxpy import _Finished, _Frame, _Object, _Tracker
from .register import as_homography

__all__ = [
    "TRAJECTORY_COLUMNS",
    "Event",
    "FrameResult",
    "TrackedObject",
    "Tracker",
    "TrackingResult",
    "frames_to_mot",
    "track_video",
]

PathLike = Union[str, "os.PathLike[str]"]

TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "frame",
    "x",
    "y",
    "bb_left",
    "bb_top",
    "bb_width",
    "bb_height",
    "area",
    "in_group",
)
"""Columns of :attr:`TrackingResult.observations` arrays (frames 0-based, centroid x, y)."""


@dataclass(frozen=True)
class TrackedObject:
    """One object in one frame.

    Attributes
    ----------
    id : int
        Persistent id (1-based), kept through groups and occlusions.
    bbox : (int, int, int, int)
        Box of its pixels: x (column of the left edge), y (row of the top), width, height.
    centroid : (float, float)
        Centroid (x, y) of its pixels.
    area : int
        Pixels.
    in_group : bool
        Whether it is a member of a merged group in this frame (its pixels then come from
        the cluster watershed of Alg. 4).
    state : str
        ``"moving"``, or ``"stationary"`` for an object that stopped: it is reported with
        the mask of its appearance where it stopped (track option ``stationary``).
    """

    id: int
    bbox: tuple[int, int, int, int]
    centroid: tuple[float, float]
    area: int
    in_group: bool
    state: str = "moving"


class Event(NamedTuple):
    """A tracking event: a tuple ``(frame, kind, ids)`` with named fields."""

    frame: int
    """0-based frame of the event (``events.json`` of ``fluxtrack track`` counts from 1, as
    its ``tracks.txt``)."""
    kind: str
    """``"appearance"``, ``"disappearance"``, ``"merge"``, ``"split"``, ``"stop"`` (a moving
    object stands still) or ``"start"`` (it moves again)."""
    ids: tuple[int, ...]
    """The ids involved (the merged or split members)."""


@dataclass(frozen=True)
class FrameResult:
    """The result for one input frame.

    Attributes
    ----------
    index : int
        0-based index of the input frame it describes (``latency`` frames before the newest
        input while streaming).
    motion_mask : ndarray of bool, shape (H, W)
        FGM, the flux tensor motion mask.
    labels : ndarray of uint32, shape (H, W)
        The id of the object at each pixel, 0 for background.
    regions : ndarray of uint32, shape (H, W)
        FGR, the refined regions of the segmentation (its own labels, not ids).
    objects : list of TrackedObject
        The objects seen in the frame (occluded members of a group are absent).
    threshold : float
        The motion threshold T of the frame (estimated from the noise with
        ``threshold="auto"``, the default), in squared input units.
    noise_sigma : float
        The IR sensor's noise as the detector sees it (input units).
    ended : TrackingResult
        With ``Tracker(keep_history=False)``: the trajectories (``observations``), events
        and pruned ids that became final with this frame, revised and filtered as
        :meth:`Tracker.finish` would, and then forgotten by the tracker (``frames`` is
        empty). A track open for very long comes in several pieces with its id, in order.
        Always empty with the default ``keep_history=True``.
    """

    index: int
    motion_mask: npt.NDArray[np.bool_]
    labels: npt.NDArray[np.uint32]
    regions: npt.NDArray[np.uint32]
    objects: list[TrackedObject]
    threshold: float
    noise_sigma: float
    ended: TrackingResult = field(default_factory=lambda: TrackingResult([], {}, []))


@dataclass(frozen=True)
class TrackingResult:
    """What :meth:`Tracker.finish` returns.

    Attributes
    ----------
    frames : list of FrameResult
        The results of the frames still in flight at the end of the stream.
    observations : dict of int to ndarray of float64, shape (N, 9)
        Per id, one row per frame it was seen in, columns :data:`TRAJECTORY_COLUMNS`.
        Only objects that passed the trajectory segment filter are here.
    events : list of Event
        ``(frame, kind, ids)`` named tuples with kind ``"appearance"``, ``"disappearance"``,
        ``"merge"``, ``"split"``, ``"stop"`` or ``"start"``, in frame order.
    pruned : list of int
        Ids dropped by the segment filter (too short, too small or too static).
    """

    frames: list[FrameResult]
    observations: dict[int, npt.NDArray[np.float64]]
    events: list[Event]
    pruned: list[int] = field(default_factory=list)

    @property
    def trajectories(self) -> dict[int, npt.NDArray[np.float64]]:
        """Per id, an (N, 3) float64 array of ``frame, x, y`` (centroids, frames 0-based)."""
        return {k: v[:, :3].copy() for k, v in self.observations.items()}

    def mot_rows(self) -> npt.NDArray[np.float64]:
        """The trajectories as MOTChallenge rows, float64 (N, 9), sorted by frame then id.

        Columns: frame (1-based), id, bb_left, bb_top, bb_width, bb_height, conf (1), class
        (-1), visibility (-1); box coordinates are 0-based pixels, as the ground truth of
        ``fluxpy.synth`` and ``fluxtrack synth``.
        """
        parts = []
        for obj_id, obs in self.observations.items():
            rows = np.empty((len(obs), 9), np.float64)
            rows[:, 0] = obs[:, 0] + 1
            rows[:, 1] = obj_id
            rows[:, 2:6] = obs[:, 3:7]
            rows[:, 6] = 1.0
            rows[:, 7:9] = -1.0
            parts.append(rows)
        if not parts:
            return np.empty((0, 9), np.float64)
        rows = np.concatenate(parts)
        return rows[np.lexsort((rows[:, 1], rows[:, 0]))]

    def to_mot(self, path: PathLike) -> None:
        """Writes :meth:`mot_rows` as a MOTChallenge text file (its folder must exist)."""
        from .eval.mot import write_mot

        write_mot(path, self.mot_rows())


def _object(o: _Object) -> TrackedObject:
    return TrackedObject(
        id=int(o.id),
        bbox=(int(o.bbox[0]), int(o.bbox[1]), int(o.bbox[2]), int(o.bbox[3])),
        centroid=(float(o.centroid[0]), float(o.centroid[1])),
        area=int(o.area),
        in_group=bool(o.in_group),
        state=str(o.state),
    )


def _frame(raw: _Frame) -> FrameResult:
    ended = raw.ended
    return FrameResult(
        index=int(raw.index),
        motion_mask=raw.motion_mask,
        labels=raw.labels,
        regions=raw.regions,
        objects=[_object(o) for o in raw.objects],
        threshold=float(raw.threshold),
        noise_sigma=float(raw.noise_sigma),
        ended=TrackingResult([], {}, []) if ended is None else _result(ended),
    )


def _result(done: _Finished) -> TrackingResult:
    """The Python form of what ``_Tracker.finish`` (or one frame's ``ended``) returned."""
    observations = {}
    for t in done.trajectories:
        rows = [_observation_row(f, o) for f, o in zip(t.frames, t.objects)]
        obs = np.array(rows, np.float64).reshape(len(rows), len(TRAJECTORY_COLUMNS))
        observations[int(t.id)] = obs
    return TrackingResult(
        frames=[_frame(f) for f in done.frames],
        observations=observations,
        events=[
            Event(int(e.frame), str(e.kind), tuple(int(i) for i in e.ids)) for e in done.events
        ],
        pruned=[int(i) for i in done.pruned],
    )


def _observation_row(frame: int, o: _Object) -> tuple[float, ...]:
    """One row of an observations array, in the order of :data:`TRAJECTORY_COLUMNS`."""
    row = {
        "frame": frame,
        "x": o.centroid[0],
        "y": o.centroid[1],
        "bb_left": o.bbox[0],
        "bb_top": o.bbox[1],
        "bb_width": o.bbox[2],
        "bb_height": o.bbox[3],
        "area": o.area,
        "in_group": o.in_group,
    }
    return tuple(float(row[c]) for c in TRAJECTORY_COLUMNS)


def _roi(roi: npt.ArrayLike | None) -> npt.NDArray[np.bool_] | None:
    """A region of interest as the compiled module takes it: bool, 2-D, C-contiguous."""
    if roi is None:
        return None
    a = np.asarray(roi)
    if a.ndim != 2:
        raise ShapeError(f"roi must have shape (H, W), got an array of shape {a.shape}")
    return np.ascontiguousarray(a != 0)


class Tracker:
    """Motion detection (Section II), segmentation (III–V) and tracking (VI) of a stream.

    Parameters
    ----------
    keep_history : bool, default True
        True keeps every trajectory, event and correspondence-graph node until
        :meth:`finish`, which revises and filters the whole stream (batch behaviour).
        False bounds the memory for endless streams: each trajectory is revised and filtered
        as soon as nothing can change it (at the latest :attr:`history_horizon` frames
        after it ended), handed out in :attr:`FrameResult.ended` and forgotten, and
        :meth:`finish` returns only what is still open. Ids and per-frame objects are the
        same in both modes, and so is everything handed out (split between the frames and
        :meth:`finish`) unless a revision had to be decided while its tracks were still
        open or a track stayed open for very long (it then comes in pieces).
    fps : float, optional
        The stream's frame rate. The time-like settings (durations in frames, speeds,
        the Kalman filter's acceleration, the background rates) are given for 30 fps and
        scaled to it, as ``fluxtrack track --fps`` does (``TrackConfig::for_frame_rate``
        in Rust; unchanged at 30); :attr:`config` then shows the scaled values. Default:
        the settings as given.
    homography : array-like, shape (3, 3), optional
        The homography from RGB to IR pixel coordinates (``x`` column, ``y`` row, 0-based,
        pixel centres at integers; :func:`fluxpy.estimate_homography` finds one,
        :func:`fluxpy.read_homography` reads ``fluxtrack register``'s file) when the colour
        frames are not registered with the IR frames: each is then warped onto the IR
        grid (bilinear) before fusion, and may have another size. Where the colour frame
        does not reach, visible motion and colour edges are not used. A singular or
        non-finite matrix raises :class:`~fluxpy.RegistrationError`.
    roi : array-like, shape (H, W), optional
        Region of interest of the IR frames' size, nonzero = watched (CDnet's
        ``ROI.bmp``): nothing outside it becomes motion or an object, and what moves outside
        does not change the motion inside (the detectors see the pixels outside frozen at
        the stream's first frame, so their spatial windows carry no change across the
        border). Another size than the frames raises :class:`~fluxpy.ShapeError` at the
        first :meth:`update`; an all-zero mask raises it at once.
    **config
        ``preset`` (``"default"`` or ``"paper"``: exactly the paper's system, IR-only
        motion and T = 4), ``object_scale`` and up to four sections, each a dict of one
        stage's options; missing options keep the preset's values and unknown ones raise
        :class:`~fluxpy.ConfigError`:

        - ``object_scale``: how large objects are against the defaults' 320x240 scale,
          ``"auto"`` (the default: ``sqrt(H * W / (240 * 320))`` of the first frame) or a
          number (the paper preset: 1). The object-sized options below (the least areas
          ``flux.min_area``, ``segment`` ``min_area`` and ``min_part_area``,
          ``track.min_mean_area``, times the scale squared, and the edges' smoothing
          ``sigma``, times the scale up to 1) are given at that reference;
          :attr:`object_scale` says what the stream got;

        - ``flux``: the options of :class:`fluxpy.FluxTensor` (n_ds, n_dt, n_as, n_at,
          threshold — ``"auto"`` or a number —, noise_factor, closing_radius, fill_holes,
          min_area);
        - ``motion``: where the motion mask comes from, ``"fused"`` (the default: IR
          joined by what the colour frames see move, shadows and light changes left out;
          IR alone without colour frames), ``"ir"`` (the paper) or ``"rgb"``; or a dict
          with ``source`` and the visible detector's options ``rgb_scale``,
          ``light_min_ratio``, ``light_max_ratio``, ``max_ratio_spread``,
          ``background_rate``, ``ir_agreement_sigmas`` (3; 0 turns it off: see docs/design.md),
          ``background_match_sigmas`` (4: motion that matches the background in colour and
          IR leaves the mask; 0 turns it off);
        - ``segment``: the keywords of :class:`fluxpy.Segmenter` (listed with their
          defaults by :meth:`fluxpy.Segmenter.default_config`), or the nested
          ``edges`` / ``contour`` / ``split`` / ``stage`` tables of :attr:`config`);
        - ``track``: the tracker's options (see :attr:`config` for names and defaults):
          the D_MOD thresholds ``min_support_overlap``, ``box_margin``, ``gate``; the
          Kalman noise ``accel_sigma``, ``measurement_sigma``, ``group_measurement_sigma``,
          ``initial_velocity_sigma``; ``cluster_analysis`` (Alg. 4 on/off),
          ``min_member_fraction``, ``hidden_box_fraction`` (0.5: a group member showing
          less of itself is reported with its whole predicted box; 0 as the paper),
          ``max_fragment_fraction``, ``max_coast``; the join of
          an object's pieces ``join_fragments``, ``join_min_gap``, ``join_max_gap``,
          ``join_bridge_fraction``, ``join_contrast_sigmas``, ``join_velocity_tolerance``,
          ``absorb_any_size``; objects that stop ``stationary``, ``stationary_max_speed``,
          ``stationary_keep``, ``background_rate`` (``join_fragments``,
          ``absorb_any_size`` and ``stationary`` false and ``hidden_box_fraction`` 0
          reproduce the paper's tracker); the
          segment filter ``min_duration``, ``min_displacement``, ``min_mean_area``.

    Examples
    --------
    >>> t = fluxpy.Tracker(flux={"threshold": 6.0}, track={"max_coast": 5})  # doctest: +SKIP
    >>> paper = fluxpy.Tracker(preset="paper")  # doctest: +SKIP
    >>> lepton = fluxpy.Tracker(object_scale=0.5)  # doctest: +SKIP
    >>> ir_only = fluxpy.Tracker(motion="ir")  # doctest: +SKIP
    >>> live = fluxpy.Tracker(keep_history=False)  # doctest: +SKIP
    >>> wide = fluxpy.Tracker(homography=fluxpy.read_homography("H.txt"))  # doctest: +SKIP
    >>> fence = fluxpy.Tracker(roi=cv2.imread("ROI.bmp", 0))  # doctest: +SKIP
    """

    def __init__(
        self,
        *,
        keep_history: bool = True,
        fps: float | None = None,
        homography: npt.ArrayLike | None = None,
        roi: npt.ArrayLike | None = None,
        **config: Any,
    ) -> None:
        if fps is not None:
            config["fps"] = fps
        self._inner = _Tracker(
            keep_history=keep_history,
            homography=None if homography is None else as_homography(homography),
            roi=_roi(roi),
            **config,
        )

    @classmethod
    def from_toml(
        cls,
        path: PathLike,
        *,
        keep_history: bool = True,
        homography: npt.ArrayLike | None = None,
        roi: npt.ArrayLike | None = None,
    ) -> Tracker:
        """A tracker configured by a TOML file with ``[flux]``, ``[motion]``,
        ``[segment.edges]``, ``[segment.contour]``, ``[segment.split]``, ``[segment.stage]``
        and ``[track]`` tables and optional top-level ``preset``, ``object_scale`` and
        ``homography`` (the form :meth:`config_toml` writes); ``homography`` and ``roi`` as
        for the constructor."""
        self = cls.__new__(cls)
        self._inner = _Tracker.from_toml(
            os.fspath(path),
            keep_history=keep_history,
            homography=None if homography is None else as_homography(homography),
            roi=_roi(roi),
        )
        return self

    @property
    def object_scale(self) -> float | None:
        """The object scale of the stream (see the parameters), or None while
        ``object_scale="auto"`` has not seen a frame yet."""
        s = self._inner.object_scale
        return None if s is None else float(s)

    @property
    def homography(self) -> npt.NDArray[np.float64] | None:
        """The homography (RGB to IR) the colour frames are warped by, or None."""
        h = self._inner.homography
        return None if h is None else np.asarray(h, dtype=np.float64)

    @property
    def roi(self) -> npt.NDArray[np.bool_] | None:
        """The region of interest (bool (H, W)), or None."""
        return self._inner.roi

    @property
    def keep_history(self) -> bool:
        """Whether the whole history is kept until :meth:`finish` (see the parameters)."""
        return bool(self._inner.keep_history)

    @property
    def history_horizon(self) -> int:
        """With ``keep_history=False``: frames after its end by which a trajectory is
        handed out (``revise_window + max_coast + max(min_duration, 10) + 1``)."""
        return int(self._inner.history_horizon)

    def retained(self) -> dict[str, int]:
        """What the tracker holds now, the measures of its memory: ``open_tracks``,
        ``ended_tracks`` (waiting for their revision), ``observations``, ``masks``,
        ``events`` and ``graph_nodes``."""
        keys = ("open_tracks", "ended_tracks", "observations", "masks", "events", "graph_nodes")
        return dict(zip(keys, (int(v) for v in self._inner.retained())))

    @property
    def config(self) -> dict[str, Any]:
        """Every option, nested by stage (``Tracker(**t.config)`` builds the same tracker)."""
        return self._inner.config  # type: ignore[no-any-return]

    def config_toml(self) -> str:
        """The configuration as a TOML document (for :meth:`from_toml`)."""
        return self._inner.config_toml()  # type: ignore[no-any-return]

    @property
    def latency(self) -> int:
        """Frames between an input and its result (5 with the paper's n_dt = 5, n_at = 7)."""
        return int(self._inner.latency)

    @property
    def frames_in(self) -> int:
        """Frames given since the start of the stream."""
        return int(self._inner.frames_in)

    @property
    def stage_seconds(self) -> dict[str, float]:
        """Seconds spent so far in each stage: ``motion``, ``segment``, ``track``."""
        m, s, t = self._inner.stage_seconds
        return {"motion": m, "segment": s, "track": t}

    def update(self, ir: npt.ArrayLike, rgb: npt.ArrayLike | None = None) -> FrameResult | None:
        """Takes the next frame; returns the result for frame ``frames_in - 1 - latency``
        once there is one.

        Parameters
        ----------
        ir : ndarray of uint8, uint16 or float32, shape (H, W)
            The IR frame. Every frame of a stream has the first one's shape and dtype.
        rgb : ndarray of shape (H, W, 3), optional
            The registered colour frame (RGB order), the size of the IR frame; give it with
            every frame or with none.

        Raises
        ------
        ShapeError, DtypeError, NonFiniteError, ModalityError
            For a frame of another shape or dtype than the first, an RGB frame of another
            size than the IR one, NaN or infinity, or RGB given for some frames and not
            others. The tracker is unchanged and takes the next frame.
        """
        raw = self._inner.update(ir, rgb)
        return None if raw is None else _frame(raw)

    def finish(self) -> TrackingResult:
        """Ends the stream: the remaining frames, the trajectories and the events, after the
        trajectory segment filter. The tracker is then ready for a new stream.

        With ``keep_history=False`` only what is still open is here (revised and filtered
        the same way): what became final earlier went out in :attr:`FrameResult.ended`,
        including that of the returned ``frames``."""
        return _result(self._inner.finish())

    def reset(self) -> None:
        """Starts a new stream (ids start again at 1)."""
        self._inner.reset()

    def __repr__(self) -> str:
        return f"Tracker(latency={self.latency}, frames_in={self.frames_in})"


def frames_to_mot(frames: list[FrameResult]) -> npt.NDArray[np.float64]:
    """The objects of per-frame results as MOTChallenge rows (as :meth:`TrackingResult.mot_rows`).

    These are the ids as reported online, before :meth:`Tracker.finish` revised groups and
    dropped short tracks.
    """
    rows = [(f.index + 1, o.id, *o.bbox, 1.0, -1.0, -1.0) for f in frames for o in f.objects]
    if not rows:
        return np.empty((0, 9), np.float64)
    arr = np.asarray(rows, np.float64)
    return arr[np.lexsort((arr[:, 1], arr[:, 0]))]


def _stream(
    name: str, video: npt.ArrayLike | PathLike, ndim: int, grey: bool
) -> tuple[Iterator[np.ndarray], int | None]:
    """The frames of `video` one at a time, and their count when known (arrays)."""
    from ._errors import ShapeError
    from .video import frames

    if isinstance(video, (str, os.PathLike)):
        return frames(video, grey=grey), None
    arr = np.asarray(video)
    if arr.ndim != ndim:
        shape = "(T, H, W)" if ndim == 3 else "(T, H, W, 3)"
        raise ShapeError(f"{name} must be a {shape} video or a path, got shape {arr.shape}")
    return iter(arr), len(arr)


def track_video(
    ir: npt.ArrayLike | PathLike,
    rgb: npt.ArrayLike | PathLike | None = None,
    *,
    fps: float | None = None,
    **config: Any,
) -> tuple[list[FrameResult], TrackingResult]:
    """Runs a :class:`Tracker` over a whole video.

    Parameters
    ----------
    ir : ndarray, shape (T, H, W), or str or os.PathLike
        IR frames: an array, or a folder of images or a video file, read one frame at a
        time with :func:`fluxpy.frames` (``grey=True``: colour as its luma).
    rgb : ndarray, shape (T, H, W, 3), or str or os.PathLike, optional
        Registered colour frames, as an array, a folder or a video file.
    fps : float, optional
        The frame rate the settings are scaled to (see :class:`Tracker`). Default: the
        video's own rate when `ir` is a video file; otherwise the settings as given (for
        30 fps).
    **config
        The :class:`Tracker` sections.

    Returns
    -------
    (list of FrameResult, TrackingResult)
        One result per frame in order (those returned while streaming and the tail), and
        what :meth:`Tracker.finish` returned.

    Raises
    ------
    ShapeError
        For arrays of the wrong dimensions, or IR and RGB inputs of different lengths.
    FileNotFoundError, FormatError, MissingDependencyError
        For paths, as :func:`fluxpy.frames`.
    """
    from ._errors import ShapeError
    from .video import frame_rate

    ir_frames, n_ir = _stream("ir", ir, 3, grey=True)
    rgb_frames, n_rgb = (None, None) if rgb is None else _stream("rgb", rgb, 4, grey=False)
    if n_ir is not None and n_rgb is not None and n_ir != n_rgb:
        raise ShapeError(
            f"rgb must be a (T, H, W, 3) video with the {n_ir} frames of ir, got {n_rgb} frames"
        )
    if fps is None and isinstance(ir, (str, os.PathLike)):
        fps = frame_rate(ir)
    tracker = Tracker(fps=fps, **config)
    results: list[FrameResult] = []
    t = 0
    for frame in ir_frames:
        colour = None
        if rgb_frames is not None:
            colour = next(rgb_frames, None)
            if colour is None:
                raise ShapeError(f"rgb ends after {t} frames, before ir")
        r = tracker.update(frame, colour)
        if r is not None:
            results.append(r)
        t += 1
    if rgb_frames is not None and next(rgb_frames, None) is not None:
        raise ShapeError(f"rgb has more frames than the {t} of ir")
    result = tracker.finish()
    return results + result.frames, result
