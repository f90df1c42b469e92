"""A response whose evaluated channels were processed otherwise than the limit set's rules
(another cut-off or window) is contradictory data: the monitor refuses it, by name."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tstbi_ros.criteria.limits import load_limit_set
from tstbi_ros.model.measurement import Evaluated
from tstbi_ros.safety.indices import ResponseSample, SafetyMonitor


def _sample(lowpass_hz=20.0, window_m=2.0, climbing=0):
    n_w = 8
    p = np.full(n_w, 7e4)
    ev = Evaluated(
        np.zeros(n_w),
        np.full(n_w, 0.1),
        np.zeros(n_w),
        np.zeros(n_w),
        np.zeros(n_w // 2),
        np.zeros(n_w // 2),
        np.array([climbing] + [0] * (n_w - 1), np.uint8),
        lowpass_hz,
        window_m,
        0.05,
    )
    return ResponseSample(
        1.0, 10.0, 83.0, 1, p, np.zeros(n_w), p, np.zeros(n_w // 2), np.zeros(1), np.zeros(1), ev
    )


def test_other_processing_is_refused_by_name():
    m = SafetyMonitor(load_limit_set(), 480.0, 25.0)
    assert m.processing_problem(_sample()) == ""
    with pytest.raises(ValueError, match="at 30 Hz, the limit set 'default' evaluates"):
        m.update(_sample(lowpass_hz=30.0))
    with pytest.raises(ValueError, match="over 4 m, the limit set 'default' evaluates"):
        m.update(_sample(window_m=4.0))


def test_a_climbing_wheel_counts_at_the_limit():
    m = SafetyMonitor(load_limit_set(), 480.0, 25.0)
    qp = next(s for s in m.update(_sample(climbing=1)) if s.name == "derailment_factor")
    assert qp.ratio == pytest.approx(1.0) and qp.climbing
    assert (qp.car, qp.wheelset, qp.side) == (0, 0, 0)
    qp = next(
        s
        for s in m.update(dataclasses.replace(_sample(), t_s=1.01))
        if s.name == "derailment_factor"
    )
    assert qp.ratio == pytest.approx(0.125) and not qp.climbing


def test_a_climbing_wheel_stops_the_train_and_says_why():
    from tstbi_ros.safety.policy import load_policy
    from tstbi_ros.safety.triggers import index_conditions

    m = SafetyMonitor(load_limit_set(), 480.0, 25.0)
    m.update(dataclasses.replace(_sample(), t_s=0.2))
    states = m.update(_sample(climbing=1))
    stop = [c for c in index_conditions(states, load_policy()) if "climbing" in c.reason]
    assert stop and stop[0].level == 3, stop


def test_ratios_alone_are_the_updates_ratios():
    """What a what-if reads (``ratios``, no reliability) is what ``update`` gives, index by
    index, over a run of varied samples (a climbing wheel among them; the car-body indices
    low-passed by the monitor itself)."""
    rng = np.random.default_rng(3)
    full, light = (SafetyMonitor(load_limit_set(), 480.0, 25.0) for _ in range(2))
    names = [ix.name for ix in load_limit_set().indices]
    for k in range(200):
        base = _sample(climbing=int(k == 50))
        ev = dataclasses.replace(
            base.evaluated,
            derailment_factor_peak=rng.uniform(0, 1.2, 8),
            wheel_unloading_peak=rng.uniform(-0.5, 0.9, 8),
            wheelset_lateral_force_peak_n=rng.uniform(0, 6e4, 4),
        )
        s = dataclasses.replace(
            base,
            t_s=0.005 * k,
            chainage_m=0.4 * k,
            carbody_y_mps2=rng.normal(0, 1, 1),
            carbody_z_mps2=rng.normal(0, 1, 1),
            evaluated=ev,
        )
        want = {st.name: st.ratio for st in full.update(s)}
        assert light.ratios(s, names) == pytest.approx(want, rel=1e-12), k
