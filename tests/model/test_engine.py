"""The streaming engine: never ahead of the data, duplicates and out-of-order blocks dropped,
silent stations degrade the status, and bit-identical outputs however the blocks arrive."""

from __future__ import annotations

import numpy as np
import pytest

from tstbi_ros.groundmotion.scenario import load_scenario
from tstbi_ros.model.engine import STATUS_DEGRADED, STATUS_OK, StreamingEngine
from tstbi_ros.model.irregularity import sample_irregularity
from tstbi_ros.model.run import default_modal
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


def test_duplicates_and_out_of_order_blocks_are_dropped(scenario):
    eng = engine(scenario)
    st = scenario.stations[0]
    y, z = st.motion.y[:10], st.motion.z[:10]
    assert eng.add_block(st.station_id, 0, y, z)
    assert not eng.add_block(st.station_id, 0, y, z)  # duplicate
    assert not eng.add_block(st.station_id, 20, y, z)  # a gap: out of order
    assert not eng.add_block("NOPE", 0, y, z)
    assert eng.dropped == 3


def test_silent_station_degrades(scenario):
    eng = engine(scenario)
    for sid, k, y, z in blocks(scenario, seconds=1.0):
        if sid != "GM15" or k < 40:  # GM15 goes silent after 0.2 s
            eng.add_block(sid, k, y, z)
    eng.advance()
    assert eng.status == STATUS_DEGRADED and "GM15" in eng.detail
    assert eng.model_time_s > 0.9  # the model goes on with the live stations
