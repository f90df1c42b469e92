"""What a receiver checks of a TrainState (control/train_state.py), the one rule of the
simulator and the safety node: the kinematics on model time, so a model slower than real
time raises no false alarm, and a real jump is caught."""

from __future__ import annotations

import math

import pytest

from tstbi_ros.control.train_state import TrainStateCheck

V = 83.0


def _check() -> TrainStateCheck:
    return TrainStateCheck("T1", max_speed_mps=117.0, max_age_s=0.5)


def test_a_lagging_model_raises_no_false_alarm():
    """States every 0.05 s of model time while the model runs at a third of real time: their
    stamps are 0.15 s apart (the rule on stamps said "chainage jumped" at each); on model
    time they follow their own kinematics."""
    check = _check()
    for k in range(200):
        t = 0.05 * k
        x = -5.0 + V * t
        wall_age = 0.1 + 0.1 * (k % 3)  # stamps late by varying amounts, all fresh
        assert check.check("T1", x, V, t, wall_age) == "", k


def test_braking_states_follow_on_the_trapezoid_rule():
    check = _check()
    v, x = V, 0.0
    for k in range(100):
        t = 0.05 * k
        assert check.check("T1", x, v, t, 0.0) == ""
        v_next = max(v - 1.0 * 0.05, 0.0)
        x += 0.5 * (v + v_next) * 0.05
        v = v_next


@pytest.mark.parametrize(
    ("chainage_m", "speed_mps", "model_time_s", "problem"),
    [
        (100.0 + V * 0.05 + 300.0, V, 0.05, "chainage jumped +300.0 m against the speed over"),
        (100.0, V, -0.05, "model time went back from 0.000 s to -0.050 s"),
        (100.0, -3.0, 0.05, "speed -3.0 m/s is negative"),
        (100.0, V, math.nan, "model_time_s nan s not finite"),
    ],
)
def test_what_is_not_believed(chainage_m, speed_mps, model_time_s, problem):
    check = _check()
    assert check.check("T1", 100.0, V, 0.0, 0.0) == ""
    assert problem in check.check("T1", chainage_m, speed_mps, model_time_s, 0.0)
    # the last believed state stays: the next consistent one is believed
    assert check.check("T1", 100.0 + V * 0.1, V, 0.1, 0.0) == ""


def test_stale_and_future_stamps_and_other_trains():
    check = _check()
    assert "stale" in check.check("T1", 0.0, V, 0.0, 0.7)
    assert "in the future" in check.check("T1", 0.0, V, 0.0, -0.7)
    assert "is not 'T1'" in check.check("T2", 0.0, V, 0.0, 0.0)
