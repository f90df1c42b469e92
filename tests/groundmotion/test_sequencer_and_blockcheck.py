"""The receivers' block check (a flag is not a value) and the per-station sequencer (reorder
window, gaps, re-admission after silence), against hand-made streams and random shuffles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tstbi_ros.groundmotion.blockcheck import (
    DEGRADED,
    INVALID,
    MALFORMED,
    MAX_ABS_ACCEL_MPS2,
    OK,
    check_block,
)
from tstbi_ros.groundmotion.record import QUALITY_CLIPPED, QUALITY_INVALID, QUALITY_OK
from tstbi_ros.groundmotion.sequencer import BlockSequencer

ONES = np.ones(10)


def test_values_decide_whatever_the_flag_says():
    assert check_block(200.0, 200.0, ONES, ONES, ONES).kind == OK
    nan = ONES.copy()
    nan[4] = np.nan
    v = check_block(200.0, 200.0, ONES, nan, ONES, QUALITY_OK)
    assert v.kind == INVALID and "accel_y[4] = nan" in v.reason and v.n_samples == 10
    inf = ONES * np.inf
    assert check_block(200.0, 200.0, inf, ONES, ONES).kind == INVALID
    big = ONES * (MAX_ABS_ACCEL_MPS2 + 1)
    v = check_block(200.0, 200.0, ONES, ONES, big)
    assert v.kind == INVALID and "accel_z[0] = 51 m/s^2 is beyond" in v.reason
    assert check_block(200.0, 200.0, ONES, ONES, ONES, QUALITY_INVALID, "x").kind == INVALID
    assert check_block(200.0, 200.0, ONES, ONES, ONES, 9).kind == INVALID  # unknown code
    assert check_block(200.0, 200.0, ONES, ONES, ONES, QUALITY_CLIPPED).kind == DEGRADED


@pytest.mark.parametrize(
    ("rate", "x", "y", "z", "text"),
    [
        (0.0, ONES, ONES, ONES, "is not > 0"),
        (-200.0, ONES, ONES, ONES, "is not > 0"),
        (float("nan"), ONES, ONES, ONES, "is not > 0"),
        (100.0, ONES, ONES, ONES, "the scenario's is 200 Hz"),
        (200.0, ONES, ONES[:9], ONES, "have 10, 9, 10 samples"),
        (200.0, ONES[:0], ONES[:0], ONES[:0], "no samples"),
    ],
)
def test_malformed_blocks(rate, x, y, z, text):
    v = check_block(rate, 200.0, x, y, z)
    assert v.kind == MALFORMED and text in v.reason and not v.usable


def test_sequencer_reorders_within_the_window_and_declares_gaps_beyond():
    q = BlockSequencer(window_samples=20)
    assert [r.first for r in q.push(0, 10, "a")] == [0]
    assert q.push(20, 10, "c") == []  # waits: block 10 may still come
    runs = q.push(10, 10, "b")
    assert [(r.first, r.payload) for r in runs] == [(10, "b"), (20, "c")]
    assert q.push(10, 10, "b") == [] and q.late == 1  # duplicate
    runs = q.push(500, 10, "z")  # resumes after a silence: a gap, then the block
    assert [(r.first, r.n, r.gap) for r in runs] == [(30, 470, True), (500, 10, False)]
    assert q.next_index == 510 and q.gaps == 1


@settings(max_examples=60, deadline=None)
@given(st.permutations(range(12)), st.integers(0, 40))
def test_sequencer_releases_every_sample_once_in_order(order, window):
    q = BlockSequencer(window_samples=window)
    released = []
    for k in order:
        released += q.push(10 * k, 10, k)
    released += q.flush()
    firsts = [r.first for r in released]
    assert firsts == sorted(firsts)
    assert sum(r.n for r in released if not r.gap) == 120 - 10 * q.late  # late: in a gap
    covered = np.concatenate([np.arange(r.first, r.first + r.n) for r in released])
    assert np.array_equal(covered, np.arange(covered[0], 120)) and covered[0] == 0


def test_no_p_wave_trigger_on_an_all_zero_lead_in_and_a_dead_channel_is_said():
    from tstbi_ros.groundmotion.alerts import AlertConfig, StationDetector

    det = StationDetector(0.005, AlertConfig())
    zero = np.zeros(200)
    tiny = 1e-15 * np.sin(np.arange(200.0))  # band-limited ringing of a delayed record
    alerts = []
    for k in range(20):  # 20 s of (almost) nothing, then a weak onset far above it
        alerts += det.update(zero, zero, tiny if k % 2 else zero)
    assert det.dead and not alerts
    onset = 1e-3 * np.sin(np.arange(200.0))  # 0.1 gal: ten times the floor
    alerts += det.update(zero, zero, onset)
    assert not det.dead
    assert [a.trigger for a in alerts] == [0]  # a real onset above the floor still triggers
