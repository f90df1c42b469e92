"""Live input: SeedLink packets from a server on loopback, through the project's client,
cut into the blocks a replay of the same file gives; missing, late, mis-rated and
unselected packets; counts through the inventory's sensitivity; bad live scenarios."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import obspy
import pytest
from stationfiles import SENSITIVITY_COUNTS_PER_MPS2, inventory, write_three_channel_mseed

from tstbi_ros.bench.seedlink_server import SeedLinkServer, records_of
from tstbi_ros.codes import Quality
from tstbi_ros.datafiles import DataFileError
from tstbi_ros.groundmotion.live import LiveAssembler, build_live_source
from tstbi_ros.groundmotion.processing import assemble_motion
from tstbi_ros.groundmotion.readers import read_components
from tstbi_ros.groundmotion.seedlink import SeedLinkFeed


def _doc(server="127.0.0.1:18000", units="m/s^2", rate=100.0, **source):
    return {
        "stream": {"sample_rate_hz": rate, "block_samples": 10, "line_azimuth_deg": 30.0},
        "source": {"kind": "seedlink", "server": server, "units": units, **source},
        "station": [{"id": "A", "chainage_m": 0.0, "stream": "XX.ELC.00.HN?"}],
    }


def _elc(tmp_path, n=600):
    path = write_three_channel_mseed(tmp_path / "elc.mseed", encoding="FLOAT32")
    st = obspy.read(str(path))
    for tr in st:
        tr.data = tr.data[:n]
    st.write(str(path), format="MSEED", encoding="FLOAT32")
    return path, st


def _collect(src, server_records, rate=20.0, skip=frozenset()):
    with SeedLinkServer(server_records, rate=rate, skip=skip) as srv:
        src = build_live_source(_doc(srv.address, **src), "live.toml", Path("."))
        asm = LiveAssembler(src)
        feed = SeedLinkFeed(src.server, src.stations)
        blocks = [b for tr in feed.packets() if tr is not None for b in asm.push(tr)]
        blocks += asm.flush()
        feed.close()
    return asm, feed, blocks


def test_seedlink_feed_gives_the_blocks_of_the_file(tmp_path):
    path, st = _elc(tmp_path)
    asm, feed, blocks = _collect({}, records_of(st))
    assert feed.ended_by_server and asm.counts["packets"] == 45
    ref = assemble_motion(read_components(path, units="m/s^2"), line_azimuth_deg=30.0)
    assert [b.first_sample_index for b in blocks[:-1]] == list(range(0, 600, 10))
    for c in "xyz":
        got = np.concatenate([getattr(b, c) for b in blocks])
        assert np.array_equal(got, getattr(ref, c)), c  # bit for bit
    assert all(b.quality == Quality.OK for b in blocks)
    end = blocks[-1]  # the feed cannot know its last block: a marker without samples
    assert end.end_of_stream and end.x.size == 0 and not any(b.end_of_stream for b in blocks[:-1])
    assert asm.epoch == st[0].stats.starttime


def test_a_lost_packet_is_a_flagged_gap_never_filled(tmp_path):
    _path, st = _elc(tmp_path)
    records = records_of(st)
    lost = next(i for i, r in enumerate(records) if r.channel == "HNE" and r.due_s > 2.0)
    _asm, _feed, blocks = _collect({"max_latency_s": 0.5}, records, skip=frozenset({lost}))
    t_lost = records[lost].due_s
    lo, hi = round((t_lost - 0.4) * 100), round(t_lost * 100)  # its 40 samples
    flagged = [b for b in blocks if b.quality == Quality.GAP]
    assert [b.first_sample_index for b in flagged] == list(range(lo, hi, 10))
    for b in flagged:
        assert np.all(np.isnan(b.x)) and np.all(np.isnan(b.y))
        assert "10 samples missing" in b.quality_detail
    assert sum(b.x.size for b in blocks) == 600


def _trace(channel, start, data, rate=100.0):
    return obspy.Trace(
        np.asarray(data, dtype=np.float64),
        header={
            "network": "XX",
            "station": "ELC",
            "location": "00",
            "channel": channel,
            "sampling_rate": rate,
            "starttime": start,
        },
    )


def test_late_mis_rated_and_unselected_packets_are_dropped_and_counted():
    src = build_live_source(_doc(), "live.toml", Path("."))
    asm = LiveAssembler(src)
    t0 = obspy.UTCDateTime(2026, 12, 15)
    out = []
    for cha in ("HNN", "HNE", "HNZ"):
        out += asm.push(_trace(cha, t0, np.ones(30)))
    assert [b.first_sample_index for b in out] == [0, 10, 20]
    assert asm.push(_trace("HNN", t0 + 0.25, np.ones(10))) == []  # samples 25-34: 5 late
    assert asm.counts["late_samples"] == 5
    asm.push(_trace("HNZ", t0 + 0.3, np.ones(10), rate=50.0))
    asm.push(_trace("BHZ", t0 + 0.3, np.ones(10)))
    assert asm.counts["rejected"] == 1 and asm.counts["unmatched_packets"] == 1
    problems = asm.take_problems()
    assert any("5 samples" in p and "dropped" in p for p in problems)
    assert any("50 Hz" in p and "not resampled" in p for p in problems)
    assert any("no station selects it" in p for p in problems)
    assert asm.take_problems() == []


def test_a_silent_channel_goes_out_as_a_gap_after_the_latency():
    src = build_live_source(_doc(max_latency_s=0.2), "live.toml", Path("."))
    asm = LiveAssembler(src)
    t0 = obspy.UTCDateTime(2026, 12, 15)
    # Z has 1 s; N and E nothing yet: blocks ending 0.2 s (20 samples) or more behind the
    # newest sample go out, flagged, with no value for the missing channels' samples
    blocks = asm.push(_trace("HNZ", t0, np.ones(100)))
    assert [b.first_sample_index for b in blocks] == list(range(0, 80, 10))
    assert all(b.quality == Quality.GAP and np.isnan(b.x).all() for b in blocks)
    assert asm.push(_trace("HNN", t0, np.ones(100))) == []
    assert asm.counts["late_samples"] == 80  # N's first 0.8 s came too late
    blocks = asm.push(_trace("HNE", t0, np.ones(100)))
    assert [b.first_sample_index for b in blocks] == [80, 90]
    assert all(b.quality == Quality.OK and np.isfinite(b.y).all() for b in blocks)


def test_counts_are_converted_by_the_inventory_sensitivity(tmp_path):
    xml = tmp_path / "inv.xml"
    inventory().write(str(xml), format="STATIONXML")
    doc = _doc(units="counts", inventory=str(xml))
    src = build_live_source(doc, "live.toml", Path("."))
    asm = LiveAssembler(src, obspy.read_inventory(str(xml)))
    t0 = obspy.UTCDateTime(2026, 12, 15)
    blocks = []
    for cha in ("HN1", "HN2", "HNZ"):
        blocks += asm.push(_trace(cha, t0, np.full(10, SENSITIVITY_COUNTS_PER_MPS2)))
    (b,) = blocks
    # 1 m/s^2 on each; channel 1 points at azimuth 180, 2 at 270; line at 30 deg
    assert np.allclose(b.z, 1.0, rtol=1e-3)
    th1, th2 = np.radians(180 - 30), np.radians(270 - 30)
    assert np.allclose(b.x, np.cos(th1) + np.cos(th2), rtol=1e-3)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"server": "localhost"}, "is not HOST:PORT"),
        ({"units": "counts"}, "needs inventory"),
        ({"units": "furlongs"}, "unknown acceleration unit"),
        ({"baseline": "median"}, "baseline = 'median'"),
        ({"max_latency_s": -1.0}, "max_latency_s = -1.0 must be > 0"),
    ],
)
def test_bad_live_scenario_names_file_and_field(change, message):
    doc = _doc()
    doc["source"].update(change)
    with pytest.raises(DataFileError, match=message) as err:
        build_live_source(doc, "live.toml", Path("."))
    assert "live.toml [source]" in str(err.value)
    doc = _doc()
    doc["station"][0]["stream"] = "XX.ELC.HN?"
    with pytest.raises(DataFileError, match=r"live.toml \[\[station\]\] #1: stream"):
        build_live_source(doc, "live.toml", Path("."))


def test_running_mean_baseline_removes_an_offset_and_survives_a_nan():
    src = build_live_source(
        _doc(baseline="running_mean", baseline_tau_s=0.5), "live.toml", Path(".")
    )
    asm = LiveAssembler(src)
    t0 = obspy.UTCDateTime(2026, 12, 15)
    z = np.full(400, 0.3)  # a 0.3 m/s^2 offset on every channel
    z[150] = np.nan
    blocks = []
    for cha in ("HNN", "HNE", "HNZ"):
        blocks += asm.push(_trace(cha, t0, z))
    zs = np.concatenate([b.z for b in blocks])
    assert np.isnan(zs[150]) and np.isfinite(np.delete(zs, 150)).all()
    assert abs(zs[0]) < 1e-12 and np.nanmax(np.abs(zs)) < 1e-9  # a steady offset: removed


@pytest.mark.parametrize("silence", [False, True], ids=["killed", "silent"])
def test_a_server_lost_mid_stream_gives_gaps_in_time_and_the_feed_comes_back(silence):
    """Datalogger records (512-byte Steim-2, ~100-200 samples, channels out of step) from a
    server that is killed (connections reset, nothing listening) or falls silent (stopped,
    its connection open: the keepalive finds it) 2.5 s into a 9 s feed and comes back 3.5 s
    later:
    the feed says why it is down, the outage's blocks go out as GAP while the server is
    still down (in time, not when data resume), the client reconnects, OK blocks follow, and
    every block of every station goes out once. (How soon: `tstbi bench --live`.)"""
    from tstbi_ros.bench.live import live_figures, run_live_feed

    run = run_live_feed(9.0, kill_at_s=2.5, restart_after_s=3.5, silence=silence, guard_s=600)
    figures = live_figures(run)
    expected_error = "nothing for" if silence else "connection"
    assert expected_error in figures["error"], run.errors
    assert figures["gap_blocks_in_time"] > 0, figures
    assert figures["first_ok_after_restart_s"] is not None, figures
    assert figures["connections"] >= 2, figures
    by_station: dict[str, list[int]] = {}
    for _t, b in run.blocks:
        if b.x.size:
            by_station.setdefault(b.station_id, []).append(b.first_sample_index)
    for sid, firsts in by_station.items():
        assert firsts == list(range(0, 900, 10)), sid  # each block once, in order
    assert 100 <= figures["record_samples"]["median"] <= 140, figures["record_samples"]
