"""Nobody else's data, no PROCEED by omission, on real processes: a second writer of a
station's blocks (by content, by tag), forged and replayed acknowledgements, ground-motion
times, a block far ahead, a block of a million samples, an unauthenticated advisory (at the
train and at the line monitor)."""

from __future__ import annotations

import math
import signal
import time

import pytest
from conftest import wait_for_text
from test_faults import _alert
from test_safety_node import Feeder, safety

pytestmark = pytest.mark.slow

SHAKING = 1.5  # m/s^2 lateral: 153 gal, shaking (the release needs < 10 gal for 5 s)


class Rogue:
    """A second writer on /ground_motion (another node of this process): all-zero blocks for
    one station, one block ahead of the real stream; unsigned."""

    def __init__(self, feeder: Feeder, station: str = "GM00") -> None:
        self.feeder, self.station = feeder, station
        self.node = feeder.rclpy.create_node("rogue_writer")
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
        )
        self.pub = self.node.create_publisher(feeder.GroundMotion, "/ground_motion", qos)
        feeder.executor.add_node(self.node)
        feeder.matched(self.pub)

    def ahead(self) -> None:
        f = self.feeder
        m = f.GroundMotion()
        m.station_id, m.chainage_m, m.sample_rate_hz = self.station, 0.0, 200.0
        m.first_sample_index = f.k + f.BLOCK - f.k % f.BLOCK  # the next block's samples
        f.set_record_time(m.first_sample_time, m.first_sample_index / 200.0)
        m.header.stamp = f.node.get_clock().now().to_msg()
        m.accel_x = m.accel_y = m.accel_z = [0.0] * f.BLOCK
        self.pub.publish(m)

    def close(self) -> None:
        self.feeder.executor.remove_node(self.node)
        self.node.destroy_node()


def _feed(feeder, blocks, rogue=None, accel_y=0.01):
    for _ in range(blocks):
        if rogue is not None:
            rogue.ahead()
        feeder.step(feeder.BLOCK, accel_y=accel_y)


def _diagnostics(feeder):
    from diagnostic_msgs.msg import DiagnosticArray

    got: list = []
    feeder.node.create_subscription(DiagnosticArray, "/diagnostics", got.append, 100)
    return got


def _ack(feeder, sequence, key=None, ring=None, replay_of=None):
    """An AcknowledgeStop request by operator disp-1: signed with ``key`` (a key id in
    ``ring``), a copy of an earlier request (``replay_of``), or unsigned."""
    from tstbi_msgs.srv import AcknowledgeStop

    from tstbi_ros.ros.auth import MessageAuth

    client = feeder.node.create_client(AcknowledgeStop, "/safety/acknowledge_stop")
    if replay_of is not None:
        return feeder.call(client, replay_of), replay_of
    req = AcknowledgeStop.Request(operator_id="disp-1", sequence=sequence)
    if ring is not None:
        MessageAuth(str(ring)).sign(req, key)
    return feeder.call(client, req), req


def test_a_rogue_writer_during_shaking_is_a_conflict_and_no_ack_is_accepted(spawn, keys):
    """Authenticated: the rogue's unsigned zeros, one block ahead, while the ground shakes at
    153 gal during an alert: STOP latched (ground_motion_conflict), /diagnostics ERROR naming
    the topic's writers, every acknowledgement refused - unsigned, forged (another key's
    tag), replayed, and a correctly tagged one while the conflict is recent. After the
    rogue has gone and the ground is quiet, the correctly tagged one is accepted."""
    feeder = Feeder("integrity_feeder", str(keys))
    try:
        proc = safety(spawn, f"keys_dir:={keys}")
        assert "authenticated: 5 keys" in proc.output()
        diags = _diagnostics(feeder)
        feeder.wait_matched()
        feeder.step(900)
        feeder.wait_for(lambda a: a.level == 0)
        keep = _alert(feeder)
        _feed(feeder, 40, accel_y=SHAKING)
        rogue = Rogue(feeder)
        _feed(feeder, 60, rogue, accel_y=SHAKING)
        stop = feeder.wait_for(lambda a: a.level == 3 and "ground_motion_conflict" in a.causes)
        assert stop.latched and "GM00" in stop.reason and "two writers" in stop.reason
        feeder.until(
            lambda: any(
                st.level == b"\x02"  # ERROR
                and "two writers" in st.message
                and "rogue_writer" in st.message
                for m in diags
                for st in m.status
                if st.name.startswith("safety")
            ),
            "/diagnostics ERROR naming the rogue writer",
            lambda: [(st.name, st.level, st.message) for m in diags[-3:] for st in m.status],
        )
        latched = feeder.advisories[-1]
        assert latched.level == 3 and latched.latched
        # unsigned, forged, correctly tagged during the conflict: refused
        unsigned, _ = _ack(feeder, latched.sequence)
        assert not unsigned.accepted and "not authenticated: not signed" in unsigned.message
        from tstbi_ros.security.keys import create_keys

        create_keys(keys.parent / "other", stations=[], trains=[], operators=["disp-1"])
        forged, _ = _ack(feeder, latched.sequence, "operator:disp-1", keys.parent / "other")
        assert not forged.accepted and "tag does not verify" in forged.message
        during, _ = _ack(feeder, latched.sequence, "operator:disp-1", keys)
        assert not during.accepted and "second writer" in during.message, during.message
        rogue.close()
        _feed(feeder, 140)  # quiet ground for 7 s, one writer
        alone = time.monotonic() + 5.5  # and 5 s of the node's clock without a second writer
        while time.monotonic() < alone:
            _feed(feeder, 10)
        ok, request = _ack(feeder, latched.sequence, "operator:disp-1", keys)
        assert ok.accepted, ok.message
        again, _ = _ack(feeder, ok.advisory.sequence, replay_of=request)  # the same request
        assert not again.accepted and "replayed" in again.message
        assert "not authenticated" in proc.output() or "bad message" in proc.output()
        del keep
    finally:
        feeder.close()


def test_without_keys_a_second_writer_is_caught_by_its_blocks(spawn):
    """Unauthenticated (said in the log): the rogue's blocks for samples the real writer
    also sends differ, and the writer sequence goes back: a conflict, STOP during an alert,
    an acknowledgement refused while it is recent."""
    feeder = Feeder("integrity_feeder_nokeys")
    try:
        proc = safety(spawn)
        assert "unauthenticated (no keys_dir)" in proc.output()
        feeder.wait_matched()
        feeder.step(900)
        feeder.wait_for(lambda a: a.level == 0)
        keep = _alert(feeder)
        _feed(feeder, 40, accel_y=SHAKING)
        rogue = Rogue(feeder)
        _feed(feeder, 40, rogue, accel_y=SHAKING)
        stop = feeder.wait_for(lambda a: a.level == 3 and "ground_motion_conflict" in a.causes)
        refused, _ = _ack(feeder, feeder.advisories[-1].sequence)
        assert not refused.accepted and "second writer" in refused.message
        assert stop.latched
        rogue.close()
        del keep
    finally:
        feeder.close()


def test_ground_motion_times_are_checked(spawn):
    """A block stamped 10 s ago, one stamped 10 s ahead, one whose first_sample_time is 10 s
    off its index: not used, the station named (CAUTION without an alert), never PROCEED."""
    feeder = Feeder("times_feeder")
    proc = None
    try:
        proc = safety(spawn)
        feeder.wait_matched()
        feeder.step(900)
        go = feeder.wait_for(lambda a: a.level == 0)
        for case in ("old", "future", "offset"):

            def edit(m, case=case):  # GM08's next block, in place of the real one
                if m.station_id != "GM08":
                    return
                if case == "offset":
                    feeder.set_record_time(m.first_sample_time, m.first_sample_index / 200 + 10)
                m.header.stamp.sec += {"old": -10, "future": 10, "offset": 0}[case]

            feeder.step(10, gm_edit=edit)
            word = {"old": "s old on arrival", "future": "in the future", "offset": "off the"}
            caution = feeder.wait_for(
                lambda a, s=go.sequence, w=word[case]: (
                    a.level == 1 and a.sequence > s and "GM08" in a.reason and w in a.reason
                )
            )
            feeder.step(1400)  # the recovery hold (2 s), then the advisory's hold (3 s)
            go = feeder.wait_for(lambda a, s=caution.sequence: a.level == 0 and a.sequence > s)
    except AssertionError:
        print(proc.output()[-5000:] if proc else "")  # what the node said, beside the failure
        raise
    finally:
        feeder.close()


def test_a_block_far_ahead_and_a_huge_block_leave_the_model_on_the_others(spawn):
    """The simulator: a block 100 s ahead for one station is a jump (its model time never
    runs ahead on zeros; the other stations' samples keep being integrated, the station is
    trusted again after the hold); a block of a million samples is malformed and dropped;
    with such blocks queued it still exits on SIGTERM."""
    from tstbi_msgs.msg import TrainResponse

    feeder = Feeder("jump_feeder")
    try:
        sim = spawn(
            "node", "simulator", "--ros-args", "-p", 'cars:=["trailer"]',
            "-p", "response_topic:=/sim_response",
        )  # fmt: skip
        wait_for_text(sim, "responses every")
        responses: list = []
        sub = feeder.node.create_subscription(
            TrainResponse, "/sim_response", responses.append, 5000
        )
        feeder.until(lambda: feeder.gm.get_subscription_count() >= 1, "the simulator")
        feeder.until(lambda: sub.get_publisher_count() >= 1, "the simulator's responses")
        feeder.spin(0.3)
        feeder.step(400)
        m = feeder.GroundMotion()
        m.station_id, m.chainage_m, m.sample_rate_hz = "GM08", 256.0, 200.0
        m.first_sample_index = feeder.k + 10 - feeder.k % 10 + 20000  # 100 s ahead
        feeder.set_record_time(m.first_sample_time, m.first_sample_index / 200.0)
        m.header.stamp = feeder.node.get_clock().now().to_msg()
        m.accel_x = m.accel_y = m.accel_z = [0.0] * 10
        feeder.gm.publish(m)
        huge = feeder.GroundMotion()
        huge.station_id, huge.chainage_m, huge.sample_rate_hz = "GM15", 480.0, 200.0
        huge.first_sample_index = m.first_sample_index - 20000
        feeder.set_record_time(huge.first_sample_time, huge.first_sample_index / 200.0)
        huge.header.stamp = m.header.stamp
        huge.accel_x = huge.accel_y = huge.accel_z = [0.0] * 1_000_000
        feeder.gm.publish(huge)
        feeder.step(1200)  # 6 s more of every station
        feeder.until(lambda: responses and responses[-1].model_time_s >= feeder.k / 200 - 0.1,
                     "responses up to the fed time")  # fmt: skip
        assert max(r.model_time_s for r in responses) <= feeder.k / 200.0 + 1e-9  # no jump
        assert [r.status for r in responses[-20:]] == [0] * 20  # trusted again after the hold
        assert any(r.status == 1 and "GM08" in r.status_detail for r in responses)
        log = sim.output()
        assert "jump" in log and "1000000 samples in one block, more than 10 s" in log
        for _ in range(5):  # blocks of a million samples queued, then SIGTERM: it exits
            feeder.gm.publish(huge)
        sim.signal(signal.SIGTERM)
        assert sim.wait() == 0, sim.output()[-2000:]
    finally:
        feeder.close()


def test_the_train_takes_an_unauthenticated_advisory_as_stop(spawn, keys):
    from tstbi_ros.ros.qos import ADVISORY_QOS

    feeder = Feeder("unauth_advisory_feeder")
    try:
        train = spawn("node", "train", "--ros-args", "-p", f"keys_dir:={keys}")
        wait_for_text(train, "braking")
        pub = feeder.node.create_publisher(feeder.SpeedAdvisory, "/speed_advisory", ADVISORY_QOS)
        feeder.matched(pub)
        forged = feeder.SpeedAdvisory()
        forged.train_id, forged.level, forged.sequence = "T1", 0, 5  # PROCEED, unsigned
        forged.target_speed_mps = math.nan
        pub.publish(forged)
        feeder.until(lambda: "not authenticated" in train.output(), "the train's answer")
        assert "advisory #5 not authenticated (not signed): STOP" in train.output()
    finally:
        feeder.close()


def test_the_line_monitor_shows_an_unverified_advisory_and_none_as_stop(spawn, keys):
    """The line monitor with the key folder: before any advisory T1 shows STOP ("no advisory
    received yet"); a forged, unsigned PROCEED on T1's advisory topic shows STOP ("not
    authenticated"), never PROCEED."""
    from tstbi_msgs.msg import LineStatus

    from tstbi_ros.ros.qos import ADVISORY_QOS

    feeder = Feeder("line_monitor_feeder")
    seen: list = []
    try:
        feeder.node.create_subscription(LineStatus, "/line/status", seen.append, 10)
        monitor = spawn(
            "node", "line_monitor", "--ros-args", "-p", f"keys_dir:={keys}", "-p", "period_s:=0.1"
        )
        wait_for_text(monitor, "watching 1 trains")
        feeder.until(lambda: seen, "a /line/status")
        first = seen[-1].trains[0]
        assert first.train_id == "T1" and first.level == 3, first
        assert "no advisory received yet" in first.reason and math.isnan(first.chainage_m)
        pub = feeder.node.create_publisher(
            feeder.SpeedAdvisory, "/trains/T1/speed_advisory", ADVISORY_QOS
        )
        feeder.matched(pub)
        forged = feeder.SpeedAdvisory()
        forged.train_id, forged.level, forged.sequence = "T1", 0, 5  # PROCEED, unsigned
        forged.target_speed_mps = math.nan
        pub.publish(forged)
        feeder.until(
            lambda: "not authenticated" in seen[-1].trains[0].reason, "the monitor's answer"
        )
        shown = seen[-1].trains[0]
        assert shown.level == 3 and "advisory #5 not authenticated (not signed)" in shown.reason
        assert all(m.trains[0].level == 3 for m in seen)  # never PROCEED
    finally:
        feeder.close()


def test_the_line_monitor_shows_a_train_whose_advisory_writer_is_gone_as_stop(spawn):
    """A PROCEED from a live writer is shown as sent; once that writer is gone (its
    liveliness lost) the train shows STOP ("no live advisory writer"), not the PROCEED."""
    from tstbi_msgs.msg import LineStatus

    from tstbi_ros.ros.qos import ADVISORY_QOS

    feeder = Feeder("line_monitor_writer")
    seen: list = []
    try:
        feeder.node.create_subscription(LineStatus, "/line/status", seen.append, 10)
        monitor = spawn("node", "line_monitor", "--ros-args", "-p", "period_s:=0.1")
        wait_for_text(monitor, "watching 1 trains")
        pub = feeder.node.create_publisher(
            feeder.SpeedAdvisory, "/trains/T1/speed_advisory", ADVISORY_QOS
        )
        feeder.matched(pub)
        msg = feeder.SpeedAdvisory()
        msg.train_id, msg.level, msg.sequence = "T1", 0, 2  # PROCEED (unauthenticated run)
        msg.target_speed_mps = math.nan
        pub.publish(msg)
        feeder.until(
            lambda: seen and seen[-1].trains[0].level == 0 and seen[-1].trains[0].advisory_live,
            "the PROCEED shown",
        )
        feeder.node.destroy_publisher(pub)
        feeder.until(
            lambda: "no live advisory writer" in seen[-1].trains[0].reason, "the writer's loss"
        )
        shown = seen[-1].trains[0]
        assert shown.level == 3 and not shown.advisory_live and "PROCEED #2" in shown.reason
    finally:
        feeder.close()
