"""Lockstep replay: every node sees its inputs in the same order, at any replay speed.

In a live pipeline the order in which a node takes messages from different topics depends on
the machine's timing (a response may be taken before the ground-motion block that made it
possible, an advisory after the train has run past the response it was decided on), so a
replay is not exact. In lockstep mode (``lockstep:=true`` on the simulator, safety and train
nodes, and the player):

- each node publishes a ``ReplayProgress`` on :data:`PROGRESS_TOPIC` after every callback it
  has finished: messages taken per input topic, published per output topic;
- the player plays one input message, then waits until the pipeline is quiescent
  (:func:`quiescent`: every message published on every topic has been taken by every node
  that reads it) before the next; a ground-motion block goes first to the safety node alone
  (:data:`SAFETY_GROUND_TOPIC`), then to the simulator, so the safety node always holds the
  samples a response was integrated from;
- the nodes clock themselves by model time, never the wall clock: the safety node measures
  ages and silences on the sample clock and has no watchdog timer, the train node advances on
  the safety node's ``SafetyIndices`` and applies each advisory at the model time of the
  first indices that name it (``advisory_sequence``), and the simulator applies a TrainState
  at the model time it has reached when the state arrives (the end of the player's step).

Between the lockstep nodes (the simulator's responses to the safety node, its indices to
the train node, the train's states to both) the topics are transient-local
(:func:`between_nodes`): a reader whose discovery of a writer completes after the writer's
first message - a busy machine; seen as a replay that waited 300 s for a TrainState the
simulator never got - still receives it, where a volatile reader never would.

Only callbacks that take a counted message do work, so "every published message taken"
means nothing is left to happen: the step is over.

A message can sit in a subscription's queue without the executor waking for it until the next
one arrives (seen with rmw_fastrtps: the player kept a node's previous report while the node,
idle, had published a newer one; a live stream never notices, since another message always
follows). In lockstep nothing follows until that message is taken, so each node polls its
subscriptions every :data:`POLL_PERIOD_S` and takes what is queued, and repeats its latest
report every :data:`REPORT_PERIOD_S`; the player takes the reports itself while it waits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tstbi_ros.ros.faults import same_arity, takes_info

POLL_PERIOD_S = 0.02
REPORT_PERIOD_S = 0.2
PROGRESS_TOPIC = "/replay/progress"
SAFETY_GROUND_TOPIC = "/replay/ground_motion"  # the player's blocks for the safety node
# only a node's newest report matters; transient-local: a player that joins late gets it
PROGRESS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def between_nodes(qos: QoSProfile | int, lockstep: bool) -> QoSProfile | int:
    """``qos`` for a topic from one lockstep node to another: in lockstep, reliable and
    transient-local with at least 1000 kept (the writer's history is what a late reader
    gets); as given otherwise. (A transient-local writer serves volatile readers too.)"""
    if not lockstep:
        return qos
    base = QoSProfile(depth=qos) if isinstance(qos, int) else qos
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(base.depth, 1000),
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        liveliness=base.liveliness,
        liveliness_lease_duration=base.liveliness_lease_duration,
    )


class Progress:
    """Counts one node's messages taken and published, and reports them after each callback.

    ``counted(topic, callback)`` wraps a subscription callback; ``publisher(pub)`` wraps a
    publisher so that its messages are counted. Disabled (``enabled=False``), both return
    what they were given and nothing is published."""

    def __init__(
        self,
        node,
        enabled: bool,
        inputs: Iterable[str],
        outputs: Iterable[str],
        model_time: Callable[[], float],
    ) -> None:
        self.enabled = enabled
        self.node = node
        self.taken = {t: 0 for t in inputs}
        self.published = {t: 0 for t in outputs}
        self.model_time = model_time
        self.pub = None
        self._watched: list[tuple[object, Callable]] = []
        self._polls = 0
        if enabled:
            from tstbi_msgs.msg import ReplayProgress

            self._msg = ReplayProgress
            self.pub = node.create_publisher(ReplayProgress, PROGRESS_TOPIC, PROGRESS_QOS)
            node.create_timer(POLL_PERIOD_S, self._poll)

    def subscription(self, msg_type, topic: str, callback: Callable, qos, **kwargs):
        """``node.create_subscription`` with ``callback`` counted (and polled in lockstep)."""
        run = self.counted(topic, callback)
        sub = self.node.create_subscription(msg_type, topic, run, qos, **kwargs)
        if self.enabled:
            self._watched.append((sub, run))
        return sub

    def _poll(self) -> None:
        self._polls += 1
        if self._polls % round(REPORT_PERIOD_S / POLL_PERIOD_S) == 0:
            self.report()  # (the same counts again: harmless, and never lost for good)
        for sub, run in self._watched:
            for _ in range(1000):  # (bounded: the executor's own turn comes soon)
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                run(*got[:2]) if takes_info(run) else run(got[0])

    def counted(self, topic: str, callback: Callable) -> Callable:
        if not self.enabled:
            return callback

        def run(*args):
            try:
                callback(*args)
            finally:
                self.taken[topic] += 1
                self.report()

        return same_arity(callback, run)

    def publisher(self, pub):
        if not self.enabled:
            return pub
        return _CountingPublisher(pub, self)

    def report(self) -> None:
        if self.pub is None:
            return
        m = self._msg()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.node = self.node.get_name()
        m.inputs = list(self.taken)
        m.taken = [self.taken[t] for t in m.inputs]
        m.outputs = list(self.published)
        m.published = [self.published[t] for t in m.outputs]
        t = self.model_time()
        m.model_time_s = float(t) if t is not None and math.isfinite(t) else math.nan
        self.pub.publish(m)


class _CountingPublisher:
    def __init__(self, pub, progress: Progress) -> None:
        self._pub = pub
        self._progress = progress
        self.topic_name = pub.topic_name

    def publish(self, msg) -> None:
        self._pub.publish(msg)
        self._progress.published[self.topic_name] += 1

    def __getattr__(self, name):
        return getattr(self._pub, name)


def quiescent(
    reports: dict[str, tuple[dict[str, int], dict[str, int]]], own_published: dict[str, int]
) -> tuple[bool, str]:
    """Whether every message published on every topic (by the nodes' latest reports and the
    player's own counts) has been taken by every node that reads it; else what is pending.
    ``reports``: node -> (taken per input topic, published per output topic)."""
    total = dict(own_published)
    for _, published in reports.values():
        for topic, n in published.items():
            total[topic] = total.get(topic, 0) + n
    for node, (taken, _) in sorted(reports.items()):
        for topic, n in taken.items():
            if n != total.get(topic, 0):
                return False, f"{node} has taken {n} of {total.get(topic, 0)} on {topic}"
    return True, ""
