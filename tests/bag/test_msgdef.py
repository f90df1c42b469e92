"""Schema text and RIHS01 hash of the installed interfaces, checked against rosbags (its
``generate_msgdef`` and RIHS01) and against the rule Foxglove's parser applies."""

import re

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tstbi_ros.bag.errors import MessageDefinitionError
from tstbi_ros.bag.msgdef import PRIMITIVES, SEPARATOR, message_definition

TYPES = [
    "tstbi_msgs/msg/GroundMotion",
    "tstbi_msgs/msg/TrainState",
    "tstbi_msgs/msg/TrainResponse",
    "tstbi_msgs/msg/SafetyIndex",
    "tstbi_msgs/msg/SafetyIndices",
    "tstbi_msgs/msg/SpeedAdvisory",
    "tstbi_msgs/msg/EarthquakeAlert",
    "tstbi_msgs/msg/ReplayProgress",
    "tstbi_msgs/msg/TrainStatus",
    "tstbi_msgs/msg/LineStatus",
]


def sections(text: str) -> list[tuple[str, str]]:
    """(name, body) of each section: the root first (name ''), then each ``MSG:``."""
    chunks = text.split(SEPARATOR + "\n")
    out = [("", chunks[0])]
    for chunk in chunks[1:]:
        header, body = chunk.split("\n", 1)
        assert header.startswith("MSG: "), header
        out.append((header.removeprefix("MSG: "), body))
    return out


def full_name(name: str) -> str:
    pkg, typ = name.split("/")[0], name.split("/")[-1]
    return f"{pkg}/msg/{typ}"


def canonical(body: str) -> list[str]:
    """A section without comments, blank lines and extra spaces."""
    lines = []
    for raw in body.splitlines():
        line = re.sub(r"\s+", " ", raw.split("#", 1)[0]).strip()
        if line:
            lines.append(re.sub(r"\s*=\s*", "=", line))
    return lines


@pytest.mark.parametrize("type_name", TYPES)
def test_schema_hash_matches_independent_rihs01(type_name):
    d = message_definition(type_name)
    store = get_typestore(Stores.EMPTY)
    # rosbags parses the concatenated definition exactly as a bag reader would.
    types = {}
    for name, body in sections(d.text):
        types.update(get_types_from_msg(body, full_name(name) if name else type_name))
    store.register(types)
    assert d.type_hash.startswith("RIHS01_")
    assert store.hash_rihs01(type_name) == d.type_hash


@pytest.mark.parametrize("type_name", TYPES)
def test_sections_are_rosbags_generate_msgdef_with_comments(type_name):
    """rosbags writes the same sections under the same names, without the .msg comments:
    equal line for line once comments, blank lines and spacing are removed. The order differs:
    rosbag2 takes a message's dependencies sorted, rosbags in field order."""
    ours = sections(message_definition(type_name).text)
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name, body in ours:
        types.update(get_types_from_msg(body, full_name(name) if name else type_name))
    store.register(types)
    theirs = dict(sections(store.generate_msgdef(type_name, ros_version=2)[0]))
    assert sorted(n for n, _ in ours) == sorted(theirs)
    for name, body in ours:
        assert canonical(body) == canonical(theirs[name]), name


@pytest.mark.parametrize("type_name", TYPES)
def test_every_field_type_has_exactly_one_section_as_spelled(type_name):
    """Foxglove's @foxglove/rosmsg looks each field's type up by the name the field spells
    ('std_msgs/Header'); it refused 'MSG: std_msgs/msg/Header' ("Expected 1 top level type
    definition for 'std_msgs/Header' but found 0")."""
    secs = sections(message_definition(type_name).text)
    names = [n for n, _ in secs[1:]]
    assert len(names) == len(set(names))
    for name, body in secs:
        pkg = name.split("/")[0] if name else type_name.split("/")[0]
        for line in canonical(body):
            typ = re.sub(r"(\[.*\]|<=\d+)$", "", line.split(" ")[0])
            if typ in PRIMITIVES or "=" in line.split(" ", 1)[1]:
                continue
            spelled = typ if "/" in typ else f"{pkg}/{typ}"
            assert names.count(spelled) == 1, (name, spelled, names)


def test_dependencies_listed_once_each():
    text = message_definition("tstbi_msgs/msg/SafetyIndices").text
    deps = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert deps == sorted(set(deps), key=deps.index)
    assert "MSG: std_msgs/Header" in deps
    assert "MSG: builtin_interfaces/Time" in deps
    assert "MSG: tstbi_msgs/SafetyIndex" in deps


def test_field_comments_carry_units():
    text = message_definition("tstbi_msgs/msg/GroundMotion").text
    assert "float64[] accel_x" in text and "(m/s^2)" in text


@pytest.mark.parametrize("bad", ["tstbi_msgs/msg/NoSuchType", "no_such_pkg/msg/X", "bad name"])
def test_unknown_type_names_it(bad):
    with pytest.raises(MessageDefinitionError, match=r"NoSuchType|no_such_pkg|bad name"):
        message_definition(bad)
