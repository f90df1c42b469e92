"""Online dynamic reliability of an index: first passage of its limit over the rest of the
crossing, from running estimates of the mean, the standard deviation and the crossing rates
(seed 000 eq. 35, after its refs. [35, 36]; Vanmarcke 1975).

For each channel (a wheel, a wheelset, a car) the evaluated signal x(t) is treated as locally
stationary Gaussian with running (exponentially weighted, time constant ``tau_s``) mean mu,
standard deviation sigma (plain running means until ``tau_s`` is covered), mean up-crossing
rate nu0 and rate of maxima nu_m. The out-crossing
rate of a barrier b, with r = (b - mu) / sigma and the bandwidth q = sqrt(1 - (nu0/nu_m)^2),
is Vanmarcke's

    nu_b = nu0 exp(-r^2 / 2) (1 - exp(-sqrt(pi/2) q^1.2 r)) / (1 - exp(-r^2 / 2)),

and the reliability over the remaining time T is R = exp(-T sum nu_b) (both barriers of a
two-sided index). An index's reliability is the product over its channels (independence:
conservative for correlated wheels). The expected extreme (seed 000 eq. 35, first part) is
mu + g sigma with Davenport's peak factor g = sqrt(2 ln(nu0 T)) + 0.5772 / sqrt(2 ln(nu0 T)).
Before ``min_time_s`` of data the estimates are unknown (NaN).
"""

from __future__ import annotations

import math

import numpy as np

from tstbi_ros.safety.kernels import (
    expected_extreme,
    first_passage_reliability,
    first_passage_step,
)


class FirstPassage:
    """Running estimates of ``n_channels`` signals and their first-passage reliability; the
    per-sample loops are compiled (:mod:`tstbi_ros.safety.kernels`)."""

    def __init__(self, n_channels: int, tau_s: float = 2.0, min_time_s: float = 0.5) -> None:
        self.tau = tau_s
        self.min_time = min_time_s
        self.n = n_channels
        self.mean = np.zeros(n_channels)
        self.mean_sq = np.zeros(n_channels)
        self.nu0 = np.zeros(n_channels)
        self.nu_max = np.zeros(n_channels)
        self._prev = np.zeros(n_channels)  # the previous two samples (for the maxima)
        self._prev2 = np.zeros(n_channels)
        self._t0 = math.nan
        self._t = math.nan
        self._count = 0

    @property
    def known(self) -> bool:
        return math.isfinite(self._t0) and self._t - self._t0 >= self.min_time

    def update(self, t_s: float, x: np.ndarray) -> None:
        x = np.ascontiguousarray(x, dtype=float)
        if not math.isfinite(self._t0):
            self._t0 = self._t = t_s
            self.mean[:] = x
            self.mean_sq[:] = x * x
            self._prev[:] = x
            return
        dt = t_s - self._t
        if dt <= 0:
            return
        self._t = t_s
        self._count += 1
        # the plain running mean until tau is covered, then exponential forgetting
        a = max(min(1.0, dt / self.tau), 1.0 / (self._count + 1))
        first_passage_step(
            x,
            self._prev,
            self._prev2,
            self._count > 1,  # maxima need two samples before this one
            self.mean,
            self.mean_sq,
            self.nu0,
            self.nu_max,
            a,
            dt,
        )

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.mean_sq - self.mean**2, 0.0))

    def reliability(
        self, upper: np.ndarray, lower: np.ndarray | None, duration_s: float
    ) -> tuple[float, np.ndarray]:
        """(index reliability, per-channel reliability) of staying below ``upper`` (and above
        ``lower``, if given) for ``duration_s``; NaN while the estimates are unknown."""
        if not self.known:
            return math.nan, np.full(self.n, math.nan)
        if duration_s <= 0:
            return 1.0, np.ones(self.n)
        upper = np.ascontiguousarray(upper, dtype=float)
        channels = np.empty(self.n)
        total = first_passage_reliability(
            upper,
            upper if lower is None else np.ascontiguousarray(lower, dtype=float),
            lower is not None,
            self.mean,
            self.mean_sq,
            self.nu0,
            self.nu_max,
            float(duration_s),
            channels,
        )
        return float(total), channels

    def expected_extreme(self, duration_s: float, two_sided: bool) -> np.ndarray:
        """Expected largest value (|value| if two-sided) over ``duration_s`` per channel."""
        if not self.known:
            return np.full(self.n, math.nan)
        out = np.empty(self.n)
        expected_extreme(self.mean, self.mean_sq, self.nu0, float(duration_s), two_sided, out)
        return out
