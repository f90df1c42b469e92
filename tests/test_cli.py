"""The ``tstbi`` command line on real records and on bad input (exit codes, messages)."""

from __future__ import annotations

import json
import re

import pytest
from conftest import tstbi
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from tstbi_ros.bag import BagWriter, MessageDefinition
from tstbi_ros.bag.qos import qos_dict
from tstbi_ros.groundmotion.embedded import embedded_files


def gap_record(tmp_path):
    """A miniSEED trace from 2024-01-01T00:00:00 UTC, 1 s of data, 199 samples missing, 1 s."""
    import numpy as np
    import obspy

    start = obspy.UTCDateTime("2024-01-01T00:00:00")
    a = obspy.Trace(np.ones(100), header={"delta": 0.01, "station": "GAP", "channel": "HNE"})
    a.stats.starttime = start
    b = a.copy()
    b.stats.starttime = start + 2.99  # 199 samples missing
    path = tmp_path / "gap.mseed"
    obspy.Stream([a, b]).write(str(path), format="MSEED")
    return path


def test_gm_info_text_says_gaps_and_utc_start(tmp_path):
    path = gap_record(tmp_path)
    text = tstbi("gm", "info", str(path), "--units", "m/s^2", check=True).stdout
    assert "start 2024-01-01T00:00:00Z" in text
    assert "1 gap(s), 199 samples missing" in text
    assert "199 samples (1.99 s) from sample 100 (t 1 s, 2024-01-01T00:00:01Z)" in text
    doc = json.loads(tstbi("gm", "info", str(path), "--units", "m/s^2", "--json").stdout)
    (g,) = doc["components"][0]["gaps"]
    assert (g["first_sample"], g["samples"]) == (100, 199)
    assert "no gaps" in tstbi("gm", "info", "@knet_test", check=True).stdout


def _three_channels(station: str, scale: float, offset: float = 0.0):
    import numpy as np
    import obspy

    t = np.arange(500) * 0.01
    return [
        obspy.Trace(
            (scale * np.sin(2 * np.pi * 2.0 * t + k) + offset).astype(np.float64),
            header={
                "delta": 0.01,
                "network": "XX",
                "station": station,
                "location": "00",
                "channel": cha,
                "starttime": obspy.UTCDateTime("2024-01-01T11:34:44.025"),
            },
        )
        for k, cha in enumerate(("HNE", "HNN", "HNZ"))
    ]


def test_gm_info_several_stations_one_file_each_reported_or_picked(tmp_path):
    import obspy

    path = tmp_path / "two.mseed"
    obspy.Stream(_three_channels("AAA", 1.0) + _three_channels("BBB", 2.0)).write(
        str(path), format="MSEED", encoding="FLOAT64"
    )
    doc = json.loads(tstbi("gm", "info", str(path), "--units", "m/s^2", "--json").stdout)
    assert [c["station"] for c in doc["components"]] == ["AAA"] * 3 + ["BBB"] * 3
    assert [s["station"] for s in doc["stations"]] == ["AAA", "BBB"]
    picked = json.loads(
        tstbi("gm", "info", str(path), "--units", "m/s^2", "--station", "BBB", "--json").stdout
    )
    assert {c["station"] for c in picked["components"]} == {"BBB"}
    bad = tstbi("gm", "info", str(path), "--units", "m/s^2", "--station", "CCC")
    assert bad.returncode == 3 and "station 'CCC' is not in the file" in bad.stderr
    assert "['XX.AAA.00', 'XX.BBB.00']" in bad.stderr
    # a scenario's station still reads one station: the file is refused without a pick
    from tstbi_ros.groundmotion.errors import GroundMotionError
    from tstbi_ros.groundmotion.readers import read_components

    with pytest.raises(GroundMotionError, match="holds channels of 2 stations"):
        read_components(path, units="m/s^2")


def test_gm_info_one_demeaning_rule_significant_digits_iso_z_and_absurd_values(tmp_path):
    import obspy

    path = tmp_path / "offset.mseed"
    # a weak record on a 0.5 m/s^2 offset, in the wrong unit (gal taken as m/s^2 is 100x)
    obspy.Stream(_three_channels("OFF", 0.002, offset=0.5)).write(
        str(path), format="MSEED", encoding="FLOAT64"
    )
    doc = json.loads(tstbi("gm", "info", str(path), "--units", "m/s^2", "--json").stdout)
    c = doc["components"][0]
    assert abs(c["pga_mps2"] - 0.002) < 1e-4, c  # the mean removed, as K-NET's reader does
    assert abs(c["mean_removed_mps2"] - 0.5) < 1e-3
    assert c["start_time"] == "2024-01-01T11:34:44.025Z"
    text = tstbi("gm", "info", str(path), "--units", "m/s^2", check=True).stdout
    assert re.search(r"PGA 0\.00\d\d+ m/s\^2 = 0\.000\d\d\d+ g", text), text  # not 0.0000
    assert (
        json.loads(tstbi("gm", "info", "@knet_test", "--json").stdout)["components"][0][
            "start_time"
        ]
        == "1996-08-10T18:12:24Z"
    )
    loud = tmp_path / "loud.mseed"
    obspy.Stream(_three_channels("BIG", 1545.0)).write(str(loud), format="MSEED")
    r = tstbi("gm", "info", str(loud), "--units", "m/s^2", check=True)
    assert "is over 5 g: check the units" in r.stdout and "check the units" in r.stderr
    assert "JMA intensity" in r.stderr and "is over 7.5: check the units" in r.stderr


def test_gm_info_inventory_with_only_a_sensitivity(tmp_path):
    """A StationXML whose channels have an InstrumentSensitivity and no stages (as many
    strong-motion networks publish): the sensitivity is removed, as the live node does."""
    import numpy as np
    import obspy
    from obspy.core.inventory import Channel, Inventory, Network, Response, Station
    from obspy.core.inventory.response import InstrumentSensitivity

    traces = _three_channels("SEN", 0.1)
    for tr in traces:
        tr.data = np.round(tr.data * 4e5).astype(np.int32)  # counts at 4e5 counts/(m/s^2)
    path = tmp_path / "counts.mseed"
    obspy.Stream(traces).write(str(path), format="MSEED", encoding="STEIM2")
    start = traces[0].stats.starttime
    channels = [
        Channel(
            tr.stats.channel,
            "00",
            0.0,
            0.0,
            0.0,
            0.0,
            azimuth={"HNE": 90.0, "HNN": 0.0, "HNZ": 0.0}[tr.stats.channel],
            dip=-90.0 if tr.stats.channel == "HNZ" else 0.0,
            sample_rate=100.0,
            start_date=start - 86400,
            response=Response(
                instrument_sensitivity=InstrumentSensitivity(4e5, 1.0, "M/S**2", "COUNTS")
            ),
        )
        for tr in traces
    ]
    inv = Inventory(
        [Network("XX", [Station("SEN", 0.0, 0.0, 0.0, channels=channels)])], source="test"
    )
    xml = tmp_path / "sen.xml"
    inv.write(str(xml), format="STATIONXML")
    doc = json.loads(
        tstbi(
            "gm", "info", str(path), "--units", "counts", "--inventory", str(xml), "--json"
        ).stdout
    )
    c = doc["components"][0]
    assert abs(c["pga_mps2"] - 0.1) < 2e-3, c
    assert "sensitivity removed" in c["original_units"]


def test_gm_plot_labels_gaps_and_utc_start(tmp_path):
    from tstbi_ros.groundmotion.plot import figure_components
    from tstbi_ros.groundmotion.readers import read_component

    path = gap_record(tmp_path)
    fig = figure_components([read_component(path, units="m/s^2")])
    ax = fig.axes[0]
    assert "gap 199 samples (1.99 s)" in [t.get_text() for t in ax.texts]
    assert "start 2024-01-01T00:00:00Z" in ax.get_title()
    out = tmp_path / "gap.png"
    tstbi("gm", "plot", str(path), "--units", "m/s^2", "-o", str(out), check=True)
    assert out.stat().st_size > 10_000


def test_version_and_plain_help():
    from importlib.metadata import version

    assert tstbi("--version", check=True).stdout.strip() == f"tstbi_ros {version('tstbi_ros')}"
    text = tstbi("--help", check=True).stdout
    assert "``" not in text and "Exit codes" in text and "check" in text


def test_gm_info_json_el_centro_180():
    result = tstbi("gm", "info", "--json", str(embedded_files("elcentro1940")[0]), check=True)
    doc = json.loads(result.stdout)
    (c,) = doc["components"]
    assert abs(c["pga_g"] / 0.2808 - 1) < 0.005
    assert abs(c["pga_mps2"] / 2.754 - 1) < 0.005
    assert c["samples"] == 5372 and c["dt_s"] == 0.01


def test_gm_info_json_knet():
    doc = json.loads(tstbi("gm", "info", "--json", "@knet_test", check=True).stdout)
    (c,) = doc["components"]
    assert abs(c["pga_mps2"] * 100 / 4.383 - 1) < 0.01
    assert c["original_units"] == "gal" and c["station"] == "AKT013"


def test_gm_info_three_components_give_station_intensity():
    doc = json.loads(tstbi("gm", "info", "--json", "@elcentro1940", check=True).stdout)
    assert len(doc["components"]) == 3
    (station,) = doc["stations"]
    assert 5.0 < station["jma_intensity"] < 5.6 and station["jma_class"] == "5+"
    text = tstbi("gm", "info", "@elcentro1940", check=True).stdout
    assert "PGA 2.754 m/s^2 = 0.2808 g" in text


def test_gm_info_corrupt_file_exits_non_zero_naming_it(tmp_path):
    bad = tmp_path / "broken.AT2"
    lines = embedded_files("elcentro1940")[0].read_text().splitlines()
    bad.write_text("\n".join(lines[:200]) + "\n")  # truncated
    result = tstbi("gm", "info", str(bad))
    assert result.returncode == 3
    assert str(bad) in result.stderr and "NPTS = 5372 in the header but" in result.stderr


def test_gm_plot_writes_png(tmp_path):
    out = tmp_path / "elc.png"
    tstbi("gm", "plot", "@elcentro1940", "-o", str(out), check=True)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_gm_plot_husid_and_spectrum_panels(tmp_path):
    from tstbi_ros.groundmotion.plot import figure_components
    from tstbi_ros.groundmotion.readers import read_component

    comps = [read_component(p) for p in embedded_files("elcentro1940")]
    fig = figure_components(comps, arias=True, spectrum=True)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(fig.axes) == 5 and "Husid" in titles[3] and "5 % damping" in titles[4]
    assert fig.axes[4].get_xscale() == "log"
    out = tmp_path / "elc.png"
    tstbi("gm", "plot", "@elcentro1940", "--arias", "--spectrum", "-o", str(out), check=True)
    assert out.stat().st_size > 30_000


def test_gm_info_reads_counts_with_a_stationxml(tmp_path):
    from stationfiles import write_counts_with_inventory

    mseed, xml = write_counts_with_inventory(tmp_path)
    result = tstbi("gm", "info", "--json", str(mseed), "--units", "counts")
    assert result.returncode == 3 and "StationXML" in result.stderr
    args = ("gm", "info", "--json", str(mseed), "--units", "counts", "--inventory", str(xml))
    doc = json.loads(tstbi(*args, check=True).stdout)
    assert [c["component"] for c in doc["components"]] == ["HN1", "HN2", "HNZ"]
    assert abs(doc["components"][0]["pga_g"] / 0.2808 - 1) < 0.005


def test_play_bag_of_unknown_type_is_refused(tmp_path):
    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        w.add_topic(
            "/x", MessageDefinition("fake_pkg/msg/Thing", "string data\n", ""), [qos_dict()]
        )
        w.write("/x", serialize_message(String(data="hi")), 1)
    result = tstbi("play", str(bag))
    assert result.returncode == 3
    assert "unknown message type 'fake_pkg/msg/Thing'" in result.stderr


def _stderr_on_a_terminal(code: str, env: dict) -> str:
    import fcntl
    import os
    import pty
    import struct
    import subprocess
    import sys
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    p = subprocess.Popen(
        [sys.executable, "-c", code], stderr=slave, stdout=subprocess.DEVNULL, env=env
    )
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    p.wait()
    os.close(master)
    return b"".join(chunks).decode(errors="replace")


def test_progress_bar_on_a_terminal_only_and_never_when_quiet():
    import os
    import subprocess
    import sys

    code = (
        "from tstbi_ros.progress import bar\n"
        "with bar(4, 'modal basis', 'phase') as b:\n"
        "    for _ in range(4): b.update(1)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "TSTBI_QUIET"}
    shown = _stderr_on_a_terminal(code, env)
    assert "modal basis" in shown and "/4 [" in shown
    assert _stderr_on_a_terminal(code, {**env, "TSTBI_QUIET": "1"}) == ""
    piped = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert piped.stderr == ""  # not a terminal: a log stays clean
    from tstbi_ros.cli import build_parser

    assert build_parser().parse_args(["--quiet", "modes"]).quiet


def test_replay_refuses_a_bag_not_made_for_replay(tmp_path):
    with BagWriter(tmp_path / "plain", overwrite=True):
        pass
    r = tstbi("replay", str(tmp_path / "plain"), "--check")
    assert r.returncode == 3
    assert "custom_data has no 'tstbi.run'" in r.stderr and "tstbi bags make" in r.stderr
    r = tstbi("replay", str(tmp_path / "missing"), "--check")
    assert r.returncode == 3 and "no such bag folder" in r.stderr
    r = tstbi("replay", str(tmp_path / "plain"))  # neither --check nor --bless
    assert r.returncode == 2


def test_bags_list_names_every_suite_bag_and_make_refuses_an_unknown_one():
    r = tstbi("bags", "list", check=True)
    for name in ("no_earthquake", "elcentro_0.3g", "station_silent"):
        assert name in r.stdout
    r = tstbi("bags", "make", "no_such_bag")
    assert r.returncode == 2 and "no bag no_such_bag" in r.stderr


def _walk(parser, path=()):
    """(command path, action) for every argument of every (sub)command."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, (*path, name))
        else:
            yield path, action


def test_every_argument_has_help_and_pga_says_lateral():
    from tstbi_ros.cli import build_parser

    bare = [
        (" ".join(p), a.dest) for p, a in _walk(build_parser()) if not a.help and a.dest != "help"
    ]
    assert not bare, bare
    pga = [a.help for p, a in _walk(build_parser()) if "--pga" in a.option_strings]
    assert pga and all("lateral" in h for h in pga), pga


def test_node_help_lists_the_parameters_with_type_default_and_unit():
    from tstbi_ros.ros.nodes import NODE_KINDS, node_class

    for kind in ("ground_motion", "safety", "train"):
        text = tstbi("node", kind, "--help", check=True).stdout
        rows = {ln.split()[0]: ln.split() for ln in text.splitlines() if ln.strip()}
        for spec in node_class(kind).PARAMETERS:
            assert spec.name in rows, (kind, spec.name)
        assert kind in NODE_KINDS
    text = tstbi("node", "ground_motion", "--help", check=True).stdout
    (row,) = [ln for ln in text.splitlines() if ln.startswith("wait_for_subscribers_s ")]
    assert row.split()[1:4] == ["double", "5.0", "s"], row
    assert tstbi("node", "nosuch", "--help").returncode == 2
