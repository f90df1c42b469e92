"""QoS profiles as rosbag2 stores them (``offered_qos_profiles``), as plain dicts.

Jazzy's rosbag2 writes each profile as a mapping with string enums (``keep_last``,
``reliable``, ``transient_local``, ``automatic``) and durations as ``{sec, nsec}``; the channel
metadata of the MCAP file holds the same list as a YAML string.
"""

from __future__ import annotations

from typing import Any

import yaml

# rmw's "infinite" duration, as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}

QosDict = dict[str, Any]


LIVELINESS = ("automatic", "manual_by_topic", "system_default")
DURATION_FIELDS = ("deadline", "lifespan", "liveliness_lease_duration")


def duration_dict(seconds: float | None) -> dict[str, int]:
    """rosbag2's ``{sec, nsec}`` of a duration in seconds; ``None`` (or inf) is rmw's infinite."""
    if seconds is None or seconds == float("inf"):
        return dict(INFINITE)
    if not seconds >= 0.0:
        raise ValueError(f"QoS duration {seconds!r} s is not a duration >= 0 s")
    ns = round(seconds * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def duration_seconds(value: Any) -> float | None:
    """Seconds of a stored ``{sec, nsec}``; ``None`` for rmw's infinite (or a default 0/0,
    which rmw also reads as "not set")."""
    if not isinstance(value, dict):
        raise ValueError(f"QoS duration {value!r} is not a mapping of sec and nsec")
    sec, nsec = int(value.get("sec", 0)), int(value.get("nsec", 0))
    if (sec, nsec) == (INFINITE["sec"], INFINITE["nsec"]) or (sec, nsec) == (0, 0):
        return None
    return sec + nsec * 1e-9


def qos_dict(
    *,
    reliability: str = "reliable",
    durability: str = "volatile",
    history: str = "keep_last",
    depth: int = 10,
    deadline_s: float | None = None,
    lifespan_s: float | None = None,
    liveliness: str = "automatic",
    liveliness_lease_s: float | None = None,
) -> QosDict:
    """One offered QoS profile in rosbag2's form, every field; a duration of ``None`` is
    infinite (the rmw default)."""
    for key, value, allowed in (
        ("reliability", reliability, ("reliable", "best_effort", "system_default")),
        ("durability", durability, ("volatile", "transient_local", "system_default")),
        ("history", history, ("keep_last", "keep_all", "system_default")),
        ("liveliness", liveliness, LIVELINESS),
    ):
        if value not in allowed:
            raise ValueError(f"QoS {key} {value!r} is not one of {allowed}")
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": duration_dict(deadline_s),
        "lifespan": duration_dict(lifespan_s),
        "liveliness": liveliness,
        "liveliness_lease_duration": duration_dict(liveliness_lease_s),
        "avoid_ros_namespace_conventions": False,
    }


def dump_profiles(profiles: list[QosDict]) -> str:
    """The YAML text stored in an MCAP channel's ``offered_qos_profiles`` metadata."""
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False)


def load_profiles(text: str) -> list[QosDict]:
    """Parse ``offered_qos_profiles`` YAML; an empty or malformed text gives ``[]``."""
    try:
        value = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return [p for p in value if isinstance(p, dict)] if isinstance(value, list) else []
