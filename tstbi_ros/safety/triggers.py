"""The triggers of the advisory policy as :class:`Condition` s: the indices (over or near
their limits, predicted extremes, reliability), the optional alert rules (threshold
practice), and the fail-safe paths (nothing known yet, silent or degraded simulator, stale
ground motion, untrustworthy input, an unknown limit set)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from tstbi_ros.codes import AlertTrigger, ResponseStatus, Side
from tstbi_ros.groundmotion.pwave import PWaveEstimate
from tstbi_ros.safety.advisory import INSTANT_CAUSE, Condition
from tstbi_ros.safety.indices import BOUNDED_RELIABILITY, IndexState
from tstbi_ros.safety.policy import CAUTION, LEVEL_NAMES, PROCEED, REDUCE_SPEED, STOP, PolicyConfig

TRIGGER_NAMES = {t.value: t.key for t in AlertTrigger}  # EarthquakeAlert.trigger -> name
# the estimator of a reliability a reason gives (every reliability figure says which made it)
RELIABILITY_ESTIMATOR = "the node's first-passage {} of the recorded responses".format(
    "bound" if BOUNDED_RELIABILITY else "point estimate"
)


@dataclass(frozen=True)
class Health:
    """What the safety node knows about its inputs (wall-clock ages in seconds)."""

    limit_set_error: str = ""
    responses_seen: bool = False
    response_age_s: float = math.inf
    response_status: int = 0  # TrainResponse STATUS_*: 0 ok, 1 degraded, 2 diverged
    response_detail: str = ""
    response_problem: str = ""
    ground_motion_seen: bool = False
    ground_motion_age_s: float = math.inf  # of the station heard from longest ago
    ground_motion_silent: tuple[str, ...] = ()  # the stations silent beyond the timeout
    alert_active: bool = False
    train_state_problem: str = ""
    streams_ended: bool = False  # every station has sent its last block
    ground_motion_problems: tuple[str, ...] = ()  # stations whose newest data are not trusted
    ground_motion_conflicts: tuple[str, ...] = ()  # stations written by two writers lately
    train_state_seen: bool = False
    train_state_age_s: float = math.inf


@dataclass(frozen=True)
class AlertSeen:
    trigger: str  # p_wave, accel_threshold, intensity
    station_id: str
    pga_mps2: float
    jma_intensity: float
    arrival_model_s: float = math.nan  # model time its motion reaches the bridge; NaN unknown
    received_s: float = -math.inf  # when the decision loop received it (its own clock)
    trigger_model_s: float = math.nan  # model time of the sample that fired it; NaN unknown
    prediction: PWaveEstimate | None = None  # the station's P-wave prediction, if it has one
    p_onset_model_s: float = math.nan  # model time of that prediction's P onset


def alert_arrival_s(
    trigger_model_s: float,
    station_index: int,
    chainages_m: tuple[float, ...],
    wave_delays_s: tuple[float, ...] | None,
    bridge_end_m: float,
) -> float:
    """Model time at which the motion that triggered an alert at ``station_index`` reaches
    the bridge: the trigger time, plus the waves' travel from that station to the first
    station on the bridge when the scenario knows the delays (early warning from up the line).
    """
    if wave_delays_s is None:
        return trigger_model_s
    on_bridge = [
        d for ch, d in zip(chainages_m, wave_delays_s, strict=True) if 0.0 <= ch <= bridge_end_m
    ]
    if not on_bridge:
        return trigger_model_s
    return trigger_model_s + max(0.0, min(on_bridge) - wave_delays_s[station_index])


def assessment_conditions(
    alerts: list[AlertSeen], model_time_s: float, lookahead_since_s: float, cfg: PolicyConfig
) -> list[Condition]:
    """No PROCEED on an unassessed alert. An active alert is assessed once the simulator has
    integrated its motion at the bridge for ``assessment_s`` of model time, or once a
    look-ahead search begun after the alert (``lookahead_since_s``: start of the newest
    completed search, on the clock of ``received_s``) has answered for the forecast. Until
    then: ``assessment_pending`` (CAUTION by default), with the reason."""
    fs = cfg.fail_safe
    for a in alerts:
        if lookahead_since_s >= a.received_s:
            continue
        if (
            math.isfinite(a.arrival_model_s)
            and model_time_s >= a.arrival_model_s + fs.assessment_s
        ):
            continue
        when = (
            f"its motion reaches the bridge at model time {a.arrival_model_s:.2f} s"
            if math.isfinite(a.arrival_model_s)
            else "its arrival at the bridge is unknown"
        )
        return [
            _fixed(
                fs.assessment_pending,
                "assessment_pending",
                f"earthquake alert ({a.trigger} at {a.station_id}): assessment pending - {when}, "
                f"the model is at {model_time_s:.2f} s, no look-ahead answer yet",
            )
        ]
    return []


def _fixed(level: int, cause: str, reason: str) -> Condition:
    return Condition(level, level, cause, reason)


def _input_lost(h: Health, cause: str, levels: tuple[int, int], text: str) -> Condition:
    """An input lost or not trusted: ``levels`` (normal, during an alert) by the alert."""
    during = " during an earthquake alert" if h.alert_active else ""
    return _fixed(levels[1] if h.alert_active else levels[0], cause, f"{text}{during}")


def health_conditions(h: Health, cfg: PolicyConfig) -> list[Condition]:
    fs = cfg.fail_safe
    out = []
    if h.limit_set_error:
        out.append(_fixed(fs.unknown_limit_set, "unknown_limit_set", h.limit_set_error))
    end_of_data = h.responses_seen and h.response_age_s > fs.response_timeout_s and h.streams_ended
    if not h.responses_seen:
        out.append(_fixed(fs.waiting, "waiting", "no TrainResponse from the simulator yet"))
    elif end_of_data:
        # the recording is over and the simulator has nothing left to integrate: no data
        # to proceed on, but no failure either
        out.append(_fixed(fs.waiting, "end_of_data", "the ground-motion streams have ended"))
    elif h.response_age_s > fs.response_timeout_s:
        out.append(
            _input_lost(
                h,
                "simulator_silent",
                (fs.simulator_silent, fs.simulator_silent_during_alert),
                f"no TrainResponse for {h.response_age_s:.2f} s",
            )
        )
    if h.response_problem:
        out.append(
            _fixed(
                fs.invalid_response,
                "invalid_response",
                f"TrainResponse not trusted: {h.response_problem}",
            )
        )
    if h.responses_seen and h.response_status == ResponseStatus.DIVERGED:
        out.append(
            _fixed(
                fs.simulator_diverged,
                "simulator_diverged",
                f"simulator diverged: {h.response_detail}",
            )
        )
    elif h.responses_seen and h.response_status == ResponseStatus.DEGRADED:
        out.append(
            _fixed(
                fs.simulator_degraded,
                "simulator_degraded",
                f"simulator degraded: {h.response_detail}",
            )
        )
    if not h.ground_motion_seen:
        out.append(_fixed(fs.waiting, "waiting", "no GroundMotion block yet"))
    elif h.ground_motion_age_s > fs.ground_motion_timeout_s:
        out.append(
            _input_lost(
                h,
                "ground_motion_stale",
                (fs.ground_motion_stale, fs.ground_motion_stale_during_alert),
                f"no GroundMotion for {h.ground_motion_age_s:.2f} s"
                + (f" from {', '.join(h.ground_motion_silent)}" if h.ground_motion_silent else ""),
            )
        )
    if h.ground_motion_problems:
        out.append(
            _input_lost(
                h,
                "ground_motion_invalid",
                (fs.ground_motion_invalid, fs.ground_motion_invalid_during_alert),
                f"ground motion not trusted: {'; '.join(h.ground_motion_problems)}",
            )
        )
    if h.ground_motion_conflicts:
        out.append(
            _input_lost(
                h,
                "ground_motion_conflict",
                (fs.ground_motion_conflict, fs.ground_motion_conflict_during_alert),
                f"ground motion from two writers: {'; '.join(h.ground_motion_conflicts)}",
            )
        )
    # the train node reports on each response: once the simulator has ended with the streams,
    # its silence is that same end of data, not a train lost
    if h.train_state_seen and h.train_state_age_s > fs.train_state_timeout_s and not end_of_data:
        out.append(
            _input_lost(
                h,
                "train_state_silent",
                (fs.train_state_silent, fs.train_state_silent_during_alert),
                f"no TrainState for {h.train_state_age_s:.2f} s",
            )
        )
    if h.train_state_problem:
        out.append(
            _fixed(
                fs.invalid_train_state,
                "invalid_train_state",
                f"TrainState not trusted: {h.train_state_problem}",
            )
        )
    return out


def _where(s: IndexState) -> str:
    if s.side in (Side.LEFT, Side.RIGHT):
        return f"car {s.car} wheelset {s.wheelset} {Side(s.side).name.lower()}"
    if s.wheelset >= 0:
        return f"car {s.car} wheelset {s.wheelset}"
    return f"car {s.car}"


def _demand(
    s: IndexState, pred: float, rel: float | None, t, scale: float, rel_scale: float
) -> tuple[int, str]:
    """The level one index demands with the thresholds scaled by ``scale`` (ratios) and
    ``rel_scale`` (reliability shortfalls): 1, 1 to raise; the hysteresis to hold.
    ``rel`` None: the reliability does not act."""
    if s.climbing and s.ratio >= t.stop_ratio * scale:
        return STOP, (
            f"wheel climbing at {_where(s)}: unloaded (under the wheel-load floor), flange "
            f"against the rail ({s.name} counted at its limit {s.limit:.3g})"
        )
    if s.ratio >= t.stop_ratio * scale:
        return STOP, (
            f"{s.name} {s.value:.3g} {s.unit} over its limit {s.limit:.3g} at {_where(s)}"
        )
    if s.ratio >= t.reduce_ratio * scale:
        return REDUCE_SPEED, (
            f"{s.name} {s.value:.3g} {s.unit} at {100 * s.ratio:.0f} % of its limit at {_where(s)}"
        )
    if pred >= t.predicted_reduce_ratio * scale:
        return REDUCE_SPEED, (
            f"{s.name} predicted to reach {100 * pred:.0f} % of its limit this crossing"
        )
    if rel is not None and rel < 1 - (1 - t.reliability_target) * rel_scale:
        return REDUCE_SPEED, (
            f"{s.name} reliability {rel:.4f} below the target {t.reliability_target} "
            f"({RELIABILITY_ESTIMATOR})"
        )
    if s.ratio >= t.caution_ratio * scale:
        return CAUTION, f"{s.name} at {100 * s.ratio:.0f} % of its limit at {_where(s)}"
    if pred >= t.predicted_caution_ratio * scale:
        return CAUTION, (
            f"{s.name} predicted to reach {100 * pred:.0f} % of its limit this crossing"
        )
    if rel is not None and rel < 1 - (1 - t.reliability_caution) * rel_scale:
        return CAUTION, (
            f"{s.name} reliability {rel:.4f} below {t.reliability_caution} "
            f"({RELIABILITY_ESTIMATOR})"
        )
    return PROCEED, ""


def index_conditions(
    states: list[IndexState],
    cfg: PolicyConfig,
    target_speed_mps: float = math.nan,
    alert_active: bool = False,
) -> list[Condition]:
    """Conditions of the safety indices (comfort indices never act). The index values and
    their predicted extremes act always. Before the running estimates have ``min_time_s`` of
    data the index is waiting. The first-passage reliability (Zeng et al. 2015's dynamic
    reliability of the crossing under an earthquake) acts during an alert only: below its
    target REDUCE_SPEED, below its caution level CAUTION; unknown (too few degrees of
    freedom, or the ground motion ahead not recorded over the rest of the crossing: each
    index's reason said) ``reliability_unknown_during_alert``, with the look-ahead's
    target when that level is REDUCE_SPEED - an unknown reliability never reads as reliable.
    Without an alert it is reported, not acted on: from the track irregularity alone the
    calibrated bound reads below the target on trains the evaluated indices keep within
    their limits (README, "Dynamic reliability")."""
    t = cfg.indices
    h = t.hysteresis
    unknown_level = cfg.fail_safe.reliability_unknown_during_alert
    out = []
    unknown = []  # the indices whose reliability is unknown during the alert: one condition
    for s in states:
        if s.comfort_only:
            continue
        if not math.isfinite(s.predicted_ratio):
            out.append(_fixed(cfg.fail_safe.waiting, "waiting", f"{s.name}: not yet estimated"))
        elif not math.isfinite(s.reliability) and alert_active:
            unknown.append((s.name, s.reliability_why))
        rel = s.reliability if alert_active and math.isfinite(s.reliability) else None
        pred = s.predicted_ratio if math.isfinite(s.predicted_ratio) else 0.0

        level, reason = _demand(s, pred, rel, t, 1.0, 1.0)
        hold, hold_reason = _demand(s, pred, rel, t, h, h)
        hold = max(hold, level)
        if level == PROCEED and hold == PROCEED:
            continue
        out.append(
            Condition(
                max(level, PROCEED),
                hold,
                s.name,
                reason or hold_reason,
                target_speed_mps if REDUCE_SPEED in (level, hold) else math.nan,
            )
        )
    if unknown:
        out.append(
            Condition(
                unknown_level,
                unknown_level,
                "reliability_unknown",
                f"reliability unknown during an alert: {_grouped(unknown)}",
                target_speed_mps if unknown_level == REDUCE_SPEED else math.nan,
            )
        )
    return out


def _grouped(unknown: list[tuple[str, str]]) -> str:
    """'a, b (why); c' - the indices with the same reason said once."""
    order: dict[str, list[str]] = {}
    for name, why in unknown:
        order.setdefault(why, []).append(name)
    return "; ".join(", ".join(n) + (f" ({w})" if w else "") for w, n in order.items())


def alert_conditions(alerts: list[AlertSeen], cfg: PolicyConfig) -> list[Condition]:
    """The enabled alert rules against the alerts still active (threshold practice)."""
    out = []
    for rule in cfg.alert_rules:
        for a in alerts:
            if rule.trigger not in ("any", a.trigger):
                continue
            if a.pga_mps2 < rule.min_pga_mps2:
                continue
            if math.isfinite(rule.min_jma_intensity) and not (
                a.jma_intensity >= rule.min_jma_intensity
            ):
                continue
            out.append(
                _fixed(
                    rule.level,
                    f"alert_{a.trigger}",
                    f"alert rule: {a.trigger} at {a.station_id}, PGA {100 * a.pga_mps2:.0f} gal "
                    f"-> {LEVEL_NAMES[rule.level]}",
                )
            )
            break
    return out


def unsafe_reason(tried: list, target_mps: float) -> str:
    """Why the look-ahead's what-if at the current speed (among ``tried``) demands
    REDUCE_SPEED ('' if it is safe or was not run)."""
    current = next((w for w in tried if getattr(w, "current", False)), None)
    if current is None or current.safe:
        return ""
    name, ratio = max(current.peak_ratios.items(), key=lambda kv: kv[1])
    better = f"; {target_mps * 3.6:.0f} km/h keeps them lower" if target_mps > 0 else ""
    return (
        f"what-if at {current.speed_mps * 3.6:.0f} km/h: {name} predicted at "
        f"{100 * ratio:.0f} % of its limit{better}"
    )


def instant_conditions(answer) -> list[Condition]:
    """The instant table's target (:mod:`tstbi_ros.safety.instant`) while it stands for the
    what-ifs: REDUCE_SPEED to it, the reason saying it is the table's; none when the table
    finds the current speed meets the target, or cannot say."""
    if answer is None or not math.isfinite(answer.target_mps):
        return []
    return [Condition(REDUCE_SPEED, REDUCE_SPEED, INSTANT_CAUSE, answer.reason, answer.target_mps)]


def lookahead_conditions(current_unsafe: str, target_mps: float, cfg: PolicyConfig) -> list:
    """The look-ahead's own conditions: its what-if at the current speed unsafe (the reason
    given) -> REDUCE_SPEED to the target; no candidate safe (target 0) -> STOP."""
    if target_mps == 0.0:
        return [
            _fixed(
                STOP,
                "lookahead",
                f"no speed >= {cfg.lookahead.min_speed_kmh:g} km/h keeps the predicted "
                "indices within limits",
            )
        ]
    if current_unsafe and target_mps > 0.0:
        return [Condition(REDUCE_SPEED, REDUCE_SPEED, "lookahead", current_unsafe, target_mps)]
    return []
