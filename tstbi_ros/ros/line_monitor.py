"""``line_monitor`` node: every train of a line in one view. Subscribes to each train's
``<prefix>/<id>/speed_advisory`` (the advisory QoS: transient-local, a liveliness lease) and
``<prefix>/<id>/train_state``, and publishes ``/line/status`` (``tstbi_msgs/LineStatus``, one
``TrainStatus`` per train) every ``period_s`` and at once on every advisory, and its health on
``/diagnostics`` (ERROR while a train shows STOP, WARN while one shows REDUCE_SPEED or
CAUTION). What each train shows is read fail-safe (``tstbi_ros.line.monitor``): no advisory
yet, no live advisory writer, or an advisory that does not verify (with ``keys_dir``) shows
STOP, never PROCEED. It decides nothing: it shows what the trains' safety nodes advise.
"""

from __future__ import annotations

import time

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from tstbi_msgs.msg import LineStatus, SpeedAdvisory, TrainState

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.line.monitor import TrainView, line_health
from tstbi_ros.ros.auth import MessageAuth
from tstbi_ros.ros.convert import line_status_message
from tstbi_ros.ros.diagnostics import NodeDiagnostics, Status
from tstbi_ros.ros.faults import InputFaults, guarded
from tstbi_ros.ros.params import Param, declare_parameters, positive
from tstbi_ros.ros.qos import ADVISORY_QOS


def _train_ids(value: list[str]) -> str | None:
    if not value or any(not isinstance(v, str) or not v or "/" in v for v in value):
        return "a list of train ids, each non-empty and without '/'"
    if len(set(value)) != len(value):
        return "train ids must be unique"
    return None


PARAMS = [
    Param("trains", ["T1"], "the train ids to watch", _train_ids),
    Param("namespace_prefix", "/trains", "each train's topics are under <prefix>/<id>/"),
    Param("status_topic", "/line/status", "LineStatus topic"),
    Param("period_s", 0.5, "LineStatus every this much wall time (s)", positive),
    Param(
        "keys_dir",
        "",
        "key folder: verify each train's SpeedAdvisories; empty: unauthenticated (said)",
    ),
]


class LineMonitorNode(Node):
    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)

    def __init__(self, node_name: str = "line_monitor", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_parameters(self, PARAMS)
        self.views = [TrainView(tid) for tid in p["trains"]]
        self.faults = InputFaults(self.get_logger())
        self.auth = MessageAuth(p["keys_dir"])
        log = self.get_logger()
        (log.info if self.auth.enabled else log.warning)(self.auth.describe())
        self.pub = self.create_publisher(LineStatus, p["status_topic"], 10)
        prefix = p["namespace_prefix"].rstrip("/")
        for view in self.views:
            base = f"{prefix}/{view.train_id}"
            topic = f"{base}/speed_advisory"
            self.create_subscription(
                SpeedAdvisory,
                topic,
                guarded(self, topic, lambda m, v=view, t=topic: self._on_advisory(v, t, m)),
                ADVISORY_QOS,
                event_callbacks=SubscriptionEventCallbacks(
                    liveliness=lambda info, v=view: self._on_liveliness(v, info)
                ),
            )
            state = f"{base}/train_state"
            self.create_subscription(
                TrainState,
                state,
                guarded(self, state, lambda m, v=view: self._on_state(v, m)),
                10,
            )
        self.create_timer(p["period_s"], self.publish_status)
        self.diagnostics = NodeDiagnostics(self, "line monitor", self._diagnostic_status)
        log.info(
            f"watching {len(self.views)} trains ({', '.join(p['trains'])}) under {prefix}/, "
            f"{p['status_topic']} every {p['period_s']:g} s"
        )

    def _on_liveliness(self, view: TrainView, info) -> None:
        was = view.live
        view.live = info.alive_count > 0
        if was != view.live:
            self.publish_status()

    def _on_advisory(self, view: TrainView, topic: str, msg: SpeedAdvisory) -> None:
        if msg.train_id != view.train_id:
            view.problem = f"advisory #{msg.sequence} names train {msg.train_id!r}"
        else:
            problem = self.auth.problem(msg, expected=f"safety:{view.train_id}", channel=topic)
            if problem:
                self.faults.report(topic, view.train_id, problem)
                view.problem = f"advisory #{msg.sequence} not authenticated ({problem})"
            else:
                view.advise(
                    int(msg.level),
                    float(msg.target_speed_mps),
                    msg.reason,
                    int(msg.sequence),
                    time.monotonic(),
                )
        self.publish_status()

    def _on_state(self, view: TrainView, msg: TrainState) -> None:
        if msg.train_id and msg.train_id != view.train_id:
            self.faults.report(f"train_state of {view.train_id}", msg.train_id, "another train")
            return
        view.chainage_m, view.speed_mps = float(msg.chainage_m), float(msg.speed_mps)
        view.state_at = time.monotonic()

    def publish_status(self) -> None:
        stamp = self.get_clock().now().to_msg()
        self.pub.publish(line_status_message(self.views, time.monotonic(), stamp))

    def _diagnostic_status(self) -> Status:
        severity, text = line_health(self.views)
        values: dict[str, object] = {
            v.train_id: AdvisoryLevel(v.shown()[0]).name for v in self.views
        }
        values["bad_messages"] = self.faults.summary() or "none"
        return severity, text, values
