"""The simulator node on real processes: responses clocked by the seismograph samples, the
same whether the ground motion is streamed in real time or as fast as possible."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import read_messages, wait_for_text

pytestmark = pytest.mark.slow  # end to end: `make test`, not `make test-fast`


def crossing(tmp_path, spawn, name: str, realtime: bool):
    bag = tmp_path / name
    rec = spawn("record", "-o", str(bag), "/train_response")
    wait_for_text(rec, "recording")
    sim = spawn(
        "node",
        "simulator",
        "--ros-args",
        "-p",
        'cars:=["trailer"]',
        "-p",
        "exit_at_end:=true",
        "-p",
        "irregularity_seed:=3",
    )
    wait_for_text(sim, "responses every")
    # the ground motion clocks the simulator at once; a response published before the recorder
    # has matched it is gone (volatile, as with `ros2 bag record`), so the stream waits for it
    wait_for_text(rec, "subscribed /train_response")
    gm = spawn(
        "node",
        "ground_motion",
        "--ros-args",
        "-p",
        f"realtime:={str(realtime).lower()}",
        "-p",
        "duration_s:=1.0",
        "-p",
        "alerts:=false",
    )
    assert gm.wait() == 0, gm.output()
    assert sim.wait() == 0, sim.output()
    time.sleep(0.5)
    assert rec.stop() == 0
    return read_messages(bag, "/train_response")


def test_responses_identical_in_real_time_and_fast(tmp_path, spawn):
    fast = crossing(tmp_path, spawn, "fast", realtime=False)
    live = crossing(tmp_path, spawn, "live", realtime=True)
    assert len(fast) == len(live) == 99  # 1 s at 100 Hz of model time
    times = [m.model_time_s for m in fast]
    assert np.all(np.diff(times) > 0) and abs(times[0] - 0.01) < 1e-9
    for a, b in zip(fast, live, strict=True):
        assert a.model_time_s == b.model_time_s
        assert np.array_equal(a.wheel_vertical_force_n, b.wheel_vertical_force_n)
        assert np.array_equal(a.girder_midspan_disp_lateral_m, b.girder_midspan_disp_lateral_m)
    last = fast[-1]
    assert last.status == 0 and last.n_wheelsets == 4 and len(last.wheel_vertical_force_n) == 8
    assert len(last.girder_midspan_disp_lateral_m) == 15
    # wheel loads around their static values
    assert 0.5 < np.mean(last.wheel_vertical_force_n) / np.mean(last.wheel_static_load_n) < 1.5
