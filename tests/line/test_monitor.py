"""What the line monitor shows of each train (``tstbi_ros.line.monitor``): never PROCEED for
a train it cannot vouch for."""

from __future__ import annotations

import math

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.line.monitor import ERROR, OK, WARN, TrainView, line_health

PROCEED, CAUTION, REDUCE, STOP = AdvisoryLevel


def live(tid: str, level: int, target: float = math.nan) -> TrainView:
    v = TrainView(tid, live=True)
    v.advise(level, target, f"{tid} reason", 3, 1.0)
    return v


def test_a_default_view_reads_stop_not_proceed():
    level, reason = TrainView("T1").shown()
    assert level == STOP and "no advisory received yet" in reason


def test_a_lost_writer_shows_stop_with_the_last_advisory_named():
    v = live("T1", PROCEED)
    v.live = False
    level, reason = v.shown()
    assert level == STOP and "no live advisory writer" in reason and "PROCEED #3" in reason


def test_an_unknown_level_or_an_unverified_advisory_shows_stop():
    v = live("T1", PROCEED)
    v.advise(7, math.nan, "?", 4, 2.0)
    assert v.shown()[0] == STOP and "unknown level 7" in v.shown()[1]
    assert v.sequence == 3  # the advisory before it is not overwritten by the bad one
    w = live("T2", PROCEED)
    w.problem = "advisory #5 not authenticated (bad tag)"
    assert w.shown() == (STOP, "advisory #5 not authenticated (bad tag): treat as STOP")


def test_a_good_advisory_is_shown_as_sent():
    assert live("T1", REDUCE, 72.0).shown() == (REDUCE, "T1 reason")


def test_the_line_is_as_bad_as_its_worst_train():
    assert line_health([live("T1", PROCEED), live("T2", PROCEED)]) == (OK, "PROCEED T1, T2")
    sev, text = line_health([live("T1", CAUTION), live("T2", REDUCE, 50.0)])
    assert sev == WARN and text == "REDUCE_SPEED T2; CAUTION T1"
    sev, text = line_health([live("T1", PROCEED), TrainView("T3")])
    assert sev == ERROR and text == "STOP T3; PROCEED T1"
    assert line_health([])[0] == ERROR
