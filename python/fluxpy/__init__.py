"""fluxpy: moving-object detection in registered infrared + visible video.

Implements Bunyak, Palaniappan et al., "Flux Tensor Constrained Geodesic Active Contours with
Sensor Fusion for Persistent Object Tracking" (J. Multimedia, 2007).

>>> import numpy as np, fluxpy
>>> ft = fluxpy.FluxTensor()              # paper defaults: n_ds=5, n_dt=5, W=9, n_at=7, T=4
>>> video = np.zeros((10, 48, 64), np.uint8)
>>> results = [r for f in video if (r := ft.push(f)) is not None] + ft.flush()
>>> [r.index for r in results] == list(range(10))
True
"""

from __future__ import annotations

from . import synth, video
from ._errors import (
    ConfigError,
    DtypeError,
    FluxError,
    FormatError,
    MissingDependencyError,
    ModalityError,
    NonFiniteError,
    RegistrationError,
    ShapeError,
)
from ._fluxpy import (
    FluxFrame,
    FluxTensor,
    Segmenter,
    __version__,
    edge_indicators,
    flux_video,
    get_num_threads,
    levelset_step,
    set_num_threads,
    shape_split,
    signed_distance,
)
from .folder import track_folder
from .register import HomographyEstimate, estimate_homography, read_homography, warp_rgb
from .tracking import FrameResult, TrackedObject, Tracker, TrackingResult, track_video
from .video import frame_rate, frames

__all__ = [
    "ConfigError",
    "DtypeError",
    "FluxError",
    "FluxFrame",
    "FluxTensor",
    "FormatError",
    "FrameResult",
    "HomographyEstimate",
    "MissingDependencyError",
    "ModalityError",
    "NonFiniteError",
    "RegistrationError",
    "Segmenter",
    "ShapeError",
    "TrackedObject",
    "Tracker",
    "TrackingResult",
    "__version__",
    "edge_indicators",
    "estimate_homography",
    "flux_video",
    "frame_rate",
    "frames",
    "get_num_threads",
    "levelset_step",
    "read_homography",
    "set_num_threads",
    "shape_split",
    "signed_distance",
    "synth",
    "track_folder",
    "track_video",
    "warp_rgb",
    "video",
]
