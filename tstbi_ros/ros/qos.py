"""Conversions between rclpy QoS profiles and rosbag2's ``offered_qos_profiles`` dicts."""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.topic_endpoint_info import TopicEndpointInfo

from tstbi_ros.bag.qos import QosDict, qos_dict

_REL = {
    ReliabilityPolicy.RELIABLE: "reliable",
    ReliabilityPolicy.BEST_EFFORT: "best_effort",
    ReliabilityPolicy.SYSTEM_DEFAULT: "system_default",
}
_DUR = {
    DurabilityPolicy.VOLATILE: "volatile",
    DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
    DurabilityPolicy.SYSTEM_DEFAULT: "system_default",
}
_HIS = {
    HistoryPolicy.KEEP_LAST: "keep_last",
    HistoryPolicy.KEEP_ALL: "keep_all",
    HistoryPolicy.SYSTEM_DEFAULT: "system_default",
}


ADVISORY_LEASE_S = 1.0
# SpeedAdvisory: reliable, transient-local depth 1 (a late joiner gets the advisory in force),
# and a liveliness lease, so a subscriber learns within ADVISORY_LEASE_S that no live writer
# is left (the train node brakes then). A subscriber asking for no lease matches as well.
ADVISORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    liveliness=LivelinessPolicy.AUTOMATIC,
    liveliness_lease_duration=Duration(seconds=ADVISORY_LEASE_S),
)
# The same, deep enough that a lockstep replay (tstbi_ros.ros.lockstep) loses none of them.
LOCKSTEP_ADVISORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    liveliness=LivelinessPolicy.AUTOMATIC,
    liveliness_lease_duration=Duration(seconds=ADVISORY_LEASE_S),
)


def to_dict(profile: QoSProfile) -> QosDict:
    """rosbag2's dict form of an rclpy profile (unknown enum values map to system_default)."""
    return qos_dict(
        reliability=_REL.get(profile.reliability, "system_default"),
        durability=_DUR.get(profile.durability, "system_default"),
        history=_HIS.get(profile.history, "system_default"),
        depth=int(profile.depth),
    )


def from_dict(entry: QosDict, *, depth: int | None = None) -> QoSProfile:
    """An rclpy profile from a stored dict; ``depth`` overrides the stored history depth."""
    rel = {v: k for k, v in _REL.items()}.get(
        str(entry.get("reliability", "")).lower(), ReliabilityPolicy.RELIABLE
    )
    dur = {v: k for k, v in _DUR.items()}.get(
        str(entry.get("durability", "")).lower(), DurabilityPolicy.VOLATILE
    )
    stored_depth = int(entry.get("depth", 0) or 0)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth if depth is not None else max(stored_depth, 10),
        reliability=rel,
        durability=dur,
    )


def matching_subscription_qos(publishers: list[TopicEndpointInfo], depth: int) -> QoSProfile:
    """A subscription profile that matches every publisher (as ``ros2 bag record`` adapts).

    Reliable only if all publishers are reliable (a reliable reader does not match a
    best-effort writer); transient-local only if all are (so late-joined history is replayed).
    """
    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    transient = all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )
