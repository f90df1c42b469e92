"""The safety node's /diagnostics status from its state (no ROS processes): an alert waiting
over a second for a what-if begun after it is a WARN that says how long; a look-ahead that
cannot answer is an ERROR; OK otherwise."""

from __future__ import annotations

import math
import threading
from types import SimpleNamespace

from tstbi_ros.ros.diagnostics import ERROR, OK, WARN
from tstbi_ros.ros.safety_status import LATE_ANSWER_S, safety_status
from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.policy import load_policy
from tstbi_ros.safety.triggers import AlertSeen


class _Lookahead:
    answers, last_answer = 0, (math.nan, math.nan)

    def __init__(self) -> None:
        self.dead = ""

    def problem(self) -> str:
        return self.dead


def _node(now: float):
    records = StationRecords([("A", 0.0)], 200.0)
    decider = Decider(load_policy(), records, None, lookahead_available=True)
    return SimpleNamespace(
        lock=threading.RLock(),
        decider=decider,
        lookahead=_Lookahead(),
        records=records,
        faults=SimpleNamespace(summary=lambda: "", counts={}),
        core=SimpleNamespace(instant_line="instant table: none"),
        auth=SimpleNamespace(enabled=True, describe=lambda: "authenticated"),
        limit_error="",
        gm_writers="",
        params={"ground_motion_topic": "/ground_motion"},
        _now=lambda: now,
    )


def test_an_alert_without_an_answer_is_a_warning_after_a_second_and_a_dead_search_an_error():
    node = _node(now=10.0)
    assert safety_status(node)[0] == OK
    node.decider.alert_seen(AlertSeen("p_wave", "A", 0.5, 4.0, received_s=9.5))
    level, _text, values = safety_status(node)
    assert level == OK and values["answer_wait_s"] == 0.5  # within the second
    node._now = lambda: 9.5 + LATE_ANSWER_S + 0.4
    level, text, values = safety_status(node)
    assert level == WARN and "no what-if answer 1.4 s after the alert" in text
    node.decider.lookahead_result(250 / 3.6, [], started_at=9.6)  # begun after it: answered
    assert safety_status(node)[0] == OK
    node.lookahead.dead = "the look-ahead process has exited (code -9)"
    level, text, _ = safety_status(node)
    assert level == ERROR and text == "no look-ahead: the look-ahead process has exited (code -9)"
