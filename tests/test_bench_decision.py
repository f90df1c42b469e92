"""The decision bench's reading of a run: the look-ahead's target and the instant table's are
timed apart (a table's REDUCE_SPEED is not the physics' answer)."""

from __future__ import annotations

import math

from rclpy.serialization import serialize_message
from tstbi_msgs.msg import EarthquakeAlert, SpeedAdvisory

from tstbi_ros.bag import BagWriter
from tstbi_ros.bag.msgdef import message_definition
from tstbi_ros.bag.qos import qos_dict
from tstbi_ros.bench.decision import measure_run


def _stamped(msg, t: float):
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = round((t - int(t)) * 1e9)
    return msg


def _advisory(t: float, level: int, target_kmh: float, causes: list[str]) -> SpeedAdvisory:
    m = _stamped(SpeedAdvisory(), t)
    m.level, m.target_speed_mps, m.causes = level, target_kmh / 3.6, causes
    return m


def _bag(tmp_path, msgs):
    """A bag of alerts and advisories, in the order given."""
    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        for topic, kind in (
            ("/earthquake_alert", "tstbi_msgs/msg/EarthquakeAlert"),
            ("/speed_advisory", "tstbi_msgs/msg/SpeedAdvisory"),
        ):
            w.add_topic(topic, message_definition(kind), [qos_dict()])
        for k, (topic, m) in enumerate(msgs):
            w.write(topic, serialize_message(m), (k + 1) * 1000)
    return bag


def test_the_instant_tables_target_is_timed_apart_from_the_lookaheads(tmp_path):
    msgs = [
        ("/earthquake_alert", _stamped(EarthquakeAlert(), 10.0)),
        ("/speed_advisory", _advisory(10.4, 2, 275.0, ["instant_table"])),
        ("/speed_advisory", _advisory(10.8, 2, 260.0, ["wheelset_lateral_force"])),
    ]
    run = measure_run(_bag(tmp_path, msgs))
    assert math.isclose(run["time_to_instant_target_s"], 0.4, abs_tol=1e-6)
    assert math.isclose(run["time_to_target_s"], 0.8, abs_tol=1e-6)
    assert run["relaxed_before_answer"] is False


def test_a_restriction_relaxed_before_the_first_answer_is_counted(tmp_path):
    msgs = [
        ("/speed_advisory", _advisory(9.0, 1, math.nan, ["waiting"])),  # before the alert
        ("/earthquake_alert", _stamped(EarthquakeAlert(), 10.0)),
        ("/speed_advisory", _advisory(10.4, 2, 40.0, ["instant_table"])),
        ("/speed_advisory", _advisory(15.6, 1, math.nan, ["assessment_pending"])),
    ]
    run = measure_run(
        _bag(tmp_path, msgs)
    )  # no search answered in it: the CAUTION came with none in hand
    assert run["relaxed_before_answer"] is True and run["searches_answered"] == 0


def test_the_first_answer_begun_after_the_alert_is_read_from_the_log(tmp_path):
    from tstbi_ros.bench.decision import answer_times

    log = tmp_path / "pipeline.log"
    log.write_text(
        "[safety] [INFO] [100.50] [safety]: look-ahead at model t 1.35 s (300 km/h): target "
        "260 km/h [260 km/h safe] in 0.40 s\n"
        "[train] [INFO] [100.60] [train]: model t 1.79 s: advisory #3 level 2\n"
        "[safety] [INFO] [102.25] [safety]: look-ahead at model t 1.80 s (300 km/h): target "
        "250 km/h [260 km/h unsafe, 250 km/h safe] in 1.75 s\n"
    )
    assert answer_times(log) == [(100.5, 100.1), (102.25, 100.5)]
