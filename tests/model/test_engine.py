"""The streaming engine: never ahead of the data, duplicates and out-of-order blocks dropped,
silent stations degrade the status, and bit-identical outputs however the blocks arrive."""

from __future__ import annotations

import numpy as np
import pytest

from tstbi_ros.groundmotion.scenario import load_scenario
from tstbi_ros.model.basis import default_modal
from tstbi_ros.model.engine import STATUS_DEGRADED, STATUS_OK, StreamingEngine
from tstbi_ros.model.irregularity import sample_irregularity
from tstbi_ros.model.train import build_consist

SECONDS = 0.6


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()  # El Centro 0.3 g at three stations, wave passage


def engine(scenario):
    stations = [(st.station_id, st.chainage_m) for st in scenario.stations]
    return StreamingEngine(
        default_modal(),
        build_consist(["trailer"]),
        stations,
        scenario.sample_rate_hz,
        start_m=10.0,
        speed_mps=80.0,
        irregularity=sample_irregularity(400.0, seed=4, x0_m=11.0, taper_m=30.0),
        output_every=10,
    )


def blocks(scenario, seconds=SECONDS):
    b = scenario.block_samples
    n = int(seconds * scenario.sample_rate_hz)
    for k in range(0, n, b):  # in time order, station by station
        for st in scenario.stations:
            yield st.station_id, k, st.motion.y[k : k + b], st.motion.z[k : k + b]


def run(scenario, chunk: int | None):
    eng = engine(scenario)
    outs = []
    pending = list(blocks(scenario))
    if chunk is None:
        for blk in pending:
            eng.add_block(*blk)
        outs += eng.advance()
    else:
        for i in range(0, len(pending), chunk):
            for blk in pending[i : i + chunk]:
                eng.add_block(*blk)
            outs += eng.advance()
            assert eng.model_time_s <= eng.data_horizon_s() + 1e-12  # never ahead
    return eng, outs


def test_bit_identical_however_the_blocks_arrive(scenario):
    a_eng, a = run(scenario, chunk=None)  # all at once
    _b_eng, b = run(scenario, chunk=3)  # one block per station per call (real time)
    _c_eng, c = run(scenario, chunk=30)  # ten at a time
    assert len(a) == len(b) == len(c) > 0
    for x, y, z in zip(a, b, c, strict=True):
        assert x.t_s == y.t_s == z.t_s
        assert np.array_equal(x.p_n, y.p_n) and np.array_equal(x.p_n, z.p_n)
        assert np.array_equal(x.girder_mid_y_m, y.girder_mid_y_m)
    assert a_eng.model_time_s == pytest.approx(SECONDS - 1 / scenario.sample_rate_hz, abs=2e-4)
    assert a_eng.status == STATUS_OK


def test_duplicates_and_unknown_stations_are_dropped(scenario):
    eng = engine(scenario)
    st = scenario.stations[0]
    y, z = st.motion.y[:10], st.motion.z[:10]
    assert eng.add_block(st.station_id, 0, y, z)
    assert not eng.add_block(st.station_id, 0, y, z)  # duplicate
    assert not eng.add_block("NOPE", 0, y, z)
    assert eng.dropped == 2


def _feed(eng, scenario, seconds, skip=(), swap=None, bad=None):
    """Blocks of every station for ``seconds``; ``skip``: (station, first) pairs not sent;
    ``swap``: (station, first) whose block is sent after the next one; ``bad``: (station,
    first) -> a function making the block's (y, z) bad."""
    held = None
    for sid, k, y, z in blocks(scenario, seconds):
        if (sid, k) in skip:
            continue
        if bad and (sid, k) in bad:
            y, z = bad[(sid, k)](y, z)
        if swap == (sid, k):
            held = (sid, k, y, z)
            continue
        eng.add_block(sid, k, y, z)
        if held and sid == held[0]:
            eng.add_block(*held)
            held = None
        eng.advance()


def test_swapped_blocks_are_reordered_bit_identically(scenario):
    straight = engine(scenario)
    _feed(straight, scenario, 0.6)
    swapped = engine(scenario)
    _feed(swapped, scenario, 0.6, swap=("GM08", 40))
    assert swapped.dropped == 0 and swapped.status == STATUS_OK
    a, b = straight.sim.last, swapped.sim.last
    assert a.t_s == b.t_s and np.array_equal(a.p_n, b.p_n)


def test_a_station_resuming_after_silence_is_readmitted_and_recovers(scenario):
    eng = engine(scenario)
    silent = {("GM15", k) for k in range(40, 440, 10)}  # 2 s of silence from 0.2 s
    _feed(eng, scenario, 2.4, skip=silent)
    assert eng.status == STATUS_DEGRADED and "GM15" in eng.detail
    gm15 = next(s for s in eng.stations if s.station_id == "GM15")
    assert gm15.next_index == 480  # re-admitted where it resumed: not lost for good
    assert gm15.input.sequencer.gaps == 1 and gm15.input.sequencer.gap_samples == 400
    _feed_from(eng, scenario, 2.4, 4.6)  # 2.2 s of valid data: the hold (2 s) has passed
    assert eng.status == STATUS_OK, eng.detail
    assert eng.model_time_s > 4.5


def _feed_from(eng, scenario, t0, t1):
    fs = scenario.sample_rate_hz
    for sid, k, y, z in blocks(scenario, t1):
        if k >= round(t0 * fs):
            eng.add_block(sid, k, y, z)
            eng.advance()


def test_invalid_blocks_are_not_integrated_and_degrade_until_the_hold(scenario):
    def nan(y, z):
        return np.full_like(y, np.nan), z

    def huge(y, z):  # 8 g: beyond the physical bound
        return y + 80.0, z

    eng = engine(scenario)
    _feed(eng, scenario, 0.5, bad={("GM00", 30): nan, ("GM08", 50): huge})
    assert eng.status == STATUS_DEGRADED
    assert "GM00: block at sample 30 invalid: 10 non-finite samples" in eng.detail
    assert "beyond the physical bound 50 m/s^2" in eng.detail
    assert all(np.isfinite(eng.sim.last.p_n))  # held, never NaN in the model
    zeroed = engine(scenario)  # the same as that station's samples held at zero acceleration

    def zero(y, z):
        return np.zeros_like(y), np.zeros_like(z)

    _feed(zeroed, scenario, 0.5, bad={("GM00", 30): zero, ("GM08", 50): zero})
    assert np.array_equal(zeroed.sim.last.p_n, eng.sim.last.p_n)
    _feed_from(eng, scenario, 0.5, 2.8)
    assert eng.status == STATUS_OK, eng.detail


def test_a_malformed_block_is_dropped_as_a_gap(scenario):
    eng = engine(scenario)
    st = scenario.stations[0]
    y, z = st.motion.y, st.motion.z
    assert not eng.add_block(st.station_id, 0, y[:10], z[:9])  # lengths differ
    assert not eng.add_block(st.station_id, 0, y[:0], z[:0])  # empty
    assert not eng.add_block(st.station_id, 0, y[:10], z[:10], sample_rate_hz=-200.0)
    assert eng.add_block(st.station_id, 10, y[10:20], z[10:20])
    assert eng.add_block(st.station_id, 20, y[20:30], z[20:30])
    eng.advance()
    gm00 = eng.stations[0]
    assert gm00.next_index == 30 and gm00.input.sequencer.gap_samples == 10
    assert gm00.input.counts == {"malformed": 3}
    assert (
        "sample_rate_hz = -200 Hz is not > 0" in gm00.input.problem
        or "missing" in gm00.input.problem
    )


def test_silent_station_degrades(scenario):
    eng = engine(scenario)
    for sid, k, y, z in blocks(scenario, seconds=1.0):
        if sid != "GM15" or k < 40:  # GM15 goes silent after 0.2 s
            eng.add_block(sid, k, y, z)
    eng.advance()
    assert eng.status == STATUS_DEGRADED and "GM15" in eng.detail
    assert eng.model_time_s > 0.9  # the model goes on with the live stations
