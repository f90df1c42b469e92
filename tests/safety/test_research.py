"""Re-search when the forecast changes: a look-ahead search is asked for at most once per
period_s of model time, except that it is asked for again (once the running one is free) as
soon as the largest horizontal acceleration recorded at any station has grown by
research_growth since the last search began."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.policy import load_policy
from tstbi_ros.safety.triggers import AlertSeen

FS = 200.0


def _decider():
    cfg = load_policy()
    records = StationRecords([("A", 0.0)], FS)
    d = Decider(cfg, records, None, lookahead_available=True)
    d.alert_seen(AlertSeen("accel_threshold", "A", 0.5, 4.0, received_s=0.0))
    return cfg, records, d


def _block(records, k, amplitude):
    y = np.full(10, amplitude)
    records.add("A", k, np.zeros(10), y, np.zeros(10))


def test_a_search_is_asked_again_when_the_recorded_motion_has_grown():
    cfg, records, d = _decider()
    assert cfg.lookahead.research_growth == 0.25 and cfg.lookahead.period_s == 2.0
    _block(records, 0, 0.4)
    sample = SimpleNamespace(t_s=1.0, chainage_m=10.0, speed_mps=80.0)
    first = d._lookahead_due(sample, 1.0)
    assert first is not None and first.t_s == 1.0
    _block(records, 10, 0.49)  # +22 %: within the period, not grown enough
    assert d._lookahead_due(SimpleNamespace(t_s=1.5, chainage_m=50.0, speed_mps=80.0), 1.5) is None
    d.lookahead_busy = True  # a search runs (as response() marks it): nothing new under it
    _block(records, 20, 0.6)  # +50 %
    assert d._lookahead_due(SimpleNamespace(t_s=1.6, chainage_m=58.0, speed_mps=80.0), 1.6) is None
    d.lookahead_failed()  # it is over: the grown motion is searched at once
    again = d._lookahead_due(SimpleNamespace(t_s=1.7, chainage_m=66.0, speed_mps=80.0), 1.7)
    assert again is not None and again.t_s == 1.7
    # and then the period holds again while the motion stays
    assert d._lookahead_due(SimpleNamespace(t_s=2.0, chainage_m=90.0, speed_mps=80.0), 2.0) is None
    assert d._lookahead_due(SimpleNamespace(t_s=3.8, chainage_m=200.0, speed_mps=80.0), 3.8)


def test_missing_samples_never_count_as_growth():
    _cfg, records, d = _decider()
    _block(records, 0, 0.4)
    assert d._lookahead_due(SimpleNamespace(t_s=1.0, chainage_m=10.0, speed_mps=80.0), 1.0)
    _block(records, 10, np.nan)
    assert records.peak_horizontal_mps2() == 0.4
    assert d._lookahead_due(SimpleNamespace(t_s=1.2, chainage_m=20.0, speed_mps=80.0), 1.2) is None
