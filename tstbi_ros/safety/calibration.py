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

``rising``: the estimator as the safety node runs it during an alert, driven by the ground
motion (:mod:`tstbi_ros.safety.growth`), on what it meets then: 12 s of a quiet stationary
response (the baseline), then the shaking's part under an envelope the estimator is not given
- ramps (2x over 5 s, 3x over 10 s, 5x over 20 s), steps (1.5x, 3x), rise-then-decay
(Jennings; Saragoni-Hart) - through a broad-band (5 Hz, damping 0.5), a narrow-band (1 Hz,
0.02) or a two-mode (1.2 and 3.1 Hz, 0.05) response, the slowest mode given as the prior (as
the node is given the bridge's). It is given the drive as it arrives and a forecast ahead:
``lead`` the drive itself over the horizon (a station up the line; the node's only forecast),
``predicted`` a constant level, the envelope's largest with a lognormal error at its
``FORECAST_Z`` bound, and for information ``persistence``, the recent level (no estimator foresees
from the past alone a rise it does not know of). Its worst margin counts in ``worst_margin``
(``lead`` and ``predicted``), ``declined`` says per response and forecast how often it could not
say.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from tstbi_ros.safety.growth import SlowestMode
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


def _case_result(case, pairs: list[tuple[float, bool]]) -> dict:
    return _case_result_named(case.name, pairs)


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
    rising = rising_calibration(max(100, n_paths // 4), quick)
    for key, value in (("worst_margin", worst), ("worst_margin_upper95", worst_upper)):
        if rising[key] is not None:
            value = min(value, rising[key])
        if key == "worst_margin":
            worst = value
        else:
            worst_upper = value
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
        "rising": rising,
        "node_estimator": "bounded" if BOUNDED_RELIABILITY else "point",
        "point_estimate": {
            "worst_margin": finite(point_worst),
            "worst_margin_upper95": finite(point_upper),
            "conservative": point_upper >= 0.0,
        },
    }


# --- processes the node meets during an alert: a quiet stationary response, then the ground
# motion's part under an envelope the estimator does not know; it is given the drive (the
# ground's squared samples) as it arrives and a forecast of the drive ahead.

ONSET_S = 12.0  # the quiet response before the motion: the baseline's data
RISING_PREDICT_AFTER_S = (0.5, 1.0, 2.0, 4.0, 6.0, 9.0)
QUIET_SIGMA = 0.5  # the stationary part's standard deviation, the motion's part at a = 1
FORECAST_SIGMA_LN = 0.5  # a predicted level's lognormal error (natural log of amplitude)
FORECAST_Z = 3.0  # the forecast's bound on it: its 99.87th percentile


@dataclass(frozen=True)
class RisingCase:
    """A response to the quiet (``QUIET_SIGMA``) and to the ground's white noise under the
    amplitude envelope ``envelope`` (``ramp-F-T``: 1 at the onset rising to F over T s;
    ``step-F``: 1, then F from 3 s after the onset; ``jennings``; ``saragoni-hart``), through
    ``response`` (``broad`` 5 Hz, damping 0.5; ``narrow`` 1 Hz, damping 0.02; ``two-mode``
    1.2 and 3.1 Hz, damping 0.05, equal parts); ``forecast``: what the estimator knows ahead
    (``predicted``: a level, the envelope's largest amplitude with a lognormal error, at its
    bound, or the largest recorded if higher; ``lead``: the drive itself over the horizon, as
    recorded by a station up the line; ``persistence``: the recent level, for information)."""

    response: str
    envelope: str
    forecast: str
    two_sided: bool
    barrier_sigma: float

    @property
    def name(self) -> str:
        return (
            f"{self.response}-{self.envelope}-{self.forecast}-"
            f"{'two' if self.two_sided else 'one'}-sided-{self.barrier_sigma:g}sigma"
        )


def rising_envelope(kind: str, t: np.ndarray) -> np.ndarray:
    """The motion's amplitude envelope at times after the onset (0 before it)."""
    u = np.maximum(t, 0.0)
    if kind.startswith("ramp-"):
        _, factor, length = kind.split("-")
        env = 1.0 + (float(factor) - 1.0) * np.minimum(u / float(length), 1.0)
    elif kind.startswith("step-"):
        env = np.where(u < 3.0, 1.0, float(kind.split("-")[1]))
    elif kind == "jennings":
        env = _envelope(u)
    elif kind == "saragoni-hart":  # c t^2 exp(-t / 2): its peak 1 at 4 s
        env = (u / 4.0) ** 2 * np.exp(2.0 - u / 2.0)
    else:
        raise ValueError(f"unknown envelope {kind!r}")
    return np.where(t >= 0.0, env, 0.0)


def _largest(envelope: str) -> float:
    return float(np.max(rising_envelope(envelope, np.arange(0.0, 40.0, 0.01))))


RESPONSE_MODES = {
    "broad": ((5.0, 0.5),),
    "narrow": ((1.0, 0.02),),
    "two-mode": ((1.2, 0.05), (3.1, 0.05)),
}


def slowest_mode(response: str) -> SlowestMode:
    """The prior the estimator is given: the response's slowest mode (as the node is given
    the bridge's)."""
    return SlowestMode(*min(RESPONSE_MODES[response]))


def _filtered(response: str, white: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``white`` (T, n) through the response's oscillators, unit variance when stationary."""
    modes = RESPONSE_MODES[response]
    out = np.zeros_like(white)
    for f0, zeta in modes:
        w0 = 2 * math.pi * f0
        b, a = signal.bilinear([1.0], [1.0, 2 * zeta * w0, w0 * w0], fs=FS_HZ)
        # unit variance under unit white noise: the filter's stationary gain, measured
        probe = signal.lfilter(b, a, rng.standard_normal(200_000))[20_000:]
        out += signal.lfilter(b, a, white, axis=0) / probe.std() / math.sqrt(len(modes))
    return out


def rising_paths(
    case: RisingCase, n_paths: int, seconds: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(response (T, n), drive: the ground's squared samples (T, n)); t = 0 is the onset."""
    n = int(seconds * FS_HZ)
    spin = int(20.0 * FS_HZ)
    t = np.arange(-spin, n) / FS_HZ - ONSET_S
    env = rising_envelope(case.envelope, t)[:, None]
    ground = env * rng.standard_normal((t.size, n_paths))
    quiet = _filtered("broad", rng.standard_normal((t.size, n_paths)), rng)
    x = QUIET_SIGMA * quiet + _filtered(case.response, ground, rng)
    return x[spin:], (ground * ground)[spin:]


def _drive_ahead(
    case: RisingCase,
    drive: np.ndarray,
    k: int,
    horizon: int,
    recorded_peak: np.ndarray,
    recent: np.ndarray,
    level_error: np.ndarray,
) -> np.ndarray:
    """(n_paths, horizon) the forecast of the drive after sample k."""
    if case.forecast == "lead":
        return np.ascontiguousarray(drive[k + 1 : k + 1 + horizon].T)
    if case.forecast == "persistence":
        level = recent
    else:  # a predicted level (the envelope's largest, squared) at its bound
        level = np.maximum(_largest(case.envelope) ** 2 * level_error, recorded_peak)
    return np.ascontiguousarray(np.repeat(level[:, None], horizon, axis=1))


def run_rising(
    case: RisingCase, n_paths: int = 1000, horizon_s: float = 5.0, seed: int = 0
) -> list[tuple[float, bool]]:
    """(predicted R, survived) for every path at every prediction time after the onset;
    the barrier at ``barrier_sigma`` standard deviations of the response at the envelope's
    largest amplitude."""
    rng = np.random.default_rng(seed)
    seconds = ONSET_S + max(RISING_PREDICT_AFTER_S) + horizon_s + 0.1
    x, drive = rising_paths(case, n_paths, seconds, rng)
    sigma_peak = math.sqrt(QUIET_SIGMA**2 + _largest(case.envelope) ** 2)
    b = np.full(n_paths, case.barrier_sigma * sigma_peak)
    # each path's predicted level: lognormal error, taken at its bound (FORECAST_Z)
    level_error = np.exp(2.0 * FORECAST_SIGMA_LN * (rng.standard_normal(n_paths) + FORECAST_Z))
    fp = FirstPassage(
        n_paths,
        tau_s=1.0,
        min_time_s=0.5,
        driven=True,
        pooled=False,
        mode=slowest_mode(case.response),
    )
    horizon = round(horizon_s * FS_HZ)
    marks = {round((ONSET_S + t) * FS_HZ) for t in RISING_PREDICT_AFTER_S}
    onset = round(ONSET_S * FS_HZ)
    a_env = min(1.0, 1.0 / (FS_HZ * 0.5))
    recent = np.zeros(n_paths)
    peak = np.zeros(n_paths)
    out: list[tuple[float, bool]] = []
    for k in range(x.shape[0]):
        fp.update(k / FS_HZ, x[k], drive[k])
        recent += a_env * (drive[k] - recent)
        peak = np.maximum(peak, recent)
        if k == onset:
            fp.freeze_baseline()  # the alert: the quiet response so far is the baseline
        if k not in marks:
            continue
        future = x[k : k + horizon + 1]
        crossed = (np.abs(future) if case.two_sided else future) >= b
        survived = ~np.any(crossed, axis=0)
        ahead = _drive_ahead(case, drive, k, horizon, peak, recent, level_error)
        _, rel = fp.forecast_reliability(b, -b if case.two_sided else None, horizon_s, ahead)
        out += [(float(r), bool(ok)) for r, ok in zip(rel, survived, strict=True)]
    return out


RISING_ENVELOPES = (
    "ramp-2-5",
    "ramp-5-20",
    "ramp-3-10",
    "step-1.5",
    "step-3",
    "jennings",
    "saragoni-hart",
)


def rising_cases(quick: bool = False) -> list[RisingCase]:
    """The default rising cases: every response and envelope; with the recorded lead both
    barrier kinds at 3 and 4 sigma, with a predicted level two-sided at 3 and 4 sigma, and
    persistence (for information) two-sided at 3 sigma. ``quick``: two envelopes, 3.5 sigma."""
    out = []
    for resp in RESPONSE_MODES:
        for env in ("ramp-2-5", "step-3") if quick else RISING_ENVELOPES:
            levels = (3.5,) if quick else (3.0, 4.0)
            out += [
                RisingCase(resp, env, "lead", two, lv) for two in (True, False) for lv in levels
            ]
            out += [RisingCase(resp, env, "predicted", True, lv) for lv in levels]
            out.append(RisingCase(resp, env, "persistence", True, levels[0]))
    return out


MIN_BIN_COUNT = 20  # a rising case's bin with fewer predictions is judged pooled only


def rising_calibration(n_paths: int = 500, quick: bool = False) -> dict:
    """Every rising case (:func:`rising_cases`) with the forecasts the estimator can be given
    (``lead``, ``predicted``), and ``persistence`` for information. The worst margin where the
    policy acts is over the bins pooled per response and forecast (``pooled``: the cases'
    predictions together) and over each case's bins of at least ``MIN_BIN_COUNT``
    predictions (one failure in a bin of two or three reads as 'beyond the interval' for a
    well calibrated estimate one time in ten); ``declined`` per response and forecast the
    share of predictions it could not say."""
    rows: list[dict] = []
    info: list[dict] = []
    pooled: dict[str, list[tuple[float, bool]]] = {}
    for i, case in enumerate(rising_cases(quick)):
        pairs = run_rising(case, n_paths, seed=1000 + i)
        pooled.setdefault(f"{case.response} {case.forecast}", []).extend(pairs)
        (info if case.forecast == "persistence" else rows).append(_case_result(case, pairs))
    pooled_rows = {key: _case_result_named(key, pairs) for key, pairs in pooled.items()}
    worst = worst_upper = info_worst = math.inf
    for key, res in pooled_rows.items():
        low, high = _margins(res["bins"])
        if key.endswith("persistence"):
            info_worst = min(info_worst, low)
        else:
            worst, worst_upper = min(worst, low), min(worst_upper, high)
    for res in rows:
        low, high = _margins([b for b in res["bins"] if b["count"] >= MIN_BIN_COUNT])
        worst, worst_upper = min(worst, low), min(worst_upper, high)
    finite = lambda v: v if math.isfinite(v) else None  # noqa: E731
    return {
        "cases": rows,
        "pooled": list(pooled_rows.values()),
        "worst_margin": finite(worst),
        "worst_margin_upper95": finite(worst_upper),
        "conservative": worst_upper >= 0.0,
        "declined": {k: r["unknown"] / r["predictions"] for k, r in pooled_rows.items()},
        "persistence": info,
        "persistence_worst_margin": finite(info_worst),
    }


def _case_result_named(name: str, pairs: list[tuple[float, bool]]) -> dict:
    unknown = sum(1 for p, _ in pairs if not math.isfinite(p))
    return {
        "case": name,
        "predictions": len(pairs),
        "unknown": unknown,
        "survived": sum(ok for _, ok in pairs) / max(len(pairs), 1),
        "bins": bin_results(pairs),
    }
