"""The safety node's reliability checked on the TSTBI responses themselves (``tstbi check
reliability --crossings N``): Monte Carlo over the nonlinear core. Each crossing is the
default bridge at line speed, no action taken, under a synthetic motion of one Zeng et al.
2015 site class (its own seed) with its own track-irregularity sample, and a station up the
line ``warning_s`` ahead (wave passage at the matrix's apparent velocity) whose record the
reliability's forecast reads as the motion to come. The decision loop runs as the closed loop
runs it (``safety.closed_loop``); every ``every_s`` of model time during the alert, each
running-safety index's reliability over the rest of the crossing, where known, is paired
with what happened: whether the index stayed below its limit until the last axle left the
bridge. Per index and pooled: the bins of predicted R with the observed survival and its
95 % interval (``safety.calibration``), how many predictions were declined, and how soon
after the alert's motion reached the bridge the reliability was first known.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import replace
from typing import Any

from tstbi_ros.evaluate.matrix import Matrix, ScenarioKey, load_matrix

PREDICT_EVERY_S = 0.5


def crossing_pairs(
    matrix: Matrix,
    key: ScenarioKey,
    irregularity_seed: int,
    every_s: float = PREDICT_EVERY_S,
) -> dict[str, Any]:
    """One crossing: per index the (predicted R or NaN, survived) pairs, and the model time
    after the alert's motion reached the bridge that every index's R was first known."""
    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.evaluate.policies import scenario_doc
    from tstbi_ros.groundmotion.scenario import build_scenario
    from tstbi_ros.model.basis import default_modal
    from tstbi_ros.model.crossing import crossing_setup
    from tstbi_ros.model.irregularity import line_irregularity
    from tstbi_ros.model.train import build_consist
    from tstbi_ros.safety.closed_loop import run_closed_loop
    from tstbi_ros.safety.policy import load_policy

    sc = build_scenario(scenario_doc(matrix, key), source=key.label)
    crossing = crossing_setup(sc, key.speed_kmh)
    modal = default_modal(None, None, crossing.approach_length_m)
    irr = line_irregularity(
        modal.structure.line_x_m[-1], crossing.start_m, level="low", seed=irregularity_seed
    )
    limits = load_limit_set()
    running = [ix.name for ix in limits.indices if not ix.comfort_only]
    trace: list[tuple[float, dict[str, float], dict[str, float]]] = []
    next_at = [-math.inf]

    def note(t_s: float, decider) -> None:
        states = {st.name: st for st in decider.states}
        ratios = {n: states[n].ratio for n in running if n in states}
        rel: dict[str, float] = {}
        if decider.alert_reached() and t_s >= next_at[0]:
            next_at[0] = t_s + every_s
            rel = {n: states[n].reliability for n in running if n in states}
        trace.append((t_s, ratios, rel))

    result = run_closed_loop(
        sc,
        modal=modal,
        consist=build_consist(list(matrix.cars) or None),
        limits=limits,
        policy=load_policy(),
        speed_mps=key.speed_kmh / 3.6,
        duration_s=crossing.seconds,
        start_m=crossing.start_m,
        irregularity=irr,
        follow_advice=False,
        on_response=note,
    )
    pairs: dict[str, list[tuple[float, bool]]] = {n: [] for n in running}
    # the largest ratio from each response to the end of the run, per index
    future_max = {n: -math.inf for n in running}
    after: list[dict[str, float]] = []
    for _, ratios, _ in reversed(trace):
        for n in running:
            future_max[n] = max(future_max[n], ratios.get(n, -math.inf))
        after.append(dict(future_max))
    after.reverse()
    for (_, _, rel), later in zip(trace, after, strict=True):
        for n, r in rel.items():
            pairs[n].append((float(r), later[n] < 1.0))
    return {
        "scenario": key.label,
        "irregularity_seed": irregularity_seed,
        "pairs": pairs,
        "known_after_s": result.reliability_first_known_s - result.alert_reached_s,
        "crossed": result.crossed,
    }


def _one(args) -> dict[str, Any]:
    matrix, key, seed = args
    return crossing_pairs(matrix, key, seed)


def tstbi_calibration(
    crossings: int,
    *,
    site: str = "II",
    pga_g: tuple[float, ...] = (0.3, 0.4),
    speed_kmh: float = 300.0,
    warning_s: float = 10.0,
    workers: int = 1,
) -> dict[str, Any]:
    """``crossings`` crossings per PGA, each with its own motion and irregularity seed
    (see the module docstring)."""
    from tstbi_ros.evaluate.matrix import MotionSpec
    from tstbi_ros.safety.calibration import _case_result_named, _margins

    base = load_matrix(None)
    jobs = []
    for i in range(crossings):
        motion = MotionSpec(name=f"site_{site}_seed{i + 1}", site_class=site, seed=i + 1)
        matrix = replace(base, motions=(motion,))
        for pga in pga_g:
            jobs.append((matrix, ScenarioKey(motion.name, pga, speed_kmh, warning_s), 100 + i))
    with cf.ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
        runs = list(pool.map(_one, jobs))
    per_index: dict[str, list[tuple[float, bool]]] = {}
    for run in runs:
        for name, pairs in run["pairs"].items():
            per_index.setdefault(name, []).extend(pairs)
    rows = [_case_result_named(name, pairs) for name, pairs in per_index.items()]
    pooled = _case_result_named("pooled", [p for v in per_index.values() for p in v])
    low, high = _margins(pooled["bins"])
    finite = lambda v: v if math.isfinite(v) else None  # noqa: E731
    known = [r["known_after_s"] for r in runs]
    return {
        "site_class": site,
        "pga_g": list(pga_g),
        "speed_kmh": speed_kmh,
        "warning_s": warning_s,
        "crossings": len(runs),
        "predict_every_s": PREDICT_EVERY_S,
        "indices": rows,
        "pooled": pooled,
        "worst_margin": finite(low),
        "worst_margin_upper95": finite(high),
        "conservative": high >= 0.0,
        "known_within_2_s": sum(1 for k in known if math.isfinite(k) and k <= 2.0),
        "known_after_s": [finite(k) for k in known],
    }
