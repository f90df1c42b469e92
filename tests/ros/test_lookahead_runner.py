"""The look-ahead's holds while the simulator lags are bounded by the answer's deadline: an
alert that has waited over HOLD_BOUND_S for a what-if begun after it lets the what-ifs run
whatever the lag (no ROS processes)."""

from __future__ import annotations

import logging
import threading
from types import SimpleNamespace

import numpy as np

from tstbi_ros.ros.lookahead_runner import HOLD_BOUND_S, LookaheadRunner
from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.policy import load_policy
from tstbi_ros.safety.triggers import AlertSeen


def _runner(clock: list[float]):
    records = StationRecords([("A", 0.0)], 200.0)
    decider = Decider(load_policy(), records, None, lookahead_available=True)
    search = SimpleNamespace(pause=threading.Event())
    runner = LookaheadRunner(
        None,  # type: ignore[arg-type]
        "process",
        decider=decider,
        records=records,
        lock=threading.RLock(),
        now=lambda _t: clock[0],
        decide=lambda: None,
        log=logging.getLogger("test"),
        search=search,
    )
    records.add("A", 0, np.zeros(200), np.zeros(200), np.zeros(200))  # 1 s of samples
    decider.model_time = 0.5  # the simulator 0.5 s behind them
    return runner, decider, search.pause


def test_the_what_ifs_are_held_while_the_simulator_lags_until_an_alert_has_waited_too_long():
    clock = [10.0]
    runner, decider, pause = _runner(clock)
    runner.follow_lag(0.05)
    assert pause.is_set()  # lagging, no alert: held
    decider.alert_seen(AlertSeen("p_wave", "A", 0.5, 4.0, received_s=10.0))
    clock[0] = 10.0 + HOLD_BOUND_S / 2
    runner.follow_lag(0.05)
    assert pause.is_set()  # the alert has waited half the bound: still held
    clock[0] = 10.0 + HOLD_BOUND_S + 0.1
    runner.follow_lag(0.05)
    assert not pause.is_set()  # the answer first
    decider.lookahead_result(250 / 3.6, [], started_at=10.5)  # answered (begun after it)
    runner.follow_lag(0.05)
    assert pause.is_set()  # holds again: nothing waits
