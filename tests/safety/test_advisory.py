"""The advisory policy: every trigger, escalation, hysteresis and hold, the STOP latch and
its acknowledgement, and the fail-safe paths."""

import math
from dataclasses import replace

import pytest

from tstbi_ros.criteria.errors import SafetyConfigError
from tstbi_ros.safety.advisory import AdvisoryPolicy
from tstbi_ros.safety.indices import IndexState
from tstbi_ros.safety.policy import CAUTION, PROCEED, REDUCE_SPEED, STOP, load_policy
from tstbi_ros.safety.triggers import (
    AlertSeen,
    Health,
    alert_conditions,
    health_conditions,
    index_conditions,
)

CFG = load_policy()
HEALTHY = Health(
    responses_seen=True, response_age_s=0.01, ground_motion_seen=True, ground_motion_age_s=0.01
)


def state(name="wheel_unloading", ratio=0.1, rel=1.0, pred=0.1, comfort=False):
    return IndexState(
        name, "1", 0.6 * ratio, 0.6, ratio, 0.6 * ratio, ratio, 2, 9, 1, rel, pred, comfort
    )


def conds(states, health=HEALTHY, target=math.nan, alerts=()):
    return (
        health_conditions(health, CFG)
        + index_conditions(states, CFG, target)
        + alert_conditions(list(alerts), CFG)
    )


def new_policy():
    return AdvisoryPolicy(CFG.indices.hold_s, health_conditions(Health(), CFG)[0])


def test_never_proceed_before_the_pipeline_is_healthy():
    pol = new_policy()
    assert pol.current.level == CAUTION
    assert pol.update(0.0, conds([], Health())) is None  # still waiting: CAUTION stays
    c = conds([], replace(HEALTHY, ground_motion_seen=False))
    assert [x.cause for x in c] == ["waiting"] and c[0].level == CAUTION
    # indices not yet estimated: waiting as well
    assert any(x.cause == "waiting" for x in conds([state(rel=math.nan, pred=math.nan)]))
    # healthy: PROCEED only after the hold time
    assert pol.update(1.0, conds([state()])) is None
    a = pol.update(1.0 + CFG.indices.hold_s, conds([state()]))
    assert a.level == PROCEED and a.sequence == 1


@pytest.mark.parametrize(
    ("kw", "level"),
    [
        ({"ratio": 1.05}, STOP),
        ({"ratio": 0.92}, REDUCE_SPEED),
        ({"pred": 1.1}, REDUCE_SPEED),
        ({"rel": 0.95}, REDUCE_SPEED),
        ({"ratio": 0.75}, CAUTION),
        ({"pred": 0.85}, CAUTION),
        ({"rel": 0.998}, CAUTION),
        ({"ratio": 0.5}, PROCEED),
    ],
)
def test_index_triggers(kw, level):
    c = index_conditions([state(**kw)], CFG, alert_active=True)
    assert max((x.level for x in c), default=PROCEED) == level
    if level > PROCEED:
        assert "wheel_unloading" in c[0].reason


@pytest.mark.parametrize(
    ("kw", "level"),
    [
        ({"ratio": 1.05}, STOP),
        ({"ratio": 0.92}, REDUCE_SPEED),
        ({"pred": 1.1}, REDUCE_SPEED),
        ({"rel": 0.95}, PROCEED),
        ({"ratio": 0.75}, CAUTION),
        ({"pred": 0.85}, CAUTION),
        ({"rel": 0.998}, PROCEED),
    ],
)
def test_without_an_alert_the_reliability_is_not_acted_on(kw, level):
    """Without an alert the index values and their predicted extremes act alone: the
    calibrated bound reads below the target from the track irregularity alone."""
    c = index_conditions([state(**kw)], CFG)
    assert max((x.level for x in c), default=PROCEED) == level


def test_an_unknown_reliability_during_an_alert_reduces_speed_to_the_lookahead_target():
    """Too few degrees of freedom for a reliability: during an alert REDUCE_SPEED (the
    policy's ``reliability_unknown_during_alert``) to the look-ahead's target, pending
    without one; without an alert nothing."""
    unknown = state(rel=math.nan, pred=0.2)
    assert index_conditions([unknown], CFG) == []
    c = index_conditions([unknown], CFG, 72.0, alert_active=True)
    assert [x.cause for x in c] == ["reliability_unknown"] and c[0].level == REDUCE_SPEED
    assert c[0].target_speed_mps == 72.0 and "wheel_unloading" in c[0].reason
    pending = index_conditions([unknown], CFG, alert_active=True)[0]
    assert pending.level == REDUCE_SPEED and math.isnan(pending.target_speed_mps)
    # a CAUTION policy carries no target
    caution = replace(CFG, fail_safe=replace(CFG.fail_safe, reliability_unknown_during_alert=1))
    c = index_conditions([unknown], caution, 72.0, alert_active=True)
    assert c[0].level == CAUTION and math.isnan(c[0].target_speed_mps)
    # the value still acts whatever the reliability
    assert max(x.level for x in index_conditions([state(rel=math.nan, ratio=1.1)], CFG)) == STOP
    # several unknown: one condition that names each (one line for the operator)
    both = [unknown, state("derailment_factor", rel=math.nan, pred=0.2)]
    c = index_conditions(both, CFG, 72.0, alert_active=True)
    assert [x.cause for x in c] == ["reliability_unknown"]
    assert c[0].reason.endswith("wheel_unloading, derailment_factor"), c[0].reason


def test_comfort_indices_never_act():
    assert index_conditions([state("carbody_accel_lateral", ratio=3.0, comfort=True)], CFG) == []


def test_escalation_is_immediate_and_deescalation_needs_hold_and_hysteresis():
    pol = new_policy()
    a = pol.update(0.0, conds([state(ratio=0.95)], target=50.0))
    assert a.level == REDUCE_SPEED and a.target_speed_mps == 50.0 and "wheel_unloading" in a.causes
    # a lower target is applied at once; a higher one is not
    assert pol.update(0.1, conds([state(ratio=0.95)], target=40.0)).target_speed_mps == 40.0
    assert pol.update(0.2, conds([state(ratio=0.95)], target=70.0)) is None
    # below the raising threshold (0.9) but above the clearing one (0.9 x 0.85): held
    for k in range(100):
        assert pol.update(0.3 + 0.1 * k, conds([state(ratio=0.8)], target=70.0)) is None
    # clear: needs hold_s below the clearing thresholds, a blip restarts the hold
    assert pol.update(20.0, conds([state(ratio=0.3)])) is None
    assert pol.update(22.0, conds([state(ratio=0.3)])) is None
    assert pol.update(22.5, conds([state(ratio=0.8)])) is None  # blip: back above 0.765
    assert pol.update(24.0, conds([state(ratio=0.3)])) is None
    a = pol.update(24.0 + CFG.indices.hold_s, conds([state(ratio=0.3)]))
    assert a.level == PROCEED and math.isnan(a.target_speed_mps)


def test_stop_latches_until_acknowledged_and_subsided():
    pol = new_policy()
    stop = pol.update(0.0, conds([state(ratio=1.2)]))
    assert stop.level == STOP and stop.latched and stop.target_speed_mps == 0.0
    # conditions clear: the latch holds however long
    assert pol.update(100.0, conds([state()])) is None
    ok, msg, _ = pol.acknowledge(stop.sequence + 5, True, "", "op")
    assert not ok and "not the latched STOP" in msg
    ok, msg, _ = pol.acknowledge(stop.sequence, False, "GM08 peak 50 gal", "op")
    assert not ok and "not subsided: GM08 peak 50 gal" in msg
    ok, msg, adv = pol.acknowledge(stop.sequence, True, "", "operator-7")
    assert ok and adv.level == STOP and not adv.latched and "operator-7" in adv.reason
    ok, msg, _ = pol.acknowledge(adv.sequence, True, "", "op")
    assert not ok and "no latched STOP" in msg
    # released: it de-escalates after the hold like any level
    assert pol.update(101.0, conds([state()])) is None
    a = pol.update(101.0 + CFG.indices.hold_s, conds([state()]))
    assert a.level == PROCEED


@pytest.mark.parametrize(
    ("health", "cause", "level"),
    [
        (replace(HEALTHY, response_age_s=2.0), "simulator_silent", CAUTION),
        (replace(HEALTHY, response_age_s=2.0, alert_active=True), "simulator_silent", STOP),
        (
            replace(HEALTHY, response_status=1, response_detail="GM08 silent"),
            "simulator_degraded",
            CAUTION,
        ),
        (replace(HEALTHY, response_status=2, response_detail="NaN"), "simulator_diverged", STOP),
        (replace(HEALTHY, ground_motion_age_s=3.0), "ground_motion_stale", CAUTION),
        (
            replace(HEALTHY, ground_motion_age_s=3.0, alert_active=True),
            "ground_motion_stale",
            STOP,
        ),
        (
            replace(HEALTHY, response_problem="wheel_vertical_force_n[3] = nan"),
            "invalid_response",
            STOP,
        ),
        (replace(HEALTHY, train_state_problem="speed -3 m/s"), "invalid_train_state", CAUTION),
        (replace(HEALTHY, limit_set_error="unknown limit set 'x'"), "unknown_limit_set", STOP),
        (
            replace(HEALTHY, train_state_seen=True, train_state_age_s=1.5, alert_active=True),
            "train_state_silent",
            STOP,
        ),
        (
            replace(HEALTHY, train_state_seen=True, train_state_age_s=1.5),
            "train_state_silent",
            CAUTION,
        ),
        # the streams have ended and the simulator with them: the train node, which reports on
        # each response, goes quiet too - the end of data (never PROCEED), not a train lost
        (
            replace(
                HEALTHY,
                streams_ended=True,
                response_age_s=2.0,
                train_state_seen=True,
                train_state_age_s=1.5,
                alert_active=True,
            ),
            "end_of_data",
            CAUTION,
        ),
        # a train node silent while the simulator still responds: lost, whatever the streams
        (
            replace(
                HEALTHY,
                streams_ended=True,
                train_state_seen=True,
                train_state_age_s=1.5,
                alert_active=True,
            ),
            "train_state_silent",
            STOP,
        ),
    ],
)
def test_fail_safe_paths(health, cause, level):
    c = health_conditions(health, CFG)
    assert [x.cause for x in c] == [cause]
    assert c[0].level == level == c[0].hold_level
    pol = new_policy()
    pol.update(0.0, conds([state()]))
    a = pol.update(0.1, conds([state()], health))
    assert (a.level if a else pol.current.level) == level
    if a:
        assert cause in a.causes and a.reason


def test_alert_rules_are_off_by_default_and_act_when_enabled(tmp_path):
    alert = AlertSeen("accel_threshold", "GM00", 0.45, 4.2)
    assert alert_conditions([alert], CFG) == []
    from importlib import resources

    text = (resources.files("tstbi_ros") / "data/safety/policy.toml").read_text()
    f = tmp_path / "policy.toml"
    f.write_text(text.replace("enabled = false", "enabled = true"))
    cfg = load_policy(f)
    c = alert_conditions([alert], cfg)
    assert len(c) == 1 and c[0].level == STOP and "45 gal" in c[0].reason
    assert alert_conditions([replace(alert, pga_mps2=0.2)], cfg) == []  # below 40 gal
    assert alert_conditions([replace(alert, trigger="p_wave")], cfg) == []
    f.write_text(text.replace('level = "STOP"', 'level = "HALT"'))
    with pytest.raises(SafetyConfigError, match="level 'HALT'"):
        load_policy(f)
    f.write_text(text.replace("hold_s = 3.0", "hold_s = -1"))
    with pytest.raises(SafetyConfigError, match=r"\[indices\]: hold_s = -1"):
        load_policy(f)
