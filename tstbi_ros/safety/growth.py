"""How a response's variance grows while the ground shakes: the forecast the first-passage
reliability (:mod:`tstbi_ros.safety.reliability`) is given during an alert, in place of a
modulation function assumed known (Zeng et al. 2015 eq. 35 takes the evolutionary form
g(t) y(t) with g given; here g comes from the ground motion, recorded and forecast).

Model. A channel's response is the stationary response to the track irregularity (variance
sigma0^2, the baseline) plus an earthquake part of variance kappa E(t):

- e^2(t): the ground's mean-square acceleration envelope at the bridge, the drive's squared
  samples averaged with the time constant ``ENVELOPE_TAU_S``;
- E(t): e^2 seen through the channel's energy memory, dE/dt = (e^2 - E) / T_m, T_m the
  decay time 1 / (2 zeta omega0) of an oscillator's energy, the longer of the channel's own
  (omega0 = 2 pi nu0 and zeta = pi q^2 / 4 from its running spectrum: a single mode's
  Vanmarcke q^2 is 4 zeta / pi) and the structure's slowest mode's (the prior ``mode``:
  frequency and damping of the slowest mode the ground drives): a lightly damped mode keeps
  rising after its drive has stopped rising (1 Hz, 2 %: T_m 4 s), and a response in a lull
  reads broad-band while that mode is all it will answer with;
- kappa, the channel's sensitivity, is read from the data as the least of three upper
  bounds (each at ``KAPPA_Z``: together 95 %): (v - sigma0^2) / E-bar of the slow and of
  the fast estimate (v its upper bound, E-bar E averaged as that estimate averages the
  response) and of the averages since the baseline was frozen; their degrees of freedom
  2 B T with B the smaller of the channel's statistical bandwidth and the slowest mode's
  2 pi zeta f (the data cannot show that mode's share sooner); sigma0^2 the baseline's
  lower bound at the same z (the long estimate when the alert came). The largest kappa of
  an index's channels is taken for all of them (``pooled``: a wheel still on the
  embankment has not felt the bridge's motion; the wheels are alike).
- Ahead, the drive's forecast (the what-ifs' ground input: recorded, or recorded up the
  line and shifted by the wave passage, or persistence raised to a standing prediction)
  drives e^2 and E on, and sigma^2(t + s) = sigma0^2 + kappa E(t + s), never below the
  variance the running estimates give now.

It cannot say - the reliability is unknown - where the drive ahead exceeds the drive the
channel has already answered by more than ``MAX_EXTRAPOLATION`` in mean square: a
sensitivity read from the quiet before the motion says nothing of the shaking to come.
``tstbi check reliability`` measures it on rising, stepped, decaying, two-mode and
narrow-band processes (:mod:`tstbi_ros.safety.calibration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from tstbi_ros.safety.kernels import spectral_shape

ENVELOPE_TAU_S = 0.5  # the ground's mean-square envelope: this time constant
KAPPA_Z = 2.128  # each bound of the sensitivity and the baseline's: 98.3 % one-sided
MAX_EXTRAPOLATION = 100.0  # drive ahead / drive answered (mean square) beyond this: unknown
ZETA_MIN = 0.01  # the energy memory's least damping ratio (the bank's q floor is ~0.13)
MEMORY_MAX_S = 20.0


@dataclass(frozen=True)
class SlowestMode:
    """The slowest mode through which the ground drives a response (Hz, damping ratio)."""

    frequency_hz: float
    damping_ratio: float

    @property
    def memory_s(self) -> float:
        return 1.0 / (4.0 * math.pi * self.damping_ratio * self.frequency_hz)

    @property
    def bandwidth_hz(self) -> float:
        """An oscillator's statistical bandwidth 2 pi zeta f (Vanmarcke's B_e)."""
        return 2.0 * math.pi * self.damping_ratio * self.frequency_hz


@nb.njit(cache=True, nogil=True, error_model="numpy")
def energy_memory_s(power, omega, width_hz, i, dt, mode_memory_s):
    """T_m of channel i: the longer of its spectrum's 1 / (2 zeta omega0) and the slowest
    mode's, at least one step, at most ``MEMORY_MAX_S``."""
    nu0, q, _ = spectral_shape(power, omega, width_hz, i)
    tm = mode_memory_s
    if nu0 > 0.0:
        zeta = min(max(0.25 * math.pi * q * q, ZETA_MIN), 1.0)
        tm = max(tm, 1.0 / (4.0 * math.pi * zeta * nu0))
    return min(max(tm, dt), MEMORY_MAX_S)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def growth_step(
    drive_sq,
    x,
    dt,
    a_env,
    a,
    power,
    omega,
    width_hz,
    mode_memory_s,
    env,
    energy,
    energy_avg,
    since,
    mean0,
    frozen,
):
    """One sample: per channel the drive's envelope ``env`` (forgetting ``a_env``), the
    energy E, its slow and fast averages (forgetting a[0], a[1]) and, once the baseline is
    frozen, the sums since then (``since``: sum (x - mean0)^2, sum E, count), in place."""
    for i in range(energy.size):
        env[i] += a_env * (drive_sq[i] - env[i])
        tm = energy_memory_s(power, omega, width_hz, i, dt, mode_memory_s)
        energy[i] += -math.expm1(-dt / tm) * (env[i] - energy[i])
        for e in range(2):
            energy_avg[i, e] += a[e] * (energy[i] - energy_avg[i, e])
        if frozen:
            d = x[i] - mean0[i]
            since[i, 0] += d * d
            since[i, 1] += energy[i]
            since[i, 2] += 1.0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def energy_ahead(
    env, energy, power, omega, width_hz, drive_ahead, dt, a_env, mode_memory_s, m, out
):
    """Each channel's E at ``m`` equal steps over the drive's forecast (``drive_ahead``
    (channels, K): samples ``dt`` apart, the first one step after now) into ``out``
    (channels, m); ``out[:, 0]`` is now."""
    k_total = drive_ahead.shape[1]
    for i in range(energy.size):
        tm = energy_memory_s(power, omega, width_hz, i, dt, mode_memory_s)
        decay = -math.expm1(-dt / tm)
        e2, en = env[i], energy[i]
        out[i, 0] = en
        j = 1
        for k in range(k_total):
            e2 += a_env * (drive_ahead[i, k] - e2)
            en += decay * (e2 - en)
            while j < m and (k + 1) * (m - 1) >= j * k_total:
                out[i, j] = en
                j += 1
        while j < m:
            out[i, j] = en
            j += 1


def _chi2_over_n(dof: np.ndarray, z: float) -> np.ndarray:
    """Wilson-Hilferty: chi-square's quantile at the standard normal z over n, per n (at
    least one degree of freedom; the lower quantiles floored as
    :func:`~tstbi_ros.safety.kernels.chi2_lower` floors them)."""
    h = 2.0 / (9.0 * np.maximum(np.asarray(dof, dtype=float), 1.0))
    return np.maximum(1.0 - h + z * np.sqrt(h), 0.01) ** 3


def _upper(variance: np.ndarray, dof: np.ndarray) -> np.ndarray:
    """The variance's upper bound at ``KAPPA_Z`` from its estimate of ``dof`` degrees."""
    return variance / _chi2_over_n(dof, -KAPPA_Z)


def _writable(values: np.ndarray) -> np.ndarray:
    """A C-contiguous, writable float64 array of ``values``: a read-only view (what
    ``np.broadcast_to`` returns) is a type of its own to numba, compiled apart the first time
    it comes (0.4-0.7 s inside a response's evaluation, from an empty cache) instead of at
    :func:`warm_up`."""
    return np.require(values, dtype=float, requirements=("C", "W"))


class Growth:
    """The drive's running state for ``n_channels`` channels of one estimator (see the module
    docstring); :class:`~tstbi_ros.safety.reliability.FirstPassage` advances it with its own
    forgetting and asks it for the variance ahead. ``mode``: the structure's slowest mode
    (None: the channels' spectra alone)."""

    def __init__(
        self, n_channels: int, pooled: bool = True, mode: SlowestMode | None = None
    ) -> None:
        self.n = n_channels
        self.pooled = pooled
        self.mode = mode
        self.env = np.zeros(n_channels)
        self.energy = np.zeros(n_channels)
        self.energy_avg = np.zeros((n_channels, 2))  # slow, fast
        self.since = np.zeros((n_channels, 3))  # sum (x - mean0)^2, sum E, count
        self.mean0 = np.zeros(n_channels)
        self.baseline = np.zeros(n_channels)  # sigma0^2's lower bound (0: none)
        self.frozen = False
        self.dt = math.nan

    @property
    def _mode_memory_s(self) -> float:
        return 0.0 if self.mode is None else self.mode.memory_s

    def a_env(self, dt: float) -> float:
        return min(1.0, dt / ENVELOPE_TAU_S)

    def step(self, drive_sq, x: np.ndarray, dt: float, a: np.ndarray, power, omega, width) -> None:
        """``drive_sq``: one value for every channel, or one per channel; ``x`` the sample."""
        self.dt = dt
        growth_step(
            _writable(np.broadcast_to(drive_sq, (self.n,))),
            x,
            dt,
            self.a_env(dt),
            a,
            power,
            omega,
            width,
            self._mode_memory_s,
            self.env,
            self.energy,
            self.energy_avg,
            self.since,
            self.mean0,
            self.frozen,
        )

    def freeze_baseline(
        self, mean_long: np.ndarray, variance_long: np.ndarray, dof_long: np.ndarray
    ) -> None:
        """sigma0^2's lower bound from the long estimate now (its mean, variance and degrees
        of freedom), kept, and the sums since begun, until :meth:`clear_baseline`."""
        lower = _chi2_over_n(dof_long, KAPPA_Z)
        self.baseline = np.where(np.isfinite(variance_long), variance_long / lower, 0.0)
        self.mean0 = np.where(np.isfinite(mean_long), mean_long, 0.0)
        self.since[:] = 0.0
        self.frozen = True

    def clear_baseline(self) -> None:
        self.baseline = np.zeros(self.n)
        self.since[:] = 0.0
        self.frozen = False

    def _bandwidth(self, b_e: np.ndarray) -> np.ndarray:
        return b_e if self.mode is None else np.minimum(b_e, self.mode.bandwidth_hz)

    def sensitivity(
        self, variances: np.ndarray, averaging_s: np.ndarray, b_e: np.ndarray
    ) -> np.ndarray:
        """kappa per channel (see the module docstring; NaN: a channel that has not felt the
        drive yet, and pooled, none has): ``variances`` (channels, 2) of the slow and fast
        estimates, ``averaging_s`` their averaging times, ``b_e`` (channels,) the channels'
        statistical bandwidths."""
        band = self._bandwidth(b_e)
        bounds = []
        for e in range(2):
            upper = _upper(variances[:, e], 2.0 * band * averaging_s[e])
            with np.errstate(divide="ignore", invalid="ignore"):
                bounds.append((upper - self.baseline) / self.energy_avg[:, e])
        count = self.since[:, 2]
        if self.frozen and np.all(count > 0):
            variance = self.since[:, 0] / count
            upper = _upper(variance, 2.0 * band * count * self.dt)
            with np.errstate(divide="ignore", invalid="ignore"):
                bounds.append((upper - self.baseline) / (self.since[:, 1] / count))
        stacked = np.column_stack(bounds)
        stacked = np.where(np.isfinite(stacked), stacked, np.inf)
        kappa = np.maximum(np.min(stacked, axis=1), 0.0)
        felt = (np.min(self.energy_avg, axis=1) > 0.0) & np.isfinite(kappa)
        kappa[~felt] = math.nan
        if self.pooled:
            kappa[:] = np.max(kappa[felt]) if felt.any() else math.nan
        return kappa

    def variance_ahead(
        self,
        variances: np.ndarray,
        averaging_s: np.ndarray,
        b_e: np.ndarray,
        floor: np.ndarray,
        drive_ahead_sq: np.ndarray,
        dt_ahead_s: float,
        power: np.ndarray,
        omega: np.ndarray,
        width: np.ndarray,
        m: int,
    ) -> tuple[np.ndarray, str]:
        """(channels, m) variance over the horizon the drive's forecast covers (its values
        ``dt_ahead_s`` apart, the first one step after now), or all NaN and why it cannot
        say (a channel that cannot: NaN). ``floor``: the variance the running estimates give
        now; ``drive_ahead_sq``: (K,) for every channel or (channels, K)."""
        nan = np.full((self.n, m), math.nan)
        if not math.isfinite(self.dt) or drive_ahead_sq.size == 0:
            return nan, "no drive yet"
        drive = np.atleast_2d(drive_ahead_sq)
        drive = _writable(np.broadcast_to(drive, (self.n, drive.shape[1])))
        e_ahead = np.empty((self.n, m))
        energy_ahead(
            self.env,
            self.energy,
            power,
            omega,
            width,
            drive,
            dt_ahead_s,
            self.a_env(dt_ahead_s),
            self._mode_memory_s,
            m,
            e_ahead,
        )
        answered = np.min(self.energy_avg, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.max(e_ahead, axis=1) / answered
            if self.pooled:
                ratio[:] = np.max(e_ahead) / np.max(answered)
        far = ~(ratio <= MAX_EXTRAPOLATION)
        if far.all():
            if not np.max(answered) > 0.0:
                return nan, "no response has felt the ground motion at the bridge yet"
            return nan, (
                "the ground motion ahead exceeds what the responses have answered by "
                f"{float(np.min(ratio)):.3g}x in mean square (more than {MAX_EXTRAPOLATION:g}x)"
            )
        kappa = self.sensitivity(variances, averaging_s, b_e)
        path = np.maximum(self.baseline[:, None] + kappa[:, None] * e_ahead, floor[:, None])
        path[far] = math.nan
        return path, ""


def warm_up() -> None:
    """Compile (or load from numba's cache) this module's kernels: the first response and
    the first alert must not wait for them (:func:`tstbi_ros.safety.kernels.warm_up`)."""
    one = np.ones(2)
    power = np.ones((2, 3))
    omega = width = np.ones(3)
    energy_avg = np.zeros((2, 2))
    since = np.zeros((2, 3))
    growth_step(
        one, one, 0.01, 0.1, np.full(3, 0.5), power, omega, width, 0.5, np.zeros(2),
        np.zeros(2), energy_avg, since, np.zeros(2), True,
    )  # fmt: skip
    energy_ahead(
        np.zeros(2), np.zeros(2), power, omega, width, np.ones((2, 4)), 0.01, 0.1, 0.5, 3,
        np.empty((2, 3)),
    )  # fmt: skip
