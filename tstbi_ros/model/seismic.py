"""Ground motion at the supports for the structure: accelerations per support and direction,
integrated to velocity and displacement for the quasi-static part of multi-support input.

Support s = abutment 0, piers 1..spans-1, abutment ``spans``; the approaches' subgrade moves
with its abutment. Columns follow ``Structure.k_support``: (y0, z0, y1, z1, ...).
The longitudinal component is not applied: the model neglects longitudinal motion
(Zeng et al. 2015).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy import signal


def highpass_sos(highpass_hz: float, sample_rate_hz: float) -> np.ndarray:
    """The second-order Butterworth high-pass that keeps the integrated ground displacement
    from drifting (sections for ``scipy.signal.sosfilt``)."""
    return signal.butter(2, highpass_hz, "highpass", fs=sample_rate_hz, output="sos")


def trapezoid_continued(
    a_prev: np.ndarray, v_prev: np.ndarray, u_prev: np.ndarray, a: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and displacement at the samples ``a`` (n, m) by the trapezoidal rule, going
    on from the previous sample's (a, v, u) (m,): sums in sample order, so a stream split
    into blocks gives the same numbers as one array (the streaming engine relies on it)."""
    acc = np.vstack([a_prev, a])
    v = np.add.accumulate(np.vstack([v_prev, 0.5 * (acc[:-1] + acc[1:]) * dt_s]), axis=0)
    u = np.add.accumulate(np.vstack([u_prev, 0.5 * (v[:-1] + v[1:]) * dt_s]), axis=0)
    return v[1:], u[1:]


def _integrated(a: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and displacement by the trapezoidal rule from rest at the first sample."""
    rest = np.zeros((1, a.shape[1]))
    v, u = trapezoid_continued(a[0], rest[0], rest[0], a[1:], dt_s)
    return np.vstack([rest, v]), np.vstack([rest, u])


class GroundAt(Protocol):
    """What the stepper asks of the ground at the supports: (u, v, a), each (2 n_supports,)
    at one time, (n, 2 n_supports) at many (a sampled record or the live stream)."""

    def at(self, t_s: float, /) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def at_many(self, times_s: np.ndarray, /) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class SupportMotion:
    """Sampled ground accelerations a (n_samples, 2 n_supports) at ``dt_s`` from ``t0_s``;
    velocity and displacement by trapezoidal integration after a zero-phase 0.05 Hz
    high-pass (no drift in the quasi-static displacements)."""

    t0_s: float
    dt_s: float
    accel: np.ndarray
    velocity: np.ndarray
    displacement: np.ndarray

    @staticmethod
    def from_accelerations(
        accel: np.ndarray, dt_s: float, t0_s: float = 0.0, highpass_hz: float = 0.05
    ) -> SupportMotion:
        a = np.asarray(accel, dtype=float)
        if a.shape[0] > 30 and highpass_hz > 0:
            a = signal.sosfiltfilt(highpass_sos(highpass_hz, 1.0 / dt_s), a, axis=0)
        return SupportMotion(t0_s, dt_s, a, *_integrated(a, dt_s))

    @staticmethod
    def causal(
        accel: np.ndarray, dt_s: float, t0_s: float = 0.0, highpass_hz: float = 0.05
    ) -> SupportMotion:
        """As the streaming engine integrates a live stream: a causal second-order
        Butterworth high-pass from rest at the first sample, then the trapezoidal rule. For
        a window that ends in strong motion (a what-if), where the zero-phase filter of
        :meth:`from_accelerations` rings at the end."""
        a = np.asarray(accel, dtype=float)
        a = signal.sosfilt(highpass_sos(highpass_hz, 1.0 / dt_s), a, axis=0)
        return SupportMotion(t0_s, dt_s, a, *_integrated(a, dt_s))

    @staticmethod
    def uniform(
        y_mps2: np.ndarray, z_mps2: np.ndarray, dt_s: float, n_supports: int, t0_s: float = 0.0
    ) -> SupportMotion:
        a = np.zeros((y_mps2.size, 2 * n_supports))
        a[:, 0::2] = y_mps2[:, None]
        a[:, 1::2] = z_mps2[:, None]
        return SupportMotion.from_accelerations(a, dt_s, t0_s)

    @staticmethod
    def none(n_supports: int) -> SupportMotion:
        z = np.zeros((2, 2 * n_supports))
        return SupportMotion(0.0, 1.0, z, z, z)

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, v, a) at time t (linear interpolation; zero before the motion starts, the last
        displacement held after it ends)."""
        s = (t_s - self.t0_s) / self.dt_s
        n = self.accel.shape[0]
        if s <= 0:
            zero = np.zeros(self.accel.shape[1])
            return zero, zero, zero
        if s >= n - 1:
            zero = np.zeros(self.accel.shape[1])
            return self.displacement[-1], zero, zero
        i = int(s)
        w = s - i
        return (
            (1 - w) * self.displacement[i] + w * self.displacement[i + 1],
            (1 - w) * self.velocity[i] + w * self.velocity[i + 1],
            (1 - w) * self.accel[i] + w * self.accel[i + 1],
        )

    def at_many(self, times_s: np.ndarray):
        """(u, v, a) arrays (n, 2 n_supports) at many times, element for element what
        :meth:`at` gives at each."""
        s = (np.asarray(times_s, dtype=float) - self.t0_s) / self.dt_s
        n, m = self.accel.shape
        u = np.zeros((s.size, m))
        v = np.zeros_like(u)
        a = np.zeros_like(u)
        after = s >= n - 1
        u[after] = self.displacement[-1]
        inside = (s > 0) & ~after
        i = s[inside].astype(np.int64)
        w = (s[inside] - i)[:, None]
        u[inside] = (1 - w) * self.displacement[i] + w * self.displacement[i + 1]
        v[inside] = (1 - w) * self.velocity[i] + w * self.velocity[i + 1]
        a[inside] = (1 - w) * self.accel[i] + w * self.accel[i + 1]
        return u, v, a
