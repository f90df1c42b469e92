"""Core records to messages and back, in one place (no node state): stamps and seconds, the
ground-motion block and alert, the advisory a node publishes or answers with, the safety
indices, the train's state.

Every builder sets every field: a default-initialised field must never reach a reader as
"all clear" (level 0 is PROCEED, status 0 is OK, quality 0 is OK). ``tests/ros/test_convert``
builds each message from a record whose values all differ from the defaults and checks that
no field is left at its default.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from tstbi_msgs.msg import (
    EarthquakeAlert,
    GroundMotion,
    LineStatus,
    SafetyIndex,
    SafetyIndices,
    SpeedAdvisory,
    TrainResponse,
    TrainState,
    TrainStatus,
)

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.control.braking import BrakingParams
from tstbi_ros.groundmotion.pwave import PWaveEstimate
from tstbi_ros.line.monitor import TrainView
from tstbi_ros.model.measurement import Evaluated
from tstbi_ros.safety.advisory import Advisory
from tstbi_ros.safety.indices import IndexState, ResponseSample
from tstbi_ros.safety.triggers import TRIGGER_NAMES


def seconds(stamp) -> float:
    """A ``builtin_interfaces/Time`` (or a header stamp) in seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def stamp_age_s(node, stamp) -> float:
    """Age of a header stamp on ``node``'s clock (s): one machine, or synchronised clocks (a
    replayed bag's old stamps read as stale, as they should)."""
    return node.get_clock().now().nanoseconds * 1e-9 - seconds(stamp)


def set_time(stamp, t_s: float) -> None:
    """Write ``t_s`` (s) into a ``builtin_interfaces/Time``; the nanoseconds never reach 1 s."""
    sec = math.floor(t_s)
    stamp.sec = int(sec)
    stamp.nanosec = min(round((t_s - sec) * 1e9), 999_999_999)


def time_msg(t_s: float) -> Time:
    out = Time()
    set_time(out, t_s)
    return out


def advisory_message(a: Advisory, train_id: str, stamp: Time) -> SpeedAdvisory:
    """The SpeedAdvisory for ``a``, decided at ``stamp``."""
    m = SpeedAdvisory()
    m.header.stamp = stamp
    m.header.frame_id = "line"
    m.train_id = train_id
    m.model_time_s = float(a.t_s)
    m.level = int(a.level)
    m.target_speed_mps = float(a.target_speed_mps)
    m.reason = a.reason
    m.causes = list(a.causes)
    m.sequence = int(a.sequence)
    m.latched = bool(a.latched)
    return m


def not_served_advisory(train_id: str, reason: str, stamp: Time) -> SpeedAdvisory:
    """What a node answers for a train it does not advise: STOP (target 0), the reason
    naming the train, no model time, sequence 0 (no advisory of this node's), not latched
    (nothing to acknowledge) - never a default-initialised PROCEED."""
    return advisory_message(
        Advisory(
            t_s=math.nan,
            level=AdvisoryLevel.STOP,
            target_speed_mps=0.0,
            reason=reason,
            causes=("train_not_served",),
            sequence=0,
            latched=False,
        ),
        train_id,
        stamp,
    )


def fill_block_message(msg: GroundMotion, block, epoch_s: float, sample_rate_hz: float) -> None:
    """``msg`` carries ``block`` (``groundmotion.blocks.Block``) of a stream whose sample 0 is
    at ``epoch_s`` on the record clock (the header stamp is the caller's)."""
    msg.header.frame_id = "line"
    msg.sample_rate_hz = sample_rate_hz
    msg.station_id = block.station_id
    msg.chainage_m = float(block.chainage_m)
    msg.first_sample_index = block.first_sample_index
    set_time(msg.first_sample_time, epoch_s + block.first_sample_index / sample_rate_hz)
    msg.accel_x = block.x
    msg.accel_y = block.y
    msg.accel_z = block.z
    msg.quality = block.quality
    msg.quality_detail = block.quality_detail
    msg.end_of_stream = block.end_of_stream


def alert_message(block, alert, epoch_s: float, sample_rate_hz: float) -> EarthquakeAlert:
    """The EarthquakeAlert for ``alert`` (``groundmotion.alerts.Alert``) fired in ``block``
    (the header stamp is the caller's)."""
    msg = EarthquakeAlert()
    msg.header.frame_id = "line"
    msg.station_id = block.station_id
    msg.chainage_m = block.chainage_m
    msg.trigger = alert.trigger
    msg.pga_mps2 = float(alert.pga_mps2)
    msg.jma_intensity = float(alert.jma_intensity)
    set_time(msg.trigger_time, epoch_s + alert.sample_index / sample_rate_hz)
    est = alert.estimate
    nan = math.nan
    msg.tau_c_s = est.tau_c_s if est else nan
    msg.p_d_m = est.p_d_m if est else nan
    msg.magnitude = est.magnitude if est else nan
    msg.magnitude_sigma = est.magnitude_sigma if est else nan
    msg.distance_km = est.distance_km if est else nan
    msg.predicted_pga_mps2 = est.pga_mps2 if est else nan
    msg.predicted_pga_sigma_log10 = est.sigma_log10 if est else nan
    msg.p_window_hv_ratio = est.hv_ratio if est else nan
    msg.p_onset_after_s = (
        max(0.0, (alert.sample_index - alert.onset_index) / sample_rate_hz) if est else nan
    )
    return msg


# EarthquakeAlert's prediction fields, in PWaveEstimate's order
PREDICTION_FIELDS = (
    "tau_c_s",
    "p_d_m",
    "magnitude",
    "magnitude_sigma",
    "distance_km",
    "predicted_pga_mps2",
    "predicted_pga_sigma_log10",
    "p_window_hv_ratio",
)


def alert_prediction(msg: EarthquakeAlert) -> tuple[PWaveEstimate | None, float, str]:
    """(the station's prediction or None, the P onset's seconds before the trigger time, what
    is wrong with the fields ('' when nothing)). A prediction is taken only whole: every field
    finite, the amounts positive (the H/V ratio at least 0); partly filled or out of range it
    is none, and said (it can only strengthen a decision, so none is the safe reading)."""
    values = tuple(float(getattr(msg, n)) for n in PREDICTION_FIELDS)
    onset = float(msg.p_onset_after_s)
    if all(math.isnan(v) for v in (*values, onset)) or all(v == 0 for v in (*values, onset)):
        return None, math.nan, ""
    positive = all(math.isfinite(v) and v > 0 for v in values[:-1])
    if not (positive and math.isfinite(values[-1]) and values[-1] >= 0) or not (
        math.isfinite(onset) and onset >= 0
    ):
        shown = ", ".join(f"{n} = {v}" for n, v in zip(PREDICTION_FIELDS, values, strict=True))
        return None, math.nan, f"prediction not taken: {shown}, p_onset_after_s = {onset}"
    return PWaveEstimate(*(float(v) for v in values)), onset, ""


def alert_values(msg: EarthquakeAlert) -> tuple[str, float, list[str]]:
    """(trigger name, PGA m/s^2, what is wrong with them) of a received alert: an unknown
    trigger is 'unknown', a PGA that is not a finite non-negative number is infinite (an
    alert is never weakened by a bad value: every rule fires)."""
    problems = []
    trigger = TRIGGER_NAMES.get(int(msg.trigger))
    if trigger is None:
        problems.append(f"unknown trigger {msg.trigger}")
    pga = float(msg.pga_mps2)
    if not (math.isfinite(pga) and pga >= 0):
        problems.append(f"pga_mps2 = {pga}")
        pga = math.inf
    return trigger or "unknown", pga, problems


def index_message(s: IndexState) -> SafetyIndex:
    """One index as the safety node publishes it (NaN reliability: unknown)."""
    ix = SafetyIndex()
    ix.name, ix.unit = s.name, s.unit
    ix.value, ix.limit, ix.peak_value = float(s.value), float(s.limit), float(s.peak_value)
    ix.peak_limit = float(s.peak_value / s.peak_ratio) if s.peak_ratio > 0 else ix.limit
    ix.car, ix.wheelset = max(s.car, 0), max(s.wheelset, 0)
    ix.side = int(s.side)
    ix.reliability = float(s.reliability)
    ix.comfort_only = bool(s.comfort_only)
    return ix


def indices_message(
    states: list[IndexState],
    *,
    train_id: str,
    limit_set: str,
    model_time_s: float,
    advisory_sequence: int,
    stamp: Time,
) -> SafetyIndices:
    """The indices evaluated on a trusted response (``valid``; untrusted input has none)."""
    m = SafetyIndices()
    m.header.stamp = stamp
    m.header.frame_id = "line"
    m.train_id = train_id
    m.model_time_s = float(model_time_s)
    m.limit_set = limit_set
    m.valid = True
    m.detail = ""
    m.advisory_sequence = int(advisory_sequence)
    m.indices = [index_message(s) for s in states]
    return m


def train_state_message(
    *,
    train_id: str,
    chainage_m: float,
    speed_mps: float,
    accel_mps2: float,
    model_time_s: float,
    braking: BrakingParams,
    stamp: Time,
) -> TrainState:
    """The train's state at ``model_time_s`` (along the line, chainage increasing), with the
    braking it applies."""
    m = TrainState()
    m.header.stamp = stamp
    m.header.frame_id = "line"
    m.train_id = train_id
    m.chainage_m = float(chainage_m)
    m.speed_mps = float(speed_mps)
    m.accel_mps2 = float(accel_mps2)
    m.direction = TrainState.DIRECTION_INCREASING
    m.model_time_s = float(model_time_s)
    m.service_brake_mps2 = float(braking.service_mps2)
    m.emergency_brake_mps2 = float(braking.emergency_mps2)
    m.brake_delay_s = float(braking.delay_s)
    return m


def braking_of(msg: TrainState) -> BrakingParams | None:
    """The braking a TrainState says its train applies (None: not said, or not rates)."""
    try:
        return BrakingParams(
            float(msg.service_brake_mps2),
            float(msg.emergency_brake_mps2),
            float(msg.brake_delay_s),
        )
    except ValueError:
        return None


def response_sample(msg: TrainResponse) -> ResponseSample:
    """The safety core's view of a TrainResponse: its 16 per-wheel / per-car arrays and the
    evaluation rules the simulator applied (low-pass, sliding window, wheel-load floor)."""
    return ResponseSample(
        t_s=float(msg.model_time_s),
        chainage_m=float(msg.train_chainage_m),
        speed_mps=float(msg.speed_mps),
        n_cars=int(msg.n_cars),
        p_n=np.asarray(msg.wheel_vertical_force_n, dtype=float),
        q_n=np.asarray(msg.wheel_lateral_force_n, dtype=float),
        p_static_n=np.asarray(msg.wheel_static_load_n, dtype=float),
        h_n=np.asarray(msg.wheelset_lateral_force_n, dtype=float),
        carbody_y_mps2=np.asarray(msg.carbody_accel_lateral_mps2, dtype=float),
        carbody_z_mps2=np.asarray(msg.carbody_accel_vertical_mps2, dtype=float),
        evaluated=Evaluated(
            np.asarray(msg.derailment_factor_2m, dtype=float),
            np.asarray(msg.derailment_factor_2m_peak, dtype=float),
            np.asarray(msg.wheel_unloading_lp, dtype=float),
            np.asarray(msg.wheel_unloading_lp_peak, dtype=float),
            np.asarray(msg.wheelset_lateral_force_2m_n, dtype=float),
            np.asarray(msg.wheelset_lateral_force_2m_peak_n, dtype=float),
            np.asarray(msg.wheel_climbing, dtype=np.uint8),
            float(msg.force_lowpass_hz),
            float(msg.sliding_window_m),
            float(msg.wheel_load_floor),
        ),
    )


def line_status_message(views: list[TrainView], now: float, stamp: Time) -> LineStatus:
    """The line monitor's ``LineStatus``: per train what it shows (:meth:`TrainView.shown`,
    STOP where it cannot vouch for the train), its newest state and the ages (``now``: the
    views' monotonic clock, s)."""
    out = LineStatus()
    out.header.stamp = stamp
    out.header.frame_id = "line"
    for v in views:
        level, reason = v.shown()
        s = TrainStatus()
        s.train_id = v.train_id
        s.chainage_m, s.speed_mps = v.chainage_m, v.speed_mps
        s.level = int(level)
        s.target_speed_mps = v.target_mps if level == v.level else math.nan
        s.reason = reason
        s.advisory_sequence = v.sequence
        s.advisory_live = v.live
        s.advisory_age_s = now - v.advisory_at if v.level is not None else math.nan
        s.state_age_s = now - v.state_at if math.isfinite(v.state_at) else math.nan
        out.trains.append(s)
    return out
