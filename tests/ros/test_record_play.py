"""Real processes: publish -> record -> read back (rosbags, mcap); play -> record again;
a recorder killed mid-run; late topics; bad input at the command line."""

from __future__ import annotations

import itertools
import json
import signal
import time

import pytest
from conftest import HANG_S, REPO, read_messages, tstbi, wait_for_text, wait_until
from rosbags.highlevel import AnyReader

TOPICS4 = "[/rate/a, /rate/b, /rate/c, /rate/d]"
REPO_BAGS = REPO / "bags"


def source(spawn, *params: str):
    """A probe_source that waits for its subscribers as long as the suite's hang guard (its
    own default, 10 s, gives up and publishes to nobody on a slow machine)."""
    args = ["node", "probe_source", "--ros-args", "-p", f"wait_timeout_s:={HANG_S}"]
    for p in params:
        args += ["-p", p]
    return spawn(*args)


# the player waits for its subscribers as long as the hang guard (10 s by default)
PLAY_WAITS = ("--ros-args", "-p", f"wait_for_subscribers_s:={HANG_S}")


def log_times_s(bag) -> list[float]:
    """Every message's log time (s) in the bag, as rosbags reads it."""
    with AnyReader([bag]) as reader:
        return [t * 1e-9 for _, t, _ in reader.messages()]


def publish_times_s(bag) -> list[float]:
    """Every message's publish time (s): the writer's source timestamp the recorder stores
    (read with the mcap library)."""
    from mcap.reader import make_reader

    (path,) = bag.glob("*.mcap")
    with path.open("rb") as f:
        return sorted(m.publish_time * 1e-9 for _, _, m in make_reader(f).iter_messages())


def payloads_by_topic(bag) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


def test_record_2000_msgs_per_second_loses_nothing(tmp_path, spawn):
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag))
    wait_for_text(rec, "recording")
    # 4 topics x 500 Hz = 2,000 messages/s aggregate for 3 s.
    src = source(spawn, f"topics:={TOPICS4}", "rate_hz:=500.0", "count:=1500")
    assert src.wait() == 0, src.output()  # it exits once the recorder has acknowledged all
    assert rec.stop() == 0, rec.output()  # and the recorder writes what it holds as it stops
    got = payloads_by_topic(bag)
    assert {t: len(v) for t, v in got.items()} == {f"/rate/{c}": 1500 for c in "abcd"}
    info = json.loads(tstbi("bag", "info", str(bag), "--json", check=True).stdout)
    assert info["complete"] and info["message_count"] == 6000
    times = log_times_s(bag)  # the span bag info reports is the bag's own
    assert info["duration_s"] == pytest.approx(max(times) - min(times), abs=1e-6)
    with AnyReader([bag]) as reader:  # the independent reader decodes our custom type
        conn = next(c for c in reader.connections if c.topic == "/rate/a")
        _, _, raw = next(reader.messages(connections=[conn]))
        msg = reader.deserialize(raw, conn.msgtype)
        assert msg.station_id == "PROBE" and msg.first_sample_index == 0


def test_topic_appearing_later_is_picked_up(tmp_path, spawn):
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag))
    wait_for_text(rec, "recording")
    time.sleep(1.0)  # the recorder is running with nothing to record
    src = source(spawn, "topics:=[/late/topic]", "count:=100")
    assert src.wait() == 0, src.output()
    assert rec.stop() == 0
    assert len(payloads_by_topic(bag)["/late/topic"]) == 100


def test_the_bag_names_every_writer_of_a_topic(tmp_path, spawn):
    """Two writers on /gm (two processes): the bag's metadata names both, by node and
    endpoint GID (custom_data tstbi.writers./gm), as the pipeline's summary reports them."""
    from tstbi_ros.pipeline import recorded_writers

    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag), "/gm")
    wait_for_text(rec, "recording")
    first = source(spawn, "topics:=[/gm]", "count:=0")
    wait_for_text(rec, "subscribed /gm")
    second = spawn(
        "node", "probe_source", "--ros-args", "-r", "__node:=second_writer",
        "-p", "topics:=[/gm]", "-p", "count:=0",
    )  # fmt: skip
    wait_until(lambda: "second_writer" in rec.output() or _flushed(bag) > 400, "both writing")
    time.sleep(2.0)  # the recorder's graph discovery runs every second
    first.stop(), second.stop()
    assert rec.stop() == 0
    writers = recorded_writers(bag)["/gm"]
    assert len(writers) == 2 and any("/second_writer (gid " in w for w in writers), writers
    assert len({w.split("gid ")[1] for w in writers}) == 2


def _flushed(bag) -> int:
    """Messages on disk in a bag being written (0 before its first chunk)."""
    from tstbi_ros.bag.errors import BagError
    from tstbi_ros.bag.reader import BagReader

    try:
        return BagReader(bag).message_count
    except (BagError, OSError):
        return 0


def test_killed_recorder_leaves_readable_bag(tmp_path, spawn):
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag), "/gm")
    wait_for_text(rec, "recording")
    src = spawn("node", "probe_source", "--ros-args", "-p", "topics:=[/gm]", "-p", "count:=0")
    wait_for_text(rec, "subscribed /gm")
    wait_until(lambda: _flushed(bag) >= 200, "200 messages flushed to the bag")
    rec.signal(signal.SIGKILL)
    rec.wait()
    src.stop()
    info = tstbi("bag", "info", str(bag))
    assert info.returncode == 0, info.stderr
    assert "TRUNCATED" in info.stdout
    recovered = json.loads(tstbi("bag", "info", str(bag), "--json").stdout)["message_count"]
    assert recovered >= 200 * 1.0  # at least the chunks flushed each second
    assert tstbi("bag", "reindex", str(bag)).returncode == 0
    assert len(payloads_by_topic(bag)["/gm"]) == recovered


def test_play_fast_then_record_gives_identical_payloads(tmp_path, spawn):
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag))
    wait_for_text(rec, "recording")
    src = source(spawn, "topics:=[/p/a, /p/b]", "rate_hz:=400.0", "count:=400")
    assert src.wait() == 0
    assert rec.stop() == 0
    again = tmp_path / "again"
    rec2 = spawn("record", "-o", str(again), "/p/a", "/p/b")
    wait_for_text(rec2, "recording")
    play = tstbi("play", str(bag), "--fast", *PLAY_WAITS)
    assert play.returncode == 0, play.stdout + play.stderr
    assert "not all messages acknowledged" not in play.stderr + play.stdout
    assert rec2.stop() == 0
    assert payloads_by_topic(again) == payloads_by_topic(bag)


def test_timed_play_keeps_original_timing(tmp_path, spawn):
    """At --rate 2 every message is published at its recorded time from the first, halved:
    never earlier (the publish times the recorder stores, the player's own). How close to it
    on this machine is measured by `tstbi bench --transport`, not asserted here."""
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag))
    wait_for_text(rec, "recording")
    src = source(spawn, "topics:=[/timed]", "rate_hz:=100.0", "count:=200")
    assert src.wait() == 0
    assert rec.stop() == 0
    again = tmp_path / "again"
    rec2 = spawn("record", "-o", str(again))
    wait_for_text(rec2, "recording")
    play = tstbi("play", str(bag), "--rate", "2.0", *PLAY_WAITS)
    assert play.returncode == 0, play.stderr
    assert rec2.stop() == 0
    original, replayed = log_times_s(bag), publish_times_s(again)
    assert len(replayed) == len(original) == 200
    due = [(t - original[0]) / 2.0 for t in original]
    sent = [t - replayed[0] for t in replayed]
    # counted from the first message (its own wake-up delay, up to a few ms on a busy
    # machine, is the tolerance): never early...
    assert all(s >= d - 0.02 for s, d in zip(sent, due, strict=True)), "published early"
    # ...and the rate applied: the replay of the 2 s recording ends near 1 s, far earlier
    # than at rate 1 (0.5 s of margin: 50 times a wake-up delay; the schedule is absolute, so
    # lateness does not add up)
    assert sent[-1] < 0.75 * (original[-1] - original[0])


def test_play_clock_start_offset_and_loops(tmp_path, spawn):
    """--clock publishes the bag's time (never decreasing across passes), --start-offset skips
    the bag's first seconds, --loop N plays it N times."""
    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag))
    wait_for_text(rec, "recording")
    src = source(spawn, "topics:=[/timed]", "rate_hz:=100.0", "count:=200")
    assert src.wait() == 0
    assert rec.stop() == 0
    with AnyReader([bag]) as reader:
        times = [t for _, t, _ in reader.messages()]
    kept = sum(t >= times[0] + 500_000_000 for t in times)
    again = tmp_path / "again"
    rec2 = spawn("record", "-o", str(again), "/timed", "/clock")
    wait_for_text(rec2, "recording")
    play = tstbi(
        "play", str(bag), "--rate", "4", "--clock", "20", "--start-offset", "0.5", "--loop", "2",
        *PLAY_WAITS,
    )  # fmt: skip
    assert play.returncode == 0, play.stderr
    assert rec2.stop() == 0
    with AnyReader([again]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        clock = next(c for c in reader.connections if c.topic == "/clock")
        stamps = []
        for conn, _, raw in reader.messages(connections=[clock]):
            m = reader.deserialize(raw, conn.msgtype).clock
            stamps.append(m.sec * 10**9 + m.nanosec)
    assert counts["/timed"] == 2 * kept
    assert all(b > a for a, b in itertools.pairwise(stamps))  # never back
    assert stamps[0] >= times[0] + 500_000_000
    span = times[-1] - (times[0] + 500_000_000)
    assert stamps[-1] >= times[0] + 500_000_000 + span  # the second pass is shifted
    assert len(stamps) <= 2 * (span / 5e7 + 2)  # at most 20 per second of bag time


def test_record_refuses_existing_bag(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    result = tstbi("record", "-o", str(bag))
    assert result.returncode == 2
    assert "already exists" in result.stderr and str(bag) in result.stderr


def test_bag_info_and_play_on_bad_input(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 100)
    for args in (("bag", "info", str(junk)), ("play", str(junk))):
        result = tstbi(*args)
        assert result.returncode == 3, result.stderr
        assert "junk.mcap: not an MCAP file: offset 0" in result.stderr
    result = tstbi("bag", "info", str(tmp_path / "nothing"))
    assert result.returncode == 3 and "no such bag" in result.stderr


def test_recorder_stopped_with_messages_queued_writes_them(tmp_path):
    """A stop request can end the spin while the subscription queues still hold messages (a
    recorder short of CPU at the end of a run): closing the bag writes them, none is lost."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from tstbi_msgs.msg import GroundMotion

    from tstbi_ros.ros.recorder import RecorderNode

    if not rclpy.ok():
        rclpy.init()
    source = rclpy.create_node("drain_source")
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=500, reliability=ReliabilityPolicy.RELIABLE
    )
    pub = source.create_publisher(GroundMotion, "/drain", qos)
    bag = tmp_path / "bag"
    rec = RecorderNode(
        "drain_recorder",
        parameter_overrides=[
            Parameter("output", value=str(bag)),
            Parameter("topics", value=["/drain"]),
        ],
    )
    try:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (
            rec._recorded.get("/drain") and pub.get_subscription_count() >= 1
        ):
            rec._discover()
            time.sleep(0.05)
        assert pub.get_subscription_count() >= 1
        for k in range(300):  # the recorder is never spun: everything stays queued
            msg = GroundMotion()
            msg.station_id = "DRAIN"
            msg.first_sample_index = k
            pub.publish(msg)
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
    finally:
        rec.destroy_node()  # the stop: drains, then closes the bag
        source.destroy_node()
    assert rec.received == 300
    with AnyReader([bag]) as reader:
        conn = next(c for c in reader.connections if c.topic == "/drain")
        got = [
            reader.deserialize(raw, conn.msgtype).first_sample_index
            for _, _, raw in reader.messages(connections=[conn])
        ]
    assert got == list(range(300))


def _dispatch_client(tmp_path, timeout_s: float):
    """examples/dispatch_client.py in the background: (process, its JSON-lines log)."""
    import subprocess
    import sys

    from conftest import REPO

    log = tmp_path / "client.jsonl"
    out = open(log, "w")  # noqa: SIM115 (closed with the process by the caller's wait)
    proc = subprocess.Popen(
        [
            sys.executable,
            str(REPO / "examples" / "dispatch_client.py"),
            "--timeout",
            str(timeout_s),
        ],
        stdout=out,
        stderr=subprocess.STDOUT,
        cwd=REPO,
    )
    return proc, log


def _client_advisories(log) -> list[dict]:
    events = [json.loads(ln) for ln in log.read_text().splitlines() if ln.startswith("{")]
    return [e for e in events if e["event"] == "advisory"]


def test_a_dispatch_client_hears_every_advisory_of_a_replayed_bag(tmp_path, spawn):
    """A blessed bag (recorded before the lease was stored: its /speed_advisory profile says
    an infinite lease) replays with the live writer's 1 s lease, said in the log; the dispatch
    client, asking for that lease, gets every advisory in order, and on the player's end
    reports the writer gone and exits 1."""
    from tstbi_ros.bag.reader import BagReader

    bag = REPO_BAGS / "elcentro_0.3g"
    stored = BagReader(bag).topics["/speed_advisory"].offered_qos_profiles[0]
    assert stored["liveliness_lease_duration"]["sec"] > 10**9  # infinite: the old recorder's
    client, log = _dispatch_client(tmp_path, HANG_S)
    try:
        play = spawn("play", str(bag), "--topics", "/speed_advisory", *PLAY_WAITS)
        assert play.p.wait(HANG_S) == 0, play.output()
        assert client.wait(HANG_S) == 1, log.read_text()
    finally:
        if client.poll() is None:
            client.kill()
    assert "liveliness_lease_duration recorded infinite where the live writers offer 1 s" in (
        play.output()
    )
    played = [m.sequence for m in read_messages(bag, "/speed_advisory")]
    heard = [a["sequence"] for a in _client_advisories(log)]
    assert heard == played and len(played) >= 2, (heard, played)
    assert "the safety node is gone" in log.read_text()


def test_the_recorder_stores_every_offered_qos_field_and_the_player_offers_them(tmp_path, spawn):
    """A writer with the safety node's QoS and a 5 s deadline: the bag's
    offered_qos_profiles hold the 1 s lease and the deadline as rosbag2 writes them; played
    back, the same profile is offered (no field left to a default) and the client hears all."""
    import rclpy
    from rclpy.duration import Duration
    from tstbi_msgs.msg import SpeedAdvisory

    from tstbi_ros.bag.reader import BagReader
    from tstbi_ros.ros.qos import ADVISORY_QOS

    bag = tmp_path / "bag"
    rec = spawn("record", "-o", str(bag), "/speed_advisory")
    wait_for_text(rec, "recording")
    if not rclpy.ok():
        rclpy.init()
    node = rclpy.create_node("qos_writer")
    qos = ADVISORY_QOS
    qos = type(qos)(
        history=qos.history,
        depth=qos.depth,
        reliability=qos.reliability,
        durability=qos.durability,
        liveliness=qos.liveliness,
        liveliness_lease_duration=qos.liveliness_lease_duration,
        deadline=Duration(seconds=5.0),
    )
    pub = node.create_publisher(SpeedAdvisory, "/speed_advisory", qos)
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, "the recorder's subscription")
        for k in range(4):
            pub.publish(SpeedAdvisory(train_id="T1", sequence=k, level=min(k, 3)))
            rclpy.spin_once(node, timeout_sec=0.1)
        end = time.monotonic() + 1.0  # (the recorder writes what it has taken on SIGINT)
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        rec.p.send_signal(signal.SIGINT)
        rec.p.wait(HANG_S)
        node.destroy_publisher(pub)
        node.destroy_node()
    # the writer is gone before the client starts (its transient-local sample would reach it)
    probe = rclpy.create_node("qos_probe")
    try:
        wait_until(lambda: probe.count_publishers("/speed_advisory") == 0, "the writer gone")
    finally:
        probe.destroy_node()
    assert [m.sequence for m in read_messages(bag, "/speed_advisory")] == [0, 1, 2, 3]
    profile = BagReader(bag).topics["/speed_advisory"].offered_qos_profiles[0]
    assert profile["liveliness"] == "automatic"
    assert profile["liveliness_lease_duration"] == {"sec": 1, "nsec": 0}, profile
    assert profile["deadline"] == {"sec": 5, "nsec": 0}, profile
    assert profile["durability"] == "transient_local" and profile["reliability"] == "reliable"
    client, log = _dispatch_client(tmp_path, HANG_S)
    try:
        play = spawn("play", str(bag), *PLAY_WAITS)
        assert play.p.wait(HANG_S) == 0, play.output()
        client.wait(HANG_S)
    finally:
        if client.poll() is None:
            client.kill()
    assert "QoS" not in play.output(), play.output()
    assert [a["sequence"] for a in _client_advisories(log)] == [0, 1, 2, 3], log.read_text()
