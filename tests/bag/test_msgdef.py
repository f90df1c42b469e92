"""Schema text and RIHS01 hash of the installed interfaces, checked against rosbags."""

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tstbi_ros.bag.errors import MessageDefinitionError
from tstbi_ros.bag.msgdef import SEPARATOR, message_definition

TYPES = [
    "tstbi_msgs/msg/GroundMotion",
    "tstbi_msgs/msg/TrainState",
    "tstbi_msgs/msg/TrainResponse",
    "tstbi_msgs/msg/SafetyIndices",
    "tstbi_msgs/msg/SpeedAdvisory",
    "tstbi_msgs/msg/EarthquakeAlert",
]


@pytest.mark.parametrize("type_name", TYPES)
def test_schema_hash_matches_independent_rihs01(type_name):
    d = message_definition(type_name)
    store = get_typestore(Stores.EMPTY)
    # rosbags parses the concatenated definition exactly as a bag reader would.
    chunks = d.text.split(SEPARATOR + "\n")
    types = get_types_from_msg(chunks[0], type_name)
    for chunk in chunks[1:]:
        header, body = chunk.split("\n", 1)
        types.update(get_types_from_msg(body, header.removeprefix("MSG: ").strip()))
    store.register(types)
    assert d.type_hash.startswith("RIHS01_")
    assert store.hash_rihs01(type_name) == d.type_hash


def test_dependencies_listed_once_each():
    text = message_definition("tstbi_msgs/msg/SafetyIndices").text
    deps = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert deps == sorted(set(deps), key=deps.index)
    assert "MSG: std_msgs/msg/Header" in deps
    assert "MSG: builtin_interfaces/msg/Time" in deps
    assert "MSG: tstbi_msgs/msg/SafetyIndex" in deps


def test_field_comments_carry_units():
    text = message_definition("tstbi_msgs/msg/GroundMotion").text
    assert "float64[] accel_x" in text and "(m/s^2)" in text


@pytest.mark.parametrize("bad", ["tstbi_msgs/msg/NoSuchType", "no_such_pkg/msg/X", "bad name"])
def test_unknown_type_names_it(bad):
    with pytest.raises(MessageDefinitionError, match=r"NoSuchType|no_such_pkg|bad name"):
        message_definition(bad)
