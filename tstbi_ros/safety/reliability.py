"""Online dynamic reliability of an index: first passage of its limit over the rest of the
crossing, from running estimates of the response's evolutionary spectrum (Zeng et al. 2015 eq. 35,
after its refs. [35, 36]; Vanmarcke 1975; Priestley's evolutionary spectra).

For each channel (a wheel, a wheelset, a car) the evaluated signal x(t) is treated as a
Gaussian process g(t) y(t), y stationary and g a known uniform modulation (1 unless given: the
evolutionary form of the PEM paper), estimated as it streams:

- moments: three exponentially weighted estimates of the mean and mean square, slow
  (time constant ``tau_s``), fast (``tau_s / 2``) and long (``LONG_TAU_S``), each divided by
  its own running mean of g^2; plain running means until each time constant is covered;
- spectrum: a bank of band-pass filters (fourth order, 1/4 octave, 0.2 Hz to 0.3 x the sample
  rate), their squared outputs averaged over ``tau_s`` (the shape: nu0 = sqrt(l2 / l0) / 2 pi
  and Vanmarcke's q = sqrt(1 - l1^2 / (l0 l2)) from its moments l_k = sum w_j^k P_j; the
  bank's leakage keeps q >= ~0.13, the conservative side) and over the long time constant
  from ``SETTLE_S`` on (after the bank has rung up), whose statistical bandwidth
  B_e = min((sum P)^2 / sum (P^2 / width), pi^2 q^2 nu0 / 2) gives the long estimate's
  degrees of freedom n = 2 B_e T_a (T_a the time it has averaged, at most 2 x its time
  constant; the second form of B_e is a single-mode response's, which the bank's overlapping
  bands would otherwise overstate);
- the variance used: the larger of the slow and fast estimates (each scaled to its chi-square
  median) and the long estimate's upper confidence bound v n / chi2_n(lower, z) at
  ``CONFIDENCE_Z`` (99.9 %, Wilson-Hilferty); the mean: of the three, the one nearest each
  barrier, moved towards it by z sqrt(v / n). The slow and fast estimates follow a rising
  response within tau / 2; the long bound is what makes the estimate conservative: from a
  few seconds of data a variance can read a fraction of the truth, and a reliability taken
  at face value from it is far too high (Monte Carlo, 2 Hz narrow band, barriers at 2.5-3.5
  sigma: predictions of R >= 0.99 survived in 74-98 % of the cases without the bound).
  With fewer than ``MIN_DOF`` degrees of freedom the reliability is unknown (NaN): a 2 Hz,
  5 %-damped response (B_e 0.63 Hz) never has them within the long window, the wheel forces
  (B_e of some Hz) after a few seconds.

The out-crossing rate of a barrier at r(s) = (b - mu) / sigma(s), sigma(s)^2 = v g(t + s)^2,
is Vanmarcke's nu_b = nu0 exp(-r^2 / 2) (1 - exp(-c q^1.2 r)) / (1 - exp(-r^2 / 2)),
c = sqrt(pi / 2) per side of a two-sided (double) barrier, sqrt(2 pi) for a one-sided
(single) barrier; the reliability over the remaining time T is R = A exp(-int_0^T nu(s) ds)
(trapezoidal over ``AHEAD_POINTS`` times when modulated) with A the probability of starting
inside (1 - exp(-r0^2 / 2), the envelope, for two-sided; Phi(r0) one-sided). An index's
reliability is the product over its channels (independence: conservative for correlated
wheels). ``tstbi check reliability`` measures the calibration on synthetic processes. The
expected extreme (Zeng et al. 2015 eq. 35, first part) is mu + g sigma with Davenport's peak
factor g = sqrt(2 ln(nu0 T)) + 0.5772 / sqrt(2 ln(nu0 T)), from the slow and fast estimates.
Before ``min_time_s`` of data the estimates are unknown (NaN).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from tstbi_ros.safety.growth import Growth, SlowestMode
from tstbi_ros.safety.kernels import (
    bandwidths,
    bounded_variances,
    expected_extreme,
    first_passage_bank_step,
    first_passage_reliability,
    first_passage_reliability_path,
    first_passage_step,
)

BANK_LOW_HZ = 0.2
BANK_FRACTION = 0.3  # highest band centre / sample rate
BANDS_PER_OCTAVE = 4
LONG_TAU_S = 10.0  # time constant of the long estimate (the calibrated bound)
CONFIDENCE_Z = 3.09  # the long estimate's one-sided bound: 99.9 %
SETTLE_S = 1.0  # the bank rings up: its long spectrum (the degrees of freedom) starts after this
MIN_DOF = 60.0  # fewer degrees of freedom in the long estimate: the reliability is unknown
AHEAD_POINTS = 41  # a modulated forecast: the rate at this many times over the horizon

Modulation = Callable[[np.ndarray], np.ndarray]


def band_bank(sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(coefficients (n, 4): b0, b2, a1, a2 of each band's biquad, applied twice; centre
    angular frequencies; noise widths Hz) of the 1/4-octave band-pass bank: two equal
    resonators (peak gain 1, bilinear transform at the centre) of quality 0.6436 Q_band, whose
    cascade is 1/4 octave wide at half power; its skirts fall as f^-4, so the bank's leakage
    keeps q of a pure tone at ~0.13 (a single resonator: ~0.38)."""
    top = BANK_FRACTION * sample_rate_hz
    n = math.floor(BANDS_PER_OCTAVE * math.log2(top / BANK_LOW_HZ)) + 1
    f = BANK_LOW_HZ * 2.0 ** (np.arange(n) / BANDS_PER_OCTAVE)
    half = 2.0 ** (0.5 / BANDS_PER_OCTAVE)
    q_stage = math.sqrt(math.sqrt(2.0) - 1.0) / (half - 1.0 / half)
    w0 = 2 * np.pi * f / sample_rate_hz
    alpha = np.sin(w0) / (2 * q_stage)
    a0 = 1 + alpha
    coeffs = np.column_stack([alpha / a0, -alpha / a0, -2 * np.cos(w0) / a0, (1 - alpha) / a0])
    return np.ascontiguousarray(coeffs), 2 * np.pi * f, math.pi * f / (4 * q_stage)


def _confidence(bounded: bool) -> tuple[float, float]:
    """(z, minimum degrees of freedom) of the bound, or of the point estimate (0, 0)."""
    return (CONFIDENCE_Z, MIN_DOF) if bounded else (0.0, 0.0)


class FirstPassage:
    """Running estimates of ``n_channels`` signals and their first-passage reliability; the
    per-sample loops are compiled (:mod:`tstbi_ros.safety.kernels`). ``modulation``: the
    uniform modulation function g(t) of the process, if known (the evolutionary form);
    without it the process is taken as stationary from now on. ``bounded`` false: the point
    estimate (z = 0, no minimum of degrees of freedom): not conservative (see
    ``tstbi check reliability``); the safety node runs the bound
    (``safety.indices.BOUNDED_RELIABILITY``)."""

    def __init__(
        self,
        n_channels: int,
        tau_s: float = 1.0,
        min_time_s: float = 0.5,
        long_tau_s: float = LONG_TAU_S,
        modulation: Modulation | None = None,
        bounded: bool = True,
        driven: bool = False,
        pooled: bool = True,
        mode: SlowestMode | None = None,
    ) -> None:
        self.tau = tau_s
        self.taus = np.array([tau_s, tau_s / 2.0, max(long_tau_s, tau_s)])
        self.min_time = min_time_s
        self.n = n_channels
        self.modulation = modulation
        self.z, self.min_dof = _confidence(bounded)
        # per estimate (slow, fast, long): mean, E[x^2], mean squared modulation
        self.state = np.zeros((n_channels, 9))
        self._bank: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._zb = np.zeros((n_channels, 0, 4))
        self.power = np.zeros((n_channels, 0))
        self.power_long = np.zeros((n_channels, 0))
        self._t0 = math.nan
        self._t = math.nan
        self._count = 0
        self._count_long = 0
        # the ground motion's drive and the forecast of the variance ahead (growth module)
        self.growth = Growth(n_channels, pooled, mode) if driven else None
        self.forecast_problem = ""  # why the last forecast reliability was unknown

    @property
    def known(self) -> bool:
        return math.isfinite(self._t0) and self._t - self._t0 >= self.min_time

    @property
    def mean(self) -> np.ndarray:
        return self.state[:, 3]

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.state[:, 1] - self.state[:, 0] ** 2, 0.0))

    def _g2(self, t_s: np.ndarray) -> np.ndarray:
        if self.modulation is None:
            return np.ones(np.shape(t_s))
        return np.asarray(self.modulation(np.asarray(t_s, dtype=float)), dtype=float) ** 2

    def update(self, t_s: float, x: np.ndarray, drive_sq: float = 0.0) -> None:
        """One sample ``x`` per channel at ``t_s``; ``drive_sq``: the ground motion's squared
        acceleration at the bridge at this sample (a driven estimator: the growth module)."""
        x = np.ascontiguousarray(x, dtype=float)
        g2 = 1.0 if self.modulation is None else float(self._g2(np.array(t_s)))
        if not math.isfinite(self._t0):
            self._t0 = self._t = t_s
            for c in (0, 3, 6):
                self.state[:, c] = x
                self.state[:, c + 1] = x * x
                self.state[:, c + 2] = g2
            return
        dt = t_s - self._t
        if dt <= 0:
            return
        if self._bank is None:  # the bank is designed for the rate of the first two samples
            self._bank = band_bank(1.0 / dt)
            n_b = self._bank[0].shape[0]
            self._zb = np.zeros((self.n, n_b, 4))
            self.power = np.zeros((self.n, n_b))
            self.power_long = np.zeros((self.n, n_b))
        self._t = t_s
        self._count += 1
        # the plain running mean until tau is covered, then exponential forgetting
        a = np.maximum(np.minimum(1.0, dt / self.taus), 1.0 / (self._count + 1))
        first_passage_step(x, g2, self.state, a)
        a_long = 0.0
        if t_s - self._t0 > SETTLE_S:
            self._count_long += 1
            a_long = max(min(1.0, dt / self.taus[2]), 1.0 / self._count_long)
        first_passage_bank_step(
            x - self.state[:, 0],
            self._bank[0],
            self._zb,
            self.power,
            self.power_long,
            a[0],
            a_long,
        )
        if self.growth is not None:
            self.growth.step(drive_sq, x, dt, a, self.power, self._bank[1], self._bank[2])

    def _averaging_s(self) -> np.ndarray:
        seen = self._t - self._t0
        t_a = np.minimum(seen, 2.0 * self.taus)
        t_a[2] = min(max(seen - SETTLE_S, 0.0), 2.0 * self.taus[2])  # the long spectrum's time
        return t_a

    def spectral(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(nu0 Hz, q, B_e Hz) per channel (for tests and diagnostics)."""
        from tstbi_ros.safety.kernels import spectral_shape

        if self._bank is None:
            nan = np.full(self.n, math.nan)
            return nan, nan, nan
        _, omega, width = self._bank
        rows = [spectral_shape(self.power, omega, width, i) for i in range(self.n)]
        return tuple(np.array(c) for c in zip(*rows, strict=True))  # type: ignore[return-value]

    def bounded_variance(self) -> np.ndarray:
        """The variance the reliability uses per channel, of the stationary process behind the
        modulation (for tests and diagnostics)."""
        if self._bank is None:
            return np.full(self.n, math.nan)
        _, omega, width = self._bank
        out = np.empty(self.n)
        bounded_variances(
            self.state,
            self.power,
            self.power_long,
            omega,
            width,
            self._averaging_s(),
            self.z,
            out,
        )
        return out

    def reliability(
        self,
        upper: np.ndarray,
        lower: np.ndarray | None,
        duration_s: float,
        bounded: bool | None = None,
    ) -> tuple[float, np.ndarray]:
        """(index reliability, per-channel reliability) of staying below ``upper`` (and above
        ``lower``, if given) for ``duration_s``; NaN while the estimates are unknown.
        ``bounded``: the bound (True) or the point estimate (False) from the same running
        estimates; None: this estimator's own."""
        if not self.known or self._bank is None:
            return math.nan, np.full(self.n, math.nan)
        if duration_s <= 0:
            return 1.0, np.ones(self.n)
        upper = np.ascontiguousarray(upper, dtype=float)
        _, omega, width = self._bank
        if self.modulation is None:
            g2_ahead = np.ones(1)
        else:
            g2_ahead = self._g2(self._t + np.linspace(0.0, duration_s, AHEAD_POINTS))
        channels = np.empty(self.n)
        total = first_passage_reliability(
            upper,
            upper if lower is None else np.ascontiguousarray(lower, dtype=float),
            lower is not None,
            self.state,
            self.power,
            self.power_long,
            omega,
            width,
            self._averaging_s(),
            *self._confidence(bounded),
            g2_ahead,
            float(duration_s),
            channels,
        )
        return float(total), channels

    def _bandwidths(self) -> np.ndarray:
        """Each channel's statistical bandwidth B_e from the long-window spectrum (as the
        bound takes it)."""
        if self._bank is None:
            return np.full(self.n, math.nan)
        _, omega, width = self._bank
        out = np.empty(self.n)
        bandwidths(self.power_long, omega, width, out)
        return out

    def _dofs(self) -> np.ndarray:
        """(channels, 3) degrees of freedom 2 B_e T_a of the slow, fast and long estimates."""
        t_a = self._averaging_s()
        with np.errstate(invalid="ignore"):  # a constant signal: B_e inf, certain
            n = 2.0 * self._bandwidths()[:, None] * t_a[None, :]
        return np.maximum(np.where(np.isnan(n), math.inf, n), 1.0)

    def _variances(self) -> np.ndarray:
        """(channels, 3) variance of the slow, fast and long estimates, each over its mean
        squared modulation."""
        s = self.state
        cols = [
            np.maximum(s[:, c + 1] - s[:, c] ** 2, 0.0) / np.maximum(s[:, c + 2], 1e-300)
            for c in (0, 3, 6)
        ]
        return np.column_stack(cols)

    def freeze_baseline(self) -> None:
        """Keep the long estimate now as the stationary response before the ground motion
        (a driven estimator; at the start of an alert), until :meth:`clear_baseline`."""
        if self.growth is None or self._bank is None:
            return
        self.growth.freeze_baseline(self.state[:, 6], self._variances()[:, 2], self._dofs()[:, 2])

    def clear_baseline(self) -> None:
        if self.growth is not None:
            self.growth.clear_baseline()

    def forecast_reliability(
        self,
        upper: np.ndarray,
        lower: np.ndarray | None,
        duration_s: float,
        drive_ahead_sq: np.ndarray,
        dt_ahead_s: float | None = None,
    ) -> tuple[float, np.ndarray]:
        """:meth:`reliability` with the variance ahead forecast from the ground motion's
        drive (``drive_ahead_sq``: its squared acceleration over ``duration_s`` after now,
        ``dt_ahead_s`` apart (None: the samples'), for every channel (K,) or per channel
        (channels, K); see :mod:`tstbi_ros.safety.growth`); NaN, with
        ``forecast_problem`` saying why, where the forecast cannot say."""
        if self.growth is None:
            raise RuntimeError("forecast_reliability needs a driven estimator (driven=True)")
        nan = (math.nan, np.full(self.n, math.nan))
        if not self.known or self._bank is None:
            self.forecast_problem = "too little data yet"
            return nan
        if duration_s <= 0:
            return 1.0, np.ones(self.n)
        _, omega, width = self._bank
        b_e = self._bandwidths()
        t_a = self._averaging_s()
        path, problem = self.growth.variance_ahead(
            self._variances()[:, :2],
            t_a[:2],
            b_e,
            self.bounded_variance(),
            np.asarray(drive_ahead_sq, dtype=float),
            self.growth.dt if dt_ahead_s is None else dt_ahead_s,
            self.power,
            omega,
            width,
            AHEAD_POINTS,
        )
        if problem:
            self.forecast_problem = problem
            return nan
        few = 2.0 * b_e * t_a[2] < self.min_dof
        path[few] = math.nan  # as the stationary bound: too few degrees of freedom
        self.forecast_problem = "too few degrees of freedom yet" if few.any() else ""
        upper = np.ascontiguousarray(upper, dtype=float)
        channels = np.empty(self.n)
        total = first_passage_reliability_path(
            upper,
            upper if lower is None else np.ascontiguousarray(lower, dtype=float),
            lower is not None,
            self.state,
            self.power,
            self.power_long,
            omega,
            width,
            self._averaging_s(),
            self.z,
            np.ascontiguousarray(path),
            float(duration_s),
            channels,
        )
        return float(total), channels

    def _confidence(self, bounded: bool | None) -> tuple[float, float]:
        return (self.z, self.min_dof) if bounded is None else _confidence(bounded)

    def expected_extreme(self, duration_s: float, two_sided: bool) -> np.ndarray:
        """Expected largest value (|value| if two-sided) over ``duration_s`` per channel."""
        if not self.known or self._bank is None:
            return np.full(self.n, math.nan)
        _, omega, width = self._bank
        out = np.empty(self.n)
        expected_extreme(self.state, self.power, omega, width, float(duration_s), two_sided, out)
        return out
