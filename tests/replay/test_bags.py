"""The regression suite: every bag in bags/ replays, in lockstep on real processes, to the
outputs it records; a changed limit or model parameter fails the check with a readable diff;
every bag opens in independent readers and is small."""

import json
import time
from pathlib import Path

import pytest
from conftest import REPO, tstbi
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from tstbi_ros.bag.msgdef import message_definition
from tstbi_ros.bag.reader import BagReader
from tstbi_ros.replay.run_spec import read_run_spec
from tstbi_ros.replay.suite import load_suite

BAGS = REPO / "bags"
SUITE = load_suite(BAGS / "suite.toml")
NAMES = [b.name for b in SUITE]


def test_every_suite_entry_has_its_bag_and_its_readme_row():
    readme = (BAGS / "README.md").read_text()
    for name in NAMES:
        assert (BAGS / name / "metadata.yaml").is_file(), f"bags/{name} missing: tstbi bags make"
        assert f"`{name}`" in readme, f"bags/README.md has no row for {name}"
        assert f"tstbi bags make {name}" in readme


@pytest.mark.parametrize("name", NAMES)
def test_bag_is_small_and_opens_in_rosbags_and_mcap_ros2(name):
    bag = BAGS / name
    size = sum(f.stat().st_size for f in bag.iterdir())
    assert size < 5 * 2**20, f"{name}: {size / 2**20:.1f} MiB"
    reader = BagReader(bag)
    for topic in reader.topics.values():  # the schema rosbag2 writes (tests/bag/test_msgdef)
        assert topic.schema_text == message_definition(topic.type).text, topic.name
    with AnyReader([bag]) as r:
        n = sum(1 for conn, _, raw in r.messages() if r.deserialize(raw, conn.msgtype))
    assert n == reader.message_count
    (mcap,) = bag.glob("*.mcap")
    with mcap.open("rb") as f:
        decoded = list(
            make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        )
    assert len(decoded) == n
    assert {"/train_response", "/safety_indices", "/speed_advisory"} <= set(reader.topics)
    # no copy of a record: the inputs are made from the records installed with their packages
    assert "/ground_motion" not in reader.topics
    run = read_run_spec(bag)
    assert run.inputs["scenario_toml"] and run.inputs["duration_s"] > 0


def strict_json(text: str):
    """Standard JSON only (a NaN would be refused): what JSON.parse accepts."""

    def refuse(name: str):
        raise ValueError(f"not standard JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def _advisories(bag: Path) -> list:
    from tstbi_ros.pipeline import advisory_timeline

    return advisory_timeline(bag)


def test_the_suite_shows_what_its_readme_says():
    levels = {name: [a["level"] for a in _advisories(BAGS / name)] for name in NAMES}
    for quiet in ("no_earthquake", "knet_weak"):  # no action beyond the start-up caution
        assert set(levels[quiet]) <= {"CAUTION", "PROCEED"}, levels[quiet]
        assert "PROCEED" in levels[quiet]
    assert "STOP" in levels["elcentro_0.3g"] or "REDUCE_SPEED" in levels["elcentro_0.3g"]
    silent = _advisories(BAGS / "station_silent")
    stop = [a for a in silent if a["level"] == "STOP"]
    assert stop and "GM08" in stop[0]["reason"], silent
    assert all(a["level"] != "PROCEED" for a in silent if a["model_time_s"] > 2.3)


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_replay_check_passes(name):
    r = tstbi("replay", str(BAGS / name), "--check", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    summary = strict_json(r.stdout)
    assert summary["agrees"] is True
    assert [t["topic"] for t in summary["topics"]] == [
        "/speed_advisory",
        "/safety_indices",
        "/train_response",
        "/train_state",
    ]


@pytest.mark.slow
def test_a_changed_limit_fails_the_check_with_a_readable_diff(tmp_path):
    packaged = Path(__import__("tstbi_ros").__file__).parent / "data" / "safety" / "limits.toml"
    text = packaged.read_text()
    assert "prudhomme_factor = 0.85 " in text
    limits = tmp_path / "limits.toml"  # the lateral wheelset force limit 0.85 -> 0.6 (...)
    limits.write_text(text.replace("prudhomme_factor = 0.85 ", "prudhomme_factor = 0.6 ", 1))
    r = tstbi(
        "replay",
        str(BAGS / "elcentro_0.3g"),
        "--check",
        "--param",
        f"safety.limits_file={json.dumps(str(limits))}",
    )
    assert r.returncode == 1, r.stdout + r.stderr
    assert "/speed_advisory: DIFFERS" in r.stdout
    assert "first divergence at model time" in r.stdout
    assert "wheelset_lateral_force.limit" in r.stdout  # the indices name the changed limit


@pytest.mark.slow
def test_a_changed_model_parameter_fails_the_check(tmp_path):
    r = tstbi(
        "replay",
        str(BAGS / "no_earthquake"),
        "--check",
        "--param",
        "simulator.irregularity_seed=2",
        "--json",
    )
    assert r.returncode == 1, r.stdout + r.stderr
    topics = {t["topic"]: t for t in strict_json(r.stdout)["topics"]}
    response = topics["/train_response"]
    assert not response["agrees"]
    assert response["worst_field"].startswith("wheel_")
    assert response["worst_excess"] > 1.0


def _launched_pids(log: Path) -> dict[str, int]:
    """Node name -> pid, from the launcher's "started NAME (NODE), pid N" lines."""
    pids = {}
    for line in log.read_text().splitlines() if log.is_file() else []:
        if line.startswith("[launch] started ") and ", pid " in line:
            pids[line.split()[2]] = int(line.rsplit(" ", 1)[1])
    return pids


@pytest.mark.slow
def test_a_lockstep_replay_agrees_however_long_its_nodes_are_held_off_the_cpu(tmp_path, spawn):
    """A replay is clocked by the model: each node stopped (SIGSTOP) for 2 s in turn, longer
    than the advisory's 1 s liveliness lease live, changes nothing (a loaded CI machine once
    made the replayed train brake on a lapsed lease)."""
    import os
    import signal

    from conftest import wait_until

    keep = tmp_path / "keep"
    replay = spawn("replay", str(BAGS / "knet_weak"), "--check", "--keep", str(keep))
    log = keep / "replay.log"
    wait_until(lambda: "advisory #0" in (log.read_text() if log.is_file() else ""), "train up")
    pids = _launched_pids(log)
    for name in ("safety", "simulator", "train"):
        os.kill(pids[name], signal.SIGSTOP)
        time.sleep(2.0)
        os.kill(pids[name], signal.SIGCONT)
        if name == "safety":  # held while the pipeline ran, not after it
            assert "lockstep: played" not in log.read_text()
    assert replay.wait() == 0, replay.output() + log.read_text()[-3000:]
    assert "liveliness" not in log.read_text()
    assert "normal priority (lockstep replay)" in log.read_text()  # none runs flat out at RT
    assert "the replay agrees with the record" in replay.output()
