"""ROS environment defaults: discovery never leaves the machine unless a deployment asks.

With the LOCALHOST range every process also loads ``data/dds/loopback_fastdds.xml``
(``FASTRTPS_DEFAULT_PROFILES_FILE``, unless the environment names a profile already): Fast DDS
then opens sockets on 127.0.0.1 and shared memory only - with the range alone it still binds
its user-data sockets on 0.0.0.0 and on every interface. Other ranges (a real multi-host
deployment) get ``quick_acks_fastdds.xml``: the same quick heartbeats, the builtin transports.
"""

from __future__ import annotations

import importlib.resources
import os

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")


def ensure_localhost_discovery(environ: dict[str, str] | None = None) -> str:
    """Default ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to LOCALHOST (call before ``rclpy.init``).

    A value already set is kept: a real deployment sets SUBNET (or uses a Fast DDS discovery
    server) on purpose; tests, CI, benchmarks and the demo never do.
    """
    env = os.environ if environ is None else environ
    value = env.get(DISCOVERY_VAR, "").strip().upper()
    if value not in DISCOVERY_RANGES:
        value = "LOCALHOST"
    env[DISCOVERY_VAR] = value
    profile = "loopback_fastdds.xml" if value == "LOCALHOST" else "quick_acks_fastdds.xml"
    env.setdefault(PROFILES_VAR, dds_profile(profile))
    return value


PROFILES_VAR = "FASTRTPS_DEFAULT_PROFILES_FILE"


def dds_profile(name: str) -> str:
    """Path of a packaged Fast DDS profile (``data/dds/<name>``)."""
    return str(importlib.resources.files("tstbi_ros") / "data" / "dds" / name)
