"""A line as data: the packaged default (30 km, viaducts on 10, 20 and 40 m piers, six
stations, three trains), every check naming file, table and key, where each train meets each
bridge in that bridge's frame, and the parametric bridges' models (their first lateral
frequency falls with the pier height, the vertical one stays with the spans)."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from importlib import resources

import pytest

from tstbi_ros.line.line_file import LineFileError, load_line, parse_line
from tstbi_ros.line.plan import bridge_ahead, line_m, local_m, meetings, namespace


def _default_doc() -> dict:
    with (resources.files("tstbi_ros") / "data" / "lines" / "default.toml").open("rb") as f:
        return tomllib.load(f)


def test_the_packaged_line():
    line = load_line()
    assert line.length_m == 30_000.0
    assert [b.pier_height_m for b in line.bridges] == [10.0, 20.0, 40.0]
    assert [b.bridge_id for b in line.bridges] == ["B1", "B2", "B3"]
    assert len(line.stations) == 6 and len(line.trains) == 3
    assert (
        min(s.chainage_m for s in line.stations)
        < 0.0
        < line.length_m
        < max(s.chainage_m for s in line.stations)
    )  # early-warning stations beyond both ends
    assert {t.direction for t in line.trains} == {1, -1}
    assert all(190.0 < t.length_m < 200.0 for t in line.trains)  # the default consist


def _broken(change) -> str:
    doc = _default_doc()
    change(doc)
    with pytest.raises(LineFileError) as err:
        parse_line(doc, "my_line.toml")
    return str(err.value)


@pytest.mark.parametrize(
    ("change", "said"),
    [
        (lambda d: d["line"].update(gauge_m=1.435), "[line]: unknown key 'gauge_m'"),
        (lambda d: d["bridge"][1].update(id="B1"), "id = 'B1' is already used"),
        (lambda d: d["station"][0].update(id="S05"), "id = 'S05' is already used"),
        (lambda d: d["train"][0].update(id="T-1"), "id = 'T-1' must start with a letter"),
        (
            lambda d: d["bridge"][1].update(start_m=5600.0),
            "[[bridge]] B2: starts 120 m after B1 ends; at least 440 m needed (the approach",
        ),
        (
            lambda d: d["bridge"][2].update(start_m=29800.0),
            "[[bridge]] B3: ends at 30120 m, beyond the line's length_m 30000 m",
        ),
        (
            lambda d: d["station"][1].update(chainage_m=4000.0),
            "[[bridge]] B1 (5000-5480 m): no station within 500 m (nearest 1000 m)",
        ),
        (
            lambda d: d["bridge"][0].update(pier_height_m=0.5),
            "[[bridge]] B1: pier_height_m = 0.5 must be in [2, 200]",
        ),
        (lambda d: d["bridge"][0].update(spans=0), "[[bridge]] B1: spans = 0 must be an integer"),
        (
            lambda d: d["train"][0].update(start_m=5100.0),
            "[[train]] T1: start_m 5100 m puts the train on bridge B1",
        ),
        (
            lambda d: d["train"][1].update(direction="east"),
            "[[train]] T2: direction = 'east' must be 'up' or 'down'",
        ),
        (lambda d: d["train"][2].update(cars=["tram"]), "[[train]] T3: cars: car kind 'tram'"),
        (
            lambda d: d["train"][2].update(start_m=1500.0),
            "[[train]] T3: 500 m from T1 in the same direction; at least 1193.3 m needed",
        ),
        (lambda d: d["train"][0].update(start_m=100.0), "[[train]] T1: its tail at -93.3 m"),
        (lambda d: d["train"][0].update(speed_kmh=900.0), "speed_kmh = 900.0 must be in"),
        (lambda d: d.pop("train"), "my_line.toml: no [[train]]"),
    ],
)
def test_every_check_names_the_file_the_table_and_the_key(change, said):
    message = _broken(change)
    assert message.startswith("my_line.toml") and said in message, message


def test_bridges_are_spaced_by_the_approach_track_of_each_ones_own_model(tmp_path):
    """Between two bridges lie the approach track of the first one's model after it and of
    the second one's before it, each from its own bridge file."""
    text = (resources.files("tstbi_ros") / "data" / "model" / "bridge.toml").read_text()
    long_file = tmp_path / "long_approach.toml"
    long_file.write_text(text.replace("approach_length_m = 220.0", "approach_length_m = 400.0"))
    doc = _default_doc()
    doc["bridge"][1].update(file=str(long_file), start_m=5480.0 + 500.0)
    doc["station"].append({"id": "S06", "chainage_m": 6300.0})  # a station at the moved B2
    with pytest.raises(LineFileError) as err:
        parse_line(doc, "my_line.toml")
    assert (
        "[[bridge]] B2: starts 500 m after B1 ends; at least 620 m needed (the approach track "
        "of B1's model after it, 220 m, and of B2's before it, 400 m)" in str(err.value)
    )
    doc["bridge"][1].update(start_m=5480.0 + 620.0)
    line = parse_line(doc, "my_line.toml")
    assert [b.approach_length_m for b in line.bridges] == [220.0, 400.0, 220.0]


def test_a_train_models_the_bridge_it_is_on_or_approaching_until_its_tail_has_left():
    line = load_line()
    t1, t2 = (next(t for t in line.trains if t.train_id == i) for i in ("T1", "T2"))
    b1, b2, b3 = line.bridges
    assert bridge_ahead(line, t1, 1000.0) is b1
    assert bridge_ahead(line, t1, 5600.0) is b1  # its tail (5406.7 m) still on B1
    assert bridge_ahead(line, t1, 5700.0) is b2
    assert bridge_ahead(line, t1, 22600.0) is None  # past the last
    assert bridge_ahead(line, t2, 29000.0) is b3  # down the line: B3 first
    assert bridge_ahead(line, t2, 21900.0) is b3  # tail at 22093 m, on B3
    assert bridge_ahead(line, t2, 21800.0) is b2
    assert [m.bridge.bridge_id for m in meetings(line, t2)] == ["B3", "B2", "B1"]
    assert namespace(t2) == "/trains/T2"


def test_the_bridge_frame_runs_with_the_train_and_mirrors_for_a_train_running_down():
    line = load_line()
    b3 = line.bridges[2]
    assert local_m(b3, 1, 22160.0) == 160.0 and local_m(b3, -1, 22160.0) == 160.0
    assert local_m(b3, -1, 22320.0) == 0.0 and local_m(b3, -1, 22000.0) == b3.length_m
    for d in (1, -1):
        assert line_m(b3, d, local_m(b3, d, 12345.0)) == pytest.approx(12345.0)
    t2 = next(t for t in line.trains if t.train_id == "T2")
    first = meetings(line, t2)[0]
    assert first.distance_m == pytest.approx(29000.0 - 22320.0)
    assert first.eta_s == pytest.approx(first.distance_m / (300 / 3.6))
    frame = dict(first.stations)
    assert frame["C45"] < 0.0 < frame["S22"] < frame["C15"]  # C45 is up-line of T2 on B3


def test_the_parametric_bridges_have_their_own_frequencies():
    from tstbi_ros.model.basis import override_bridge
    from tstbi_ros.model.modes import first, natural_modes
    from tstbi_ros.model.params import load_bridge, load_track
    from tstbi_ros.model.structure import build_structure

    lateral, vertical = [], []
    for b in load_line().bridges:
        modes = natural_modes(
            build_structure(override_bridge(load_bridge(), b.overrides), load_track()), 20
        )
        lateral.append(first(modes, "lateral", "girder").frequency_hz)
        vertical.append(first(modes, "vertical", "girder").frequency_hz)
    assert lateral[0] > lateral[1] > lateral[2]  # taller piers, softer laterally
    assert lateral[1] == pytest.approx(3.09, abs=0.01)  # B2 is the default bridge
    assert vertical == pytest.approx([vertical[0]] * 3, rel=1e-6)  # the same 32 m spans


def test_the_plan_command():
    out = subprocess.run(
        [sys.executable, "-m", "tstbi_ros", "line", "plan", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    doc = json.loads(out.stdout)
    assert [t["namespace"] for t in doc["trains"]] == ["/trains/T1", "/trains/T2", "/trains/T3"]
    assert [m["bridge"] for m in doc["trains"][0]["meets"]] == ["B1", "B2", "B3"]


def test_the_plan_command_refuses_a_bad_file(tmp_path):
    bad = tmp_path / "line.toml"
    bad.write_text('[line]\nname = "x"\nlength_m = 5.0\n')
    out = subprocess.run(
        [sys.executable, "-m", "tstbi_ros", "line", "plan", str(bad)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 3
    assert f"{bad} [line]: length_m = 5.0 must be in [1000, 2e+06]" in out.stderr


def test_a_bridge_override_names_what_it_does_not_know():
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.model.basis import override_bridge
    from tstbi_ros.model.params import load_bridge

    bridge = override_bridge(load_bridge(), (("layout", "spans", 4), ("pier", "height_m", 12.0)))
    assert bridge.layout.spans == 4 and isinstance(bridge.layout.spans, int)
    assert bridge.pier.height_m == 12.0
    with pytest.raises(DataFileError, match="no section 'deck'"):
        override_bridge(load_bridge(), (("deck", "spans", 4),))
    with pytest.raises(DataFileError, match=r"no key 'piers' in \[layout\]"):
        override_bridge(load_bridge(), (("layout", "piers", 4),))
