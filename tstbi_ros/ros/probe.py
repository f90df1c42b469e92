"""Transport probes: ``probe_source`` streams GroundMotion blocks at a fixed rate, and
``probe_sink`` measures what arrives (count, gaps, latency from the header stamp).

They are the measuring instruments of the transport itself (like ``ros2 topic pub/hz/delay``,
which the PyPI wheels do not ship): recorder throughput and cross-process latency are measured
with them, in the tests and by ``tstbi bench --transport``.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tstbi_msgs.msg import GroundMotion

from tstbi_ros import jsonout
from tstbi_ros.ros.params import Param, at_least, declare_parameters, non_negative, positive
from tstbi_ros.ros.worker import StreamWorker, wait_for_subscribers

SOURCE_PARAMS = [
    Param("topics", ["/ground_motion"], "topics to publish every block on"),
    Param("rate_hz", 200.0, "blocks per second per topic (Hz)", positive),
    Param(
        "count",
        1000,
        "blocks to publish per topic; 0: until stopped",
        non_negative,
    ),
    Param(
        "samples_per_block",
        1,
        "samples in each block",
        at_least(1),
    ),
    Param("sample_rate_hz", 200.0, "sample rate written into the blocks (Hz)", positive),
    Param("station_id", "PROBE", "station id written into the blocks"),
    Param(
        "wait_for_subscribers",
        1,
        "wait until each topic has this many subscribers",
        non_negative,
    ),
    Param(
        "wait_timeout_s", 10.0, "give up waiting for subscribers after this long (s)", non_negative
    ),
    Param("depth", 1000, "publisher history depth", at_least(1)),
]

SINK_PARAMS = [
    Param("topics", ["/ground_motion"], "topics to subscribe"),
    Param(
        "expect",
        0,
        "exit once this many messages arrived in total; 0: run until stopped",
        non_negative,
    ),
    Param("report", "", "write a JSON report here when the node is destroyed"),
    Param("depth", 1000, "subscription history depth", at_least(1)),
]


def reliable(depth: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE
    )


class ProbeSourceNode(StreamWorker, Node):
    """Publishes ``count`` blocks per topic at ``rate_hz``, paced on a monotonic clock."""

    PARAMETERS = SOURCE_PARAMS  # what it declares (the launcher checks launch files with it)

    def __init__(self, node_name: str = "probe_source", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.params = declare_parameters(self, SOURCE_PARAMS)
        self.pubs = [
            self.create_publisher(GroundMotion, t, reliable(self.params["depth"]))
            for t in self.params["topics"]
        ]
        self.published = 0
        self.start_stream("probe_source")

    def _stream(self) -> None:
        wait_for_subscribers(
            self.pubs,
            self.params["wait_timeout_s"],
            self._stop,
            self.params["wait_for_subscribers"],
        )
        p = self.params
        self.get_logger().info(
            f"publishing {p['rate_hz']:g} blocks/s on {', '.join(p['topics'])}"
            f" ({p['count'] or 'unlimited'} blocks)"
        )
        n = p["samples_per_block"]
        dt = 1.0 / p["sample_rate_hz"]
        period = 1.0 / p["rate_hz"]
        msg = GroundMotion()
        msg.header.frame_id = "line"
        msg.station_id = p["station_id"]
        msg.sample_rate_hz = p["sample_rate_hz"]
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set() and (p["count"] == 0 or k < p["count"]):
            due = t0 + k * period
            delay = due - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            t = (k * n + np.arange(n)) * dt
            msg.first_sample_index = k * n
            msg.first_sample_time.sec = int(t[0])
            msg.first_sample_time.nanosec = round((t[0] % 1.0) * 1e9) % 1_000_000_000
            msg.accel_x = np.sin(2 * math.pi * 1.0 * t).tolist()
            msg.accel_y = np.cos(2 * math.pi * 1.0 * t).tolist()
            msg.accel_z = (0.5 * np.sin(2 * math.pi * 2.0 * t)).tolist()
            msg.end_of_stream = p["count"] > 0 and k == p["count"] - 1
            for pub in self.pubs:
                now = time.time_ns()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
                pub.publish(msg)
                self.published += 1
            k += 1
        self.wait_acked(self.pubs, 10.0)

    def destroy_node(self) -> None:
        self.stop_stream()
        super().destroy_node()


class ProbeSinkNode(Node):
    """Counts GroundMotion messages per topic and the publish-to-receive latency."""

    PARAMETERS = SINK_PARAMS  # what it declares (the launcher checks launch files with it)

    def __init__(self, node_name: str = "probe_sink", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.params = declare_parameters(self, SINK_PARAMS)
        self.counts = {t: 0 for t in self.params["topics"]}
        self.latencies_ns: list[int] = []
        self.error: BaseException | None = None
        self.finished = threading.Event()
        for topic in self.params["topics"]:
            self.create_subscription(
                GroundMotion, topic, self._callback_for(topic), reliable(self.params["depth"])
            )
        self.get_logger().info(f"listening on {', '.join(self.params['topics'])}")

    def _callback_for(self, topic: str):
        def on_message(msg: GroundMotion) -> None:
            now = time.time_ns()
            sent = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.latencies_ns.append(now - sent)
            self.counts[topic] += 1
            if self.params["expect"] and sum(self.counts.values()) >= self.params["expect"]:
                self.finished.set()

        return on_message

    def report(self) -> dict:
        lat = np.asarray(self.latencies_ns, dtype=float) * 1e-6
        stats = {"count": int(lat.size), "counts": self.counts}
        if lat.size:
            stats.update(
                latency_p50_ms=float(np.percentile(lat, 50)),
                latency_p99_ms=float(np.percentile(lat, 99)),
                latency_max_ms=float(lat.max()),
            )
        return stats

    def destroy_node(self) -> None:
        if self.params["report"]:
            Path(self.params["report"]).write_text(jsonout.dumps(self.report()))
        super().destroy_node()
