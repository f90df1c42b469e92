"""Live input end to end: the default crossing's three stations served by a SeedLink server
on loopback in real time, read by the ground_motion node through its SeedLink client,
into the simulator and safety node (separate processes): the same responses and the same
advisories as the file replay of the same records."""

from __future__ import annotations

import time

import numpy as np
import obspy
import pytest
from conftest import HANG_S, read_messages, sample_clocked_policy, wait_for_text, wait_until

from tstbi_ros.bench.seedlink_server import SeedLinkServer, records_of
from tstbi_ros.groundmotion.scenario import load_scenario

pytestmark = pytest.mark.slow

SECONDS = 5.0


def _station_files(tmp_path):
    """The default scenario's stations (El Centro 0.3 g lateral, wave passage), the first
    seconds, as one three-channel miniSEED file per station (m/s^2, float32; the line points
    north: x = N, y = -E)."""
    sc = load_scenario()
    n = round(SECONDS * sc.sample_rate_hz)
    files, streams = {}, []
    for st in sc.stations:
        m = st.motion
        traces = [
            obspy.Trace(
                np.asarray(data[:n], dtype=np.float32),
                header={
                    "network": "XX",
                    "station": st.station_id,
                    "location": "00",
                    "channel": cha,
                    "sampling_rate": sc.sample_rate_hz,
                    "starttime": obspy.UTCDateTime("2026-12-15T00:00:00"),
                },
            )
            for cha, data in (("HNN", m.x), ("HNE", -m.y), ("HNZ", m.z))
        ]
        path = tmp_path / f"XX.{st.station_id}.00.mseed"
        obspy.Stream(traces).write(str(path), format="MSEED", encoding="FLOAT32")
        files[st.station_id] = (path, st.chainage_m)
        streams.append(obspy.Stream(traces))
    return files, streams


def _scenarios(tmp_path, files, server):
    stations = "".join(
        f'[[station]]\nid = "{sid}"\nchainage_m = {ch}\n'
        f'source = {{ kind = "record", files = ["{p.name}"], units = "m/s^2", '
        'baseline = "none" }\n'
        for sid, (p, ch) in files.items()
    )
    first = next(iter(files.values()))[0].name
    replay = tmp_path / "replay.toml"
    replay.write_text(
        "[stream]\nsample_rate_hz = 200.0\nblock_samples = 10\n"
        f'[source]\nkind = "record"\nfiles = ["{first}"]\nunits = "m/s^2"\nbaseline = "none"\n'
        + stations
    )
    live = tmp_path / "live.toml"
    live.write_text(
        "[stream]\nsample_rate_hz = 200.0\nblock_samples = 10\n"
        f'[source]\nkind = "seedlink"\nserver = "{server}"\nunits = "m/s^2"\n'
        + "".join(
            f'[[station]]\nid = "{sid}"\nchainage_m = {ch}\nstream = "XX.{sid}.00.HN?"\n'
            for sid, (_p, ch) in files.items()
        )
    )
    return replay, live


class _Decided:
    """Follows /train_response and /safety_indices from this process, so that a run ends
    once the safety node has decided on every response (not after a fixed wait, which a
    loaded machine overruns)."""

    def __init__(self) -> None:
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from tstbi_msgs.msg import SafetyIndices, TrainResponse

        if not rclpy.ok():
            rclpy.init()
        self.node = rclpy.create_node("seedlink_test_watcher")
        self.response_t = self.indices_t = -1.0
        self.changed = time.monotonic()
        self.node.create_subscription(TrainResponse, "/train_response", self._on_response, 5000)
        self.node.create_subscription(SafetyIndices, "/safety_indices", self._on_indices, 5000)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on_response(self, msg) -> None:
        self.response_t = max(self.response_t, msg.model_time_s)

    def _on_indices(self, msg) -> None:
        self.indices_t, self.changed = max(self.indices_t, msg.model_time_s), time.monotonic()

    def wait(self) -> None:
        """Until the indices reach the newest response, or none came for 5 s (responses the
        node does not trust have no indices)."""
        wait_until(
            lambda: self.indices_t >= self.response_t > 0 or time.monotonic() - self.changed > 5.0,
            "the safety node's decisions on every response",
        )

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _run(tmp_path, spawn, name, scenario, policy="", gm_params=()):
    bag = tmp_path / name
    rec = spawn("record", "-o", str(bag), "/speed_advisory", "/train_response", "/diagnostics")
    wait_for_text(rec, "recording")
    sim = spawn(
        "node",
        "simulator",
        "--ros-args",
        "-p",
        f"scenario:={scenario}",
        "-p",
        "exit_at_end:=true",
    )
    safety = spawn(
        "node",
        "safety",
        "--ros-args",
        "-p",
        f"scenario:={scenario}",
        "-p",
        "lookahead_mode:=none",
        *(("-p", f"policy_file:={policy}") if policy else ()),
    )
    wait_for_text(sim, "responses every")
    wait_for_text(safety, "until the pipeline is healthy")
    wait_for_text(rec, "subscribed /train_response")
    decided = _Decided()
    gm = spawn(
        "node",
        "ground_motion",
        "--ros-args",
        "-p",
        f"scenario:={scenario}",
        "-p",
        "min_subscribers:=2",  # the simulator and the safety node
        "-p",
        f"wait_for_subscribers_s:={HANG_S}",
        *(a for kv in gm_params for a in ("-p", kv)),
    )
    try:
        assert gm.wait() == 0, gm.output()
        assert sim.wait() == 0, sim.output()
        decided.wait()
        time.sleep(1.0)  # and the silence of the streams' end, 0.5 s, said
    finally:
        decided.close()
    safety.stop()
    assert rec.stop() == 0
    return (
        read_messages(bag, "/speed_advisory"),
        read_messages(bag, "/train_response"),
        read_messages(bag, "/diagnostics"),
        gm.output(),
    )


def test_seedlink_feed_decides_as_the_file_replay(tmp_path, spawn):
    files, streams = _station_files(tmp_path)
    records = sorted(
        (r for s in streams for r in records_of(s)), key=lambda r: (r.due_s, r.station, r.channel)
    )
    with SeedLinkServer(records, rate=1.0) as server:
        replay, live = _scenarios(tmp_path, files, server.address)
        policy = sample_clocked_policy(tmp_path)
        adv_file, resp_file, _d, _log = _run(tmp_path, spawn, "file", replay, policy)
        adv_live, resp_live, diags, log = _run(tmp_path, spawn, "live", live, policy)
    assert "SeedLink feed ended by the server" in log and "late_samples 0" in log
    assert len(resp_live) == len(resp_file) > 0.9 * SECONDS * 100
    for a, b in zip(resp_file, resp_live, strict=True):
        assert a.model_time_s == b.model_time_s
        assert np.array_equal(a.wheel_vertical_force_n, b.wheel_vertical_force_n)
        assert np.array_equal(a.derailment_factor_2m_peak, b.derailment_factor_2m_peak)

    def decisions(adv):
        # the restrictions, which come from the samples alone (a CAUTION may also come from
        # the wall clock - a node late on a loaded machine - and is not compared)
        return [(a.level, a.model_time_s, list(a.causes)) for a in adv if a.level >= 2]

    assert decisions(adv_live) == decisions(adv_file)
    assert decisions(adv_live)  # the crossing is not all clear
    assert all(a.level != 0 for a in adv_live)  # and never PROCEED: the train is on the bridge
    gm_diag = [st for m in diags for st in m.status if st.name.startswith("ground_motion: ")]
    keys = {kv.key for st in gm_diag for kv in st.values}
    assert {"feed_latency_ms_last", "feed_problems"} <= keys


def test_a_live_station_falling_silent_during_an_alert_stops_the_train(tmp_path, spawn):
    """Fault case on the live path: the middle station's records stop 2.3 s into the feed,
    after the alerts (1.99 s) and before the indices would stop the train (3.08 s). The
    simulator cannot advance without that station's motion; the safety node must stop the
    train for the lost input itself - a STOP whose cause is the silence, latched, naming no
    index - and nothing below STOP after it (measured: REDUCE_SPEED at the 1.35 s alert, the
    reliability unknown so early in the run, then STOP "no GroundMotion for 0.51 s from GM08
    during an earthquake alert")."""
    files, streams = _station_files(tmp_path)
    silent_from = 2.3
    records = sorted(
        (
            r
            for s in streams
            for r in records_of(s)
            if not (r.station == "GM08" and r.due_s >= silent_from)
        ),
        key=lambda r: (r.due_s, r.station, r.channel),
    )
    with SeedLinkServer(records, rate=1.0) as server:
        _replay, live = _scenarios(tmp_path, files, server.address)
        adv, resp, _diags, log = _run(tmp_path, spawn, "live", live)
    assert resp and "SeedLink feed ended by the server" in log
    stops = [a for a in adv if a.level == 3]
    assert stops, [(a.level, a.reason) for a in adv]
    first = stops[0]
    assert first.latched
    # the silence is seen as a stale station (no block for 0.5 s), a station whose samples
    # lag the others' (the other stations go on), or a simulator that cannot advance: which
    # comes first depends on the machine's load
    lost = {"ground_motion_stale", "ground_motion_invalid", "simulator_silent"}
    assert set(first.causes) & lost, [(a.level, a.model_time_s, a.reason) for a in adv]
    index_names = {"derailment_factor", "wheel_unloading", "wheelset_lateral_force"}
    assert not set(first.causes) & index_names
    assert "GM08" in first.reason or "TrainResponse" in first.reason
    after = adv[adv.index(first) :]
    assert all(a.level == 3 for a in after)  # latched: nothing below STOP once stopped


def test_a_seedlink_server_killed_during_an_alert_stops_the_train(tmp_path, spawn):
    """Fault case on the live path: the server is killed (every connection reset, nothing
    listening) 2.3 s into the feed, after the alerts. The ground-motion node says so on
    /diagnostics (ERROR) and sends the stations' blocks on as GAP while the sample clock runs
    (its run ends after duration_s of samples); the safety node stops the train for the lost
    input - a latched STOP - and nothing below STOP comes after it."""
    import threading

    files, streams = _station_files(tmp_path)
    records = sorted(
        (r for s in streams for r in records_of(s)), key=lambda r: (r.due_s, r.station, r.channel)
    )
    with SeedLinkServer(records, rate=1.0) as server:

        def kill() -> None:
            wait_until(lambda: server.sent > 0, "the first record sent")
            time.sleep(2.3)
            server.kill()

        killer = threading.Thread(target=kill, daemon=True)
        killer.start()
        _replay, live = _scenarios(tmp_path, files, server.address)
        adv, resp, diags, log = _run(
            tmp_path, spawn, "live", live, gm_params=(f"duration_s:={SECONDS}",)
        )
        killer.join(HANG_S)
    assert resp and "SeedLink 127.0.0.1" in log and "connection" in log, log[-2000:]
    gm_errors = [
        st.message
        for m in diags
        for st in m.status
        if st.name.startswith("ground_motion: ") and st.level == 2
    ]
    assert any("SeedLink" in text for text in gm_errors), gm_errors
    stops = [a for a in adv if a.level == 3]
    assert stops and stops[0].latched, [(a.level, a.reason) for a in adv]
    after = adv[adv.index(stops[0]) :]
    assert all(a.level == 3 for a in after), [(a.level, a.reason) for a in after]
    assert all(a.level != 0 for a in adv)  # never PROCEED: the train is on the bridge
