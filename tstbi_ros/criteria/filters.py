"""Digital filters of the evaluation rules, compiled (numba, nogil) for the per-step loops
of the model's evaluated channels (:mod:`tstbi_ros.model.measurement`) and the safety
node's index evaluation (:mod:`tstbi_ros.safety.evaluation`)."""

from __future__ import annotations

import numba as nb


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
