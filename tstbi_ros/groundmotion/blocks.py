"""A GroundMotion block of one station as the core knows it, and its quality: the unit every
source (a scenario's stream, a live SeedLink feed) hands to the nodes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tstbi_ros.groundmotion.record import (
    QUALITY_CLIPPED,
    QUALITY_GAP,
    QUALITY_INVALID,
    QUALITY_OK,
)


@dataclass(frozen=True)
class Block:
    station_index: int
    station_id: str
    chainage_m: float
    first_sample_index: int
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    quality: int
    quality_detail: str
    end_of_stream: bool


def block_quality(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, flags: np.ndarray, clip_level_mps2: float
) -> tuple[int, str]:
    """Worst quality of a block and a detail text; never fills or alters samples."""
    stacked = np.vstack([x, y, z])
    finite = np.isfinite(stacked)
    worst = int(flags.max()) if flags.size else QUALITY_OK
    details = []
    if np.any(flags == QUALITY_GAP):
        details.append(f"{int(np.sum(flags == QUALITY_GAP))} samples missing (gap)")
    unexpected = ~finite & (flags == QUALITY_OK)[None, :]  # gap samples are NaN by design
    if unexpected.any():
        worst = max(worst, QUALITY_INVALID)
        details.append(f"{int(unexpected.sum())} non-finite values")
    if clip_level_mps2 > 0 and np.any(np.abs(np.where(finite, stacked, 0)) >= clip_level_mps2):
        worst = max(worst, QUALITY_CLIPPED)
        details.append(f"samples at the clip level {clip_level_mps2:g} m/s^2")
    return worst, "; ".join(details)
