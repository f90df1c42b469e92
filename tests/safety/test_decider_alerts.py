"""The indices' reliability in the decision loop: it acts from an alert's trigger time on the
sample clock (a replay decides the same however early the alert's message arrives), not
without an alert; unknown during one, REDUCE_SPEED to the look-ahead's target."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import IndexState
from tstbi_ros.safety.policy import CAUTION, REDUCE_SPEED, load_policy
from tstbi_ros.safety.triggers import AlertSeen


def _index(reliability: float) -> IndexState:
    return IndexState(
        "wheel_unloading", "1", 0.1, 0.6, 0.17, 0.1, 0.17, 0, 0, 0, reliability, 0.2, False
    )


def _loop(reliability: float):
    records = StationRecords([("A", 0.0)], 200.0)
    monitor = SimpleNamespace(update=lambda sample, drive=None: [_index(reliability)])
    return records, Decider(load_policy(), records, monitor, lookahead_available=True)  # type: ignore[arg-type]


def _step(d: Decider, records: StationRecords, k: int, t: float):
    records.add("A", k, np.zeros(10), np.zeros(10), np.zeros(10))
    d.ground("A", True, False, t)
    d.train_state("", t)
    sample = SimpleNamespace(t_s=t, chainage_m=50.0, speed_mps=300 / 3.6, problem=lambda: "")
    d.response(sample, t)  # type: ignore[arg-type]
    return d.decide(t) or d.policy.current


def test_an_unknown_reliability_acts_from_the_alerts_trigger_time():
    records, d = _loop(math.nan)
    assert _step(d, records, 0, 0.05).level == CAUTION  # start-up, no alert
    # the alert's message arrives before the model has reached the sample that fired it
    d.alert_seen(
        AlertSeen("accel_threshold", "A", 0.5, 4.0, received_s=0.06, trigger_model_s=0.15)
    )
    adv = _step(d, records, 10, 0.10)
    assert "reliability_unknown" not in adv.causes
    adv = _step(d, records, 20, 0.15)
    assert adv.level == REDUCE_SPEED and "reliability_unknown" in adv.causes
    assert math.isnan(adv.target_speed_mps)  # pending: no search has answered
    d.lookahead_result(260 / 3.6, [], started_at=0.16)
    adv = _step(d, records, 30, 0.20)
    assert adv.level == REDUCE_SPEED and math.isclose(adv.target_speed_mps, 260 / 3.6)


def test_a_low_reliability_acts_only_during_an_alert():
    records, d = _loop(0.95)
    for k in range(5):
        adv = _step(d, records, 10 * k, 0.05 * (k + 1))
        assert adv.level < REDUCE_SPEED, adv
    d.alert_seen(AlertSeen("accel_threshold", "A", 0.5, 4.0, received_s=0.3, trigger_model_s=0.3))
    adv = _step(d, records, 60, 0.30)
    assert adv.level == REDUCE_SPEED and "reliability 0.9500 below the target" in adv.reason
    assert "the node's first-passage bound of the recorded responses" in adv.reason


class _DrivenMonitor:
    """Records what the decider gives a driven monitor: the drives and the alert's start
    and end."""

    def __init__(self) -> None:
        self.in_alert = False
        self.drives: list = []
        self.events: list[str] = []

    def alert_began(self) -> None:
        self.in_alert = True
        self.events.append("began")

    def alert_ended(self) -> None:
        self.in_alert = False
        self.events.append("ended")

    def remaining_s(self, chainage_m: float, speed_mps: float) -> float:
        return 2.0

    def update(self, sample, drive=None):
        self.drives.append(drive)
        return [_index(math.nan)]


def test_the_reliability_is_driven_by_the_ground_motion_at_the_bridge_and_frozen_at_the_alert():
    """The baseline freezes when the model reaches the alert's trigger time and is released
    once every alert has ended; the drive is the squared acceleration at the bridge, and
    during the alert the motion ahead is unknown without a station up the line, the reason
    said in the advisory."""
    records = StationRecords([("A", 0.0)], 200.0)
    monitor = _DrivenMonitor()
    d = Decider(
        load_policy(),
        records,
        monitor,  # type: ignore[arg-type]
        lookahead_available=True,
        support_x_m=np.array([0.0, 32.0]),
    )

    def step(k: int, t: float, y: float):
        records.add("A", k, np.zeros(10), np.full(10, y), np.full(10, 0.5 * y))
        d.ground("A", True, False, t)
        d.train_state("", t)
        sample = SimpleNamespace(t_s=t, chainage_m=50.0, speed_mps=80.0, problem=lambda: "")
        d.response(sample, t)  # type: ignore[arg-type]
        return d.decide(t) or d.policy.current

    step(0, 0.045, 0.2)
    assert (
        monitor.drives[-1].now_sq == np.float64(0.2**2 + 0.1**2) and not monitor.drives[-1].alert
    )
    d.alert_seen(AlertSeen("accel_threshold", "A", 0.5, 4.0, received_s=0.05, trigger_model_s=0.1))
    step(10, 0.095, 0.2)
    assert monitor.events == []  # not yet reached on the sample clock
    adv = step(20, 0.145, 0.4)
    assert monitor.events == ["began"]
    drive = monitor.drives[-1]
    assert drive.alert and drive.ahead_sq is None and "recorded ahead reaches" in drive.why
    assert "reliability_unknown" in adv.causes
    d.alerts = []  # every alert ended
    step(30, 0.195, 0.0)
    assert monitor.events == ["began", "ended"]
