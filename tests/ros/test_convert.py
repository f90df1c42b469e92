"""Every message a node builds sets every field: built from records whose values all differ
from the message's defaults, no field is left at its default (level 0 is PROCEED, quality 0
is OK: a forgotten field would read as "all clear"). And what a node answers for a train it
does not serve is a STOP."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.safety.advisory import Advisory
from tstbi_ros.safety.indices import IndexState

AUTH = {"auth_key_id", "auth_counter", "auth_tag"}  # set by the node's signing (below)


def _default_fields(msg, default, prefix: str = "") -> list[str]:
    """The fields of ``msg`` (recursively) still equal to those of a default ``default``
    (but the authentication fields, which the node's signing sets)."""
    out = []
    for name in msg.get_fields_and_field_types():
        if name in AUTH:
            continue
        value, base = getattr(msg, name), getattr(default, name)
        if hasattr(value, "get_fields_and_field_types"):
            out += _default_fields(value, base, f"{prefix}{name}.")
            continue
        if isinstance(value, float) and math.isnan(value):
            continue  # NaN is never a default (0.0)
        same = (
            np.array_equal(np.asarray(value), np.asarray(base))
            if not isinstance(value, str)
            else value == base
        )
        if same:
            out.append(prefix + name)
    return out


def _stamp():
    from tstbi_ros.ros.convert import time_msg

    return time_msg(1_797_000_000.25)


def test_seconds_and_time_round_trip():
    from tstbi_ros.ros.convert import seconds, time_msg

    for t in (0.0, 0.999_999_999_9, 12.5, 1_797_000_000.123456789):
        m = time_msg(t)
        assert 0 <= m.nanosec < 1_000_000_000
        assert seconds(m) == pytest.approx(t, abs=1e-9)


def test_the_advisory_message_sets_every_field():
    from tstbi_msgs.msg import SpeedAdvisory

    from tstbi_ros.ros.convert import advisory_message

    a = Advisory(AdvisoryLevel.STOP, 0.5, "why", ("derailment_factor",), 7, True, 3.25)
    m = advisory_message(a, "T1", _stamp())
    assert _default_fields(m, SpeedAdvisory()) == []


def test_a_train_not_served_gets_a_stop_naming_it():
    from tstbi_msgs.msg import SpeedAdvisory

    from tstbi_ros.ros.convert import not_served_advisory

    m = not_served_advisory("T9", "no advisory for train 'T9' here", _stamp())
    assert m.level == SpeedAdvisory.STOP and m.target_speed_mps == 0.0
    assert m.train_id == "T9" and "T9" in m.reason and m.causes == ["train_not_served"]
    assert math.isnan(m.model_time_s)
    # target 0 (a STOP's), sequence 0 and not latched are deliberate here (no advisory of
    # this node's, nothing to acknowledge); everything else is set
    assert set(_default_fields(m, SpeedAdvisory())) == {"target_speed_mps", "sequence", "latched"}


def test_the_indices_message_sets_every_field():
    from tstbi_msgs.msg import SafetyIndex, SafetyIndices

    from tstbi_ros.ros.convert import indices_message

    state = IndexState(
        name="derailment_factor",
        unit="1",
        value=0.4,
        limit=0.8,
        ratio=0.5,
        peak_value=0.6,
        peak_ratio=0.75,
        car=2,
        wheelset=5,
        side=1,
        reliability=0.97,
        predicted_ratio=0.9,
        comfort_only=True,
    )
    m = indices_message(
        [state],
        train_id="T1",
        limit_set="default",
        model_time_s=2.5,
        advisory_sequence=4,
        stamp=_stamp(),
    )
    # `detail` is empty because the indices are valid (untrusted input has no indices)
    assert _default_fields(m, SafetyIndices()) == ["detail"]
    assert m.valid
    assert _default_fields(m.indices[0], SafetyIndex()) == []


def test_the_train_state_message_sets_every_field():
    from tstbi_msgs.msg import TrainState

    from tstbi_ros.control.braking import BrakingParams
    from tstbi_ros.ros.convert import braking_of, train_state_message

    braking = BrakingParams(0.4, 0.9, 0.6)
    m = train_state_message(
        train_id="T1",
        chainage_m=12.0,
        speed_mps=80.0,
        accel_mps2=-0.5,
        model_time_s=3.5,
        braking=braking,
        stamp=_stamp(),
    )
    assert _default_fields(m, TrainState()) == []
    assert braking_of(m) == braking and braking_of(TrainState()) is None  # 0: not said


def test_the_line_status_message_sets_every_field_and_stop_where_unknown():
    from tstbi_msgs.msg import LineStatus, TrainStatus

    from tstbi_ros.line.monitor import TrainView
    from tstbi_ros.ros.convert import line_status_message

    seen = TrainView("T1", live=True, chainage_m=120.0, speed_mps=80.0, state_at=9.5)
    seen.advise(AdvisoryLevel.REDUCE_SPEED, 72.0, "what-if", 4, 9.0)
    m = line_status_message([seen, TrainView("T2")], 10.0, _stamp())
    assert _default_fields(m, LineStatus()) == []
    assert _default_fields(m.trains[0], TrainStatus()) == []
    assert (m.trains[0].advisory_age_s, m.trains[0].state_age_s) == (1.0, 0.5)
    unknown = m.trains[1]
    assert unknown.level == AdvisoryLevel.STOP and "treat as STOP" in unknown.reason
    assert math.isnan(unknown.target_speed_mps) and math.isnan(unknown.advisory_age_s)


def test_the_ground_motion_and_alert_messages_set_every_field():
    from tstbi_msgs.msg import EarthquakeAlert, GroundMotion

    from tstbi_ros.ros.convert import alert_message, fill_block_message

    block = SimpleNamespace(
        station_id="GM08",
        chainage_m=256.0,
        first_sample_index=40,
        x=np.full(10, 0.1),
        y=np.full(10, 0.2),
        z=np.full(10, 0.3),
        quality=2,
        quality_detail="clipped",
        end_of_stream=True,
    )
    m = GroundMotion()
    m.header.stamp = _stamp()  # the caller's
    fill_block_message(m, block, 1_797_000_000.0, 200.0)
    assert _default_fields(m, GroundMotion()) == []
    # a block's quality is whatever the block says: an OK block says 0, and 0 is OK only
    # because the block said it (tests/groundmotion check the blocks' own quality)
    from tstbi_ros.groundmotion.pwave import PWaveEstimate

    est = PWaveEstimate(2.0, 0.01, 6.5, 0.41, 30.0, 1.2, 0.3, 0.6)
    alert = SimpleNamespace(
        trigger=1, pga_mps2=0.5, jma_intensity=3.5, sample_index=44, estimate=est, onset_index=4
    )
    a = alert_message(block, alert, 1_797_000_000.0, 200.0)
    a.header.stamp = _stamp()
    assert _default_fields(a, EarthquakeAlert()) == []


def test_an_alerts_prediction_is_taken_whole_or_not_at_all():
    """The P-wave prediction travels field for field; none reads as none (NaN, or a default
    message's zeros), and a partly filled or out-of-range one is refused and said - it can only
    strengthen a decision, so refusing it is the safe reading."""
    from tstbi_msgs.msg import EarthquakeAlert

    from tstbi_ros.groundmotion.pwave import PWaveEstimate
    from tstbi_ros.ros.convert import alert_message, alert_prediction

    block = SimpleNamespace(station_id="EW54", chainage_m=-54000.0)
    est = PWaveEstimate(2.0, 0.01, 6.5, 0.41, 30.0, 1.2, 0.3, 0.6)
    alert = SimpleNamespace(
        trigger=3, pga_mps2=0.1, jma_intensity=2.0, sample_index=800, estimate=est, onset_index=200
    )
    msg = alert_message(block, alert, 0.0, 200.0)
    assert alert_prediction(msg) == (est, 3.0, "")
    none = alert_message(block, SimpleNamespace(**{**vars(alert), "estimate": None}), 0.0, 200.0)
    assert alert_prediction(none) == (None, pytest.approx(math.nan, nan_ok=True), "")
    assert alert_prediction(EarthquakeAlert())[0] is None
    msg.magnitude = math.inf
    got, _, problem = alert_prediction(msg)
    assert got is None and "magnitude = inf" in problem
    msg.magnitude, msg.p_d_m = 6.5, -0.01
    assert alert_prediction(msg)[0] is None


def test_signing_sets_the_authentication_fields_and_any_change_is_found(keys):
    """ros/auth.py over the CDR bytes: a signed block verifies once; changed in any field,
    or sent again, it does not."""
    from tstbi_msgs.msg import GroundMotion

    from tstbi_ros.ros.auth import MessageAuth

    signer, receiver = MessageAuth(str(keys)), MessageAuth(str(keys))
    m = GroundMotion(station_id="GM00", sample_rate_hz=200.0, first_sample_index=10)
    m.accel_x = m.accel_y = m.accel_z = [0.1] * 10
    signer.sign(m, "station:GM00")
    assert m.auth_key_id == "station:GM00" and m.auth_counter > 0 and len(m.auth_tag) == 32
    check = {"expected": "station:GM00", "channel": "/ground_motion"}
    changed = GroundMotion(**{f: getattr(m, f) for f in m.get_fields_and_field_types()})
    changed.accel_y = [0.0] * 10
    assert "does not verify" in receiver.problem(changed, **check)
    assert receiver.problem(m, **check) == ""
    assert "replayed" in receiver.problem(m, **check)
    assert "not 'station:GM08'" in receiver.problem(m, expected="station:GM08", channel="/x")
    assert MessageAuth("").problem(m, **check) == ""  # unauthenticated: nothing verified


def test_a_train_response_becomes_the_cores_sample_field_for_field():
    """Every array and rule of a TrainResponse reaches the safety core's ResponseSample (each
    filled with values of its own, so a field read from the wrong one shows)."""
    from tstbi_msgs.msg import TrainResponse

    from tstbi_ros.ros.convert import response_sample

    msg = TrainResponse()
    msg.model_time_s, msg.train_chainage_m, msg.speed_mps, msg.n_cars = 1.25, 42.0, 80.0, 2
    arrays = {}
    k = 0
    for name, kind in msg.get_fields_and_field_types().items():
        if kind == "sequence<double>":
            k += 1
            arrays[name] = [float(k), float(k) + 0.5]
            setattr(msg, name, arrays[name])
    msg.wheel_climbing = [1, 0]
    msg.force_lowpass_hz, msg.sliding_window_m, msg.wheel_load_floor = 20.0, 2.0, 0.1
    s = response_sample(msg)
    assert (s.t_s, s.chainage_m, s.speed_mps, s.n_cars) == (1.25, 42.0, 80.0, 2)
    pairs = {
        "p_n": "wheel_vertical_force_n",
        "q_n": "wheel_lateral_force_n",
        "p_static_n": "wheel_static_load_n",
        "h_n": "wheelset_lateral_force_n",
        "carbody_y_mps2": "carbody_accel_lateral_mps2",
        "carbody_z_mps2": "carbody_accel_vertical_mps2",
    }
    for field, name in pairs.items():
        assert getattr(s, field).tolist() == arrays[name], field
    ev = s.evaluated
    got = [np.asarray(v).tolist() for v in vars(ev).values() if isinstance(v, np.ndarray)]
    for name in (
        "derailment_factor_2m",
        "derailment_factor_2m_peak",
        "wheel_unloading_lp",
        "wheel_unloading_lp_peak",
        "wheelset_lateral_force_2m_n",
        "wheelset_lateral_force_2m_peak_n",
    ):
        assert arrays[name] in got, name
    assert [1, 0] in got
    assert tuple(v for v in vars(ev).values() if isinstance(v, float)) == (20.0, 2.0, 0.1)
