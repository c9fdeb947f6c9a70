"""Synthetic registered IR + RGB scenes with ground truth (the ``fluxsynth`` crate).

A stationary camera watches a street: a facade with windows, lamp posts, grass, a sidewalk
and a two-lane road. People (head, torso, swinging arms and legs) and vehicles move at
different speeds; the scenes reproduce what the paper (Sections I and VII) says makes real
recordings hard: moving cast shadows and a sweeping cloud shadow in RGB only, static IR hot
spots (lit windows, lamp posts, warm ground), a dark halo around warm objects, low IR SNR
(noise sigma 3.5 grey levels, 8 in the "noisy" scene), objects that are not warmer than
their surroundings or that have the background's colour, people walking side by side, and
people crossing.

>>> from fluxpy import synth
>>> s = synth.scene("crossing", n_frames=8, size=(72, 96), seed=1)
>>> s.ir.shape, s.rgb.shape, s.labels.dtype.name
((8, 72, 96), (8, 72, 96, 3), 'uint32')
>>> sorted(set(s.boxes["id"].tolist()))
[1, 2, 3]

Sizes and speeds scale with the frame relative to 320 x 240 (x by width / 320, y by
height / 240); the timing in frames does not (the walkers of "crossing" meet around frame
62 at any size). The seed changes the noise and small colour / contrast variations; the
paths and the labels are the same for every seed.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from . import _fluxpy
from ._errors import ConfigError

__all__ = [
    "BOX_DTYPE",
    "CAR",
    "CDNET_BACKGROUND",
    "CDNET_BOUNDARY",
    "CDNET_OBJECT",
    "CDNET_SHADOW",
    "FRAME_RATE",
    "PEDESTRIAN",
    "SCENES",
    "SynthScene",
    "scene",
]

#: The scene names. "crossing" is the default (and the demo's).
SCENES: tuple[str, ...] = tuple(_fluxpy.synth_scene_names())

#: MOTChallenge (MOT17) class numbers used in :attr:`SynthScene.boxes` ``cls``.
PEDESTRIAN = 1
CAR = 3

#: CDnet 2014 codes of :attr:`SynthScene.cdnet`.
CDNET_BACKGROUND = 0
CDNET_SHADOW = 50
CDNET_BOUNDARY = 170
CDNET_OBJECT = 255

#: Frame rate the scenes' speeds are designed for.
FRAME_RATE = 30

#: dtype of :attr:`SynthScene.boxes`: one record per visible object per frame.
BOX_DTYPE = np.dtype(
    [
        ("frame", np.int64),
        ("id", np.int64),
        ("x", np.int64),
        ("y", np.int64),
        ("w", np.int64),
        ("h", np.int64),
        ("cls", np.int64),
        ("visibility", np.float32),
    ]
)


@dataclass(frozen=True, eq=False)
class SynthScene:
    """A rendered scene and its ground truth.

    Attributes
    ----------
    name : str
        The scene's name.
    seed : int
        The seed it was rendered with.
    ir : ndarray of uint8, shape (T, H, W)
        IR video.
    rgb : ndarray of uint8, shape (T, H, W, 3)
        Colour video, registered with the IR, channels in RGB order (not OpenCV's BGR).
    labels : ndarray of uint32, shape (T, H, W)
        Id of the object seen at each pixel (the nearest one), 0 for background.
    cdnet : ndarray of uint8, shape (T, H, W)
        CDnet 2014 codes: 0 background, 50 moving cast shadow (never on an object), 170 a
        band of one pixel on each side of every object outline, 255 object.
    boxes : structured ndarray of :data:`BOX_DTYPE`, shape (N,)
        One record per visible object per frame, sorted by frame then id: ``frame``
        (0-based), ``id`` (1-based, the object's value in ``labels``), ``x``, ``y``, ``w``,
        ``h`` (the box of the object's visible pixels: columns ``x .. x + w - 1``, rows
        ``y .. y + h - 1``, 0-based), ``cls`` (:data:`PEDESTRIAN` or :data:`CAR`) and
        ``visibility`` (visible pixels over the pixels of the whole silhouette, in (0, 1]).
    hot_spots : ndarray of bool, shape (H, W)
        The static IR hot spots (lit windows, lamp posts, warm ground).
    """

    name: str
    seed: int
    ir: npt.NDArray[np.uint8]
    rgb: npt.NDArray[np.uint8]
    labels: npt.NDArray[np.uint32]
    cdnet: npt.NDArray[np.uint8]
    boxes: np.ndarray
    hot_spots: npt.NDArray[np.bool_]

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.ir.shape[0])

    @property
    def size(self) -> tuple[int, int]:
        """Frame size (H, W)."""
        return int(self.ir.shape[1]), int(self.ir.shape[2])

    def to_mot(self) -> npt.NDArray[np.float64]:
        """The ground truth as MOTChallenge ``gt.txt`` rows, float64 of shape (N, 9).

        Columns: frame (1-based), id, bb_left, bb_top, bb_width, bb_height, conf (1),
        class (1 pedestrian, 3 car, as in MOT17), visibility. Box coordinates are the 0-based
        pixel coordinates of :attr:`boxes` (the same as ``fluxtrack synth`` writes). Save
        with ``np.savetxt(path, rows, fmt="%d,%d,%d,%d,%d,%d,%d,%d,%.4f")``.
        """
        b = self.boxes
        rows = np.empty((len(b), 9), np.float64)
        rows[:, 0] = b["frame"] + 1
        rows[:, 1] = b["id"]
        rows[:, 2] = b["x"]
        rows[:, 3] = b["y"]
        rows[:, 4] = b["w"]
        rows[:, 5] = b["h"]
        rows[:, 6] = 1.0
        rows[:, 7] = b["cls"]
        rows[:, 8] = b["visibility"]
        return rows

    def __repr__(self) -> str:
        t, h, w = self.ir.shape
        n_ids = len(np.unique(self.boxes["id"]))
        return (
            f"SynthScene(name={self.name!r}, seed={self.seed}, frames={t}, size=({h}, {w}), "
            f"objects={n_ids}, boxes={len(self.boxes)})"
        )


def _count(value: object, what: str, low: int, high: int | None = None) -> int:
    """`value` as an int in [low, high], or a ConfigError naming `what`."""
    try:
        v = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise ConfigError(f"{what} must be an integer, got {value!r}") from None
    if v < low or (high is not None and v > high):
        bound = f"at least {low}" if high is None else f"in [{low}, {high}]"
        raise ConfigError(f"{what} must be {bound}, got {v}")
    return v


def scene(
    name: str = "crossing",
    n_frames: int = 120,
    size: tuple[int, int] = (240, 320),
    seed: int = 0,
    *,
    objects: bool = True,
) -> SynthScene:
    """Renders a synthetic registered IR + RGB scene with its ground truth.

    Parameters
    ----------
    name : str
        One of :data:`SCENES`: "crossing" (two people walk towards each other on one line:
        occlusion, merge and split around frame 62; a third walks on the grass),
        "side_by_side" (two people walk as one blob; from frame 50 one turns away),
        "shadows" (long moving cast shadows and a cloud shadow sweeping across most of the
        frame, RGB only), "camouflage" (one person faint in IR but colourful, one in the
        grass's colour but warm), "traffic" (cars and a van at different speeds, a
        pedestrian), "noisy" (three people modestly warmer than the ground, IR noise sigma 8
        and a column pattern of sigma 4), "cold" (three people hard in IR: a torso at the
        ground's temperature, one colder than the ground, one whose contrast fades to 5 %
        in frames 40-100 of 120, scaled with n_frames), "stop_and_go" (three people who
        stand still, legs too: one in frames 40-110 then walks on, one in frames 45-145
        then turns back, one next to the first in frames 65-185).
    n_frames : int
        Number of frames T, at least 1.
    size : (int, int)
        Frame size (H, W), at least (48, 64).
    seed : int
        Seed in [0, 2**64): the noise and small appearance variations.
    objects : bool
        False renders the same sequence without its objects (nor their halos and shadows):
        the same background, cloud and noise, all-zero labels and no boxes.

    Returns
    -------
    SynthScene

    Raises
    ------
    ConfigError
        For an unknown name (the message lists the valid ones), a size under 48 x 64 or
        over 8192 per side, no frames, more than 2**28 pixels in all, or a bad seed.
    """
    if not isinstance(name, str):
        raise ConfigError(f"name must be one of {', '.join(SCENES)}; got {name!r}")
    big = 2**63 - 1  # anything larger is refused by the generator's size limits anyway
    n = _count(n_frames, "n_frames", 0, big)
    try:
        h_in, w_in = size
    except (TypeError, ValueError):
        raise ConfigError(f"size must be (height, width), got {size!r}") from None
    h = _count(h_in, "size[0] (height)", 0, big)
    w = _count(w_in, "size[1] (width)", 0, big)
    s = _count(seed, "seed", 0, 2**64 - 1)
    ir, rgb, labels, cdnet, table, visibility, hot = _fluxpy.synth_scene(
        name, n, h, w, s, objects=bool(objects)
    )
    boxes = np.empty(len(table), BOX_DTYPE)
    for k, field in enumerate(("frame", "id", "x", "y", "w", "h", "cls")):
        boxes[field] = table[:, k]
    boxes["visibility"] = visibility
    return SynthScene(
        name=name,
        seed=s,
        ir=ir,
        rgb=rgb,
        labels=labels,
        cdnet=cdnet,
        boxes=boxes,
        hot_spots=hot,
    )
