"""The decider takes whole inputs, so that the safety node and ``tstbi closed-loop`` drive it
alike: a ground block goes to the records through it (a contradiction of a block kept is a
conflict, a station live on the clock of its newest sample), an alert's arrival at the bridge
comes from the layout, a response says whether it was trusted and evaluated, and the
look-ahead is busy from the request it issues to the answer (or the failure)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from tstbi_ros.groundmotion.station_input import CONFLICT
from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import IndexState
from tstbi_ros.safety.policy import load_policy

FS = 200.0


def _decider(**kw):
    # up the line at -2 km (its waves 4 s before the bridge's), on the bridge at 100 m
    records = StationRecords([("UP", -2000.0), ("B", 100.0)], FS, wave_delays_s=(0.0, 4.0))
    state = IndexState("wheel_unloading", "1", 0.1, 0.6, 0.17, 0.1, 0.17, 0, 0, 0, 1.0, 0.2, False)
    monitor = SimpleNamespace(update=lambda sample, drive=None: [state])
    return records, Decider(load_policy(), records, monitor, bridge_end_m=500.0, **kw)  # type: ignore[arg-type]


def test_a_ground_block_is_offered_and_its_station_live_on_its_newest_sample():
    records, d = _decider(clock=lambda t: 100.0 + t)  # the driver's clock: 100 s + sample time
    y = np.full(20, 0.1)
    offer = d.ground_block("B", 40, np.zeros(20), y, np.zeros(20))
    assert offer.accepted
    assert d.gm_last_at["B"] == 100.0 + 60 / FS  # samples 40..59: newest ends at 60 / fs
    # the same samples with other values from a second writer: a conflict, the station not
    # trusted
    other = d.ground_block("B", 40, np.zeros(20), -y, np.zeros(20))
    assert other.kind == CONFLICT and not other.accepted
    assert "B" in records.conflicts() and d.last_conflict_at == 100.0 + 40 / FS
    assert d.health(100.5).ground_motion_conflicts  # named in the fail-safe conditions
    d.ground_block("B", 60, np.zeros(1), np.zeros(1), np.zeros(1), end_of_stream=True)
    assert "B" in d.gm_ended


def test_an_alert_reaches_the_bridge_when_the_layout_says():
    _records, d = _decider()
    up = d.alert("accel_threshold", "UP", 0.5, 4.0, fired_model_s=1.0, now=1.2)
    assert up.arrival_model_s == 5.0 and up.trigger_model_s == 1.0 and up.received_s == 1.2
    on = d.alert("p_wave", "B", 0.2, 3.0, fired_model_s=6.0, now=6.1)
    assert on.arrival_model_s == 6.0  # on the bridge: at once
    unknown = d.alert("p_wave", "ELSEWHERE", 0.2, 3.0, fired_model_s=2.0, now=2.1)
    assert math.isnan(unknown.arrival_model_s) and math.isnan(unknown.trigger_model_s)
    assert len(d.alerts) == 3
    assert math.isnan(d.alert("p_wave", "UP", 0.2, 3.0, math.nan, 2.2).arrival_model_s)


def _sample(t: float, problem: str = ""):
    return SimpleNamespace(t_s=t, chainage_m=50.0, speed_mps=80.0, problem=lambda: problem)


def test_a_response_says_what_became_of_it_and_the_lookahead_is_busy_until_it_answers():
    records, d = _decider(lookahead_available=True)
    d.ground_block("UP", 0, np.zeros(20), np.full(20, 0.5), np.zeros(20))
    d.alert("accel_threshold", "UP", 0.5, 4.0, fired_model_s=0.05, now=0.05)
    got = d.response(_sample(0.1), 0.1)  # type: ignore[arg-type]
    assert got.evaluated and not got.problem and got.lookahead is not None
    assert d.lookahead_busy
    assert d.response(_sample(0.2), 0.2).lookahead is None  # type: ignore[arg-type]
    d.lookahead_result(250 / 3.6, [], started_at=0.1)
    assert not d.lookahead_busy and math.isclose(d.target_mps, 250 / 3.6)
    later = d.response(_sample(2.2), 2.2)  # type: ignore[arg-type]
    assert later.lookahead is not None and d.lookahead_busy  # the next period's search
    d.lookahead_failed()  # a failed search frees the loop for the next one
    assert not d.lookahead_busy
    stale = d.response(_sample(2.3), 2.3, problem="header stamp 0.60 s old (stale)")  # type: ignore[arg-type]
    assert stale.problem.startswith("header stamp") and not stale.evaluated
    back = d.response(_sample(2.15), 2.4)  # type: ignore[arg-type]
    assert "does not advance" in back.problem and back.lookahead is None
    assert records.ids == ["UP", "B"]
