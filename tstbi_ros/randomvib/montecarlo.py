"""Monte Carlo check of the pseudo-excitation method on the same linear model.

Sample paths of the same discrete processes (every harmonic of every spectrum with an
independent uniform phase, :func:`.excitation.sample_paths`) run through the same compiled
step as the pseudo-excitations; their mean square at each output time estimates the variance
PEM computes. With n paths the estimate of a standard deviation has a relative sampling error
of about 1 / sqrt(2 n) (Gaussian responses), so PEM is right where sigma_MC / sigma_PEM - 1 stays
within a few of these at every time and response.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from tstbi_ros.model.crossing import START_M
from tstbi_ros.randomvib import excitation as exc
from tstbi_ros.randomvib.linear_model import Reduction, integrate
from tstbi_ros.randomvib.pem import OUTPUT_EVERY, PemCase, case_model, case_spectra

QUICK_CASE = PemCase(
    speed_kmh=300.0,
    cars=("motor", "trailer"),
    irregularity_bins=16,
    ground_bins=16,
    ground_dense_bins=8,
    seconds=3.0,
)
FULL_PATHS = 400
QUICK_PATHS = 800
# (800 paths: 11 s on this 2-vCPU VM; the error shrinks as 1 / sqrt(n): 0.20 / 0.10 / 0.045 at
# 200 / 800 / 3200 paths, always ~4 sampling errors at the worst of the comparisons)
# the responses compared wherever their sigma is at least this fraction of its largest: the
# first instants (all at rest) carry no information about the method
SIGNIFICANT_FRACTION = 0.05
# what the check allows: the largest |error| over all compared times and responses within this
# many sampling errors (thousands of correlated comparisons: the maximum of |z| over them
# reaches ~4 by chance); and the mean signed error (a bias) within 1 sampling error
ALLOWED_SAMPLING_ERRORS = 5.0


@dataclass
class MonteCarloCheck:
    case: PemCase
    paths: int
    max_rel_err: float
    sampling_rel_err: float
    worst: dict
    per_channel: dict
    seconds_pem: float
    seconds_mc: float

    mean_rel_err: float = 0.0

    @property
    def passed(self) -> bool:
        return (
            self.max_rel_err <= ALLOWED_SAMPLING_ERRORS * self.sampling_rel_err
            and abs(self.mean_rel_err) <= self.sampling_rel_err
        )

    def summary(self) -> dict:
        return {
            "case": self.case.describe(),
            "paths": self.paths,
            "max_rel_err": self.max_rel_err,
            "mean_rel_err": self.mean_rel_err,
            "sampling_rel_err": self.sampling_rel_err,
            "allowed_rel_err": ALLOWED_SAMPLING_ERRORS * self.sampling_rel_err,
            "passed": self.passed,
            "worst": self.worst,
            "per_channel": self.per_channel,
            "seconds_pem": self.seconds_pem,
            "seconds_mc": self.seconds_mc,
        }


def check_monte_carlo(
    quick: bool = True, paths: int | None = None, seed: int = 0
) -> MonteCarloCheck:
    """PEM against ``paths`` Monte Carlo sample paths on one case (the reduced
    :data:`QUICK_CASE`, or the paper's 8-car train at 300 km/h for 4 s)."""
    case = QUICK_CASE if quick else replace(QUICK_CASE, cars=None, seconds=4.0)
    paths = paths or (QUICK_PATHS if quick else FULL_PATHS)
    model = case_model(case)
    spectra, eq = case_spectra(case)
    v = model.speed_mps
    modulation = eq.modulation if eq else None
    enter_s = -START_M / v
    ch = model.channels
    sel = np.array([0])
    seconds = case.seconds or 3.0

    def run(cols: exc.Columns) -> tuple[Reduction, float]:
        red = Reduction(cols.weights, cols.omega_time, sel, OUTPUT_EVERY)
        t0 = time.perf_counter()
        integrate(model, cols.excitation, red, START_M, seconds, case.dt_s, modulation, enter_s)
        return red, time.perf_counter() - t0

    pem, s_pem = run(exc.pseudo_excitations(spectra, v))
    mc, s_mc = run(exc.sample_paths(spectra, paths, np.random.default_rng(seed)))
    groups = {
        "carbody_accel_vertical": ch.carbody_z,
        "carbody_accel_lateral": ch.carbody_y,
        "wheelset_lateral_force": ch.lateral_force,
        "wheel_load": ch.wheel_load,
        "girder_accel_vertical": ch.girder_z,
        "girder_accel_lateral": ch.girder_y,
    }
    worst: dict = {"rel_err": 0.0}
    per_channel = {}
    signed: list[np.ndarray] = []
    for name, sl in groups.items():
        for evaluated in (0, 1):
            s_p = np.sqrt(pem.moments[evaluated, sl, :, 0])
            s_m = np.sqrt(mc.moments[evaluated, sl, :, 0])
            peak = s_p.max(axis=1, keepdims=True)
            mask = s_p >= SIGNIFICANT_FRACTION * np.maximum(peak, 1e-300)
            ratio = s_m / np.where(mask, s_p, 1.0) - 1.0
            signed.append(ratio[mask])
            err = np.where(mask, np.abs(ratio), 0.0)
            key = f"{name}{'_evaluated' if evaluated else ''}"
            per_channel[key] = float(err.max())
            if err.max() > worst["rel_err"]:
                i, k = np.unravel_index(int(np.argmax(err)), err.shape)
                worst = {
                    "rel_err": float(err[i, k]),
                    "response": key,
                    "channel": int(i),
                    "time_s": float(pem.times_s[k]),
                    "sigma_pem": float(s_p[i, k]),
                    "sigma_mc": float(s_m[i, k]),
                }
    return MonteCarloCheck(
        case,
        paths,
        worst["rel_err"],
        1.0 / math.sqrt(2 * paths),
        worst,
        per_channel,
        s_pem,
        s_mc,
        float(np.mean(np.concatenate(signed))),
    )
