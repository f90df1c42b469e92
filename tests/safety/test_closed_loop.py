"""The closed loop without ROS (issue 6): the braking plans the look-ahead assumes, the
early-warning forecast of the bridge's motion from a station up the line, and the closed
loop against the open loop on the early-warning scenario."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import tstbi

from tstbi_ros.control.braking import BrakingPlan
from tstbi_ros.model.simulation import TrainPath
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.policy import load_policy

pytestmark = pytest.mark.slow  # end to end: `make test`, not `make test-fast`


def test_braking_plan_is_the_train_nodes_braking():
    """Hold for the delay, brake at a constant rate to the target, hold: position, time and
    the speed profile agree with each other and with the closed form."""
    plan = BrakingPlan(
        t_now=2.0, x_now=-1000.0, v_now=80.0, target_mps=60.0, decel_mps2=0.5, delay_s=0.5
    )
    # braking from 2.5 s to 42.5 s; then 60 m/s
    assert plan.position_at(2.5) == pytest.approx(-1000.0 + 40.0)
    x_end_braking = -1000.0 + 40.0 + (80.0 + 60.0) / 2 * 40.0
    assert plan.position_at(42.5) == pytest.approx(x_end_braking)
    assert plan.position_at(52.5) == pytest.approx(x_end_braking + 600.0)
    for t in (2.0, 2.3, 10.0, 42.5, 50.0):
        assert plan.time_at(plan.position_at(t)) == pytest.approx(t, abs=1e-9)
    times, speeds = plan.profile(5.0)  # what-if time 0 = model time 5 s
    path = TrainPath(plan.position_at(5.0), times, speeds)
    for t in np.linspace(0.0, 50.0, 11):
        expected = max(60.0, 80.0 - 0.5 * max(0.0, t + 5.0 - 2.5))
        assert path.speed(t) == pytest.approx(expected)
    stop = BrakingPlan(0.0, -100.0, 20.0, 0.0, 1.0, 0.0)  # stands after 200 m
    assert stop.position_at(100.0) == pytest.approx(100.0)
    assert math.isinf(stop.time_at(150.0))


def test_forecast_from_a_station_up_the_line():
    """With wave passage known, the bridge station's future is the early station's past,
    shifted by the difference of the arrival delays; without it, persistence."""
    fs = 200.0
    delays = (0.0, 3.0)  # the waves reach station B 3 s after station A
    rng = np.random.default_rng(0)
    motion = rng.normal(size=(int(10 * fs), 3))
    shift = int(3 * fs)
    for known in (delays, None):
        rec = StationRecords([("A", -9000.0), ("B", 0.0)], fs, wave_delays_s=known)
        n = int(5 * fs)  # 5 s of stream: A has seen the motion for 5 s, B for 2 s
        b = np.vstack([np.zeros((shift, 3)), motion])[:n]
        rec.add("A", 0, *motion[:n].T)
        rec.add("B", 0, *b.T)
        acc = rec.support_accelerations(0.0, 7.0, np.array([0.0]), 2.0)
        future = acc[n : int(7 * fs), 0]  # lateral at B from 5 s to 7 s
        if known:
            np.testing.assert_allclose(future, motion[n - shift : int(7 * fs) - shift, 1])
        else:  # the last 2 s of B repeat
            np.testing.assert_allclose(future[: int(2 * fs)], b[n - int(2 * fs) : n, 1])


def test_early_warning_closed_loop_keeps_the_indices_within_limits():
    """Issue 6: the train at 300 km/h meets El Centro on the bridge (Zeng et al.'s 2015 case) with
    18 s of warning from a station up the line: 0.225 g lateral (0.3 g on its larger, along-
    line component). At constant speed it exceeds its limits; in closed loop the alert
    reduces the speed at once (the reliability is unknown: the simulator has run for 1.4 s)
    to the look-ahead's target, the what-ifs on the forecast motion find the current speed
    unsafe and the target safe before the train reaches the bridge, and the peaks stay within
    the limits (at 0.3 g lateral they do not). Decisions at once (no compute latency): ~20 s
    of one core."""
    from tstbi_ros.safety.closed_loop import compare_loops

    res = compare_loops(scenario="early_warning", pga_g=0.225, speed_kmh=300.0)
    safety = ("derailment_factor", "wheel_unloading", "wheelset_lateral_force")
    open_, closed = res["open_loop"], res["closed_loop"]
    assert open_["crossed"] and closed["crossed"]  # both crossings complete
    assert max(open_["peak_ratios"][k] for k in safety) > 1.0, open_["peak_ratios"]
    assert all(closed["peak_ratios"][k] < 1.0 for k in safety), closed["peak_ratios"]
    acts = [a for a in closed["advisories"] if a["level"] in ("REDUCE_SPEED", "STOP")]
    alert_s = 1.4  # the early station's 40 gal alert
    assert acts and math.isclose(acts[0]["model_time_s"], alert_s, abs_tol=0.02), acts
    assert "reliability unknown during an alert" in acts[0]["reason"], acts[0]
    assert acts[0]["target_speed_kmh"] == 260.0  # the look-ahead's, answered at once here
    # long before the train is on the bridge (it would reach it at 18 s) the what-if at the
    # current speed is unsafe, the target safe: it stands
    early = [la for la in closed["lookaheads"] if la["model_time_s"] < 10.0]
    assert any(not w["safe"] for la in early for w in la["what_ifs"] if w["current"]), early
    assert all(la["target_kmh"] == 260.0 for la in closed["lookaheads"])
    assert closed["final_speed_kmh"] <= 260.0 + 1e-6  # braking did the work
    assert_instant_never_above_the_what_ifs(res)


def assert_instant_never_above_the_what_ifs(res: dict) -> None:
    """At every search during an alert, what the packaged instant table would send against
    what the what-ifs then find. The what-ifs' answer: the train's speed where their what-if at
    it ran and was safe (no reduction), otherwise their target - or, where they find no speed
    safe (STOP), the lowest candidate, the lowest a REDUCE_SPEED asks for (their STOP takes
    over at once when they answer). A table's reduction is to at most that; where the table
    finds the train's speed meets its target, the what-if at that speed (where one ran) is
    safe."""
    assert "sha256" in res["instant_table"], res["instant_table"]
    closed = res["closed_loop"]
    searches = {la["model_time_s"]: la for la in closed["lookaheads"]}
    floor = load_policy().lookahead.min_speed_kmh
    assert closed["instant"], "no search during an alert"
    for i in closed["instant"]:
        la = searches[i["model_time_s"]]
        assert i["target_kmh"] is not None, i  # the table answers within its speeds
        current = [w for w in la["what_ifs"] if w["current"]]
        if current and all(w["safe"] for w in current):
            theirs = i["speed_kmh"]
        else:
            theirs = la["target_kmh"] if la["target_kmh"] > 0 else floor
        if i["target_kmh"] < i["speed_kmh"] - 1e-9:  # the table reduces
            assert i["target_kmh"] <= theirs + 1e-9, (i, la)
        else:
            assert all(w["safe"] for w in current), (i, la)


def test_the_instant_table_is_never_above_the_what_ifs_on_the_demo_crossing():
    """The demo's crossing (El Centro 0.3 g lateral, 300 km/h, the 8-car train): what the
    instant table would send at each search during the alert is at most the target the
    what-ifs then find."""
    from tstbi_ros.safety.closed_loop import compare_loops

    assert_instant_never_above_the_what_ifs(compare_loops())


def test_closed_loop_command_prints_both_loops():
    """``tstbi closed-loop`` on the default crossing: both loops, their advisories and the
    peaks (the seed case: REDUCE_SPEED then STOP, the peak H over its limit either way)."""
    r = tstbi("closed-loop", "--no-lookahead", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout)
    for name in ("open_loop", "closed_loop"):
        levels = [a["level"] for a in res[name]["advisories"]]
        assert levels[0] == "CAUTION" and "STOP" in levels, levels
        assert res[name]["peak_ratios"]["wheelset_lateral_force"] > 1.0
    assert res["closed_loop"]["final_speed_kmh"] < res["open_loop"]["final_speed_kmh"]


def test_the_lookahead_plan_brakes_as_the_train_node():
    """The look-ahead's closed-form plan and the train node's stepped braking are two
    descriptions of one REDUCE_SPEED: the same parameters (both read data/control/braking.toml)
    and the same trajectory, within 2 cm over 50 s."""
    from tstbi_ros.control.braking import REDUCE_SPEED, TrainControl, default_braking
    from tstbi_ros.safety.lookahead import LookaheadSetup, build_lookahead

    params = default_braking()
    assert (
        build_lookahead(LookaheadSetup(None, "default", None, None, "none", 1, -5.0)).braking
        == params
    )
    plan = BrakingPlan(0.0, -1000.0, 80.0, 60.0, params.service_mps2, params.delay_s)
    train = TrainControl(params, -1000.0, 80.0)
    train.advise(0.0, REDUCE_SPEED, 60.0)
    for t in np.arange(0.5, 50.0, 0.5):
        train.advance(t)
        assert train.x == pytest.approx(plan.position_at(t), abs=0.02), t
