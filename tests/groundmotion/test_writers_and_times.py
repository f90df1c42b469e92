"""One writer per station, block times and bounded blocks (ROS-free): what the simulator and
the safety node share (groundmotion.station_input, blocktime, blockcheck)."""

from __future__ import annotations

import numpy as np
import pytest

from tstbi_ros.groundmotion.blockcheck import MALFORMED, MAX_BLOCK_S
from tstbi_ros.groundmotion.blocktime import BlockClock
from tstbi_ros.groundmotion.station_input import CONFLICT, JUMP, LATE, StationInput, ahead_limit
from tstbi_ros.safety.ground import StationRecords

FS = 200.0


def _input() -> StationInput:
    return StationInput("GM00", FS, window_samples=20, hold_samples=400)


def _block(value: float, n: int = 10):
    a = np.full(n, value)
    return a, a, a


def test_a_resend_is_harmless_another_writers_block_a_conflict():
    q = _input()
    for k in range(0, 50, 10):
        assert q.offer(k, *_block(0.01 * k)).accepted
    resend = q.offer(20, *_block(0.2))  # the same samples again: a DDS resend
    assert resend.kind == LATE and not q.in_conflict() and q.trusted()
    rogue = q.offer(30, *_block(0.0))  # zeros for samples already taken: a second writer
    assert rogue.kind == CONFLICT and rogue.bad and not rogue.accepted
    assert "two blocks for samples 30-39 differ" in rogue.problem
    assert q.in_conflict() and not q.trusted()


def test_a_rogue_one_block_ahead_is_caught_when_the_real_block_comes():
    """The review's attack: all-zero blocks one block ahead of the real stream. The rogue's
    block is taken first; the real one for the same samples then differs: a conflict, and
    the station stays untrusted while the rogue writes, trusted again after the hold."""
    q = _input()
    q.offer(0, *_block(0.3))
    conflicts = 0
    for k in range(10, 400, 10):
        q.offer(k, *_block(0.0))  # rogue, ahead
        conflicts += q.offer(k, *_block(0.3)).kind == CONFLICT  # the real writer
    assert conflicts == 39 and q.in_conflict() and not q.trusted()
    for k in range(400, 820, 10):  # the rogue gone: one writer alone for the hold
        q.offer(k, *_block(0.3))
    assert not q.in_conflict() and q.trusted()


def test_writer_sequence_numbers_that_go_back_are_two_writers():
    q = _input()
    for seq, k in ((3, 0), (6, 10), (9, 20)):  # one writer of three stations: 3, 6, 9
        assert q.offer(k, *_block(0.1), writer_seq=seq).accepted
    other = q.offer(30, *_block(0.1), writer_seq=1, writer="/rogue")
    assert other.kind == CONFLICT and "publication sequence number 1 after 9" in other.problem
    assert "/rogue" in other.problem and not q.trusted()


def test_a_block_far_ahead_of_the_other_stations_is_a_jump_not_a_resumption():
    """A block 100 s ahead: dropped (no 100 s of zeros integrated), the station untrusted;
    its real blocks go on at once and it is trusted after the hold. A station resuming
    where the others are is re-admitted as before (the gap rule)."""
    rec = StationRecords([("GM00", 0.0), ("GM08", 256.0), ("GM15", 480.0)], FS)
    for k in range(0, 2400, 10):
        for sid in ("GM00", "GM08", "GM15"):
            assert rec.add(sid, k, *_block(0.01)).accepted
    jump = rec.add("GM08", 2400 + round(100 * FS), *_block(0.01))
    assert jump.kind == JUMP and not jump.accepted and "jump" in jump.problem
    assert "GM08" in rec.problems()
    for k in range(2400, 3300, 10):
        for sid in ("GM00", "GM08", "GM15"):
            assert rec.add(sid, k, *_block(0.01)).accepted, (sid, k)
    assert rec.problems() == {}
    # GM15 silent for 2 s, then resuming where the others are: re-admitted (a gap)
    for k in range(3300, 3700, 10):
        for sid in ("GM00", "GM08"):
            rec.add(sid, k, *_block(0.01))
    back = rec.add("GM15", 3700, *_block(0.01))
    assert back.accepted and back.runs[0].gap and back.runs[0].n == 400


def test_ahead_limit_counts_from_the_most_advanced_other_station():
    a, b = _input(), StationInput("GM08", FS, 20, 400)
    for k in range(0, 100, 10):
        a.offer(k, *_block(0.0))
    assert ahead_limit([a, b], 1) == 100 + round(10.0 * FS)
    assert ahead_limit([a], 0) is None


def test_a_block_longer_than_the_bound_is_malformed_before_any_work():
    q = _input()
    n = round(MAX_BLOCK_S * FS) + 1
    huge = [0.0] * n  # a plain list: its length is read, not its values
    offer = q.offer(0, huge, huge, huge)
    assert offer.kind == MALFORMED and f"{n} samples in one block" in offer.problem


@pytest.mark.parametrize(
    ("age_s", "first_time_s", "problem"),
    [
        (10.0, 1000.05, "header stamp 10.00 s old on arrival (stale)"),
        (-10.0, 1000.05, "header stamp 10.00 s in the future"),
        (0.01, 1010.05, "+10.000 s off the station's epoch"),
        (None, 1000.05, ""),  # a lockstep replay: stamps not checked, times consistent
        (0.01, 1000.05, ""),
    ],
)
def test_block_times(age_s, first_time_s, problem):
    clock = BlockClock(FS, max_age_s=2.0)
    assert clock.problem("GM00", 0, 1000.0, 0.0) == ""  # the station's epoch: 1000 s
    got = clock.problem("GM00", 10, first_time_s, age_s)
    assert (problem in got) if problem else got == ""
