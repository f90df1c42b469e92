"""The inputs of a regression bag, made offline from a ground-motion scenario: the blocks and
alerts the ground_motion node would publish (the same message builders and detectors), each
logged at the wall time its last sample would exist on a real-time stream from
:data:`EPOCH_S`. Faults are applied to the stream: ``silent`` stations send nothing from a
given time on (no end marker either), ``at_rest`` replaces every sample by 0 (an earthquake-free
run through the same pipeline)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from tstbi_ros.bag.msgdef import message_definition
from tstbi_ros.bag.writer import BagWriter
from tstbi_ros.groundmotion.scenario import Scenario
from tstbi_ros.replay.run_spec import RUN_KEY, RunSpec

EPOCH_S = 1_767_225_600  # 2026-01-01T00:00:00Z: the record clock of sample 0
GROUND_TYPE = "tstbi_msgs/msg/GroundMotion"
ALERT_TYPE = "tstbi_msgs/msg/EarthquakeAlert"


def input_messages(
    scenario: Scenario,
    duration_s: float,
    *,
    silent: dict[str, float] | None = None,
    at_rest: bool = False,
) -> Iterator[tuple[str, object, int]]:
    """(topic, message, log time ns) in publication order."""
    from tstbi_msgs.msg import GroundMotion

    from tstbi_ros.groundmotion.alerts import StationDetector, default_alert_config
    from tstbi_ros.groundmotion.stream import blocks
    from tstbi_ros.ros.convert import alert_message, fill_block_message

    fs = scenario.sample_rate_hz
    silent = silent or {}
    unknown = sorted(set(silent) - {s.station_id for s in scenario.stations})
    if unknown:
        raise ValueError(f"silent stations {unknown} are not in the scenario")
    config = default_alert_config()
    detectors = [StationDetector(1.0 / fs, config) for _ in scenario.stations]
    for block in blocks(scenario, 0.0, round(duration_s * fs)):
        if at_rest:
            zero = np.zeros_like(block.x)
            block = dataclasses.replace(block, x=zero, y=zero.copy(), z=zero.copy())
        if block.first_sample_index / fs >= silent.get(block.station_id, np.inf):
            continue
        log_ns = EPOCH_S * 10**9 + round((block.first_sample_index + block.x.size) / fs * 1e9)
        msg = GroundMotion()
        fill_block_message(msg, block, float(EPOCH_S), fs)
        _stamp_ns(msg.header.stamp, log_ns)
        yield "/ground_motion", msg, log_ns
        if block.x.size:
            for alert in detectors[block.station_index].update(block.x, block.y, block.z):
                a = alert_message(block, alert, float(EPOCH_S), fs)
                _stamp_ns(a.header.stamp, log_ns)
                yield "/earthquake_alert", a, log_ns


def _stamp_ns(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = ns // 10**9, ns % 10**9


def make_input_bag(run: RunSpec, path: Path) -> Path:
    """The inputs a suite bag describes (``run.inputs``), made now from the records installed
    with their packages, into the bag ``path``."""
    from tstbi_ros.groundmotion.scenario import load_scenario

    spec = run.inputs
    path.parent.mkdir(parents=True, exist_ok=True)
    scenario_file = path.parent / "scenario.toml"
    scenario_file.write_text(spec["scenario_toml"])
    messages = input_messages(
        load_scenario(scenario_file),
        float(spec["duration_s"]),
        silent={str(k): float(v) for k, v in (spec.get("silent") or {}).items()},
        at_rest=bool(spec.get("at_rest", False)),
    )
    write_input_bag(path, messages, run)
    return path


def write_input_bag(path: Path, messages, run: RunSpec) -> dict[str, int]:
    """A bag of ``messages`` with ``run`` in its custom_data; the count per topic."""
    from rclpy.serialization import serialize_message

    from tstbi_ros.ros import qos as rqos
    from tstbi_ros.ros.ground_motion import ALERT_QOS, STREAM_QOS

    counts: dict[str, int] = {}
    with BagWriter(path, overwrite=True) as writer:
        writer.custom_data[RUN_KEY] = run.to_json()
        writer.add_topic(
            "/ground_motion", message_definition(GROUND_TYPE), [rqos.to_dict(STREAM_QOS)]
        )
        writer.add_topic(
            "/earthquake_alert", message_definition(ALERT_TYPE), [rqos.to_dict(ALERT_QOS)]
        )
        for topic, msg, log_ns in messages:
            writer.write(topic, serialize_message(msg), log_ns)
            counts[topic] = counts.get(topic, 0) + 1
    return counts
