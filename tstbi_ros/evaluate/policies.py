"""One scenario of the matrix crossed under each policy, by the same closed-loop code
(:func:`~tstbi_ros.safety.closed_loop.run_closed_loop`, decisions at once) with the same
braking model (``data/control/braking.toml``):

- ``none``: the train keeps its line speed;
- ``threshold``: emergency braking at the first on-site acceleration alert of the threshold's
  level (40 gal, horizontal vector) at any station (railway practice);
- ``model``: the safety node's policy as shipped (instant table, look-ahead what-ifs,
  reliability, indices), every advisory acted on;
- ``best``: in hindsight, the best of a fixed set of actions taken at the first alert of any
  kind at any station: no action, service braking to each candidate speed (the look-ahead's
  grid: line speed minus n x ``step_kmh``, down to ``min_speed_kmh``), emergency braking.
  The best is the safe action that loses the least time; where none is safe, the one whose
  worst running-safety index is least over its limit. Lost time grows with each action
  down the list (a lower target brakes longer and accelerates back longer; a stop adds the
  restart), so the first safe one in that order is the best and the rest are not run; a
  target the service brake cannot reach before the train has left the bridge runs the same
  crossing as every lower one, so the first such target stands for them all.

The train is placed so that at line speed it enters the bridge as the motion reaches the
bridge's first station (``model.crossing``); a warning time W puts a station up the line,
which the waves reach W s earlier. A run ends when the last axle has left the bridge, or
when the train stands still after the shaking is over (every station below the policy's
subsided level), or with the motion.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from tstbi_ros.codes import AdvisoryLevel, AlertTrigger
from tstbi_ros.datafiles import load_packaged
from tstbi_ros.evaluate.matrix import Matrix, ScenarioKey
from tstbi_ros.evaluate.outcome import Outcome, outcome

POLICIES = ("none", "threshold", "model", "best")


def scenario_doc(matrix: Matrix, key: ScenarioKey) -> dict[str, Any]:
    """The ground-motion scenario of a cell: the packaged bridge stations, wave passage at
    the matrix's apparent velocity, and for a warning time W a station W x velocity up the
    line."""
    base = load_packaged("scenarios/ground_motion.toml")
    c = matrix.apparent_velocity_mps
    stations = [dict(st) for st in base["station"]]
    if key.warning_s > 0:
        up = -key.warning_s * c
        stations.insert(0, {"id": f"EW{-up / 1000:.0f}", "chainage_m": up})
    return {
        "stream": dict(base["stream"]),
        "source": matrix.motion(key.motion).source_table(key.pga_g),
        "spatial": {"kind": "wave_passage", "apparent_velocity_mps": c, "angle_deg": 0.0},
        "station": stations,
    }


def alert_times(scenario, threshold_mps2: float) -> tuple[float, float]:
    """(first alert of any kind at any station, first acceleration alert at the threshold),
    each at the end of the block that carries it (when a node decides on it); inf: none."""
    from tstbi_ros.groundmotion.alerts import StationDetector, default_alert_config
    from tstbi_ros.groundmotion.stream import blocks

    fs = scenario.sample_rate_hz
    cfg = default_alert_config()
    on_site = [StationDetector(1.0 / fs, cfg) for _ in scenario.stations]
    practice = [
        StationDetector(1.0 / fs, replace(cfg, accel_threshold_mps2=threshold_mps2))
        for _ in scenario.stations
    ]
    first_any = first_accel = math.inf
    for b in blocks(scenario):
        t_block = (b.first_sample_index + b.x.size - 1) / fs
        if on_site[b.station_index].update(b.x, b.y, b.z):
            first_any = min(first_any, t_block)
        hits = practice[b.station_index].update(b.x, b.y, b.z)
        if any(a.trigger == AlertTrigger.ACCEL_THRESHOLD for a in hits):
            first_accel = min(first_accel, t_block)
    return first_any, first_accel


def quiet_after_s(scenario, level_mps2: float) -> float:
    """Model time after which every station's horizontal acceleration stays below
    ``level_mps2`` (every station's stream starts at model time 0)."""
    last = 0
    for st in scenario.stations:
        m = st.motion
        loud = np.flatnonzero(np.hypot(m.x, m.y) >= level_mps2)
        if loud.size:
            last = max(last, int(loud[-1]) + 1)
    return last / scenario.sample_rate_hz


def reaches_before(
    leave_m: float, start_m: float, v0: float, t_order: float, target_mps: float, braking
) -> bool:
    """Whether a train from ``start_m`` at ``v0``, service braking ordered at ``t_order``
    (after the brake delay, ``control.braking``), is down to ``target_mps`` before its
    leading axle reaches ``leave_m`` (where the run ends: its last axle off the bridge)."""
    at_target = (
        start_m
        + v0 * (t_order + braking.delay_s)
        + (v0 * v0 - target_mps * target_mps) / (2 * braking.service_mps2)
    )
    return at_target < leave_m


def evaluate_scenario(matrix: Matrix, key: ScenarioKey) -> dict[str, Any]:
    """Every policy's outcome on one cell, with the alert times and compute time."""
    from tstbi_ros.control.braking import default_braking
    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.groundmotion.scenario import build_scenario
    from tstbi_ros.model.basis import default_modal
    from tstbi_ros.model.crossing import crossing_setup
    from tstbi_ros.model.irregularity import line_irregularity
    from tstbi_ros.model.train import build_consist
    from tstbi_ros.safety.closed_loop import FixedOrder, run_closed_loop
    from tstbi_ros.safety.instant import load_instant_advice
    from tstbi_ros.safety.lookahead import LookaheadSetup, build_lookahead
    from tstbi_ros.safety.policy import load_policy

    wall0 = time.perf_counter()
    sc = build_scenario(scenario_doc(matrix, key), source=key.label)
    v0 = key.speed_kmh / 3.6
    cars = list(matrix.cars) or None
    consist = build_consist(cars)
    crossing = crossing_setup(sc, key.speed_kmh)
    start, approach = crossing.start_m, crossing.approach_length_m
    modal = default_modal(None, None, approach)
    irr = line_irregularity(modal.structure.line_x_m[-1], start, level="low", seed=1)
    policy, limits, braking = load_policy(), load_limit_set(), default_braking()
    lt = matrix.lost_time
    fs = sc.sample_rate_hz
    whole_s = sc.n_samples / fs
    t_any, t_accel = alert_times(sc, matrix.threshold_gal / 100.0)
    still_after = quiet_after_s(sc, policy.stop_release.subsided_pga_mps2) + 1.0
    runs = 0

    def cross(action: str, **kw) -> Outcome:
        nonlocal runs
        runs += 1
        t0 = time.perf_counter()
        r = run_closed_loop(
            sc,
            modal=modal,
            consist=consist,
            limits=limits,
            policy=policy,
            speed_mps=v0,
            duration_s=kw.pop("duration_s", whole_s),
            start_m=start,
            braking=braking,
            irregularity=irr,
            still_after_s=still_after,
            **kw,
        )
        return replace(
            outcome(action, r, limits, v0, braking, lt), wall_s=time.perf_counter() - t0
        )

    none = cross("line speed", follow_advice=False, duration_s=crossing.seconds)
    out: dict[str, Outcome] = {"none": none}

    def emergency_at(t: float) -> Outcome:
        return cross(
            f"STOP at {t:.2f} s",
            follow_advice=False,
            order=FixedOrder(t, AdvisoryLevel.STOP, 0.0),
        )

    stop_at_alert: Outcome | None = None
    if math.isfinite(t_accel):
        out["threshold"] = emergency_at(t_accel)
        if t_accel == t_any:
            stop_at_alert = out["threshold"]
    else:
        out["threshold"] = replace(none, action="no alert at the threshold: line speed")
    # the model: the shipped policy, every advisory acted on
    la = None
    if policy.lookahead.enabled:
        la = build_lookahead(
            LookaheadSetup(
                tuple(cars) if cars else None,
                "default",
                None,
                None,
                "low",
                1,
                start,
                approach_length_m=approach,
            )
        )
    instant, _line = load_instant_advice(
        "default",
        cars=list(consist.kinds),
        limits=limits,
        site="",
        reliability_target=policy.indices.reliability_target,
        floor_mps=policy.lookahead.min_speed_kmh / 3.6,
    )
    out["model"] = cross("advised", lookahead=la, instant=instant)
    # best in hindsight: the fixed actions at the first alert
    tried: list[Outcome] = [none]
    if not none.safe and math.isfinite(t_any):
        step, floor = policy.lookahead.step_kmh, policy.lookahead.min_speed_kmh
        leave_m = modal.structure.bridge_end_m + 5.0 - consist.axle_offsets_m[-1]
        n = 1
        while key.speed_kmh - n * step >= floor - 1e-9:
            target = key.speed_kmh - n * step
            unreached = not reaches_before(leave_m, start, v0, t_any, target / 3.6, braking)
            o = cross(
                f"REDUCE_SPEED to {target:g} km/h at {t_any:.2f} s",
                follow_advice=False,
                order=FixedOrder(t_any, AdvisoryLevel.REDUCE_SPEED, target / 3.6),
            )
            tried.append(o)
            if o.safe or unreached:
                # a target the service brake does not reach before the train has left the
                # bridge: every lower one runs the same crossing (and loses more time after)
                break
            n += 1
        if not tried[-1].safe:
            tried.append(stop_at_alert or emergency_at(t_any))
    safe = [o for o in tried if o.safe]
    out["best"] = (
        min(safe, key=lambda o: o.lost_time_s) if safe else min(tried, key=lambda o: o.worst_ratio)
    )
    return {
        "scenario": {
            "motion": key.motion,
            "pga_g": key.pga_g,
            "speed_kmh": key.speed_kmh,
            "warning_s": key.warning_s,
        },
        "first_alert_s": t_any if math.isfinite(t_any) else None,
        "threshold_alert_s": t_accel if math.isfinite(t_accel) else None,
        "start_m": start,
        "crossings_run": runs,
        "wall_s": time.perf_counter() - wall0,
        "policies": {name: out[name].row() for name in POLICIES},
        "best_tried": [o.action for o in tried],
    }
