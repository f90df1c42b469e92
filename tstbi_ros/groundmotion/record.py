"""Typed, immutable seismograph records: one component, and one station's three components."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import datetime

import numpy as np
import numpy.typing as npt

from tstbi_ros.codes import Quality
from tstbi_ros.groundmotion.errors import GroundMotionError

# Per-sample quality, as in GroundMotion.quality.
QUALITY_OK, QUALITY_GAP, QUALITY_CLIPPED, QUALITY_INVALID = Quality


_NO_FLAGS = np.zeros(0, np.uint8)  # "not given": every sample OK


def _frozen(values: npt.ArrayLike, dtype=np.float64) -> np.ndarray:
    arr = np.ascontiguousarray(values, dtype=dtype).copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Component:
    """One component of a record.

    ``accel_mps2``: samples (m/s^2), shape (n,). ``azimuth_deg``: horizontal direction of
    positive motion, clockwise from north (None for the vertical). ``vertical``: positive up.
    ``quality``: per-sample flag (QUALITY_*), shape (n,).
    """

    station: str
    component: str
    dt_s: float
    accel_mps2: np.ndarray
    source: str
    original_units: str
    start_time: datetime | None = None
    azimuth_deg: float | None = None
    vertical: bool = False
    quality: np.ndarray = field(default_factory=lambda: _NO_FLAGS)  # zeros after __post_init__

    def __post_init__(self) -> None:
        object.__setattr__(self, "accel_mps2", _frozen(self.accel_mps2))
        q = self.quality
        if q is None or q is _NO_FLAGS:
            q = np.zeros(self.accel_mps2.shape, np.uint8)
        object.__setattr__(self, "quality", _frozen(q, np.uint8))
        if not (math.isfinite(self.dt_s) and self.dt_s > 0):
            raise GroundMotionError(
                f"{self.source}: sample interval dt = {self.dt_s} s must be > 0"
            )
        if self.quality.shape != self.accel_mps2.shape:
            raise GroundMotionError(f"{self.source}: quality and samples differ in length")

    @property
    def n(self) -> int:
        return int(self.accel_mps2.size)

    @property
    def duration_s(self) -> float:
        return self.n * self.dt_s

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.dt_s

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(self.n) * self.dt_s

    def with_samples(
        self,
        accel_mps2: npt.ArrayLike,
        dt_s: float | None = None,
        quality: npt.ArrayLike | None = None,
    ) -> Component:
        """A copy with new samples (and optionally a new dt); quality reset unless given."""
        from dataclasses import replace

        return replace(
            self,
            accel_mps2=np.asarray(accel_mps2, dtype=float),
            dt_s=self.dt_s if dt_s is None else dt_s,
            quality=_NO_FLAGS if quality is None else np.asarray(quality, dtype=np.uint8),
        )


@dataclass(frozen=True)
class StationMotion:
    """Three components of one station in the line frame (x along the line, y lateral to the
    left, z up), all at one sample interval. Shapes (n,)."""

    station: str
    dt_s: float
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    sources: tuple[str, ...] = ()
    quality: np.ndarray = field(default_factory=lambda: _NO_FLAGS)  # zeros after __post_init__
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("x", "y", "z"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        if not (self.x.shape == self.y.shape == self.z.shape):
            raise GroundMotionError(
                f"station {self.station}: components differ in length: "
                f"x {self.x.size}, y {self.y.size}, z {self.z.size} samples"
            )
        q = self.quality
        if q is None or q is _NO_FLAGS:
            q = np.zeros(self.x.shape, np.uint8)
        object.__setattr__(self, "quality", _frozen(q, np.uint8))

    @property
    def n(self) -> int:
        return int(self.x.size)

    @property
    def duration_s(self) -> float:
        return self.n * self.dt_s

    def stacked(self) -> np.ndarray:
        """Samples as an array of shape (3, n): rows x, y, z."""
        return np.vstack([self.x, self.y, self.z])
