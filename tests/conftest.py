"""Shared fixtures: generated videos and the path of the shared real recordings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """`../shared/data` beside the clone; skips when it is absent (a user's clone)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not found at {SHARED_DATA.resolve()} (CI has them)")
    return SHARED_DATA


def moving_square_video(
    n_frames: int = 16,
    size: tuple[int, int] = (48, 64),
    speed: int = 2,
    contrast: float = 120.0,
    noise: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """A textured static background with a bright square moving right by `speed` px/frame."""
    h, w = size
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    background = 60 + 20 * np.sin(xx / 5.0) * np.cos(yy / 7.0)
    video = np.empty((n_frames, h, w), np.float32)
    for t in range(n_frames):
        frame = background.copy()
        x0 = 4 + speed * t
        frame[h // 3 : h // 3 + 12, x0 : x0 + 12] += contrast
        if noise:
            frame += rng.normal(0, noise, frame.shape)
        video[t] = frame
    return np.clip(video, 0, 255)


def square_position(t: int, speed: int = 2) -> tuple[int, int]:
    """(row, col) of the top-left corner of the square of `moving_square_video` in frame t."""
    return 48 // 3, 4 + speed * t
