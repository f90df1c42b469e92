"""Compiled per-sample loops of the safety core (numba, nogil): the running first-passage
estimates and Vanmarcke's reliability (see :mod:`tstbi_ros.safety.reliability`) and the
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

_SQRT_HALF_PI = math.sqrt(math.pi / 2)
_DBL_MAX = np.finfo(np.float64).max


@nb.njit(cache=True, nogil=True, error_model="numpy")
def first_passage_step(x, prev, prev2, have_prev2, mean, mean_sq, nu0, nu_max, a, dt):
    """One sample of the running estimates, in place: up-crossings of the mean and maxima
    (from the previous two samples) counted as rates, then exponential forgetting by ``a``;
    ``prev2``/``prev`` shift to the newest samples."""
    for i in range(x.size):
        up = (prev[i] - mean[i]) < 0.0 and (x[i] - mean[i]) >= 0.0
        peak = have_prev2 and prev[i] > prev2[i] and prev[i] >= x[i]
        mean[i] += a * (x[i] - mean[i])
        mean_sq[i] += a * (x[i] * x[i] - mean_sq[i])
        nu0[i] += a * ((1.0 if up else 0.0) / dt - nu0[i])
        nu_max[i] += a * ((1.0 if peak else 0.0) / dt - nu_max[i])
        prev2[i] = prev[i]
        prev[i] = x[i]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _bandwidth(nu0, nu_max):
    alpha = nu0 / max(nu_max, 1e-300) if nu_max > 0 else 1.0
    q = math.sqrt(min(max(1.0 - alpha**2, 0.0), 1.0))
    return min(max(q, 0.05), 1.0)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def vanmarcke_rate(r, nu0, q):
    """Out-crossing rate of the standardised barrier r (inf at or beyond the mean)."""
    if r <= 0.0:
        return math.inf
    if not math.isfinite(r):
        return 0.0
    e = math.exp(-0.5 * r * r)
    factor = (1.0 - math.exp(-_SQRT_HALF_PI * q**1.2 * r)) / -math.expm1(-0.5 * r * r)
    if math.isnan(factor):
        factor = 1.0
    elif math.isinf(factor):
        factor = _DBL_MAX if factor > 0 else -_DBL_MAX
    return nu0 * e * factor


@nb.njit(cache=True, nogil=True, error_model="numpy")
def first_passage_reliability(
    upper, lower, two_sided, mean, mean_sq, nu0, nu_max, duration_s, channels
):
    """Reliability of staying below ``upper`` (and above ``lower`` if two-sided) for
    ``duration_s``, per channel into ``channels``; returns their product."""
    total = 1.0
    for i in range(upper.size):
        std = math.sqrt(max(mean_sq[i] - mean[i] ** 2, 0.0))
        sigma = max(std, 1e-12 * (abs(upper[i]) + 1e-30))
        q = _bandwidth(nu0[i], nu_max[i])
        nu = vanmarcke_rate((upper[i] - mean[i]) / sigma, nu0[i], q)
        if two_sided:
            nu = nu + vanmarcke_rate((mean[i] - lower[i]) / sigma, nu0[i], q)
        channels[i] = math.exp(-nu * duration_s)
        total *= channels[i]
    return total


@nb.njit(cache=True, nogil=True, error_model="numpy")
def expected_extreme(mean, mean_sq, nu0, duration_s, two_sided, out):
    """Davenport's expected largest value (|value| if two-sided) per channel into ``out``."""
    for i in range(mean.size):
        n = max(nu0[i] * duration_s * (2 if two_sided else 1), math.e)
        ln = math.sqrt(2.0 * math.log(n))
        g = ln + 0.5772 / ln
        std = math.sqrt(max(mean_sq[i] - mean[i] ** 2, 0.0))
        centre = abs(mean[i]) if two_sided else mean[i]
        out[i] = centre + g * std


@nb.njit(cache=True, nogil=True, error_model="numpy")
def sos_step(sos, zi, x, out):
    """One sample of a cascade of second-order sections (direct form II transposed, the
    operations of scipy's ``sosfilt``) for every channel: ``zi`` (sections, 2, channels)
    is updated in place, the filtered values go to ``out``."""
    for c in range(x.size):
        v = x[c]
        for s in range(sos.shape[0]):
            x_n = v
            v = sos[s, 0] * x_n + zi[s, 0, c]
            zi[s, 0, c] = sos[s, 1] * x_n - sos[s, 4] * v + zi[s, 1, c]
            zi[s, 1, c] = sos[s, 2] * x_n - sos[s, 5] * v
        out[c] = v


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now: a node calls this at start-up,
    so that the first responses of a stream do not wait for it (a one-off stall of a few
    hundred ms delays every response queued behind it)."""
    one = np.ones(2)
    first_passage_step(
        one,
        one.copy(),
        one.copy(),
        True,
        one.copy(),
        one.copy(),
        one.copy(),
        one.copy(),
        0.5,
        0.005,
    )
    first_passage_reliability(one, -one, True, one * 0, one, one, one, 1.0, np.empty(2))
    expected_extreme(one * 0, one, one, 1.0, True, np.empty(2))
    sos_step(np.ones((1, 6)), np.zeros((1, 2, 2)), one, np.empty(2))
