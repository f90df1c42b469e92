"""The decision loop of the pipeline without ROS, clocked by the ground-motion samples: the
streaming engine (as the simulator node runs it), the on-site detectors (as the ground-motion
node), the safety node's own decision loop (:class:`~tstbi_ros.safety.decider.Decider`, the
same object the node drives) and the train's braking (as the train node), in one process and
one model time.

Every decision is taken at the response it depends on: the look-ahead's what-ifs are run at
once, as if computed in no time. On a fast enough machine the live pipeline decides the same;
on a slow one its look-ahead answers later (``tstbi pipeline`` shows by how much). So this
loop is the closed loop's reference: deterministic, comparable with an open-loop run of the
same scenario, and what the closed-loop tests check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.control.braking import (
    BrakingParams,
    TrainControl,
    default_braking,
    open_loop_braking,
)
from tstbi_ros.criteria.limits import LimitSet
from tstbi_ros.groundmotion.alerts import StationDetector, default_alert_config
from tstbi_ros.groundmotion.scenario import Scenario
from tstbi_ros.groundmotion.stream import blocks
from tstbi_ros.model.simulation import DEFAULT_DT_S, RESPONSE_INTERVAL_S, steps_per
from tstbi_ros.randomvib.table import InstantAnswer
from tstbi_ros.safety.advisory import Advisory
from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import ResponseSample, bridge_monitor, support_positions_m
from tstbi_ros.safety.instant import InstantAdvice
from tstbi_ros.safety.policy import PolicyConfig
from tstbi_ros.safety.triggers import (
    TRIGGER_NAMES,
)

RESPONSE_EVERY = steps_per(RESPONSE_INTERVAL_S, DEFAULT_DT_S)  # the simulator node's rate


@dataclass(frozen=True)
class FixedOrder:
    """An order the train takes up at model time ``t_s`` and keeps whatever is advised
    after it: a fixed rule (emergency braking at an alert) or an oracle's action."""

    t_s: float
    level: AdvisoryLevel
    target_mps: float = math.nan


@dataclass
class ClosedLoopResult:
    advisories: list[Advisory]
    peak_ratios: dict[str, float]  # index -> peak evaluated value / limit over the run
    lookaheads: list[tuple[float, float, float, list]] = field(default_factory=list)
    # (model time, speed, target, what-ifs)
    instants: list[tuple[float, float, InstantAnswer | None]] = field(default_factory=list)
    # at each search during an alert: (model time, speed, the instant table's answer)
    crossed: bool = False  # the last axle left the bridge within the run
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_m: float = math.nan  # the leading axle at model time 0
    end_m: float = math.nan  # and at the end of the run
    # the order the train was braking to at the end (a STOP or REDUCE_SPEED it still follows)
    train_level: AdvisoryLevel = AdvisoryLevel.CAUTION
    train_target_mps: float = math.nan
    # the running-safety indices' reliability during an alert: responses, those with every
    # one known, the model time of the first (NaN: none), and when the first alert's motion
    # reaches the bridge
    alert_responses: int = 0
    reliability_known: int = 0
    reliability_first_known_s: float = math.nan
    alert_reached_s: float = math.nan

    @property
    def final_speed_mps(self) -> float:
        return float(self.speed_mps[-1]) if self.speed_mps.size else math.nan


def run_closed_loop(
    scenario: Scenario,
    *,
    modal,
    consist,
    limits: LimitSet,
    policy: PolicyConfig,
    speed_mps: float,
    duration_s: float,
    start_m: float = -5.0,
    braking: BrakingParams | None = None,
    irregularity=None,
    lookahead=None,
    brake_from_s: float = math.inf,
    instant: InstantAdvice | None = None,
    order: FixedOrder | None = None,
    follow_advice: bool = True,
    still_after_s: float = math.inf,
    on_response=None,
) -> ClosedLoopResult:
    """One crossing under ``scenario`` (its first sample at model time 0) from ``start_m``
    at ``speed_mps``; ``braking.open_loop`` keeps the speed. ``lookahead``: a
    :class:`SpeedLookahead` for REDUCE_SPEED targets (None: targets stay pending).
    ``brake_from_s``: an oracle that orders emergency braking at this model time whatever
    the advisories (a bound on what any decision could achieve). ``instant``: the instant
    table; what it would answer is recorded at every search during an alert (here the
    what-ifs answer at once, so its target never stands in an advisory). ``order``: a fixed
    order taken up at its time (``brake_from_s`` is one: STOP); ``follow_advice`` False: the
    advisories are decided and recorded, never acted on. ``still_after_s``: the run ends once
    the train stands still after this model time (the shaking over: nothing more happens).
    ``on_response(t_s, decider)``: called after each response is decided (a calibration
    reads the indices' states there)."""
    from tstbi_ros.model.engine import StreamingEngine

    braking = braking or default_braking()
    if order is None and math.isfinite(brake_from_s):
        order = FixedOrder(brake_from_s, AdvisoryLevel.STOP, 0.0)
    ordered = False
    stations = [(st.station_id, st.chainage_m) for st in scenario.stations]
    fs = scenario.sample_rate_hz
    engine = StreamingEngine(
        modal,
        consist,
        stations,
        fs,
        start_m=start_m,
        speed_mps=speed_mps,
        irregularity=irregularity,
        output_every=RESPONSE_EVERY,
    )
    s = modal.structure
    monitor = bridge_monitor(limits, modal, consist)
    records = StationRecords(stations, fs, wave_delays_s=scenario.wave_delays_s)
    detectors = [StationDetector(1.0 / fs, default_alert_config()) for _ in stations]
    train = TrainControl(braking, start_m, speed_mps)
    p_static = consist.static_wheel_loads()
    # the safety node's decision loop, on model time: every input is "received" at the model
    # time of the sample it carries, so nothing is ever late or silent here
    decider = Decider(
        policy,
        records,
        monitor,
        lookahead_available=lookahead is not None,
        instant=instant,
        bridge_end_m=s.bridge_end_m,
        support_x_m=support_positions_m(s),
    )
    tail_offset = consist.axle_offsets_m[-1]
    bridge_end = s.bridge_end_m
    result = ClosedLoopResult([decider.policy.current], {}, start_m=start_m)
    ts, vs = [], []
    n_end = round(duration_s * fs)
    for b in blocks(scenario, max_samples=n_end + scenario.block_samples):
        t_block = (b.first_sample_index + b.x.size - 1) / fs
        decider.ground_block(
            b.station_id, b.first_sample_index, b.x, b.y, b.z, end_of_stream=b.end_of_stream
        )
        for a in detectors[b.station_index].update(b.x, b.y, b.z):
            fired = a.sample_index / fs
            decider.alert(
                TRIGGER_NAMES[a.trigger],
                b.station_id,
                a.pga_mps2,
                a.jma_intensity,
                fired,
                t_block,
                a.estimate,
                (a.sample_index - a.onset_index) / fs if a.estimate else math.nan,
            )
        engine.add_block(b.station_id, b.first_sample_index, b.y, b.z)
        if b.station_index != len(stations) - 1:
            continue
        for o in engine.advance():
            if o.t_s > duration_s:
                break
            train.advance(o.t_s)
            sample = ResponseSample.from_step(
                o, engine.path.speed(o.t_s), consist.n_cars, p_static
            )
            request = decider.response(
                sample, o.t_s, status=engine.status, detail=engine.detail
            ).lookahead
            if decider.alert_reached():
                _count_reliability(result, decider, o.t_s)
            if on_response is not None:
                on_response(o.t_s, decider)
            if request is not None and instant is not None and decider.alerts:
                answer = instant.answer(sample.speed_mps, decider.instant_pga_mps2()[0])
                result.instants.append((o.t_s, sample.speed_mps, answer))
            if request is not None:  # answered at once: as if computed in no time
                found, tried = lookahead.target_speed(
                    records,
                    request.t_s,
                    request.chainage_m,
                    request.speed_mps,
                    request.standing_mps,
                    forecast_floor_mps2=request.forecast_floor_mps2,
                )
                result.lookaheads.append((o.t_s, sample.speed_mps, found, tried))
                decider.lookahead_result(found, tried, o.t_s)
            adv = decider.decide(o.t_s)
            due = order is not None and o.t_s >= order.t_s
            if adv is not None:
                result.advisories.append(adv)
                if follow_advice and not due:
                    train.advise(o.t_s, adv.level, adv.target_speed_mps)
            if order is not None and due and not ordered:
                train.advise(o.t_s, order.level, order.target_mps)
                ordered = True
            result.peak_ratios = {st.name: st.peak_ratio for st in decider.states}
            engine.set_train_speed(o.t_s, train.v)
            ts.append(o.t_s)
            vs.append(train.v)
            if train.x + tail_offset > bridge_end + 5.0:  # the last axle has left the bridge
                result.crossed = True
                break
            if train.v == 0.0 and o.t_s > still_after_s:
                break
        else:
            continue
        break
    result.t_s, result.speed_mps = np.array(ts), np.array(vs)
    result.end_m = train.x
    result.train_level, result.train_target_mps = train.level, train.target
    return result


def _count_reliability(result: ClosedLoopResult, decider: Decider, t_s: float) -> None:
    """One response during an alert: whether every running-safety index's reliability was
    known (what ``tstbi evaluate policy`` reports of the estimator: how often it speaks);
    ``alert_reached_s`` the model time the first alert's motion reaches the bridge."""
    if math.isnan(result.alert_reached_s):
        arrivals = [a.arrival_model_s for _, a in decider.alerts]
        result.alert_reached_s = min((a for a in arrivals if math.isfinite(a)), default=t_s)
    result.alert_responses += 1
    running = [st for st in decider.states if not st.comfort_only]
    if running and all(math.isfinite(st.reliability) for st in running):
        result.reliability_known += 1
        if math.isnan(result.reliability_first_known_s):
            result.reliability_first_known_s = t_s


def compare_loops(
    record: str | None = None,
    pga_g: float | None = 0.3,
    speed_kmh: float = 300.0,
    *,
    scenario: str = "ground_motion",
    lookahead: bool = True,
    brake_from_s: float = math.inf,
    instant_table: bool = True,
) -> dict:
    """Open and closed loop of one crossing of the default bridge under a packaged scenario
    (``data/scenarios/<scenario>.toml``, its record replaced by ``record`` and scaled to
    ``pga_g``), with the simulator node's irregularity sample and the peaks and advisories
    of each. The train is placed so that at constant speed it enters the bridge as the
    motion reaches the bridge's first station (the pipeline's case: 5 m before the bridge at
    model time 0); a scenario whose motion reaches a station up the line first (early
    warning) puts it that much further back, on an approach modelled long enough. The open
    loop runs without the look-ahead (its advisories do not move the train)."""
    import tempfile
    from pathlib import Path

    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.groundmotion.scenario import load_scenario
    from tstbi_ros.groundmotion.scenario_file import write_scenario
    from tstbi_ros.model.basis import default_modal
    from tstbi_ros.model.crossing import crossing_setup
    from tstbi_ros.model.irregularity import line_irregularity
    from tstbi_ros.model.train import build_consist
    from tstbi_ros.safety.instant import load_instant_advice
    from tstbi_ros.safety.lookahead import LookaheadSetup, build_lookahead
    from tstbi_ros.safety.policy import load_policy

    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario(write_scenario(Path(tmp), record, pga_g, base=scenario))
    v = speed_kmh / 3.6
    consist = build_consist(None)
    crossing = crossing_setup(sc, speed_kmh)
    start, approach = crossing.start_m, crossing.approach_length_m
    modal = default_modal(None, None, approach)
    s = modal.structure
    duration = crossing.seconds
    # the simulator node's sample (its defaults: low, seed 1, from the start chainage)
    irr = line_irregularity(s.line_x_m[-1], start, level="low", seed=1)
    policy, limits = load_policy(), load_limit_set()
    la = (
        build_lookahead(
            LookaheadSetup(
                None, "default", None, None, "low", 1, start, approach_length_m=approach
            )
        )
        if lookahead and policy.lookahead.enabled
        else None
    )
    instant, instant_line = load_instant_advice(
        "default" if instant_table else "none",
        cars=list(consist.kinds),
        limits=limits,
        site="",
        reliability_target=policy.indices.reliability_target,
        floor_mps=policy.lookahead.min_speed_kmh / 3.6,
    )
    out: dict[str, Any] = {
        "scenario": scenario,
        "instant_table": instant_line,
        "record": record or "El Centro 1940 (embedded)",
        "pga_g": pga_g,
        "input_peak_mps2": sc.input_peaks(),
        "speed_kmh": speed_kmh,
        "start_m": start,
        "approach_length_m": approach,
        "open_loop_duration_s": duration,
    }
    for name, open_loop in (("open_loop", True), ("closed_loop", False)):
        r = run_closed_loop(
            sc,
            modal=modal,
            consist=consist,
            limits=limits,
            policy=policy,
            speed_mps=v,
            # the closed loop runs until its own last axle has left the bridge
            duration_s=duration if open_loop else sc.n_samples / sc.sample_rate_hz,
            start_m=start,
            braking=open_loop_braking() if open_loop else default_braking(),
            irregularity=irr,
            lookahead=None if open_loop else la,
            brake_from_s=brake_from_s,
            instant=None if open_loop else instant,
        )
        out[name] = {
            "peak_ratios": r.peak_ratios,
            "final_speed_kmh": r.final_speed_mps * 3.6,
            "end_s": float(r.t_s[-1]) if r.t_s.size else math.nan,
            "crossed": r.crossed,
            "advisories": [
                {
                    "model_time_s": a.t_s,
                    "level": a.level_name,
                    "target_speed_kmh": a.target_speed_mps * 3.6,
                    "reason": a.reason,
                }
                for a in r.advisories
            ],
            "lookaheads": [
                {
                    "model_time_s": t,
                    "speed_kmh": sp * 3.6,
                    "target_kmh": tg * 3.6,
                    "what_ifs": [
                        {
                            "speed_kmh": w.speed_mps * 3.6,
                            "current": w.current,  # at the train's speed (as it is)
                            "safe": w.safe,
                            "peak_ratio": max(w.peak_ratios.values(), default=0.0),
                            "wall_s": w.wall_s,  # its compute time here (one core)
                        }
                        for w in tried
                    ],
                }
                for t, sp, tg, tried in r.lookaheads
            ],
            # what the instant table answers at each search during an alert (the speed
            # itself where the table finds it meets the target; null where it cannot say)
            "instant": [
                {
                    "model_time_s": t,
                    "speed_kmh": sp * 3.6,
                    "target_kmh": None
                    if a is None
                    else (sp if math.isnan(a.target_mps) else a.target_mps) * 3.6,
                    "reason": "" if a is None else a.reason,
                }
                for t, sp, a in r.instants
            ],
        }
    return out
