"""Compiled per-sample loops of the safety core (numba, nogil): the running first-passage
estimates (moments, band-pass bank) and Vanmarcke's reliability (see
:mod:`tstbi_ros.safety.reliability`) and the
second-order-section low-pass of the evaluation rules (see :mod:`tstbi_ros.safety.evaluation`).

The safety node evaluates every response (200 Hz, 64 wheels) and each what-if of the
look-ahead evaluates thousands: as numpy expressions over a few dozen channels these cost
about a millisecond per sample, mostly call overhead. Each kernel does the same floating-point
operations in the same order as the numpy expression it replaced (tested against it: equal to
rounding, numpy's vectorised exp and pow may differ in the last bit); ``error_model="numpy"``
keeps IEEE inf/nan where numpy gives them.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from tstbi_ros.criteria.crossing_rates import vanmarcke_rate
from tstbi_ros.criteria.filters import sos_step


@nb.njit(cache=True, nogil=True, error_model="numpy")
def first_passage_step(x, g2, state, a):
    """One sample of the running moments of every channel, in place: state columns
    [mean, E[x^2], squared modulation] for the slow, fast and long estimates (columns 0-2,
    3-5, 6-8), forgetting by a[0], a[1], a[2]; ``g2`` is the squared modulation function at
    this sample (1 for a stationary process)."""
    for i in range(x.size):
        v = x[i]
        for e in range(3):
            c = 3 * e
            state[i, c] += a[e] * (v - state[i, c])
            state[i, c + 1] += a[e] * (v * v - state[i, c + 1])
            state[i, c + 2] += a[e] * (g2 - state[i, c + 2])


@nb.njit(cache=True, nogil=True, error_model="numpy")
def first_passage_bank_step(x, bank, zb, power, power_long, a, a_long):
    """The band-pass bank on every channel: per band two equal biquads in cascade (direct form
    II transposed; b1 = 0; states zb (channels, bands, 4)), the squared output averaged with
    forgetting ``a`` into ``power`` (channels, bands)."""
    for i in range(x.size):
        for j in range(bank.shape[0]):
            b0, b2, a1, a2 = bank[j, 0], bank[j, 1], bank[j, 2], bank[j, 3]
            v = x[i]
            for st in range(2):
                y = b0 * v + zb[i, j, 2 * st]
                zb[i, j, 2 * st] = -a1 * y + zb[i, j, 2 * st + 1]
                zb[i, j, 2 * st + 1] = b2 * v - a2 * y
                v = y
            power[i, j] += a * (v * v - power[i, j])
            power_long[i, j] += a_long * (v * v - power_long[i, j])


@nb.njit(cache=True, nogil=True, error_model="numpy")
def spectral_shape(power, omega, width_hz, i):
    """(nu0 Hz, Vanmarcke's q, statistical bandwidth B_e Hz) of channel i from its band
    powers: lambda_k = sum omega_j^k P_j, nu0 = sqrt(l2 / l0) / 2 pi,
    q = sqrt(1 - l1^2 / (l0 l2)); B_e the smaller of the bank's (sum P_j)^2 /
    sum (P_j^2 / width_j) and a single-mode response's pi^2 q^2 nu0 / 2 (an oscillator of
    damping zeta: q^2 = 4 zeta / pi, B_e = 2 pi zeta f0): the bank's overlapping bands
    widen a narrow spectrum (a 2 Hz, 5 % oscillator's 0.63 Hz reads ~1.4 Hz), which would
    overstate the estimates' degrees of freedom."""
    l0 = l1 = l2 = sq = 0.0
    for j in range(omega.size):
        pw = max(power[i, j], 0.0)
        l0 += pw
        l1 += omega[j] * pw
        l2 += omega[j] * omega[j] * pw
        sq += pw * pw / width_hz[j]
    if l0 <= 0.0 or l2 <= 0.0:  # a constant signal: no crossings, its variance certain
        return 0.0, 1.0, math.inf
    q = min(max(math.sqrt(min(max(1.0 - l1 * l1 / (l0 * l2), 0.0), 1.0)), 0.05), 1.0)
    nu0 = math.sqrt(l2 / l0) / (2 * math.pi)
    return nu0, q, min(l0 * l0 / sq, 0.5 * math.pi * math.pi * q * q * nu0)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def chi2_lower(n, z):
    """Wilson-Hilferty: the lower quantile of chi-square with n degrees of freedom at the
    standard normal quantile -z, over n (floored at 1e-6; z = 0: the median over n)."""
    h = 2.0 / (9.0 * n)
    return max(1.0 - h - z * math.sqrt(h), 0.01) ** 3


@nb.njit(cache=True, nogil=True, error_model="numpy")
def bounded_variance(state, power, power_long, omega, width_hz, averaging_s, z, i):
    """(variance of the stationary process behind channel i, nu0, q, degrees of freedom of
    the long estimate): the larger of the slow and fast estimates (each over its mean
    squared modulation, scaled to its chi-square median) and the long estimate's upper
    confidence bound v n / chi2_n(lower, z); n = 2 B_e T_a per estimate (T_a its
    ``averaging_s``), B_e from the long-window spectrum (a short window's shape is too
    noisy: a calm second of a narrow-band process can read q 0.5 for 0.23). NaN when no
    estimate has seen any modulation yet."""
    nu0, q, _ = spectral_shape(power, omega, width_hz, i)
    _, _, b_e = spectral_shape(power_long, omega, width_hz, i)
    v = -1.0
    n_long = 1.0
    for e in range(3):
        c = 3 * e
        g2 = state[i, c + 2]
        if g2 <= 1e-12:
            continue
        n = max(2.0 * b_e * averaging_s[e], 1.0) if averaging_s[e] > 0.0 else 1.0
        var = max(state[i, c + 1] - state[i, c] ** 2, 0.0) / g2
        v = max(v, var / chi2_lower(n, z if e == 2 else 0.0))
        if e == 2:
            n_long = n
    return (v if v >= 0.0 else math.nan), nu0, q, n_long


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _passage(upper, lower, two_sided, mu_up, mu_lo, nu0, q, var_path, duration_s):
    """Reliability of one channel whose variance follows ``var_path`` (equal steps over
    ``duration_s``; one value: stationary): the probability of starting inside times
    exp(-integral of Vanmarcke's rate), trapezoidal."""
    m = var_path.size
    integral = 0.0
    r_start = math.inf
    prev = 0.0
    for k in range(m):
        sig = math.sqrt(var_path[k])
        r_up = (upper - mu_up) / sig
        nu = vanmarcke_rate(r_up, nu0, q, two_sided)
        r_min = r_up
        if two_sided:
            r_lo = (mu_lo - lower) / sig
            nu += vanmarcke_rate(r_lo, nu0, q, True)
            r_min = min(r_up, r_lo)
        if k == 0:
            r_start = r_min
        else:
            integral += 0.5 * (prev + nu) * duration_s / (m - 1)
        prev = nu
    if m == 1:
        integral = prev * duration_s
    if r_start <= 0.0:
        start = 0.0
    elif two_sided:
        start = -math.expm1(-0.5 * r_start * r_start)  # envelope below the barrier
    else:
        start = 0.5 * math.erfc(-r_start / math.sqrt(2.0))  # below the barrier
    return start * math.exp(-integral) if math.isfinite(integral) else 0.0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def bandwidths(power, omega, width_hz, out):
    """Every channel's statistical bandwidth B_e (:func:`spectral_shape`) into ``out``."""
    for i in range(out.size):
        out[i] = spectral_shape(power, omega, width_hz, i)[2]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def bounded_variances(state, power, power_long, omega, width_hz, averaging_s, z, out):
    """Every channel's :func:`bounded_variance` into ``out``."""
    for i in range(out.size):
        out[i] = bounded_variance(state, power, power_long, omega, width_hz, averaging_s, z, i)[0]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def first_passage_reliability(
    upper,
    lower,
    two_sided,
    state,
    power,
    power_long,
    omega,
    width_hz,
    averaging_s,
    z,
    min_dof,
    g2_ahead,
    duration_s,
    channels,
):
    """Reliability of staying below ``upper`` (and above ``lower`` if two-sided) for
    ``duration_s``, per channel into ``channels``; returns their product. ``g2_ahead``: the
    squared modulation at equal steps over the duration (one value: stationary). A channel
    whose long estimate has fewer than ``min_dof`` degrees of freedom is unknown (NaN). See
    :mod:`tstbi_ros.safety.reliability` for the estimator."""
    total = 1.0
    m = g2_ahead.size
    path = np.empty(m)
    for i in range(upper.size):
        v, nu0, q, n = bounded_variance(
            state, power, power_long, omega, width_hz, averaging_s, z, i
        )
        if not math.isfinite(v) or n < min_dof:
            channels[i] = math.nan
            total = math.nan
            continue
        floor = 1e-24 * (abs(upper[i]) + abs(lower[i]) + 1e-30) ** 2
        v = max(v, floor / max(g2_ahead[0], 1e-12))
        # the mean (not modulated): of the three estimates the one nearest each barrier,
        # moved towards it by its uncertainty
        shift = z * math.sqrt(v * g2_ahead[0] / n)
        mu_up = max(state[i, 0], state[i, 3], state[i, 6]) + shift
        mu_lo = min(state[i, 0], state[i, 3], state[i, 6]) - shift
        for k in range(m):
            path[k] = max(v * g2_ahead[k], floor)
        channels[i] = _passage(
            upper[i], lower[i], two_sided, mu_up, mu_lo, nu0, q, path, duration_s
        )
        total *= channels[i]
    return total


@nb.njit(cache=True, nogil=True, error_model="numpy")
def first_passage_reliability_path(
    upper,
    lower,
    two_sided,
    state,
    power,
    power_long,
    omega,
    width_hz,
    averaging_s,
    z,
    var_ahead,
    duration_s,
    channels,
):
    """As :func:`first_passage_reliability`, the variance of each channel given over the
    duration (``var_ahead`` (channels, m), a forecast: :mod:`tstbi_ros.safety.growth`) instead
    of the running estimate times a modulation; a channel whose forecast is NaN is unknown.
    The mean and the spectral shape are the running estimates', the mean moved towards each
    barrier by z standard errors of the forecast's first variance."""
    total = 1.0
    for i in range(upper.size):
        _, nu0, q, n = bounded_variance(
            state, power, power_long, omega, width_hz, averaging_s, z, i
        )
        path = var_ahead[i]
        if not np.isfinite(path).all():
            channels[i] = math.nan
            total = math.nan
            continue
        floor = 1e-24 * (abs(upper[i]) + abs(lower[i]) + 1e-30) ** 2
        path = np.maximum(path, floor)
        shift = z * math.sqrt(path[0] / n)
        mu_up = max(state[i, 0], state[i, 3], state[i, 6]) + shift
        mu_lo = min(state[i, 0], state[i, 3], state[i, 6]) - shift
        channels[i] = _passage(
            upper[i], lower[i], two_sided, mu_up, mu_lo, nu0, q, path, duration_s
        )
        total *= channels[i]
    return total


@nb.njit(cache=True, nogil=True, error_model="numpy")
def expected_extreme(state, power, omega, width_hz, duration_s, two_sided, out):
    """Davenport's expected largest value (|value| if two-sided) per channel into ``out``,
    from the fast mean and the larger of the slow and fast variance estimates."""
    for i in range(out.size):
        nu0, _, _ = spectral_shape(power, omega, width_hz, i)
        n = max(nu0 * duration_s * (2 if two_sided else 1), math.e)
        ln = math.sqrt(2.0 * math.log(n))
        g = ln + 0.5772 / ln
        v = max(state[i, 1] - state[i, 0] ** 2, state[i, 4] - state[i, 3] ** 2, 0.0)
        mean = state[i, 3]
        centre = abs(mean) if two_sided else mean
        out[i] = centre + g * math.sqrt(v)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now, the growth forecast's too: a
    node calls this at start-up, so that the first responses of a stream and the first alert
    do not wait for it (a one-off stall of a few hundred ms delays every response queued
    behind it)."""
    one = np.ones(2)
    state = np.ones((2, 9))
    bank = np.ones((3, 4)) * 0.1
    zb = np.zeros((2, 3, 4))
    power = np.ones((2, 3))
    omega, width = np.ones(3), np.ones(3)
    first_passage_step(one, 1.0, state, np.full(3, 0.5))
    first_passage_bank_step(one, bank, zb, power, power.copy(), 0.5, 0.1)
    first_passage_reliability(
        one,
        -one,
        True,
        state,
        power,
        power,
        omega,
        width,
        np.ones(3),
        1.0,
        1.0,
        one,
        1.0,
        np.empty(2),
    )
    expected_extreme(state, power, omega, width, 1.0, True, np.empty(2))
    first_passage_reliability_path(
        one, -one, True, state, power, power, omega, width, np.ones(3), 1.0,
        np.ones((2, 3)), 1.0, np.empty(2),
    )  # fmt: skip
    bandwidths(power, omega, width, np.empty(2))
    bounded_variances(state, power, power, omega, width, np.ones(3), 1.0, np.empty(2))
    sos_step(np.ones((1, 6)), np.zeros((1, 2, 2)), one, np.empty(2))
    from tstbi_ros.safety import growth  # (it builds on these kernels)

    growth.warm_up()
