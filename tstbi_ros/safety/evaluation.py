"""Evaluation rules applied to the published response samples of an index before they are
compared with the limit (the rule of each index is in its limit set; the ``filtered*`` rules
are evaluated by the model at its step, ``model.measurement``).

- ``sliding_mean``: the mean of the samples over the last ``window_m`` of track travelled
  (EN 14363:2016 evaluates the derailment quotient Y/Q and the track-shifting force as 2 m
  sliding means); at least one sample, at most ``max_window_s`` of them when the train
  crawls or stands.
- ``lowpass``: a second-order Butterworth low-pass at ``cutoff_hz`` (bilinear transform at
  the response rate, learnt from the first two samples; car-body accelerations).
- ``peak``: the samples themselves.

Streaming and offline use the same class, so the safety node and ``tstbi simulate`` / the
benchmark evaluate the indices identically.
"""

from __future__ import annotations

import math

import numpy as np

from tstbi_ros.criteria.filters import sos_step
from tstbi_ros.criteria.limits import IndexLimit


class IrregularSamplingError(ValueError):
    """Response samples do not arrive at the rate the low-pass filter was designed for."""


class Evaluator:
    """Streaming evaluation of ``n_channels`` signals under one rule."""

    def __init__(self, rule: IndexLimit, n_channels: int, max_window_s: float = 1.0) -> None:
        if rule.rule not in ("sliding_mean", "lowpass", "peak"):
            raise ValueError(
                f"{rule.name}: rule {rule.rule!r} is evaluated by the model at its step "
                "(model.measurement), not on the published samples"
            )
        self.rule = rule
        self.n = n_channels
        self.max_window_s = max_window_s
        self._t: list[float] = []  # low-pass: the last sample's time and the first values
        self._v: list[np.ndarray] = []
        # sliding mean: the samples in the window are rows k0..k1-1 of these buffers
        self._wt = np.empty(16)
        self._wx = np.empty(16)
        self._wv = np.empty((16, n_channels))
        self._k0 = self._k1 = 0
        self._sos: np.ndarray | None = None
        self._zi: np.ndarray | None = None
        self._dt = math.nan

    def update(self, t_s: float, chainage_m: float, values: np.ndarray) -> np.ndarray:
        """The evaluated value of every channel after the sample at (t_s, chainage_m)."""
        values = np.asarray(values, dtype=float)
        kind = self.rule.rule
        if kind == "peak":
            return values.copy()
        if kind == "sliding_mean":
            return self._sliding_mean(t_s, chainage_m, values)
        return self._lowpass(t_s, values)

    def _sliding_mean(self, t_s: float, chainage_m: float, values: np.ndarray) -> np.ndarray:
        if self._k1 == self._wt.size:  # full: move the window to the front, grow if needed
            k0, k1 = self._k0, self._k1
            size = self._wt.size * (2 if k0 < self._wt.size // 2 else 1)
            wt, wx, wv = np.empty(size), np.empty(size), np.empty((size, self.n))
            wt[: k1 - k0], wx[: k1 - k0], wv[: k1 - k0] = (
                self._wt[k0:k1],
                self._wx[k0:k1],
                self._wv[k0:k1],
            )
            self._wt, self._wx, self._wv = wt, wx, wv
            self._k0, self._k1 = 0, k1 - k0
        k1 = self._k1
        self._wt[k1], self._wx[k1], self._wv[k1] = t_s, chainage_m, values
        self._k1 = k1 = k1 + 1
        x_min = chainage_m - self.rule.window_m
        t_min = t_s - self.max_window_s
        k = k1 - 1  # the newest sample always counts
        while k > self._k0 and self._wx[k - 1] > x_min and self._wt[k - 1] > t_min:
            k -= 1
        self._k0 = k  # older samples are never needed again
        return self._wv[k:k1].mean(axis=0)

    def _lowpass(self, t_s: float, values: np.ndarray) -> np.ndarray:
        if not self._t:  # the first sample starts the filter at rest on it
            self._t.append(t_s)
            self._v.append(values)
            return values.copy()
        dt = t_s - self._t[-1]
        self._t[-1] = t_s
        if self._sos is None:
            self._dt = dt
            fs = 1.0 / dt
            wn = min(self.rule.cutoff_hz, 0.45 * fs)
            from scipy import signal  # here: importing the node modules ~1 s sooner

            self._sos = signal.butter(2, wn, "lowpass", fs=fs, output="sos")
            zi = signal.sosfilt_zi(self._sos)  # (sections, 2): steady state at unit input
            self._zi = np.ascontiguousarray(zi[:, :, None] * self._v[0][None, None, :])
        elif abs(dt - self._dt) > 0.01 * self._dt:
            raise IrregularSamplingError(
                f"response interval {dt * 1e3:.3f} ms, the filter of {self.rule.name} was "
                f"designed for {self._dt * 1e3:.3f} ms"
            )
        out = np.empty(self.n)
        sos_step(self._sos, self._zi, np.ascontiguousarray(values), out)  # scipy's sosfilt
        return out


def evaluate_history(
    rule: IndexLimit, t_s: np.ndarray, chainage_m: np.ndarray, values: np.ndarray
) -> np.ndarray:
    """Offline: the evaluated values (T, C) of a whole time history (T, C)."""
    ev = Evaluator(rule, values.shape[1])
    return np.array(
        [ev.update(float(t), float(x), v) for t, x, v in zip(t_s, chainage_m, values, strict=True)]
    )
