"""The fault suite: each fault fed to real processes, and what came out asserted - no PROCEED
on invalid data or an unassessed alert, STOP latched where stated, nodes that survive bad
messages, a dying node under the launcher ending in the fail-safe advisory (recorded), the
train braking when the safety node is gone, stations that recover, a recorder that keeps a
burst, loopback-only sockets, prompt exits on SIGTERM, and clear errors with their codes."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import HANG_S, read_messages, tstbi, wait_for_text, watchdog_policy
from test_safety_node import Feeder, safety

pytestmark = pytest.mark.slow


@pytest.fixture
def feeder():
    f = Feeder("fault_test_feeder")
    yield f
    f.close()


def _alert(feeder, station="GM00"):
    from tstbi_msgs.msg import EarthquakeAlert

    from tstbi_ros.ros.ground_motion import ALERT_QOS

    pub = feeder.node.create_publisher(EarthquakeAlert, "/earthquake_alert", ALERT_QOS)
    feeder.matched(pub)
    a = EarthquakeAlert()
    a.station_id, a.trigger, a.pga_mps2, a.jma_intensity = station, 1, 0.8, 4.5
    feeder.set_record_time(a.trigger_time, feeder.k / 200.0)
    a.header.stamp = feeder.node.get_clock().now().to_msg()
    feeder.auth.sign(a, f"station:{station}")
    pub.publish(a)
    return pub


def _call(feeder, client, req):
    return feeder.call(client, req)


def test_alert_unassessed_then_nan_blocks_stop_latched_never_proceed(spawn, feeder):
    from tstbi_msgs.srv import AcknowledgeStop, GetAdvisory

    safety(spawn)
    feeder.wait_matched()
    feeder.step(900)
    go = feeder.wait_for(lambda a: a.level == 0)
    keep = _alert(feeder)  # an alert: PROCEED no longer holds until the model has assessed it
    pending = feeder.wait_for(lambda a: a.sequence > go.sequence)
    # CAUTION while it is not assessed; or, where the node still had responses of the burst
    # to evaluate when the alert came (a loaded machine), the alert is already reached on
    # the sample clock and the unknown reliability asks REDUCE_SPEED: never PROCEED either way
    assert (pending.level == 1 and "assessment_pending" in pending.causes) or (
        pending.level == 2 and "reliability_unknown" in pending.causes
    ), (pending.level, pending.causes, pending.reason)
    feeder.step(300)  # 1.5 s of the alerting motion integrated at the bridge: assessed
    feeder.step(700)
    # assessed, and it cannot vouch for the rest of the crossing: no what-ifs here, and the
    # ground motion ahead is forecast by nobody (no station up the line): REDUCE_SPEED, never
    # PROCEED, while the alert stands
    unknown = "reliability unknown during an alert"
    again = feeder.wait_for(lambda a: a.sequence >= pending.sequence and unknown in a.reason)
    assert again.level == 2 and "no forecast is calibrated" in again.reason, again.reason
    assert all(a.level != 0 for a in feeder.advisories if a.sequence > go.sequence)
    # NaN samples marked QUALITY_OK during the alert (the response stream stays regular, so
    # the ground-motion check alone must stop): STOP, latched, whatever the flag says
    feeder.step(1, gm_nan_station="GM00")
    feeder.step(40)
    stop = feeder.wait_for(lambda a: a.level == 3 and a.sequence > again.sequence)
    assert stop.latched and "ground_motion_invalid" in stop.causes
    assert "non-finite" in stop.reason and "GM00" in stop.reason
    ack = feeder.node.create_client(AcknowledgeStop, "/safety/acknowledge_stop")
    refused = _call(feeder, ack, AcknowledgeStop.Request(operator_id="d", sequence=stop.sequence))
    assert not refused.accepted and "missing or invalid samples" in refused.message
    feeder.step(400)
    assert all(a.level != 0 for a in feeder.advisories if a.sequence > again.sequence)
    get = feeder.node.create_client(GetAdvisory, "/safety/get_advisory")
    other = _call(feeder, get, GetAdvisory.Request(train_id="T9"))
    assert not other.valid and "no advisory for train 'T9' here" in other.message
    # and a client that reads only the level reads STOP, never the default PROCEED
    assert other.advisory.level == 3 and other.advisory.train_id == "T9"
    assert "no advisory for train 'T9' here" in other.advisory.reason
    del keep


def test_malformed_messages_are_counted_and_never_kill_the_nodes(spawn, feeder):
    from tstbi_msgs.msg import EarthquakeAlert

    proc = safety(spawn)
    sim = spawn(
        "node",
        "simulator",
        "--ros-args",
        "-p",
        'cars:=["trailer"]',
        "-p",
        "response_topic:=/sim_response",
    )
    wait_for_text(sim, "responses every")
    feeder.wait_matched()
    feeder.step(900)
    go = feeder.wait_for(lambda a: a.level == 0)
    bad = [
        ([1.0, 2.0], [1.0], [1.0], 200.0),  # lengths differ
        ([], [], [], 200.0),  # empty
        ([0.0], [0.0], [0.0], -200.0),  # negative rate
        ([0.0], [math.inf], [0.0], 200.0),  # inf
        ([0.0], [99.0], [0.0], 200.0),  # beyond the physical bound
    ]
    for x, y, z, rate in bad:
        m = feeder.GroundMotion()
        m.station_id, m.chainage_m, m.sample_rate_hz = "GM08", 256.0, rate
        m.first_sample_index = feeder.k
        m.accel_x, m.accel_y, m.accel_z = x, y, z
        feeder.gm.publish(m)
    r = feeder.TrainResponse()  # wrong lengths
    r.header.stamp = feeder.node.get_clock().now().to_msg()
    r.train_id, r.model_time_s, r.n_cars = "T1", 1e6, 1
    r.wheel_vertical_force_n = [1.0, 2.0]
    feeder.resp.publish(r)
    s = feeder.TrainState()
    s.header.stamp = feeder.node.get_clock().now().to_msg()
    s.train_id, s.chainage_m, s.speed_mps = "T1", 10.0, 1e5
    feeder.state.publish(s)
    a = EarthquakeAlert()
    a.station_id, a.trigger, a.pga_mps2 = "GM00", 7, math.nan
    from tstbi_ros.ros.ground_motion import ALERT_QOS

    pub = feeder.node.create_publisher(EarthquakeAlert, "/earthquake_alert", ALERT_QOS)
    feeder.matched(pub)
    pub.publish(a)
    feeder.step(100)
    after = [x for x in feeder.advisories if x.sequence > go.sequence]
    assert after and all(x.level != 0 for x in after)
    assert any(x.level == 3 for x in after)  # the malformed TrainResponse: STOP
    assert proc.p.poll() is None and sim.p.poll() is None  # both alive
    log = proc.output()
    assert "bad message #1 on /ground_motion from GM08" in log
    assert "bad message #1 on /train_state from T1" in log and "above the consist" in log
    assert "bad message #1 on /earthquake_alert from GM00" in log
    slog = sim.output()
    assert "bad message #1 on /ground_motion from GM08" in slog
    assert "bad message #1 on /train_state from T1" in slog


def test_simulator_death_under_the_pipeline_ends_fail_safe_recorded(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [*__import__("conftest").TSTBI, "pipeline", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=__import__("conftest").REPO,
    )
    lines, pid, killed_at, ended = [], None, None, None
    for line in proc.stdout:
        lines.append(line)
        m = re.search(r"started simulator \(simulator\), pid (\d+)", line)
        if m:
            pid = int(m.group(1))
        if pid and killed_at is None and "EARTHQUAKE ALERT" in line:
            time.sleep(0.5)
            killed_at = time.monotonic()
            subprocess.run(["kill", "-9", str(pid)], check=False)
        if "[launch] node simulator was killed by SIGKILL; stopped the rest" in line:
            ended = time.monotonic()
    code = proc.wait(HANG_S)
    log = "".join(lines)
    assert code == 1, log[-3000:]
    # the rest stopped after the death, and the time it took said (measured, not asserted
    # here: `tstbi bench --faults`)
    assert killed_at is not None and ended is not None, log[-3000:]
    assert re.search(r"stopped the rest \S+ s after its death", log), log[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run_ok"] is False and summary["failure"]["node"] == "simulator"
    assert "RUN FAILED: simulator (node simulator" in log
    adv = read_messages(out / "bag", "/speed_advisory")
    assert adv[-1].level == 3 and adv[-1].latched, [(a.level, a.reason) for a in adv]
    # the STOP names the lost input: the simulator's responses, or, on a loaded machine, the
    # ground motion whose watchdog (packaged 0.5 s) lapsed first; a latched STOP stays in
    # force with its first reason
    first_stop = next(a for a in adv if a.level == 3 and a.latched)
    assert any(w in first_stop.reason for w in ("no TrainResponse for", "no GroundMotion for")), [
        a.reason for a in adv
    ]


def test_train_brakes_when_the_safety_node_is_killed(spawn, feeder):
    """SIGKILL of the safety node: the train node takes the loss of its advisory writer's
    liveliness (lease 1 s) as STOP and brakes (how soon: `tstbi bench --faults`). Fed at
    real time, as the simulator feeds it: at 4 x real time (800 responses/s) the train
    node's executor served the responses and not the liveliness event, for a minute."""
    feeder.RATE = 1.0
    proc = safety(spawn)
    train = spawn("node", "train")
    wait_for_text(train, "braking")
    feeder.wait_matched()
    # both readers of the responses matched (the safety node's alone satisfies wait_matched):
    # the train advances its model time on them, and publishes TrainState as it does
    feeder.until(lambda: feeder.resp.get_subscription_count() >= 2, "the train's responses")
    states = []
    sub = feeder.node.create_subscription(feeder.TrainState, "/train_state", states.append, 100)
    feeder.until(lambda: sub.get_publisher_count() >= 1, "the train's TrainState")
    end = time.monotonic() + HANG_S
    while not states and time.monotonic() < end:
        feeder.step(20)
    assert states, "no TrainState from the train"
    # the train has the safety node's advisory (its writer matched and alive): only then
    # can its liveliness be lost (a writer killed before the match is never seen at all)
    feeder.until(lambda: "advisory #" in train.output(), "the train's first advisory")
    proc.kill()  # SIGKILL: no goodbye, only the liveliness lease (1 s) tells
    end = time.monotonic() + HANG_S
    while "advisory publisher is lost" not in train.output() and time.monotonic() < end:
        feeder.step(20)
    assert "advisory publisher is lost (liveliness): STOP" in train.output()
    before = states[-1].speed_mps
    feeder.step(600)  # 3 s of model time: emergency braking after the brake delay
    assert states[-1].speed_mps < before - 1.0


def test_recorder_keeps_a_burst_of_5000_reliable_messages(tmp_path):
    """A writer whose history holds the whole burst loses nothing to the recorder, however
    slow the machine; one that keeps the last 1000 can lose messages to a recorder that falls
    behind (on a busy machine: 1 of 5000), and every one lost is counted in the bag's
    metadata - none goes silently (how fast it keeps up: `tstbi bench --transport`)."""
    from tstbi_ros.bench.transport import recorder_burst

    r = recorder_burst(tmp_path, 5000, 5000)
    assert r["recorded"] == 5000 and r["recorder_says_lost"] == 0, r
    r = recorder_burst(tmp_path, 5000, 1000)
    assert r["recorded"] + r["recorder_says_lost"] == 5000, r


def test_receiving_sockets_are_on_the_loopback_only(spawn):
    proc = spawn("node", "probe_sink")
    wait_for_text(proc, "listening")
    time.sleep(1.0)
    ss = subprocess.run(["ss", "-uanp"], capture_output=True, text=True, check=True).stdout
    mine = [ln.split() for ln in ss.splitlines() if f"pid={proc.p.pid}," in ln]
    assert mine, ss
    low, _high = (
        int(v) for v in Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()
    )
    for cols in mine:
        addr, port = cols[3].rsplit(":", 1)
        if addr != "127.0.0.1":
            # rmw_fastrtps 8.4 (Jazzy) adds a UDPv4 transport of its own under LOCALHOST,
            # without an interface whitelist: its send-only sockets take ephemeral ports
            # (see the README). Every socket Fast DDS listens on is on the loopback.
            assert int(port) >= low, cols


@pytest.mark.parametrize(
    "kind", ["ground_motion", "safety", "train", "recorder", "simulator", "player"]
)
def test_every_node_exits_cleanly_on_sigterm(spawn, tmp_path, kind):
    """SIGTERM to a running node: it exits, with 0 (how soon - the README's 1 s - is
    measured by `tstbi bench --faults`, not asserted here)."""
    args = {
        "recorder": ["-p", f"output:={json.dumps(str(tmp_path / 'bag'))}"],
        "player": [
            "-p",
            f"bag:={json.dumps(str(_truncated_bag(tmp_path / 'play', truncate=False)))}",
            "-p",
            "rate:=0.01",
            "-p",
            "wait_for_subscribers_s:=0.0",
        ],
    }
    ready = {
        "ground_motion": "wave passage",
        "safety": "until the pipeline is healthy",
        "train": "braking",
        "recorder": "recording",
        "simulator": "responses every",
        "player": "playing anyway",
    }
    proc = spawn("node", kind, "--ros-args", *args.get(kind, []))
    wait_for_text(proc, ready[kind])
    time.sleep(0.5)  # running, past its start-up
    proc.signal(signal.SIGTERM)
    assert proc.wait() == 0, proc.output()


def test_clear_errors_with_their_exit_codes(tmp_path):
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "metadata.yaml").write_bytes(bytes(range(256)))
    r = tstbi("bag", "info", str(garbage))
    assert r.returncode == 3 and "not a text file" in r.stderr and "Traceback" not in r.stderr
    (garbage / "metadata.yaml").write_text("just: a string\n")
    r = tstbi("bag", "info", str(garbage))
    assert r.returncode == 3 and "not a rosbag2 metadata file" in r.stderr
    r = tstbi("pipeline", "--record", str(tmp_path / "missing.AT2"), "--out", str(tmp_path / "o"))
    assert r.returncode == 3 and "missing.AT2" in r.stderr and "Traceback" not in r.stderr
    policy = tmp_path / "policy.toml"
    text = watchdog_policy(tmp_path, 0.5).read_text()
    policy.write_text(text.replace("response_timeout_s =", "response_timeout ="))
    r = tstbi("pipeline", "--policy", str(policy), "--out", str(tmp_path / "p"))
    assert (
        r.returncode == 3 and f"{policy} [fail_safe]: unknown key 'response_timeout'" in r.stderr
    )
    assert not (tmp_path / "p").exists()  # refused before any node starts
    r = tstbi("node", "simulator", "--ros-args", "-p", "speed_kmhh:=200.0")
    assert r.returncode == 2 and "unknown parameter 'speed_kmhh'" in r.stderr
    r = tstbi("node", "safety", "--ros-args", "-p", "cars:=5")
    assert r.returncode == 2 and "car kinds: motor, trailer" in r.stderr
    r = tstbi("node", "safety", "--ros-args", "-p", 'cars:=["motor", "tram"]')
    assert r.returncode == 2 and "unknown car kind 'tram'" in r.stderr
    launch = tmp_path / "l.toml"
    launch.write_text('[[node]]\nname = "s"\nkind = "safety"\n[node.parameters]\nx = {a = 1}\n')
    r = tstbi("launch", str(launch))
    assert r.returncode == 2 and str(launch) in r.stderr and "'x'" in r.stderr
    launch.write_text(
        '[[node]]\nname = "sim"\nkind = "simulator"\n[node.parameters]\nspeed_kmh = "fast"\n'
    )
    r = tstbi("launch", str(launch))  # checked before any node starts
    assert r.returncode == 2 and "started" not in r.stdout, r.stdout
    assert f"{launch}: node 'sim' (simulator): parameter 'speed_kmh' = 'fast'" in r.stderr
    knet = _obspy_test_knet()
    cut = tmp_path / "cut.knet"
    cut.write_bytes(knet.read_bytes()[:-7])  # cut inside its last line
    r = tstbi("gm", "info", str(cut))
    assert r.returncode == 3 and f"{cut}, line 755" in r.stderr and "Traceback" not in r.stderr
    bag = _truncated_bag(tmp_path / "bag")
    r = tstbi("play", str(bag))
    assert r.returncode == 3 and "is truncated" in r.stderr and "messages are missing" in r.stderr
    assert "--allow-truncated" in r.stderr


def _obspy_test_knet():
    from importlib.resources import files

    return files("obspy") / "io" / "nied" / "tests" / "data" / "test.knet"


def _truncated_bag(path, truncate: bool = True):
    """A bag of 300 GroundMotion messages whose MCAP file lost its second half (a crash)."""
    from rclpy.serialization import serialize_message
    from tstbi_msgs.msg import GroundMotion

    from tstbi_ros.bag import BagWriter, message_definition
    from tstbi_ros.bag.qos import qos_dict

    with BagWriter(path, chunk_size_bytes=4096) as writer:
        writer.add_topic("/gm", message_definition("tstbi_msgs/msg/GroundMotion"), [qos_dict()])
        for k in range(300):
            m = GroundMotion(station_id="S", sample_rate_hz=200.0, first_sample_index=10 * k)
            m.accel_x = m.accel_y = m.accel_z = [0.01 * k] * 10
            writer.write("/gm", serialize_message(m), 1_000_000_000 + 5_000_000 * k)
    if truncate:
        mcap = path / f"{path.name}_0.mcap"
        mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    return path


def test_the_pipeline_after_its_recorder_is_killed(tmp_path):
    import conftest

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [*conftest.TSTBI, "pipeline", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=conftest.REPO,
    )
    lines, pid, killed = [], None, False
    for line in proc.stdout:
        lines.append(line)
        m = re.search(r"started recorder \(recorder\), pid (\d+)", line)
        if m:
            pid = int(m.group(1))
        if pid and not killed and "EARTHQUAKE ALERT" in line:
            time.sleep(1.5)  # a chunk or more is on disk
            subprocess.run(["kill", "-9", str(pid)], check=False)
            killed = True
    code = proc.wait(HANG_S)
    log = "".join(lines)
    assert code == 1, log[-3000:]
    assert "[launch] node recorder was killed by SIGKILL" in log
    assert re.search(r"recorder recorder died: bag \S+ reindexed \(\d+ messages\)", log), log[
        -2000:
    ]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run_ok"] is False and summary["failure"]["node"] == "recorder"
    assert read_messages(out / "bag", "/speed_advisory")  # what it had recorded is kept


def test_a_station_resuming_after_silence_is_readmitted_by_the_safety_node(spawn, feeder):
    import test_safety_node as tsn

    safety(spawn, watchdog_s=3.0)  # a 4 s silence: late on the wall and the sample clocks
    feeder.wait_matched()
    feeder.step(900)
    go = feeder.wait_for(lambda a: a.level == 0)
    everyone = tsn.STATIONS
    tsn.STATIONS = tuple(s for s in everyone if s[0] != "GM08")  # GM08 falls silent for 4 s
    try:
        feeder.step(800)
    finally:
        tsn.STATIONS = everyone
    feeder.step(1600)  # it resumes at its new sample index; 8 s of data for the hold times
    seen = [a for a in feeder.advisories if a.sequence > go.sequence]
    degraded = [a for a in seen if a.level == 1 and "GM08" in a.reason]
    assert degraded, [(a.level, a.reason) for a in seen]
    # PROCEED again: its blocks are taken again (a station whose blocks were all dropped
    # as out of order would stay silent, and CAUTION, for good)
    back = feeder.wait_for(lambda a: a.level == 0 and a.sequence > degraded[0].sequence)
    assert back.reason == "all indices within limits"


def _packets_off_loopback() -> int:
    """Packets sent and received on every interface but the loopback (/proc/net/dev)."""
    total = 0
    for line in Path("/proc/net/dev").read_text().splitlines()[2:]:
        name, data = line.split(":", 1)
        if name.strip() != "lo":
            fields = data.split()
            total += int(fields[1]) + int(fields[9])  # rx packets, tx packets
    return total


def test_no_packet_leaves_the_loopback_while_nodes_talk(spawn):
    deltas = []
    for _ in range(2):  # a second try only if something else on the machine sent
        before = _packets_off_loopback()
        sink = spawn("node", "probe_sink", "--ros-args", "-p", "expect:=400")
        wait_for_text(sink, "listening")
        source = spawn("node", "probe_source", "--ros-args", "-p", "count:=400")
        assert source.wait() == 0 and sink.wait() == 0, sink.output()
        deltas.append(_packets_off_loopback() - before)
        if deltas[-1] == 0:
            break
    assert min(deltas) == 0, deltas


def test_the_train_takes_an_advisory_it_cannot_understand_as_stop(spawn, feeder):
    from tstbi_ros.ros.qos import ADVISORY_QOS

    train = spawn("node", "train")
    wait_for_text(train, "braking")
    pub = feeder.node.create_publisher(feeder.SpeedAdvisory, "/speed_advisory", ADVISORY_QOS)
    feeder.matched(pub)
    bad = feeder.SpeedAdvisory()
    bad.train_id, bad.level, bad.sequence = "T1", 7, 4
    bad.target_speed_mps = math.nan
    pub.publish(bad)
    feeder.until(lambda: "not understood" in train.output(), "the train's answer")
    assert "advisory #4 not understood (unknown level 7): STOP" in train.output()
    assert "bad message #1 on /speed_advisory from T1" in train.output()
    assert train.p.poll() is None


def _pipeline_killing(tmp_path, node: str, after_alert_s: float = 0.5):
    """``tstbi pipeline`` with ``node`` SIGKILLed ``after_alert_s`` after the first alert:
    (exit code, log)."""
    import conftest

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [*conftest.TSTBI, "pipeline", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=conftest.REPO,
    )
    lines, pid, killed = [], None, False
    for line in proc.stdout:
        lines.append(line)
        m = re.search(rf"started {node} \(\w+\), pid (\d+)", line)
        if m:
            pid = int(m.group(1))
        if pid and not killed and "EARTHQUAKE ALERT" in line:
            time.sleep(after_alert_s)
            subprocess.run(["kill", "-9", str(pid)], check=False)
            killed = True
    return proc.wait(HANG_S), "".join(lines), out


def test_the_safety_node_killed_under_the_pipeline_ends_with_the_train_braking(tmp_path):
    """The launcher keeps the train node and the recorder up until the train has taken the
    loss of its advisory writer as STOP and its braking is recorded: the bag ends with
    emergency braking, the run failed naming the safety node."""
    code, log, out = _pipeline_killing(tmp_path, "safety")
    assert code == 1, log[-3000:]
    assert "the train took the loss of safety as STOP" in log, log[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run_ok"] is False and summary["failure"]["node"] == "safety"
    last = summary["train_state_last"]
    assert last["accel_mps2"] == pytest.approx(-1.0), last  # emergency braking, recorded
    states = read_messages(out / "bag", "/train_state")
    assert states[-1].accel_mps2 == pytest.approx(-1.0)
    assert states[-1].speed_mps < states[0].speed_mps
    assert "RUN FAILED: safety" in log


def test_a_full_disk_ends_the_pipeline_saying_so(tmp_path):
    """The recorder on a 5 MB tmpfs: it dies with ENOSPC; the pipeline ends saying "RUN
    FAILED: recorder: no space left on device", exit 1, no traceback, the summary printed
    when it does not fit; the bag, copied where there is space, is readable after
    tstbi bag reindex."""
    import shutil

    import conftest

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=5m", "tmpfs", str(disk)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        out = disk / "run"
        r = subprocess.run(
            [*conftest.TSTBI, "pipeline", "--out", str(out)],
            capture_output=True,
            text=True,
            cwd=conftest.REPO,
            timeout=HANG_S,
            check=False,
        )
        log = r.stdout + r.stderr
        assert r.returncode == 1, log[-3000:]
        assert "RUN FAILED: recorder: no space left on device" in log, log[-3000:]
        assert "Traceback" not in log, log[-5000:]
        if not (out / "summary.json").is_file():
            assert "summary.json not written" in log and '"run_ok": false' in log
        copy = tmp_path / "bag"
        shutil.copytree(out / "bag", copy)
    finally:
        subprocess.run(["umount", str(disk)], check=False)
    r = tstbi("bag", "reindex", str(copy))
    assert r.returncode == 0, r.stdout + r.stderr
    assert read_messages(copy, "/ground_motion")  # what the bag holds is read again
