"""The lockstep barrier, the run a bag carries, the layout file and the suite file."""

import json

import numpy as np
import pytest

from tstbi_ros.datafiles import DataFileError
from tstbi_ros.groundmotion.errors import GroundMotionError
from tstbi_ros.groundmotion.scenario import layout_toml, load_layout, load_scenario
from tstbi_ros.replay.check import parse_overrides
from tstbi_ros.replay.inputs import EPOCH_S, input_messages
from tstbi_ros.replay.run_spec import ReplayError, RunSpec, read_run_spec
from tstbi_ros.replay.suite import load_suite
from tstbi_ros.ros.lockstep import quiescent


def test_quiescent_when_every_published_message_is_taken_by_every_reader():
    reports = {
        "simulator": ({"/ground_motion": 3, "/train_state": 1}, {"/train_response": 10}),
        "safety": ({"/train_response": 10}, {"/safety_indices": 10, "/speed_advisory": 2}),
        "train": ({"/safety_indices": 10, "/speed_advisory": 2}, {"/train_state": 1}),
    }
    assert quiescent(reports, {"/ground_motion": 3}) == (True, "")
    ok, pending = quiescent(reports, {"/ground_motion": 4})
    assert not ok and pending == "simulator has taken 3 of 4 on /ground_motion"
    reports["safety"] = ({"/train_response": 9}, {"/safety_indices": 9, "/speed_advisory": 2})
    ok, pending = quiescent(reports, {"/ground_motion": 3})
    assert not ok and "safety has taken 9 of 10" in pending


def test_a_node_that_took_more_than_the_latest_report_says_was_sent_is_not_quiescent():
    # the publisher's report lags its message: wait for it, never call the step done
    reports = {
        "safety": ({}, {"/speed_advisory": 1}),
        "train": ({"/speed_advisory": 2}, {}),
    }
    assert not quiescent(reports, {})[0]


def test_run_spec_round_trip_and_overrides():
    run = RunSpec("[layout]\n", {"simulator": {"speed_kmh": 300.0}}, "made", "shows")
    back = RunSpec.from_json(run.to_json(), "x")
    assert back == run
    changed = back.with_overrides({"simulator": {"irregularity_seed": 2}})
    assert changed.parameters["simulator"] == {"speed_kmh": 300.0, "irregularity_seed": 2}
    with pytest.raises(ReplayError, match="no node 'sim'"):
        back.with_overrides({"sim": {"x": 1}})
    with pytest.raises(ReplayError, match="version"):
        RunSpec.from_json(json.dumps({"version": 99}), "metadata.yaml")


def test_a_bag_not_made_for_replay_says_so(tmp_path):
    from tstbi_ros.bag.writer import BagWriter

    with BagWriter(tmp_path / "plain", overwrite=True):
        pass
    with pytest.raises(ReplayError, match="not made for replay"):
        read_run_spec(tmp_path / "plain")
    with pytest.raises(ReplayError, match=r"no metadata\.yaml"):
        read_run_spec(tmp_path)


def test_parse_overrides_reads_toml_values():
    got = parse_overrides(["simulator.irregularity_seed=2", "safety.limit_set=strict", "t.x=[1]"])
    assert got == {"simulator": {"irregularity_seed": 2}, "safety": {"limit_set": "strict"},
                   "t": {"x": [1]}}  # fmt: skip
    with pytest.raises(ReplayError, match=r"NODE\.KEY=VALUE"):
        parse_overrides(["seed=2"])


def test_layout_file_round_trip_and_errors(tmp_path):
    layout = load_layout(None)
    path = tmp_path / "layout.toml"
    path.write_text(layout_toml(layout))
    assert load_layout(path) == layout
    path.write_text('[layout]\nsample_rate_hz = 0.0\n[[station]]\nid = "A"\nchainage_m = 0.0\n')
    with pytest.raises(GroundMotionError, match=r"sample_rate_hz = 0\.0 Hz"):
        load_layout(path)


def test_input_messages_silence_a_station_and_keep_the_others(tmp_path):
    sc = load_scenario(None)
    msgs = list(input_messages(sc, 3.0, silent={"GM08": 2.3}))
    gm = [m for t, m, _ in msgs if t == "/ground_motion"]
    gm08 = [m for m in gm if m.station_id == "GM08"]
    assert max(m.first_sample_index for m in gm08) / sc.sample_rate_hz < 2.3
    assert not any(m.end_of_stream for m in gm08)  # fell silent: no end marker either
    gm00 = [m for m in gm if m.station_id == "GM00"]
    assert (max(m.first_sample_index for m in gm00) + 10) / sc.sample_rate_hz == 3.0
    assert gm00[-1].end_of_stream
    assert any(t == "/earthquake_alert" for t, _, _ in msgs)
    logs = [ns for _, _, ns in msgs]
    assert logs == sorted(logs) and logs[0] > EPOCH_S * 10**9
    with pytest.raises(ValueError, match="XX"):
        list(input_messages(sc, 1.0, silent={"XX": 0.0}))


def test_input_messages_at_rest_have_zero_samples_and_no_alert():
    msgs = list(input_messages(load_scenario(None), 3.0, at_rest=True))
    assert all(t == "/ground_motion" for t, _, _ in msgs)
    assert all(not np.any(np.asarray(m.accel_y)) for _, m, _ in msgs)


def test_the_suite_file_loads_and_bad_entries_are_named(tmp_path):
    suite = load_suite()
    assert {b.name for b in suite} >= {"no_earthquake", "elcentro_0.3g", "station_silent"}
    bad = tmp_path / "suite.toml"
    bad.write_text('[[bag]]\nname = "x"\nshows = "y"\nspeed = 3\n')
    with pytest.raises(DataFileError, match="unknown key 'speed'"):
        load_suite(bad)
    bad.write_text('[[bag]]\nname = "x"\nshows = "y"\n[[bag]]\nname = "x"\nshows = "z"\n')
    with pytest.raises(DataFileError, match="more than once"):
        load_suite(bad)
