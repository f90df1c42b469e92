"""The run report: from a bag of the pipeline's topics, the verdict in words, three plots and
one self-contained HTML page; a bag that is not one is refused with exit 3."""

from __future__ import annotations

import math
import re

import numpy as np
from conftest import tstbi
from rclpy.serialization import serialize_message

from tstbi_ros.bag import BagWriter
from tstbi_ros.bag.msgdef import message_definition
from tstbi_ros.bag.qos import qos_dict
from tstbi_ros.report import read_run, verdict, write_report


def _bag(tmp_path):
    from tstbi_msgs.msg import (
        EarthquakeAlert,
        GroundMotion,
        SafetyIndex,
        SafetyIndices,
        SpeedAdvisory,
        TrainResponse,
    )

    bag = tmp_path / "bag"
    types = {
        "/ground_motion": "tstbi_msgs/msg/GroundMotion",
        "/earthquake_alert": "tstbi_msgs/msg/EarthquakeAlert",
        "/safety_indices": "tstbi_msgs/msg/SafetyIndices",
        "/speed_advisory": "tstbi_msgs/msg/SpeedAdvisory",
        "/train_response": "tstbi_msgs/msg/TrainResponse",
    }
    epoch = 1.8e9
    with BagWriter(bag) as w:
        for topic, t in types.items():
            w.add_topic(topic, message_definition(t), [qos_dict()])
        ns = 1
        for k in range(0, 400, 10):  # 2 s at 200 Hz, one station
            m = GroundMotion()
            m.station_id, m.chainage_m, m.sample_rate_hz = "GM00", 0.0, 200.0
            m.first_sample_index = k
            t0 = epoch + k / 200.0
            m.first_sample_time.sec, m.first_sample_time.nanosec = int(t0), round(t0 % 1 * 1e9)
            m.accel_x = [0.0] * 10
            m.accel_y = list(np.sin(np.arange(k, k + 10) / 20.0))
            m.accel_z = [0.0] * 10
            w.write("/ground_motion", serialize_message(m), ns)
            ns += 1000
        end = GroundMotion()  # a live feed's end marker: empty float64[], which Fast-CDR pads
        end.station_id, end.sample_rate_hz, end.end_of_stream = "GM00", 200.0, True
        end.first_sample_index = 400
        w.write("/ground_motion", serialize_message(end), ns)
        a = EarthquakeAlert()
        a.station_id, a.trigger, a.pga_mps2 = "GM00", 2, 0.5
        ta = epoch + 0.4
        a.trigger_time.sec, a.trigger_time.nanosec = int(ta), round(ta % 1 * 1e9)
        w.write("/earthquake_alert", serialize_message(a), ns)
        for j, t in enumerate(np.arange(0.01, 2.0, 0.01)):
            si = SafetyIndices()
            si.model_time_s, si.valid = float(t), True
            ratio = 0.5 + 0.6 * t  # H passes its limit at 0.83 s and peaks at the end
            h = SafetyIndex()
            h.name, h.unit, h.limit, h.value = "wheelset_lateral_force", "N", 5e4, ratio * 5e4
            h.peak_value, h.peak_limit, h.car, h.wheelset = ratio * 5e4, 5e4, 0, 1
            si.indices = [h]
            w.write("/safety_indices", serialize_message(si), ns + j)
            r = TrainResponse()
            r.model_time_s, r.train_chainage_m = float(t), -5 + 83 * t
            r.speed_mps = 83.0 - (5.0 * (t - 1.0) if t > 1.0 else 0.0)
            for name in r.get_fields_and_field_types():  # every array filled, as the model's
                if r.get_fields_and_field_types()[name] == "sequence<double>":
                    setattr(r, name, [0.0] * 8)
            w.write("/train_response", serialize_message(r), ns + j)
        for t, level, reason in (
            (math.nan, 1, "waiting"),
            (0.70, 2, "H near"),
            (0.83, 3, "H over"),
        ):
            adv = SpeedAdvisory()
            adv.model_time_s, adv.level, adv.reason = t, level, reason
            adv.target_speed_mps = 0.0 if level == 3 else (220 / 3.6 if level == 2 else math.nan)
            adv.latched = level == 3
            w.write("/speed_advisory", serialize_message(adv), ns + 500)
    return bag


def test_report_reads_the_run_and_says_it_in_words(tmp_path):
    bag = _bag(tmp_path)
    rec = read_run(bag)
    assert rec.stations["GM00"]["t"].size == 400
    (alert,) = rec.alerts
    assert abs(alert["t_s"] - 0.4) < 1e-6  # on the record's clock, not the wall clock
    words = verdict(rec)
    assert words[0] == "First alert: intensity at GM00 at 0.40 s."  # trigger 2: INTENSITY
    assert words[1] == "STOP at 0.83 s: H over."
    assert words[2] == "First restriction: REDUCE_SPEED at 0.70 s."
    assert re.match(
        r"Lateral wheelset force H peaked at 169 % of its limit at 1\.99 s \(car 0, wheelset 1\): "
        r"over its limit\.$",
        words[3],
    ), words[3]
    assert words[4].startswith("The train ran at 299 km/h and was at 281 km/h at the end")


def test_alert_labels_follow_the_message_constants():
    """The report's names of alert triggers and advisory levels are the message's codes (a
    private table had them shifted by one: the acceleration alert drawn as "P-wave")."""
    from tstbi_msgs.msg import EarthquakeAlert, SpeedAdvisory

    from tstbi_ros.codes import trigger_label
    from tstbi_ros.report import LEVEL_NAMES

    assert trigger_label(EarthquakeAlert.TRIGGER_P_WAVE) == "P-wave"
    assert trigger_label(EarthquakeAlert.TRIGGER_ACCEL_THRESHOLD) == "acceleration"
    assert trigger_label(EarthquakeAlert.TRIGGER_INTENSITY) == "intensity"
    assert trigger_label(9) == "unknown trigger 9"
    for name in ("PROCEED", "CAUTION", "REDUCE_SPEED", "STOP"):
        assert LEVEL_NAMES[getattr(SpeedAdvisory, name)] == name


def test_report_page_is_self_contained(tmp_path):
    bag = _bag(tmp_path)
    out = tmp_path / "report"
    page = write_report(bag, out)
    text = page.read_text()
    assert text.count('src="data:image/png;base64,') == 3
    assert not re.search(r'(src|href)="(http|//|/)', text)  # nothing fetched: opens offline
    assert "STOP at 0.83 s" in text and "REDUCE_SPEED" in text
    for name in ("ground_motion.png", "indices.png", "speed.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = tstbi("report", str(bag), "-o", str(tmp_path / "cli"), check=True)
    assert r.stdout.strip().endswith("report.html")
    bad = tstbi("report", str(tmp_path / "nothing"), "-o", str(tmp_path / "x"))
    assert bad.returncode == 3 and "no such bag" in bad.stderr
