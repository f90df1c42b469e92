"""Every IntEnum of ``tstbi_ros.codes`` equals the constants of its ``tstbi_msgs`` message:
each member has its constant, and each constant its member."""

from __future__ import annotations

import pytest
from tstbi_msgs.msg import EarthquakeAlert, GroundMotion, SafetyIndex, SpeedAdvisory, TrainResponse

from tstbi_ros.codes import (
    AdvisoryLevel,
    AlertTrigger,
    ContactState,
    Quality,
    ResponseStatus,
    Side,
)

CASES = [
    (AdvisoryLevel, SpeedAdvisory, ""),
    (AlertTrigger, EarthquakeAlert, "TRIGGER_"),
    (ResponseStatus, TrainResponse, "STATUS_"),
    (Quality, GroundMotion, "QUALITY_"),
    (ContactState, TrainResponse, "CONTACT_"),
    (Side, SafetyIndex, "SIDE_"),
]


@pytest.mark.parametrize(("enum", "msg", "prefix"), CASES, ids=[c[0].__name__ for c in CASES])
def test_enum_equals_the_message_constants(enum, msg, prefix):
    names = {n for n in dir(msg) if n.isupper() and n != "SLOT_TYPES"}  # SLOT_TYPES: rosidl
    constants = {n[len(prefix) :]: getattr(msg, n) for n in names if n.startswith(prefix)}
    assert constants == {m.name: m.value for m in enum}
