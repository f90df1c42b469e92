"""``recorder`` node: every topic (or the named ones) to a rosbag2 MCAP bag, raw CDR bytes.

Like ``ros2 bag record``: topics are discovered from the graph every ``discovery_period_s``
(so topics that appear later are picked up, their type read from the graph), each subscription
matches its publishers' QoS, and messages are stored exactly as they arrived. The chunk in
progress is closed every ``flush_period_s``, so a crash loses at most that much.

Nothing it could have kept is lost, and nothing silently: a subscription to reliable
publishers keeps all samples (KEEP_ALL: a reliable writer waits for it rather than the
reader overwriting what it has not yet taken), each callback takes everything queued on its
topic at once (no executor round trip per message), and what DDS still reports lost (a
best-effort topic, a publisher's own short history overwritten before delivery) is counted
per topic, logged at WARN and written into the bag's ``metadata.yaml`` under ``custom_data``
(``tstbi.lost./topic``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from tstbi_ros.bag.msgdef import message_definition
from tstbi_ros.bag.writer import BagWriter
from tstbi_ros.ros import qos as rqos
from tstbi_ros.ros.msgtypes import message_class
from tstbi_ros.ros.params import Param, at_least, declare_parameters, non_empty, positive
from tstbi_ros.ros.writers import writers_of

# Graph-internal topics that `ros2 bag record --all` users rarely want in a regression bag.
DEFAULT_EXCLUDED = ("/rosout", "/parameter_events")

PARAMS = [
    Param("output", "", "bag folder to create (must not exist unless overwrite)", non_empty),
    Param("topics", [], "topics to record; empty: all but /rosout and /parameter_events"),
    Param("overwrite", False, "replace an existing bag folder"),
    Param("discovery_period_s", 0.2, "how often the graph is polled for new topics (s)", positive),
    Param("flush_period_s", 1.0, "close the MCAP chunk in progress this often (s)", positive),
    Param(
        "chunk_size_bytes",
        1 << 20,
        "close an MCAP chunk at this uncompressed size (bytes)",
        at_least(1024),
    ),
    Param(
        "queue_depth",
        2000,
        "subscription history depth per topic for best-effort publishers (messages); reliable "
        "ones are recorded with KEEP_ALL",
        at_least(1),
    ),
]


class RecorderNode(Node):
    """Records topics into ``output`` (a rosbag2 folder); closes the bag on destroy."""

    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)

    def __init__(self, node_name: str = "recorder", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.params = declare_parameters(self, PARAMS)
        self._wanted = [self._absolute(t) for t in self.params["topics"]]
        self.writer = BagWriter(
            Path(self.params["output"]),
            overwrite=self.params["overwrite"],
            chunk_size_bytes=self.params["chunk_size_bytes"],
        )
        self._recorded: dict[str, object] = {}
        self._writers: dict[str, dict[str, str]] = {}  # topic -> gid -> who
        self.received = 0
        self.lost: dict[str, int] = {}
        self._discover()
        self.create_timer(self.params["discovery_period_s"], self._discover)
        self.create_timer(self.params["flush_period_s"], self.writer.flush)
        self.get_logger().info(
            f"recording {'all topics' if not self._wanted else ', '.join(self._wanted)} "
            f"to {self.writer.path}"
        )

    def _absolute(self, topic: str) -> str:
        return topic if topic.startswith("/") else "/" + topic

    def _wants(self, topic: str) -> bool:
        if self._wanted:
            return topic in self._wanted
        return topic not in DEFAULT_EXCLUDED

    def _note_writers(self) -> None:
        """Every writer each recorded topic has had (node and endpoint GID), into the bag's
        ``custom_data`` as ``tstbi.writers.<topic>``: whoever else wrote /ground_motion or
        /earthquake_alert during the run is named in the bag (and the run's summary)."""
        for topic, sub in self._recorded.items():
            if sub is None:
                continue
            seen = self._writers.setdefault(topic, {})
            for gid, who in writers_of(self, topic).items():
                if gid not in seen or "_NODE_NAME_UNKNOWN_" in seen[gid]:  # named later
                    seen[gid] = who
            if seen:
                self.writer.custom_data[f"tstbi.writers.{topic}"] = ", ".join(seen.values())

    def _discover(self) -> None:
        self._note_writers()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not self._wants(topic):
                continue
            publishers = [
                p
                for p in self.get_publishers_info_by_topic(topic)
                if p.node_name != self.get_name()
            ]
            if not publishers:
                continue
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warning(
                    f"{topic} is published with several types {types}; recording {type_name}"
                )
            try:
                msgdef = message_definition(type_name)
                cls = message_class(type_name)
            except Exception as exc:
                # unknown type: say so once, keep recording the rest
                self.get_logger().error(f"cannot record {topic}: {exc}")
                self._recorded[topic] = None
                continue
            profile: QoSProfile = rqos.matching_subscription_qos(
                publishers, self.params["queue_depth"]
            )
            if profile.reliability == ReliabilityPolicy.RELIABLE:
                profile.history = HistoryPolicy.KEEP_ALL
            offered = [rqos.to_dict(p.qos_profile) for p in publishers]
            self.writer.add_topic(topic, msgdef, offered)
            self._recorded[topic] = self.create_subscription(
                cls,
                topic,
                self._callback_for(topic),
                profile,
                raw=True,
                event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_lost_for(topic)),
            )
            self.get_logger().info(f"subscribed {topic} [{type_name}]")
        self._note_writers()

    def _on_lost_for(self, topic: str):
        def on_lost(info) -> None:
            self.lost[topic] = int(info.total_count)
            self.writer.custom_data[f"tstbi.lost.{topic}"] = str(self.lost[topic])
            self.get_logger().warning(
                f"{topic}: {info.total_count_change} messages lost before they reached the "
                f"recorder ({info.total_count} in all)"
            )

        return on_lost

    def _store(self, topic: str, data, info) -> None:
        received = info.get("received_timestamp") if isinstance(info, dict) else None
        source = info.get("source_timestamp") if isinstance(info, dict) else None
        log_time = int(received) if received else time.time_ns()
        self.writer.write(topic, bytes(data), log_time, int(source) if source else log_time)
        self.received += 1

    def _callback_for(self, topic: str):
        def on_message(data: bytes, info) -> None:
            self._store(topic, data, info)
            sub = self._recorded.get(topic)
            if sub is None:
                return
            for _ in range(10_000):  # take the rest of the queue now (bounded: timers run)
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                self._store(topic, got[0], got[1])

        return on_message

    def drain(self, timeout_s: float = 2.0) -> int:
        """Write what has arrived but was not yet taken (the spin ended with a stop request
        while the queues still held messages: a recorder short of CPU would lose the end of
        the run). Returns how many were written."""
        deadline = time.monotonic() + timeout_s
        taken = 0
        for topic, sub in self._recorded.items():
            if sub is None:
                continue
            while time.monotonic() < deadline:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                self._store(topic, got[0], got[1])
                taken += 1
        return taken

    def destroy_node(self) -> None:
        if self.context.ok():
            self.drain()
        try:
            self.writer.close()
        except OSError as exc:  # the disk is full: what was written stays, without an index
            print(
                f"[ERROR] [{self.get_name()}]: bag {self.writer.path} not finished: "
                f"{exc.strerror}; what it holds: tstbi bag reindex {self.writer.path} (where "
                "there is space)",
                file=sys.stderr,
                flush=True,
            )
            super().destroy_node()
            return
        text = f"bag closed: {self.writer.path} ({self.received} messages)"
        if self.lost:
            text += "; LOST " + ", ".join(f"{t}: {n}" for t, n in sorted(self.lost.items()))
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after shutdown rosout is gone; the log line still belongs on the console
            print(f"[INFO] [{self.get_name()}]: {text}", file=sys.stderr, flush=True)
        super().destroy_node()
