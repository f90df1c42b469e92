"""``player`` node: republish a bag's messages, with their original timing or as fast as the
subscribers take them.

Timed mode sleeps to each message's receive time (scaled by ``rate``) on a monotonic clock,
drift-free. ``fast`` mode publishes on reliable, deep publishers and, after every
``fast_batch`` messages, waits until every subscriber has acknowledged them: a subscriber that
keeps a history at least that deep (the project's nodes do) loses none.
"""

from __future__ import annotations

import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from tstbi_ros.bag.reader import BagReader
from tstbi_ros.ros import qos as rqos
from tstbi_ros.ros.msgtypes import message_class
from tstbi_ros.ros.params import Param, declare_parameters, non_empty, non_negative, positive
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
        lambda v: None if v >= 1 else "must be >= 1",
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
        "depth",
        1000,
        "publisher history depth (messages)",
        lambda v: None if v >= 1 else "must be >= 1",
    ),
]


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
            profile: QoSProfile = rqos.from_dict(stored, depth=self.params["depth"])
            if self.params["fast"]:
                profile.reliability = ReliabilityPolicy.RELIABLE
            self.publishers_by_topic[name] = self.create_publisher(
                message_class(info.type), name, profile
            )
        self.published = 0
        self.start_stream("player")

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
        since_ack = 0
        t0_bag: int | None = None
        t0_wall = time.monotonic()
        for msg in self.reader.messages(self.topics):
            if self._stop.is_set():
                break
            if not fast:
                if t0_bag is None:
                    t0_bag = msg.log_time_ns
                    t0_wall = time.monotonic()
                due = t0_wall + (msg.log_time_ns - t0_bag) * 1e-9 / rate
                delay = due - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
            self.publishers_by_topic[msg.topic].publish(msg.data)
            self.published += 1
            if fast:
                since_ack += 1
                if since_ack >= batch:
                    self._wait_acked()
                    since_ack = 0
        self._wait_acked()
        self.get_logger().info(f"played {self.published} messages from {self.reader.path}")

    def destroy_node(self) -> None:
        self.stop_stream()
        super().destroy_node()
