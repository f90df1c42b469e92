"""``player`` node: republish a bag's messages, with their original timing or as fast as the
subscribers take them.

Timed mode sleeps to each message's receive time (scaled by ``rate``) on a monotonic clock,
drift-free. ``fast`` mode publishes on reliable, deep publishers and, after every
``fast_batch`` messages, waits until every subscriber has acknowledged them: a subscriber that
keeps a history at least that deep (the project's nodes do) loses none.

With ``clock_hz`` > 0 the player publishes ``/clock`` (``rosgraph_msgs/Clock``) with the bag's
time, before the message it belongs to and at most ``clock_hz`` times per second of bag time,
so that nodes with ``use_sim_time`` follow the replay at any rate. ``start_offset_s`` skips the
bag's first seconds; ``loops`` plays it that many times (0: until stopped), each pass's times
shifted by the played span so that ``/clock`` never goes back.

``lockstep`` mode (``tstbi replay``, see :mod:`tstbi_ros.ros.lockstep`): after each message the
player waits until the ``lockstep_nodes`` have taken everything published since (their
``ReplayProgress``); a GroundMotion block goes to the safety node's topic first, then to the
simulator's. The ``collect_topics`` (the pipeline's outputs) are subscribed and written, as
received, to the bag ``collect_bag``; the player finishes only when it holds every message the
nodes say they published on them.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from tstbi_ros.bag.msgdef import message_definition
from tstbi_ros.bag.reader import BagReader
from tstbi_ros.bag.writer import BagWriter
from tstbi_ros.ros import lockstep as ls
from tstbi_ros.ros import qos as rqos
from tstbi_ros.ros.msgtypes import message_class
from tstbi_ros.ros.params import (
    Param,
    at_least,
    declare_parameters,
    non_empty,
    non_negative,
    positive,
)
from tstbi_ros.ros.worker import StreamWorker, wait_for_subscribers

PARAMS = [
    Param("bag", "", "bag folder or .mcap file to play", non_empty),
    Param("rate", 1.0, "playback speed factor (1 = recorded timing)", positive),
    Param("fast", False, "ignore timing: publish as fast as subscribers acknowledge"),
    Param("topics", [], "topics to play; empty: all"),
    Param(
        "fast_batch",
        50,
        "fast mode: messages per topic between acknowledgement waits",
        at_least(1),
    ),
    Param(
        "wait_for_subscribers_s",
        10.0,
        "wait up to this long for every topic to have a subscriber before starting (s)",
        non_negative,
    ),
    Param(
        "ack_timeout_s",
        30.0,
        "fast mode / end: give up waiting for acknowledgements (s)",
        positive,
    ),
    Param(
        "clock_hz", 0.0, "publish /clock with the bag's time at up to this rate (Hz)", non_negative
    ),
    Param("start_offset_s", 0.0, "skip the bag's first seconds (s)", non_negative),
    Param(
        "loops",
        1,
        "how many times to play the bag; 0: until stopped",
        non_negative,
    ),
    Param(
        "depth",
        1000,
        "publisher history depth (messages)",
        at_least(1),
    ),
    Param("lockstep", False, "lockstep replay: one message at a time, the pipeline quiescent"),
    Param(
        "lockstep_nodes",
        ["simulator", "safety", "train"],
        "lockstep: the nodes whose progress is waited for",
    ),
    Param("safety_ground_topic", ls.SAFETY_GROUND_TOPIC, "lockstep: the safety node's blocks"),
    Param("step_timeout_s", 300.0, "lockstep: give up when one step takes longer (s)", positive),
    Param("collect_topics", [], "lockstep: output topics to subscribe and write"),
    Param("collect_bag", "", "lockstep: bag folder the collected topics are written to"),
]

GROUND_MOTION_TYPE = "tstbi_msgs/msg/GroundMotion"
COMPLETE_KEY = "tstbi.lockstep.played"  # in the collected bag: every input was played


class LockstepError(RuntimeError):
    """A lockstep replay that cannot go on (a node that stopped reporting, lost messages)."""


class PlayerNode(StreamWorker, Node):
    """Plays ``bag`` once in a worker thread; ``finished`` is set when it is done."""

    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)
    # Reliable writers heartbeat every 10 ms (Fast DDS default 3 s): an acknowledgement wait
    # then ends as soon as the readers hold the batch, not at the next 3 s heartbeat.

    def __init__(self, node_name: str = "player", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.params = declare_parameters(self, PARAMS)
        self.reader = BagReader(Path(self.params["bag"]))
        wanted = self.params["topics"] or list(self.reader.topics)
        unknown = [t for t in wanted if t not in self.reader.topics]
        if unknown:
            raise ValueError(f"{self.reader.path}: no topic {', '.join(unknown)} in the bag")
        self.topics = wanted
        self.publishers_by_topic = {}
        for name in wanted:
            info = self.reader.topics[name]
            stored = info.offered_qos_profiles[0] if info.offered_qos_profiles else {}
            profile, notes = rqos.from_dict(stored, depth=self.params["depth"], topic=name)
            for note in notes:
                self.get_logger().info(f"{self.reader.path}: {name}: QoS {note}")
            if self.params["fast"]:
                profile.reliability = ReliabilityPolicy.RELIABLE
            self.publishers_by_topic[name] = self.create_publisher(
                message_class(info.type), name, profile
            )
        self.clock_pub = (
            self.create_publisher(Clock, "/clock", QoSProfile(depth=10))
            if self.params["clock_hz"] > 0
            else None
        )
        self.clock_published = 0
        self.published = 0
        self.lockstep = bool(self.params["lockstep"])
        if self.lockstep:
            self._setup_lockstep()
        self.start_stream("player")

    # -- lockstep -----------------------------------------------------------------------------
    def _setup_lockstep(self) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy
        from tstbi_msgs.msg import ReplayProgress

        p = self.params
        self.own_published: dict[str, int] = dict.fromkeys(self.publishers_by_topic, 0)
        self.safety_ground_pub = None
        ground = [t for t in self.topics if self.reader.topics[t].type == GROUND_MOTION_TYPE]
        if ground:
            profile = QoSProfile(depth=self.params["depth"])
            profile.reliability = ReliabilityPolicy.RELIABLE
            self.safety_ground_pub = self.create_publisher(
                message_class(GROUND_MOTION_TYPE), p["safety_ground_topic"], profile
            )
            self.own_published[p["safety_ground_topic"]] = 0
        self.reports: dict[str, tuple[dict[str, int], dict[str, int]]] = {}
        self.progress_changed = threading.Condition()
        self.progress_sub = self.create_subscription(
            ReplayProgress, ls.PROGRESS_TOPIC, self._on_progress, ls.PROGRESS_QOS
        )
        self.collected: dict[str, int] = {}
        self.collectors: list[tuple[object, object]] = []
        self.collect_writer = None
        if p["collect_topics"]:
            if not p["collect_bag"]:
                raise ValueError("collect_topics needs collect_bag")
            self.collect_writer = BagWriter(Path(p["collect_bag"]), overwrite=True)
            types = dict(self.get_topic_names_and_types())
            for topic in p["collect_topics"]:
                type_name = _COLLECT_TYPES.get(topic) or (types.get(topic) or [""])[0]
                if not type_name:
                    raise ValueError(f"collect topic {topic}: type unknown")
                if topic == "/speed_advisory":
                    profile = rqos.LOCKSTEP_ADVISORY_QOS
                else:
                    profile = QoSProfile(
                        depth=100000,
                        history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE,
                    )
                self.collect_writer.add_topic(
                    topic, message_definition(type_name), [rqos.to_dict(profile)]
                )
                self.collected[topic] = 0
                callback = self._collector(topic)
                sub = self.create_subscription(
                    message_class(type_name), topic, callback, profile, raw=True
                )
                self.collectors.append((sub, callback))

    def _collector(self, topic: str):
        def on_message(data: bytes, info) -> None:
            received = info.get("received_timestamp") if isinstance(info, dict) else None
            log_time = int(received) if received else time.time_ns()
            assert self.collect_writer is not None
            with self.progress_changed:  # (the executor and the waiting thread both take)
                self.collect_writer.write(topic, bytes(data), log_time)
                self.collected[topic] += 1
                self.progress_changed.notify_all()

        return on_message

    def _on_progress(self, msg) -> None:
        taken = dict(zip(msg.inputs, (int(n) for n in msg.taken), strict=True))
        published = dict(zip(msg.outputs, (int(n) for n in msg.published), strict=True))
        with self.progress_changed:
            self.reports[msg.node] = (taken, published)
            self.progress_changed.notify_all()

    def _take_reports(self) -> None:
        """The reports queued on the progress subscription, taken here and now (the executor
        may not wake for the last one, see tstbi_ros.ros.lockstep)."""
        for sub, callback in [(self.progress_sub, None), *self.collectors]:
            for _ in range(1000):
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                if callback is None:
                    self._on_progress(got[0])
                else:
                    callback(got[0], got[1])

    def _totals(self) -> dict[str, int]:
        total = dict(self.own_published)
        for _, published in self.reports.values():
            for topic, n in published.items():
                total[topic] = total.get(topic, 0) + n
        return total

    def _wait_until(self, ready, what: str) -> None:
        """Wait (in 50 ms slices, a stop request honoured) until ``ready()`` gives (True, _)."""
        start = time.monotonic()
        deadline = start + self.params["step_timeout_s"]
        said = start
        with self.progress_changed:
            while True:
                ok, pending = ready()
                if ok or self._stop.is_set():
                    return
                now = time.monotonic()
                if now - said > 10.0:
                    said = now
                    self.get_logger().warning(
                        f"lockstep: waiting {now - start:.0f} s for {what}: {pending}"
                    )
                self._take_reports()
                if now > deadline:
                    raise LockstepError(
                        f"lockstep: {what} not reached in {self.params['step_timeout_s']:g} s "
                        f"({pending})"
                    )
                self.progress_changed.wait(0.05)

    def _everyone_reported(self) -> tuple[bool, str]:
        missing = [n for n in self.params["lockstep_nodes"] if n not in self.reports]
        return (not missing, f"no progress yet from {', '.join(missing)}")

    def _quiescent(self) -> tuple[bool, str]:
        ok, pending = self._everyone_reported()
        if not ok:
            return ok, pending
        return ls.quiescent(self.reports, self.own_published)

    def _collected_all(self) -> tuple[bool, str]:
        total = self._totals()
        for topic, n in self.collected.items():
            if n < total.get(topic, 0):
                return False, f"collected {n} of {total.get(topic, 0)} on {topic}"
        return True, ""

    def _step(self, pub, topic: str, data) -> None:
        pub.publish(data)
        with self.progress_changed:
            self.own_published[topic] += 1
        self._wait_until(self._quiescent, f"quiescence after message {self.published + 1}")

    def _stream_lockstep(self) -> None:
        self._wait_until(self._everyone_reported, "progress from every lockstep node")
        self._wait_until(self._quiescent, "a quiescent pipeline before the first message")
        for topic in self.collected:
            self._wait_until(
                lambda t=topic: (self.count_publishers(t) > 0, f"no publisher on {t}"),
                f"a publisher on {topic}",
            )
        time.sleep(0.3)  # (matching is two-sided: the writers see the collector too)
        begin = self.reader.start_ns + round(self.params["start_offset_s"] * 1e9)
        for msg in self.reader.messages(self.topics):
            if self._stop.is_set():
                break
            if msg.log_time_ns < begin:
                continue
            is_ground = self.reader.topics[msg.topic].type == GROUND_MOTION_TYPE
            if is_ground and self.safety_ground_pub is not None:
                # the safety node holds the samples before any response made from them
                self._step(self.safety_ground_pub, self.params["safety_ground_topic"], msg.data)
            self._step(self.publishers_by_topic[msg.topic], msg.topic, msg.data)
            self.published += 1
        self._wait_until(self._collected_all, "every output collected")
        if self.collect_writer is not None:
            with self.progress_changed:
                if not self._stop.is_set():  # (a replay stopped early is not complete)
                    self.collect_writer.custom_data[COMPLETE_KEY] = str(self.published)
                self.collect_writer.close()
        total = self._totals()
        self.get_logger().info(
            f"lockstep: played {self.published} messages from {self.reader.path}; collected "
            + ", ".join(f"{t} {self.collected[t]}/{total.get(t, 0)}" for t in self.collected)
        )

    def _wait_acked(self) -> None:
        late = self.wait_acked(
            list(self.publishers_by_topic.values()), self.params["ack_timeout_s"]
        )
        for pub in late:
            if not self._stop.is_set():
                self.get_logger().warning(
                    f"{pub.topic_name}: not all messages acknowledged in time"
                )

    def _stream(self) -> None:
        if self.lockstep:
            self._stream_lockstep()
            return
        if not wait_for_subscribers(
            list(self.publishers_by_topic.values()),
            self.params["wait_for_subscribers_s"],
            self._stop,
        ):
            lonely = [
                t for t, p in self.publishers_by_topic.items() if not p.get_subscription_count()
            ]
            self.get_logger().warning(f"no subscriber yet on {', '.join(lonely)}: playing anyway")
        fast = self.params["fast"]
        rate = self.params["rate"]
        batch = self.params["fast_batch"]
        first, last = self.reader.start_ns, self.reader.end_ns
        begin = first + round(self.params["start_offset_s"] * 1e9)
        span = max(last - begin, 0) + 1  # each pass's times shift by this
        clock_every = round(1e9 / self.params["clock_hz"]) if self.clock_pub else 0
        last_clock = None
        since_ack = 0
        t0_wall = time.monotonic()
        loops = self.params["loops"]
        n = 0
        while not self._stop.is_set() and (loops == 0 or n < loops):
            for msg in self.reader.messages(self.topics):
                if self._stop.is_set():
                    break
                if msg.log_time_ns < begin:
                    continue
                bag_t = msg.log_time_ns + n * span  # the replay's own, never-decreasing time
                if not fast:
                    due = t0_wall + (bag_t - begin) * 1e-9 / rate
                    delay = due - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
                if self.clock_pub and (last_clock is None or bag_t - last_clock >= clock_every):
                    self.clock_pub.publish(
                        Clock(clock=Time(sec=bag_t // 10**9, nanosec=bag_t % 10**9))
                    )
                    self.clock_published += 1
                    last_clock = bag_t
                self.publishers_by_topic[msg.topic].publish(msg.data)
                self.published += 1
                if fast:
                    since_ack += 1
                    if since_ack >= batch:
                        self._wait_acked()
                        since_ack = 0
            n += 1
        self._wait_acked()
        clock = f", {self.clock_published} /clock" if self.clock_pub else ""
        self.get_logger().info(
            f"played {self.published} messages{clock} from {self.reader.path} ({n} pass(es))"
        )

    def destroy_node(self) -> None:
        self.stop_stream()
        writer = getattr(self, "collect_writer", None)
        if writer is not None and not writer.closed:
            with self.progress_changed:
                writer.close()  # a replay stopped early keeps what it collected
        super().destroy_node()


_COLLECT_TYPES = {  # the pipeline's outputs (their publishers may not be discovered yet)
    "/train_response": "tstbi_msgs/msg/TrainResponse",
    "/safety_indices": "tstbi_msgs/msg/SafetyIndices",
    "/speed_advisory": "tstbi_msgs/msg/SpeedAdvisory",
    "/train_state": "tstbi_msgs/msg/TrainState",
}
