"""The train's braking (control/braking.py): the brake delay, and a train already braking
that keeps braking through the delay of an escalation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tstbi_ros.control.braking import (
    CAUTION,
    PROCEED,
    REDUCE_SPEED,
    STOP,
    TrainControl,
    default_braking,
)

V0 = 300.0 / 3.6


def _run(advisories, until_s=12.0, step_s=0.01):
    """(times, speeds, accelerations) with ``advisories`` [(t, level, target)] taken up."""
    train = TrainControl(default_braking(), 0.0, V0)
    pending = sorted(advisories)
    ts, vs, acc = [], [], []
    for t in np.arange(step_s, until_s, step_s):
        while pending and pending[0][0] <= t:
            train.advise(*pending.pop(0))
        train.advance(t)
        ts.append(t)
        vs.append(train.v)
        acc.append(train.a)
    return np.array(ts), np.array(vs), np.array(acc)


def test_the_first_application_waits_for_the_brake_delay():
    t, _v, a = _run([(1.0, REDUCE_SPEED, math.nan)])
    assert np.all(a[t < 1.5 - 1e-9] == 0.0)
    assert np.allclose(a[(t > 1.52) & (t < 5.0)], -0.5)


def test_an_escalation_keeps_the_braking_through_its_delay():
    """The demo's sequence: REDUCE_SPEED with its target pending at 1.39 s, the target
    260 km/h at 1.65 s, STOP at 3.08 s. Service braking from 1.89 s; at the STOP it goes on at
    the service rate until the emergency brake applies at 3.58 s - never released between
    (it was: 0.5 s with no braking at all)."""
    seq = [(1.39, REDUCE_SPEED, math.nan), (1.65, REDUCE_SPEED, 260 / 3.6), (3.08, STOP, 0.0)]
    t, v, a = _run(seq)
    braking = (t > 1.9) & (v > 0)
    assert np.all(a[braking] < 0), t[braking][a[braking] >= 0][:5]
    assert np.allclose(a[(t > 1.9) & (t < 3.57)], -0.5)
    assert np.allclose(a[(t > 3.6) & (t < 10.0)], -1.0)
    assert np.all(np.diff(v) <= 1e-12)


def test_a_reduction_reached_during_the_delay_stops_at_its_target():
    """Braking carried through the delay of a change keeps the earlier target: a train that
    reaches it meanwhile holds it."""
    target = V0 - 0.1  # reached 0.2 s into the braking
    t, v, a = _run([(0.0, REDUCE_SPEED, target), (1.0, CAUTION, math.nan)], until_s=3.0)
    assert v.min() == pytest.approx(target)
    assert np.all(a[t > 1.0] == 0.0)


def test_de_escalation_releases_after_the_delay():
    t, _v, a = _run([(0.0, STOP, 0.0), (2.0, PROCEED, math.nan)], until_s=5.0)
    assert np.allclose(a[(t > 0.52) & (t < 2.49)], -1.0)  # braking through the release delay
    assert np.all(a[t > 2.52] == 0.0)
