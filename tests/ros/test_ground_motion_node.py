"""The ground_motion node on real processes: what it streams equals the scenario, sample for
sample; gaps are flagged, never filled; alerts; pacing; bad scenarios."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import obspy
import pytest
from conftest import read_messages, tstbi, wait_for_text

from tstbi_ros.groundmotion.scenario import load_scenario


def test_fast_stream_equals_scenario_and_alerts(tmp_path, spawn):
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag))
    wait_for_text(rec, "recording")
    gm = spawn(
        "node", "ground_motion", "--ros-args", "-p", "realtime:=false", "-p", "duration_s:=20.0"
    )
    assert gm.wait() == 0, gm.output()
    time.sleep(0.5)
    assert rec.stop() == 0
    blocks = read_messages(bag, "/ground_motion")
    scenario = load_scenario()
    assert len(blocks) == 3 * 400  # 20 s at 200 Hz in blocks of 10, three stations
    for st in scenario.stations:
        mine = [b for b in blocks if b.station_id == st.station_id]
        assert [b.first_sample_index for b in mine] == list(range(0, 4000, 10))
        assert mine[-1].end_of_stream and not any(b.end_of_stream for b in mine[:-1])
        assert all(b.quality == 0 and b.sample_rate_hz == 200.0 for b in mine)
        assert mine[0].chainage_m == st.chainage_m
        x = np.concatenate([b.accel_x for b in mine])
        z = np.concatenate([b.accel_z for b in mine])
        assert np.array_equal(x, st.motion.x[:4000]) and np.array_equal(z, st.motion.z[:4000])
    alerts = read_messages(bag, "/earthquake_alert")
    assert {a.station_id for a in alerts if a.trigger == 1} == {"GM00", "GM08", "GM15"}
    first = {
        a.station_id: a.trigger_time.sec + 1e-9 * a.trigger_time.nanosec
        for a in alerts
        if a.trigger == 1
    }
    # wave passage: the farther stations trigger later, by about their delay
    assert first["GM00"] < first["GM08"] < first["GM15"]
    assert first["GM15"] - first["GM00"] == pytest.approx(0.16, abs=0.02)


def test_realtime_pacing_report(tmp_path, spawn):
    report = tmp_path / "gm.json"
    sink = spawn("node", "probe_sink", "--ros-args", "-p", "topics:=[/ground_motion]")
    wait_for_text(sink, "listening")
    gm = spawn(
        "node",
        "ground_motion",
        "--ros-args",
        "-p",
        "duration_s:=4.0",
        "-p",
        f"report:={json.dumps(str(report))}",
        "-p",
        "alerts:=false",
    )
    assert gm.wait() == 0, gm.output()
    r = json.loads(report.read_text())
    assert r["blocks"] == 3 * 80 and r["streamed_s"] == pytest.approx(4.0)
    # the report has the pacing figures; how well the schedule is kept on this machine is
    # measured by `tstbi bench --stream`, not asserted here
    assert {"drift_ms_end"} <= set(r) and math.isfinite(r["drift_ms_end"])


def test_gap_is_flagged_never_filled(tmp_path, spawn):
    start = obspy.UTCDateTime(2020, 1, 1)
    files = []
    for cha in ("HNN", "HNE", "HNZ"):
        data = np.sin(np.arange(2000) * 0.05) * 0.5
        traces = [
            obspy.Trace(
                data[:800].copy(),
                {"delta": 0.005, "station": "GAPS", "channel": cha, "starttime": start},
            )
        ]
        if cha == "HNE":  # 0.5 s missing from sample 800 on
            traces.append(
                obspy.Trace(
                    data[900:].copy(),
                    {
                        "delta": 0.005,
                        "station": "GAPS",
                        "channel": cha,
                        "starttime": start + 900 * 0.005,
                    },
                )
            )
        else:
            traces = [
                obspy.Trace(
                    data.copy(),
                    {"delta": 0.005, "station": "GAPS", "channel": cha, "starttime": start},
                )
            ]
        path = tmp_path / f"{cha}.mseed"
        obspy.Stream(traces).write(str(path), format="MSEED")
        files.append(path.name)
    scenario = tmp_path / "gap.toml"
    scenario.write_text(
        "[stream]\nsample_rate_hz = 200.0\nblock_samples = 50\n"
        f'[source]\nkind = "record"\nfiles = {json.dumps(files)}\nunits = "m/s^2"\n'
        'baseline = "none"\n[[station]]\nid = "GAPS"\nchainage_m = 0.0\n'
    )
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag), "/ground_motion")
    wait_for_text(rec, "recording")
    gm = spawn(
        "node",
        "ground_motion",
        "--ros-args",
        "-p",
        f"scenario:={json.dumps(str(scenario))}",
        "-p",
        "realtime:=false",
        "-p",
        "alerts:=false",
    )
    assert gm.wait() == 0, gm.output()
    time.sleep(0.3)
    assert rec.stop() == 0
    blocks = read_messages(bag, "/ground_motion")
    assert len(blocks) == 40
    flagged = [b.first_sample_index for b in blocks if b.quality == 1]
    assert flagged == [800, 850]
    gap_block = blocks[16]
    assert "gap" in gap_block.quality_detail
    assert np.all(np.isnan(np.asarray(gap_block.accel_y)))  # the E-W gap lands on the line's y
    assert all(b.quality == 0 for b in blocks if b.first_sample_index not in (800, 850))


def test_bad_scenario_is_a_usage_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[source]\nkind = "record"\nrecord = "elcentro1940"\nwobble = 1\n'
        '[[station]]\nid = "A"\nchainage_m = 0.0\n'
    )
    result = tstbi(
        "node", "ground_motion", "--ros-args", "-p", f"scenario:={json.dumps(str(bad))}"
    )
    assert result.returncode == 2
    assert "bad.toml [source]: unknown key 'wobble'" in result.stderr
