"""The replay comparison on hand-made messages: what agrees, what differs, and the diff."""

import math

import pytest
from tstbi_msgs.msg import SafetyIndex, SafetyIndices, SpeedAdvisory, TrainResponse, TrainState

from tstbi_ros.datafiles import DataFileError
from tstbi_ros.replay.compare import (
    compare_advisories,
    compare_indices,
    compare_outputs,
    compare_responses,
    compare_states,
    load_tolerance,
)

TOL = load_tolerance()


def advisory(seq, level, t, target=math.nan, causes=(), reason=""):
    m = SpeedAdvisory()
    m.sequence, m.level, m.model_time_s, m.target_speed_mps = seq, level, t, target
    m.causes, m.reason = list(causes), reason
    return m


def indices(t, value, seq=0, limit=0.8, reliability=0.999):
    m = SafetyIndices()
    m.model_time_s, m.valid, m.advisory_sequence, m.limit_set = t, True, seq, "default"
    ix = SafetyIndex()
    ix.name, ix.value, ix.limit, ix.peak_value, ix.reliability = (
        "derailment_factor",
        value,
        limit,
        value,
        reliability,
    )
    m.indices.append(ix)
    return m


def response(t, force=1.0e4, speed=83.3):
    m = TrainResponse()
    m.model_time_s, m.speed_mps, m.train_chainage_m = t, speed, speed * t
    m.wheel_static_load_n = [7.0e4] * 4
    m.wheel_vertical_force_n = [7.0e4, 7.0e4, force + 6.0e4, 7.0e4]
    m.wheel_lateral_force_n = [0.0] * 4
    m.wheelset_lateral_force_n = [0.0, 0.0]
    return m


def test_identical_advisories_agree_and_a_reworded_reason_is_only_noted():
    a = [advisory(0, 1, math.nan), advisory(1, 2, 2.6, 72.2, ["reliability"], "R 0.9880")]
    b = [advisory(0, 1, math.nan), advisory(1, 2, 2.6, 72.2, ["reliability"], "R 0.988")]
    d = compare_advisories(a, b)
    assert d.agrees
    assert d.notes and "reason" in d.notes[0]


@pytest.mark.parametrize(
    ("changed", "field"),
    [
        (advisory(1, 3, 2.6, 72.2), "level"),
        (advisory(1, 2, 2.605, 72.2), "model_time_s"),
        (advisory(1, 2, 2.6, 69.4), "target_speed_mps"),
    ],
)
def test_an_advisory_differing_in_level_time_or_target_is_a_divergence(changed, field):
    d = compare_advisories([advisory(1, 2, 2.6, 72.2)], [changed])
    assert not d.agrees
    assert d.first_divergence_s == 2.6
    assert field in d.worst_field
    assert "DIFFERS" in d.line() and "REDUCE_SPEED" in d.line()


def test_an_advisory_missing_from_the_replay_is_named():
    d = compare_advisories([advisory(0, 1, math.nan), advisory(1, 3, 3.1)], [advisory(0, 1, 0)])
    assert not d.agrees
    assert any("only in the recorded run" in n for n in d.notes)


def test_indices_within_tolerance_agree_beyond_it_diverge_at_the_first_time():
    rec = [indices(0.01 * k, 0.3) for k in range(10)]
    near = [indices(0.01 * k, 0.3 + 0.5e-3 * 0.8) for k in range(10)]
    assert compare_indices(rec, near, TOL).agrees
    far = [indices(0.01 * k, 0.3 + (0.01 if k >= 4 else 0.0)) for k in range(10)]
    d = compare_indices(rec, far, TOL)
    assert not d.agrees
    assert d.first_divergence_s == pytest.approx(0.04)
    assert d.worst_field in ("derailment_factor.value", "derailment_factor.peak_value")
    assert d.worst_excess == pytest.approx(0.01 / (1e-3 * 0.8))


def test_a_changed_limit_or_advisory_sequence_in_the_indices_is_exact():
    assert not compare_indices([indices(0.1, 0.3)], [indices(0.1, 0.3, limit=0.79)], TOL).agrees
    assert not compare_indices([indices(0.1, 0.3)], [indices(0.1, 0.3, seq=1)], TOL).agrees


def test_nan_reliability_on_both_sides_agrees_nan_against_a_number_does_not():
    nan = [indices(0.1, 0.3, reliability=math.nan)]
    assert compare_indices(nan, nan, TOL).agrees
    assert not compare_indices(nan, [indices(0.1, 0.3, reliability=0.99)], TOL).agrees


def test_responses_compare_forces_against_the_static_load_and_name_the_wheel():
    rec = [response(0.01 * k) for k in range(5)]
    assert compare_responses(rec, [response(0.01 * k) for k in range(5)], TOL).agrees
    d = compare_responses(rec, [response(0.01 * k, force=1.0e4 + 700.0) for k in range(5)], TOL)
    assert not d.agrees
    assert d.worst_field == "wheel_vertical_force_n[2]"
    assert d.worst_excess == pytest.approx(700.0 / (1e-3 * 7.0e4))
    d = compare_responses(rec, rec[:3], TOL)
    assert not d.agrees and d.first_divergence_s == pytest.approx(0.03)


def test_train_states_in_order():
    def state(x, v):
        m = TrainState()
        m.chainage_m, m.speed_mps = x, v
        return m

    rec = [state(1.0, 83.3), state(5.2, 83.3)]
    assert compare_states(rec, [state(1.0, 83.3), state(5.2, 83.3)], TOL).agrees
    assert not compare_states(rec, [state(1.0, 83.3), state(5.2, 80.0)], TOL).agrees
    assert not compare_states(rec, rec[:1], TOL).agrees


def test_compare_outputs_gives_one_diff_per_topic():
    empty = {t: [] for t in ("/speed_advisory", "/safety_indices", "/train_response")}
    empty["/train_state"] = []
    diffs = compare_outputs(empty, empty, TOL)
    assert [d.topic for d in diffs] == [
        "/speed_advisory",
        "/safety_indices",
        "/train_response",
        "/train_state",
    ]
    assert all(d.agrees for d in diffs)


def test_a_tolerance_file_is_validated(tmp_path):
    bad = tmp_path / "tol.toml"
    bad.write_text("[tolerance]\nindex_of_limit = -1.0\n")
    with pytest.raises(DataFileError, match=r"tol\.toml"):
        load_tolerance(bad)
    good = tmp_path / "good.toml"
    good.write_text(
        "[tolerance]\nindex_of_limit = 0.01\nreliability = 0.01\nforce_of_static_load = 0.01\n"
        "speed_mps = 0.01\nchainage_m = 0.01\n"
    )
    assert load_tolerance(good).index_of_limit == 0.01
