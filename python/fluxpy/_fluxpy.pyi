"""Type stubs of the compiled module fluxpy._fluxpy."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, Literal, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "ConfigError",
    "DtypeError",
    "FluxError",
    "FluxFrame",
    "FluxTensor",
    "FormatError",
    "ModalityError",
    "NonFiniteError",
    "RegistrationError",
    "Segmenter",
    "ShapeError",
    "_Event",
    "_Finished",
    "_Frame",
    "_Object",
    "_Tracker",
    "_Trajectory",
    "__version__",
    "edge_indicators",
    "estimate_homography",
    "flux_video",
    "get_num_threads",
    "levelset_step",
    "list_images",
    "read_homography",
    "set_num_threads",
    "shape_split",
    "signed_distance",
    "synth_scene",
    "synth_scene_names",
    "track_folder",
    "warp_rgb",
]

__version__: str

class FluxError(Exception):
    """Base class of every error raised by fluxpy."""

class ConfigError(FluxError, ValueError):
    """A parameter is unknown, of the wrong type, or out of its allowed range."""

class ShapeError(FluxError, ValueError):
    """An array has the wrong number of dimensions, no pixels, or another size than expected."""

class DtypeError(FluxError, TypeError):
    """An array has an unsupported dtype, or another dtype than the stream started with."""

class NonFiniteError(FluxError, ValueError):
    """A float frame holds NaN or an infinity."""

class ModalityError(FluxError, ValueError):
    """RGB frames were given for some frames of a stream and not for others."""

class FormatError(FluxError, ValueError):
    """A file does not hold what its format requires (a MOTChallenge text file, a mask image)."""

class RegistrationError(FluxError, ValueError):
    """A homography cannot be used (wrong count of numbers, non-finite, singular) or point
    pairs do not determine one (fewer than 4, duplicated, collinear)."""

@final
class FluxFrame:
    """One result of the flux tensor detector."""

    @property
    def index(self) -> int:
        """0-based index of the input frame this result describes."""
    @property
    def trace(self) -> npt.NDArray[np.float32]:
        """trace(J_F), shape (H, W)."""
    @property
    def mask(self) -> npt.NDArray[np.bool_]:
        """Motion mask FGM, shape (H, W)."""
    @property
    def threshold(self) -> float:
        """The threshold T the mask was cut at (fixed, or estimated from the noise)."""
    @property
    def noise_sigma(self) -> float:
        """The sensor's noise as the detector sees it (input units)."""

@final
class FluxTensor:
    """Streaming flux tensor motion detector (paper Section II)."""

    def __new__(
        cls,
        n_ds: int | None = None,
        n_dt: int | None = None,
        n_as: int | None = None,
        n_at: int | None = None,
        threshold: float | Literal["auto"] | None = None,
        closing_radius: int | None = None,
        fill_holes: bool | None = None,
        min_area: int | None = None,
        noise_factor: float | None = None,
        preset: Literal["default", "paper"] | None = None,
    ) -> FluxTensor:
        """Options left out (or None) take the values of `preset` (`"default"`: the
        automatic threshold; `"paper"`: the paper's `T = 4`), which `config` shows."""
    @property
    def latency(self) -> int:
        """Frames between an input and its result: (n_dt - 1)/2 + (n_at - 1)/2."""
    @property
    def frames_in(self) -> int:
        """Input frames accepted in the current stream."""
    @property
    def config(self) -> dict[str, int | float | bool | str]:
        """The configuration."""
    def push(self, frame: npt.NDArray[np.uint8 | np.uint16 | np.float32]) -> FluxFrame | None:
        """Feeds one (H, W) frame; returns the result `latency` frames back, or None.

        The result's arrays belong to the caller and never change afterwards. Arrays of
        earlier results that nothing references any more are refilled instead of
        allocating new ones (up to three of each kind are kept for that). Their data starts
        a cache line: each is a view into an array one line longer (its `base`).
        """
    def flush(self) -> list[FluxFrame]:
        """Returns the remaining results and readies the detector for a new stream."""
    def reset(self) -> None:
        """Forgets the current stream."""

def flux_video(
    video: npt.NDArray[np.uint8 | np.uint16 | np.float32],
    n_ds: int | None = None,
    n_dt: int | None = None,
    n_as: int | None = None,
    n_at: int | None = None,
    threshold: float | Literal["auto"] | None = None,
    closing_radius: int | None = None,
    fill_holes: bool | None = None,
    min_area: int | None = None,
    noise_factor: float | None = None,
    preset: Literal["default", "paper"] | None = None,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
    """Runs the detector over a (T, H, W) video; returns (trace, mask), both (T, H, W)."""

def synth_scene(
    name: str,
    n_frames: int,
    height: int,
    width: int,
    seed: int,
    objects: bool = True,
) -> tuple[
    npt.NDArray[np.uint8],
    npt.NDArray[np.uint8],
    npt.NDArray[np.uint32],
    npt.NDArray[np.uint8],
    npt.NDArray[np.int64],
    npt.NDArray[np.float32],
    npt.NDArray[np.bool_],
]:
    """Renders a scene: (ir (T, H, W), rgb (T, H, W, 3), labels (T, H, W) uint32, cdnet
    (T, H, W), boxes (N, 7) int64 [frame, id, x, y, w, h, MOT17 class], visibility (N,),
    hot_spots (H, W)). Use fluxpy.synth.scene instead."""

def synth_scene_names() -> list[str]:
    """The scene names."""

def track_folder(argv: list[str]) -> dict[str, Any]:
    """Runs ``fluxtrack track`` with the arguments ``argv`` (those after ``fluxtrack track``)
    in this process, the GIL released; returns its summary. Use fluxpy.track_folder."""

def list_images(dir: str | os.PathLike[str]) -> list[str]:
    """The images of a folder in the order fluxtrack reads them (natural order)."""

def estimate_homography(
    rgb_points: Sequence[Sequence[float]], ir_points: Sequence[Sequence[float]]
) -> tuple[npt.NDArray[np.float64], float, float]:
    """(matrix (3, 3), rms_error, max_error) of the homography mapping each [x, y] of
    rgb_points onto ir_points. Use fluxpy.estimate_homography instead."""

def read_homography(path: str) -> npt.NDArray[np.float64]:
    """The (3, 3) matrix of a homography text file."""

def warp_rgb(
    rgb: npt.NDArray[np.uint8 | np.uint16 | np.float32],
    homography: Sequence[Sequence[float]],
    shape: tuple[int, int],
) -> npt.NDArray[np.uint8 | np.uint16 | np.float32]:
    """The (H, W, 3) colour frame rgb warped onto an IR grid of shape (H, W)."""

def set_num_threads(n: int) -> None:
    """Sets the worker threads of every fluxpy call; 0 restores the default."""

def get_num_threads() -> int:
    """Number of worker threads fluxpy calls use now."""

@final
class Segmenter:
    """Motion-constrained segmentation (Algorithm 1): FGM blobs to FGR object labels.

    Keyword options: those of `default_config()`, with its defaults for those left out
    (or None); unknown options and values of the wrong type raise ConfigError.
    """

    def __new__(cls, **config: object) -> Segmenter: ...
    @staticmethod
    def default_config() -> dict[str, object]:
        """The default configuration: every keyword the constructor takes."""
    @property
    def config(self) -> dict[str, object]:
        """The configuration (the constructor's keywords)."""
    @property
    def last_stats(self) -> dict[str, int]:
        """Counters of the last segment call: blobs, regions, iterations, converged, splits."""
    def segment(
        self,
        ir: npt.NDArray[np.uint8] | npt.NDArray[np.uint16] | npt.NDArray[np.float32],
        rgb: npt.NDArray[np.uint8] | npt.NDArray[np.uint16] | npt.NDArray[np.float32] | None,
        motion_mask: npt.NDArray[np.bool_] | npt.NDArray[np.uint8],
    ) -> npt.NDArray[np.uint32]:
        """Segments one frame: FGR as uint32 (H, W) labels, 0 background."""

def edge_indicators(
    ir: npt.NDArray[np.uint8] | npt.NDArray[np.uint16] | npt.NDArray[np.float32],
    rgb: npt.NDArray[np.uint8] | npt.NDArray[np.uint16] | npt.NDArray[np.float32] | None = None,
    *,
    sigma: float | None = None,
    ir_contrast: float | None = None,
    rgb_contrast: float | None = None,
    color_edge: str | None = None,
    harris_k: float | None = None,
    fusion: str | None = None,
    ir_weight: float | None = None,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """(g_IR, g_RGB, g_F), each float32 (H, W) in (0, 1] (eqs. 17-27)."""

def signed_distance(mask: npt.NDArray[np.bool_] | npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
    """Exact signed distance of a (H, W) mask, negative inside."""

def levelset_step(
    phi: npt.NDArray[np.float32],
    g: npt.NDArray[np.float32],
    c: float = 1.0,
    dt: float = 0.25,
) -> npt.NDArray[np.float32]:
    """One explicit update of eq. 15 on the whole grid."""

def shape_split(
    region: npt.NDArray[np.bool_] | npt.NDArray[np.uint8],
    se1_radius: int | None = None,
    se2_radius: int | None = None,
    min_part_area: int | None = None,
    min_part_fraction: float | None = None,
    max_separator_fraction: float | None = None,
    max_column_overlap: float | None = None,
    min_part_aspect: float | None = None,
) -> npt.NDArray[np.uint32]:
    """Shape-based split (Algorithm 2) of one region: uint32 part labels, 0 on separators."""

@final
class _Object:
    """One object in one frame (the fields of fluxpy.TrackedObject)."""

    @property
    def id(self) -> int: ...
    @property
    def bbox(self) -> tuple[int, int, int, int]: ...
    @property
    def centroid(self) -> tuple[float, float]: ...
    @property
    def area(self) -> int: ...
    @property
    def in_group(self) -> bool: ...
    @property
    def state(self) -> str: ...

@final
class _Frame:
    """The result of one frame (the fields of fluxpy.FrameResult)."""

    @property
    def index(self) -> int: ...
    @property
    def motion_mask(self) -> npt.NDArray[np.bool_]: ...
    @property
    def labels(self) -> npt.NDArray[np.uint32]: ...
    @property
    def regions(self) -> npt.NDArray[np.uint32]: ...
    @property
    def objects(self) -> list[_Object]: ...
    @property
    def threshold(self) -> float: ...
    @property
    def noise_sigma(self) -> float: ...
    @property
    def ended(self) -> _Finished | None: ...

@final
class _Trajectory:
    """The observations of one kept trajectory."""

    @property
    def id(self) -> int: ...
    @property
    def frames(self) -> list[int]: ...
    @property
    def objects(self) -> list[_Object]: ...

@final
class _Event:
    """A tracking event."""

    @property
    def frame(self) -> int: ...
    @property
    def kind(self) -> str: ...
    @property
    def ids(self) -> list[int]: ...

@final
class _Finished:
    """What _Tracker.finish returns."""

    @property
    def frames(self) -> list[_Frame]: ...
    @property
    def trajectories(self) -> list[_Trajectory]: ...
    @property
    def events(self) -> list[_Event]: ...
    @property
    def pruned(self) -> list[int]: ...

@final
class _Tracker:
    """The compiled pipeline that :class:`fluxpy.Tracker` wraps."""

    def __new__(
        cls,
        *,
        keep_history: bool = True,
        fps: float | None = None,
        homography: Sequence[Sequence[float]] | None = None,
        roi: npt.NDArray[np.bool_] | None = None,
        **config: Any,
    ) -> _Tracker: ...
    @staticmethod
    def from_toml(
        path: str,
        *,
        keep_history: bool = True,
        homography: Sequence[Sequence[float]] | None = None,
        roi: npt.NDArray[np.bool_] | None = None,
    ) -> _Tracker: ...
    @property
    def object_scale(self) -> float | None: ...
    @property
    def homography(self) -> list[list[float]] | None: ...
    @property
    def roi(self) -> npt.NDArray[np.bool_] | None: ...
    @property
    def keep_history(self) -> bool: ...
    @property
    def history_horizon(self) -> int: ...
    def retained(self) -> tuple[int, int, int, int, int, int]: ...
    @property
    def config(self) -> dict[str, Any]: ...
    def config_toml(self) -> str: ...
    @property
    def latency(self) -> int: ...
    @property
    def frames_in(self) -> int: ...
    @property
    def stage_seconds(self) -> tuple[float, float, float]: ...
    def update(self, ir: npt.ArrayLike, rgb: npt.ArrayLike | None = None) -> _Frame | None: ...
    def finish(self) -> _Finished: ...
    def reset(self) -> None: ...
