"""The launcher on real processes: start, log prefixes, clean stop, crash propagation,
finite nodes, single-process mode, bad configurations and bad parameters."""

from __future__ import annotations

import json
import os
import re
import signal
import time

import pytest
from conftest import tstbi, wait_for_text, wait_until

from tstbi_ros.ros.launch_config import LaunchConfigError, load_launch_config
from tstbi_ros.ros.launcher import ros_arguments
from tstbi_ros.ros.nodes import NODE_KINDS

CONFIG = """
[launch]
stop_timeout_s = 5.0

[[node]]
name = "sink"
kind = "probe_sink"
required = {required}
[node.parameters]
topics = ["/launch/gm"]
report = "{report}"
expect = {count}

[[node]]
name = "source"
kind = "probe_source"
[node.parameters]
topics = ["/launch/gm"]
rate_hz = 200
count = {count}
"""


def write_config(tmp_path, count=0, required=False):
    report = tmp_path / "sink.json"
    path = tmp_path / "launch.toml"
    path.write_text(CONFIG.format(report=report, count=count, required=str(required).lower()))
    return path, report


def pid_of(output: str, name: str) -> int:
    return int(re.search(rf"started {name} \(\w+\), pid (\d+)", output).group(1))


def test_sigint_stops_all_nodes_cleanly(tmp_path, spawn):
    cfg, report = write_config(tmp_path)
    launch = spawn("launch", str(cfg))
    wait_for_text(launch, "[source]")  # publishing: the sink has matched it
    time.sleep(1.0)  # ~200 blocks
    launch.signal(signal.SIGINT)
    assert launch.wait() == 0, launch.output()
    out = launch.output()
    assert "[launch] stopped on request" in out
    stats = json.loads(report.read_text())  # the sink shut down cleanly and wrote its report
    assert stats["count"] > 0
    for name in ("sink", "source"):
        with pytest.raises(ProcessLookupError):
            os.kill(pid_of(out, name), 0)


def test_sigterm_stops_too(tmp_path, spawn):
    cfg, report = write_config(tmp_path)
    launch = spawn("launch", str(cfg))
    wait_for_text(launch, "[source]")
    time.sleep(1.0)
    launch.signal(signal.SIGTERM)
    assert launch.wait() == 0, launch.output()
    assert report.exists()


def test_a_dying_node_stops_the_rest_and_is_named(tmp_path, spawn):
    cfg, _ = write_config(tmp_path)
    launch = spawn("launch", str(cfg))
    wait_for_text(launch, "started source")
    time.sleep(1.5)
    sink_pid = pid_of(launch.output(), "sink")
    os.kill(sink_pid, signal.SIGKILL)
    assert launch.wait() == 1
    out = launch.output()
    assert "node sink was killed by SIGKILL; stopped the rest" in out
    with pytest.raises(ProcessLookupError):
        os.kill(pid_of(out, "source"), 0)


def test_finished_nodes_end_the_launch(tmp_path, spawn):
    cfg, report = write_config(tmp_path, count=200)
    launch = spawn("launch", str(cfg))
    assert launch.wait() == 0, launch.output()
    assert "every node finished" in launch.output()
    assert json.loads(report.read_text())["count"] == 200


def test_required_node_ends_the_launch(tmp_path, spawn):
    cfg, report = write_config(tmp_path, count=0, required=True)
    cfg.write_text(cfg.read_text().replace("expect = 0", "expect = 300"))
    launch = spawn("launch", str(cfg))
    assert launch.wait() == 0, launch.output()
    assert "required node sink finished; stopped the rest" in launch.output()
    assert json.loads(report.read_text())["count"] >= 300


def test_killed_launcher_leaves_no_orphans(tmp_path, spawn):
    cfg, _ = write_config(tmp_path)
    launch = spawn("launch", str(cfg))
    wait_for_text(launch, "started source")
    pids = [pid_of(launch.output(), n) for n in ("sink", "source")]
    launch.signal(signal.SIGKILL)
    launch.wait()
    wait_until(lambda: not any(_alive(p) for p in pids), "the nodes ending with the launcher")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie awaiting its reaper is gone for our purposes
        return f.read().split()[2] != "Z"


def test_single_process_mode(tmp_path, spawn):
    cfg, report = write_config(tmp_path, count=100, required=True)
    launch = spawn("launch", str(cfg), "--single-process")
    assert launch.wait() == 0, launch.output()
    assert json.loads(report.read_text())["count"] == 100


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[[node]]\nname = "a"\nkind = "probe_sink"\ncolour = "red"\n', "unknown key 'colour'"),
        ('[[node]]\nname = "a"\nkind = "no_such_node"\n', "kind 'no_such_node' is not one of"),
        ('[[node]]\nname = 3\nkind = "probe_sink"\n', "key 'name' = 3 has the wrong type"),
        (
            '[launch]\ndomain_id = 200\n[[node]]\nname = "a"\nkind = "probe_sink"\n',
            "domain_id 200 is not in 0..101",
        ),
        (
            '[launch]\ndiscovery_range = "planet"\n[[node]]\nname = "a"\nkind = "probe_sink"\n',
            "discovery_range 'PLANET'",
        ),
        (
            '[[node]]\nname = "a"\nkind = "probe_sink"\n[node.parameters]\nx = {y = 1}\n',
            "'x' = {'y': 1} is not a bool",
        ),
        ("this is = = not toml", "not valid TOML"),
        (
            '[launch]\nkeys_dir = "nowhere"\n[[node]]\nname = "a"\nkind = "probe_sink"\n',
            "keys_dir 'nowhere': no such folder",
        ),
        ("[launch]\n", "nothing to launch"),
        (
            '[launch]\ncontain_failures = "all"\n[[node]]\nname = "a"\nkind = "probe_sink"\n',
            "contain_failures 'all' is not",
        ),
        (
            '[[node]]\nname = "a"\nkind = "probe_sink"\nnamespace = "/t/T1"\n'
            '[[node]]\nname = "a"\nkind = "probe_sink"\nnamespace = "t/T1"\n',
            "node names are not unique in their namespace: t/T1/a",
        ),
    ],
)
def test_bad_config_names_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(LaunchConfigError, match=re.escape(message)) as err:
        load_launch_config(path, set(NODE_KINDS))
    assert str(path) in str(err.value)


def test_the_launch_key_folder_goes_to_every_node_that_signs_or_verifies(tmp_path):
    from tstbi_ros.ros.launch_config import with_keys_dir
    from tstbi_ros.ros.nodes import node_class

    (tmp_path / "keys").mkdir()
    path = tmp_path / "run.toml"
    path.write_text(
        '[launch]\nkeys_dir = "keys"\n'
        + "".join(f'[[node]]\nname = "{k}"\nkind = "{k}"\n' for k in ("recorder", "safety"))
        + '[[node]]\nname = "train"\nkind = "train"\n[node.parameters]\nkeys_dir = "/own"\n'
    )
    config = with_keys_dir(
        load_launch_config(path, set(NODE_KINDS)),
        lambda kind: any(p.name == "keys_dir" for p in node_class(kind).PARAMETERS),
    )
    given = {n.name: n.parameters.get("keys_dir") for n in config.nodes}
    assert given == {"recorder": None, "safety": str(tmp_path / "keys"), "train": "/own"}
    kinds = [k for k in NODE_KINDS if any(p.name == "keys_dir" for p in node_class(k).PARAMETERS)]
    assert sorted(kinds) == ["ground_motion", "line_monitor", "safety", "simulator", "train"]


def test_bad_config_exit_code(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[[node]]\nname = "a"\nkind = "probe_sink"\ncolour = "red"\n')
    result = tstbi("launch", str(path))
    assert result.returncode == 2 and "unknown key 'colour'" in result.stderr


def test_parameters_are_passed_as_typed_ros_args():
    from tstbi_ros.ros.launch_config import NodeSpec

    args = ros_arguments(
        NodeSpec("n", "probe_source", "ns", {"rate_hz": 200, "topics": ["/a", "/b"], "x": "1"})
    )
    assert args == [
        "--ros-args",
        "-r",
        "__node:=n",
        "-r",
        "__ns:=/ns",
        "-p",
        "rate_hz:=200",
        "-p",
        'topics:=["/a", "/b"]',
        "-p",
        'x:="1"',
    ]


@pytest.mark.parametrize(
    ("param", "message"),
    [
        ("rate_hz:=fast", "parameter 'rate_hz' = 'fast' is not a double"),
        ("rate_hz:=-5.0", "parameter 'rate_hz' = -5.0: must be > 0"),
        ("count:=1.5", "parameter 'count' = 1.5 is not an integer"),
    ],
)
def test_node_rejects_bad_parameters(param, message):
    result = tstbi("node", "probe_source", "--ros-args", "-p", param)
    assert result.returncode == 2
    assert message in result.stderr


def test_unknown_node_is_a_usage_error():
    result = tstbi("node", "no_such_node")
    assert result.returncode == 2 and "known nodes" in result.stderr


def test_recorders_are_stopped_after_the_nodes_they_record():
    """What the other nodes send as they exit (their last samples) must still be recorded:
    the launcher signals the recorders only once every other node has exited."""
    import io
    import threading
    from pathlib import Path

    from tstbi_ros.ros.launch_config import LaunchConfig, NodeSpec
    from tstbi_ros.ros.launcher import Launcher, _Child

    events: list[tuple[str, str]] = []

    class Process:  # exits a moment after SIGINT, as a node does once its publishers are acked
        def __init__(self, name: str) -> None:
            self.name, self.stop_at = name, None

        def poll(self):
            if self.stop_at is not None and time.monotonic() >= self.stop_at:
                if ("exit", self.name) not in events:
                    events.append(("exit", self.name))
                return 0
            return None

        def send_signal(self, sig) -> None:
            events.append(("signal", self.name))
            self.stop_at = time.monotonic() + 0.2

    specs = [
        NodeSpec("rec", "recorder"),
        NodeSpec("sim", "simulator"),
        NodeSpec("gm", "ground_motion"),
    ]
    launcher = Launcher(LaunchConfig(Path("<test>"), tuple(specs)), out=io.StringIO())
    done = threading.Thread(target=lambda: None)
    done.start()
    launcher.children = [_Child(s, Process(s.name), done) for s in specs]
    launcher._stop_all()
    assert events.index(("signal", "rec")) > max(
        events.index(("exit", "sim")), events.index(("exit", "gm"))
    )
    assert all(c.process.poll() == 0 for c in launcher.children)


def test_a_node_whose_dds_teardown_hangs_exits_with_its_runs_code():
    """Fast DDS's participant deletion can spin for ever (eProsima/Fast-DDS issue 6513): the
    teardown watchdog ends the process with the run's exit code and says why."""
    import subprocess
    import sys

    code = (
        "import time, tstbi_ros.ros.nodes as n\n"
        "n.TEARDOWN_LIMIT_S = 0.3\n"
        "n._teardown_watchdog('player', [3])\n"
        "time.sleep(30)\n"  # the hung teardown
    )
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 3 and time.monotonic() - t0 < 20
    assert "the DDS teardown has not ended after 0.3 s" in r.stderr


def test_one_node_name_in_two_namespaces_is_two_nodes(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(
        '[launch]\ncontain_failures = "namespace"\n'
        '[[node]]\nname = "a"\nkind = "probe_sink"\nnamespace = "/trains/T1"\n'
        '[[node]]\nname = "a"\nkind = "probe_sink"\nnamespace = "/trains/T2"\n'
        '[[node]]\nname = "a"\nkind = "probe_sink"\n'
    )
    cfg = load_launch_config(path, set(NODE_KINDS))
    assert [n.label for n in cfg.nodes] == ["trains/T1/a", "trains/T2/a", "a"]
    assert cfg.contain_failures == "namespace"
