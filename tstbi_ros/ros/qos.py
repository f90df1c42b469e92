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

from tstbi_ros.bag.qos import DURATION_FIELDS, QosDict, duration_seconds, qos_dict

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
_LIV = {
    LivelinessPolicy.AUTOMATIC: "automatic",
    LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
    LivelinessPolicy.SYSTEM_DEFAULT: "system_default",
}
_INFINITE_NS = 9223372036854775807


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
# A lockstep replay (tstbi_ros.ros.lockstep): deep enough to lose none of them, and no lease.
# A replay is clocked by the model, never the wall clock; a lease is wall-clock time, and a
# loaded machine that kept the safety node off the CPU for 1 s made the replayed train brake
# on "liveliness lost" (the writer is still noticed when it goes: its reader count drops).
LOCKSTEP_ADVISORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    liveliness=LivelinessPolicy.AUTOMATIC,
)


# The model's streams (GroundMotion blocks, TrainResponses, SafetyIndices): reliable, and deep
# enough that a reader behind by seconds loses none.
RELIABLE_DEEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE
)

# What the project's live writers offer where it differs from rmw's defaults: a bag that does
# not say (recorded before every field was stored) replays with this.
LIVE_QOS: dict[str, QoSProfile] = {"/speed_advisory": ADVISORY_QOS}


def _seconds(d: Duration) -> float | None:
    ns = int(d.nanoseconds)
    return None if ns <= 0 or ns >= _INFINITE_NS else ns * 1e-9


def _said(seconds: float | None) -> str:
    return "infinite" if seconds is None else f"{seconds:g} s"


def _duration(seconds: float | None) -> Duration:
    return Duration() if seconds is None else Duration(nanoseconds=round(seconds * 1e9))


def to_dict(profile: QoSProfile) -> QosDict:
    """rosbag2's dict form of an rclpy profile, every field (unknown enum values map to
    system_default; an unset or infinite duration is rmw's infinite)."""
    return qos_dict(
        reliability=_REL.get(profile.reliability, "system_default"),
        durability=_DUR.get(profile.durability, "system_default"),
        history=_HIS.get(profile.history, "system_default"),
        depth=int(profile.depth),
        deadline_s=_seconds(profile.deadline),
        lifespan_s=_seconds(profile.lifespan),
        liveliness=_LIV.get(profile.liveliness, "system_default"),
        liveliness_lease_s=_seconds(profile.liveliness_lease_duration),
    )


def from_dict(
    entry: QosDict, *, depth: int | None = None, topic: str = ""
) -> tuple[QoSProfile, list[str]]:
    """An rclpy profile from a stored dict, and notes on the fields it did not hold.

    ``depth`` overrides the stored history depth. A field the dict lacks takes the value that
    ``topic``'s live writers offer (``LIVE_QOS``, else rmw's default); so does an infinite
    liveliness lease on a topic whose live writers always offer a finite one (bags recorded
    before the lease was stored hold rmw's infinite there, and a reader asking for the live
    lease would not match it). Each such field is named in the notes."""
    live = LIVE_QOS.get(topic)
    notes: list[str] = []

    def pick(key: str, table: dict, default):
        if key not in entry:
            value = getattr(live, key) if live is not None else default
            notes.append(f"{key} not recorded: {table.get(value, value)} (the live default)")
            return value
        value = entry[key]
        if isinstance(value, int) and not isinstance(value, bool):  # rosbag2 before Iron
            got = next((k for k in table if int(k) == value), None)
        else:
            got = {v: k for k, v in table.items()}.get(str(value).lower())
        if got is None:
            raise ValueError(f"QoS {key} {value!r} is not one of {sorted(table.values())}")
        return got

    reliability = pick("reliability", _REL, ReliabilityPolicy.RELIABLE)
    durability = pick("durability", _DUR, DurabilityPolicy.VOLATILE)
    liveliness = pick("liveliness", _LIV, LivelinessPolicy.AUTOMATIC)
    durations: dict[str, Duration] = {}
    for key in DURATION_FIELDS:
        live_value = getattr(live, key) if live is not None else Duration()
        if key not in entry:
            durations[key] = live_value
            notes.append(f"{key} not recorded: {_said(_seconds(live_value))} (the live default)")
            continue
        stored = duration_seconds(entry[key])
        if stored is None and _seconds(live_value) is not None:
            durations[key] = live_value
            notes.append(
                f"{key} recorded infinite where the live writers offer "
                f"{_said(_seconds(live_value))}: replayed with that"
            )
            continue
        durations[key] = _duration(stored)
    stored_depth = int(entry.get("depth", 0) or 0)
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth if depth is not None else max(stored_depth, 10),
        reliability=reliability,
        durability=durability,
        liveliness=liveliness,
        deadline=durations["deadline"],
        lifespan=durations["lifespan"],
        liveliness_lease_duration=durations["liveliness_lease_duration"],
    )
    return profile, notes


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
