"""Monte Carlo calibration of the online first-passage reliability (``tstbi check reliability``):
the estimator of :mod:`tstbi_ros.safety.reliability` runs, at the safety node's settings (100 Hz
samples, ``tau_s`` 1 s), on sample paths of Gaussian processes with a known law; at prediction
times it gives R for the next ``horizon_s``, and the paths say whether the barrier was crossed.
Per case and per bin of predicted R: the mean predicted R, the observed survival fraction, the
count and the binomial (Wilson) 95 % interval.

Processes: white noise through a single-degree-of-freedom filter (Clough-Penzien's building block),
narrow band (2 Hz, damping 0.05: Vanmarcke q ~ 0.25) and broad band (5 Hz, damping 0.5), stationary
or uniformly modulated (Jennings' envelope: t^2 rise over 2 s, 4 s of strong motion, exponential
decay), barriers one-sided (x < b) and two-sided (|x| < b) at 2.5 to 4.5 standard deviations of
the strong-motion phase. A modulated process's estimator is given its modulation function (the
evolutionary form, as the PEM paper's eq. 35 assumes); ``modulation_unknown`` repeats those cases
with the stationary estimator, for information: no estimator foresees from the past alone a rise it
does not know of (``worst_margin`` does not include them). Predictions the estimator declines (too
few degrees of freedom: NaN) are counted per case as ``unknown``. ``point_estimate``: the same
cases for the estimator without its bound (``bounded`` false), for comparison;
``node_estimator`` says which one the safety node runs. ``worst_margin`` is
min(observed - predicted) over the bins with predicted R >= 0.9 (where the policy acts);
``conservative``: the bins' 95 % upper bounds are all at or above their predictions.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from tstbi_ros.safety.reliability import FirstPassage

FS_HZ = 100.0
BINS = (0.0, 0.5, 0.9, 0.99, 0.999, 1.0 + 1e-12)


@dataclass(frozen=True)
class Case:
    band: str  # "narrow" or "broad"
    modulated: bool
    two_sided: bool
    barrier_sigma: float

    @property
    def name(self) -> str:
        return (
            f"{self.band}-{'modulated' if self.modulated else 'stationary'}-"
            f"{'two' if self.two_sided else 'one'}-sided-{self.barrier_sigma:g}sigma"
        )


def _envelope(t: np.ndarray) -> np.ndarray:
    """Jennings et al.'s uniform modulation: (t / 2)^2 to 2 s, 1 to 6 s, exp(-0.4 (t - 6))."""
    return np.where(t < 2.0, (t / 2.0) ** 2, np.where(t < 6.0, 1.0, np.exp(-0.4 * (t - 6.0))))


def sample_paths(case: Case, n_paths: int, seconds: float, rng: np.random.Generator) -> np.ndarray:
    """(T, n_paths) sample paths of unit strong-motion standard deviation."""
    f0, zeta = (2.0, 0.05) if case.band == "narrow" else (5.0, 0.5)
    w0 = 2 * math.pi * f0
    # the SDOF's relative displacement to white-noise base acceleration, discretised (bilinear)
    b, a = signal.bilinear([1.0], [1.0, 2 * zeta * w0, w0 * w0], fs=FS_HZ)
    n = int(seconds * FS_HZ)
    spin_up = int(20.0 / (zeta * w0) * FS_HZ)  # start the filter in its stationary state
    white = rng.standard_normal((n + spin_up, n_paths))
    x = signal.lfilter(b, a, white, axis=0)[spin_up:]
    x /= x.std()  # unit standard deviation (over all paths and times)
    if case.modulated:
        x *= _envelope(np.arange(n) / FS_HZ)[:, None]
    return x


def run_case(
    case: Case,
    n_paths: int = 2000,
    horizon_s: float = 5.0,
    predict_at_s: tuple[float, ...] = (1.5, 2.5, 4.0, 6.0, 8.0),
    seed: int = 0,
    modulation_known: bool = True,
    bounded: bool = True,
) -> list[tuple[float, bool]]:
    """(predicted R, survived) for every path and prediction time; a modulated process's
    estimator is given its modulation function unless ``modulation_known`` is false."""
    (pairs,) = run_estimators(
        case, ((modulation_known, bounded),), n_paths, horizon_s, predict_at_s, seed
    )
    return pairs


def run_estimators(
    case: Case,
    estimators: tuple[tuple[bool, bool], ...],
    n_paths: int = 2000,
    horizon_s: float = 5.0,
    predict_at_s: tuple[float, ...] = (1.5, 2.5, 4.0, 6.0, 8.0),
    seed: int = 0,
) -> list[list[tuple[float, bool]]]:
    """:func:`run_case` for several estimators, each ``(modulation_known, bounded)``, on the
    same sample paths in one pass (the paths and the barrier crossings are the same for all,
    and the bound and the point estimate read the same running estimates)."""
    rng = np.random.default_rng(seed)
    seconds = max(predict_at_s) + horizon_s + 0.01
    x = sample_paths(case, n_paths, seconds, rng)
    passages = {
        known: FirstPassage(
            n_paths,
            tau_s=1.0,
            min_time_s=0.5,
            modulation=_envelope if case.modulated and known else None,
        )
        for known in {known for known, _ in estimators}
    }
    b = np.full(n_paths, case.barrier_sigma)
    out: list[list[tuple[float, bool]]] = [[] for _ in estimators]
    marks = {round(t * FS_HZ): t for t in predict_at_s}
    for k in range(x.shape[0]):
        for fp in passages.values():
            fp.update(k / FS_HZ, x[k])
        if k not in marks:
            continue
        future = x[k : k + round(horizon_s * FS_HZ) + 1]
        crossed = (np.abs(future) if case.two_sided else future) >= b
        survived = np.logical_not(np.any(crossed, axis=0))
        for (known, bounded), pairs in zip(estimators, out, strict=True):
            _, rel = passages[known].reliability(
                b, -b if case.two_sided else None, horizon_s, bounded=bounded
            )
            pairs += [(float(r), bool(ok)) for r, ok in zip(rel, survived, strict=True)]
    return out


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's score interval of a binomial proportion."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (0.0 if successes == 0 else c - h), (1.0 if successes == n else c + h)


def bin_results(pairs: list[tuple[float, bool]]) -> list[dict]:
    """Per bin of predicted R (unknown predictions left out): the mean prediction, the
    observed survival fraction, the count and the Wilson 95 % interval."""
    rel = np.array([p for p, _ in pairs])
    ok = np.array([s for _, s in pairs], dtype=bool)
    rows = []
    for lo, hi in itertools.pairwise(BINS):
        sel = (rel >= lo) & (rel < hi)
        n = int(sel.sum())
        if n == 0:
            continue
        k = int(ok[sel].sum())
        low, high = wilson(k, n)
        rows.append(
            {
                "bin": [lo, min(hi, 1.0)],
                "predicted": float(rel[sel].mean()),
                "observed": k / n,
                "count": n,
                "interval95": [low, high],
            }
        )
    return rows


def _margins(rows: list[dict]) -> tuple[float, float]:
    """(min observed - predicted, min 95 % upper bound - predicted) over the bins >= 0.9."""
    top = [r for r in rows if r["bin"][0] >= 0.9]
    return (
        min((r["observed"] - r["predicted"] for r in top), default=math.inf),
        min((r["interval95"][1] - r["predicted"] for r in top), default=math.inf),
    )


def _case_result(case: Case, pairs: list[tuple[float, bool]]) -> dict:
    unknown = sum(1 for p, _ in pairs if not math.isfinite(p))
    return {
        "case": case.name,
        "predictions": len(pairs),
        "unknown": unknown,
        "survived": sum(ok for _, ok in pairs) / max(len(pairs), 1),
        "bins": bin_results(pairs),
    }


def calibration(n_paths: int = 2000, quick: bool = False) -> dict:
    """Every case, its bins and the worst margin where the policy acts."""
    from tstbi_ros.safety import reliability as rel
    from tstbi_ros.safety.indices import BOUNDED_RELIABILITY

    cases = [
        Case(band, modulated, two, level)
        for band in ("narrow", "broad")
        for modulated in (False, True)
        for two in (True, False)
        for level in ((3.0,) if quick else (2.5, 3.0, 3.5, 4.0, 4.5))
    ]
    results, informative = [], []
    worst = worst_upper = point_worst = point_upper = math.inf
    for i, case in enumerate(cases):
        # the node's estimator, the point estimate, and (modulated) the modulation unknown
        kinds = ((True, True), (True, False)) + (((False, True),) if case.modulated else ())
        pairs = run_estimators(case, kinds, n_paths=n_paths, seed=i)
        res = _case_result(case, pairs[0])
        low, high = _margins(res["bins"])
        worst, worst_upper = min(worst, low), min(worst_upper, high)
        results.append(res)
        if case.modulated:
            informative.append(_case_result(case, pairs[2]))
        point = _case_result(case, pairs[1])
        p_low, p_high = _margins(point["bins"])
        point_worst, point_upper = min(point_worst, p_low), min(point_upper, p_high)
    info_low = min((_margins(r["bins"])[0] for r in informative), default=math.inf)
    finite = lambda v: v if math.isfinite(v) else None  # noqa: E731
    return {
        "estimator": (
            "Vanmarcke's first passage from an evolutionary spectrum (1/4-octave bank); the "
            f"variance a {rel.LONG_TAU_S:g} s estimate's upper bound at z = "
            f"{rel.CONFIDENCE_Z:g}, unknown under {rel.MIN_DOF:g} degrees of freedom"
        ),
        "sample_rate_hz": FS_HZ,
        "tau_s": 1.0,
        "horizon_s": 5.0,
        "paths_per_case": n_paths,
        "cases": results,
        "worst_margin": finite(worst),
        "worst_margin_upper95": finite(worst_upper),
        "conservative": worst_upper >= 0.0,
        "modulation_unknown": informative,
        "modulation_unknown_worst_margin": finite(info_low),
        "node_estimator": "bounded" if BOUNDED_RELIABILITY else "point",
        "point_estimate": {
            "worst_margin": finite(point_worst),
            "worst_margin_upper95": finite(point_upper),
            "conservative": point_upper >= 0.0,
        },
    }
