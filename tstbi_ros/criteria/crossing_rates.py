"""The out-crossing rate of a barrier by a Gaussian response, as the first-passage estimates
of the safety core (:mod:`tstbi_ros.safety.kernels`) and the PEM reliability
(:mod:`tstbi_ros.randomvib.pem`) both use it: Vanmarcke's (Vanmarcke 1975), with the
bandwidth q of the response's spectral moments. Compiled (numba, nogil): it is called per
sample and channel inside the safety kernels."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_SQRT_HALF_PI = math.sqrt(math.pi / 2)
_DBL_MAX = np.finfo(np.float64).max


@nb.njit(cache=True, nogil=True, error_model="numpy")
def vanmarcke_rate(r, nu0, q, two_sided):
    """Out-crossing rate of one barrier at r standard deviations (inf at or beyond the mean):
    nu0 exp(-r^2 / 2) (1 - exp(-c q^1.2 r)) / (1 - exp(-r^2 / 2)), c = sqrt(pi / 2) for a side
    of a double barrier, sqrt(2 pi) for a single barrier (Vanmarcke 1975)."""
    if r <= 0.0:
        return math.inf
    if not math.isfinite(r):
        return 0.0
    c = _SQRT_HALF_PI if two_sided else 2.0 * _SQRT_HALF_PI
    e = math.exp(-0.5 * r * r)
    factor = (1.0 - math.exp(-c * q**1.2 * r)) / -math.expm1(-0.5 * r * r)
    if math.isnan(factor):
        factor = 1.0
    elif math.isinf(factor):
        factor = _DBL_MAX if factor > 0 else -_DBL_MAX
    return nu0 * e * factor
