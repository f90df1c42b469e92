"""The decision-quality matrix's file, the lost-time model in closed form, the table's
counting, and the scenarios a cell builds (no crossing is run here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.control.braking import default_braking
from tstbi_ros.criteria.limits import load_limit_set
from tstbi_ros.datafiles import DataFileError
from tstbi_ros.evaluate.matrix import LostTime, load_matrix
from tstbi_ros.evaluate.outcome import lost_time_s, outcome
from tstbi_ros.evaluate.summary import format_table, summarize
from tstbi_ros.safety.closed_loop import ClosedLoopResult


def test_the_packaged_matrix_is_the_issues_default():
    m = load_matrix()
    assert [x.name for x in m.motions][:4] == [
        "elcentro1940",
        "lomaprieta1989",
        "northridge1994",
        "sanfernando1971",
    ]
    assert {x.site_class for x in m.motions[4:]} == {"I", "II", "III"}
    assert m.pga_g == (0.05, 0.1, 0.15, 0.2, 0.3, 0.4)
    assert m.speed_kmh == (200.0, 300.0, 350.0) and m.warning_s == (0.0, 5.0, 10.0, 20.0)
    assert len(m.scenarios()) == 7 * 6 * 3 * 4 and m.threshold_gal == 40.0
    quick = load_matrix(quick=True)
    assert len(quick.scenarios()) == 8
    # the longest approach first: a pool starts on the slowest cells
    first = quick.scenarios()[0]
    assert first.warning_s == 5.0


def test_a_matrix_file_overrides_and_its_errors_name_file_table_and_key(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text("[grid]\npga_g = [0.25]\n[threshold]\naccel_gal = 80.0\n")
    m = load_matrix(f)
    assert m.pga_g == (0.25,) and m.speed_kmh == (200.0, 300.0, 350.0)
    assert m.threshold_gal == 80.0
    for text, words in (
        ("[grid]\npga = [0.2]\n", f"{f} [grid]: unknown key 'pga'"),
        ("[grids]\n", f"{f}: unknown key 'grids'"),
        ("[grid]\npga_g = [0.2, -1]\n", "pga_g has -1; expected numbers > 0"),
        ("[grid]\nwarning_s = []\n", "warning_s is empty"),
        ('[[motion]]\nname = "a"\nrecord = "x"\nsite_class = "I"\n', "exactly one of"),
        ('[[motion]]\nname = "a"\nfiles = ["nope.AT2"]\n', "nope.AT2 is not a file"),
        ("[lost_time]\nrestart_s = -1\n", "restart_s = -1.0 s must be >= 0"),
    ):
        f.write_text(text)
        with pytest.raises(DataFileError) as e:
            load_matrix(f)
        assert words in str(e.value), (text, str(e.value))


def _result(speeds, start_m=-5.0, level=AdvisoryLevel.CAUTION, target=math.nan, dt=0.1):
    v = np.asarray(speeds, dtype=float)
    t = np.arange(v.size) * dt
    end = start_m + float(np.sum(0.5 * (v[1:] + v[:-1])) * dt) if v.size > 1 else start_m
    return ClosedLoopResult(
        [], {}, t_s=t, speed_mps=v, start_m=start_m, end_m=end, train_level=level,
        train_target_mps=target, crossed=True,
    )  # fmt: skip


def test_lost_time_in_closed_form():
    lt = LostTime(distance_m=10_000.0, accel_mps2=0.3, restart_s=300.0)
    b = default_braking()
    v0 = 300 / 3.6
    lost, stood = lost_time_s(_result([v0] * 81), v0, b, lt)
    assert lost == pytest.approx(0.0, abs=1e-9) and not stood
    # a stand at the end of the run: restart, then back to line speed at 0.3 m/s^2
    speeds = np.maximum(v0 - 1.0 * np.arange(101) * 0.1 * 10, 0.0)
    r = _result(speeds)
    lost, stood = lost_time_s(r, v0, b, lt)
    covered = r.end_m - r.start_m
    expect = r.t_s[-1] + 300.0 + v0 / 0.3 + (10_000 - covered - v0**2 / 0.6) / v0 - 10_000 / v0
    assert stood and lost == pytest.approx(expect, rel=1e-12)
    # still braking to a STOP when the run ends: the stand comes after it
    r = _result([v0] * 11, level=AdvisoryLevel.STOP, target=0.0)
    lost, stood = lost_time_s(r, v0, b, lt)
    brake = v0 / b.emergency_mps2
    expect = (
        1.0 + brake + 300.0 + v0 / 0.3
        + (10_000 - v0 * 1.0 - v0**2 / (2 * b.emergency_mps2) - v0**2 / 0.6) / v0
        - 10_000 / v0
    )  # fmt: skip
    assert stood and lost == pytest.approx(expect, rel=1e-12)
    # a REDUCE_SPEED to 200 km/h still braking: service rate down, then back up
    r = _result([v0] * 11, level=AdvisoryLevel.REDUCE_SPEED, target=200 / 3.6)
    lost, stood = lost_time_s(r, v0, b, lt)
    dv = v0 - 200 / 3.6
    d_brake = (v0**2 - (200 / 3.6) ** 2) / (2 * b.service_mps2)
    d_acc = (v0**2 - (200 / 3.6) ** 2) / 0.6
    expect = 1.0 + dv / b.service_mps2 + dv / 0.3 + (10_000 - v0 - d_brake - d_acc) / v0
    assert not stood and lost == pytest.approx(expect - 10_000 / v0, rel=1e-12)


def test_comfort_is_reported_never_unsafe_and_nan_is_not_safe():
    limits = load_limit_set()
    lt = LostTime(10_000.0, 0.3, 300.0)
    r = _result([80.0] * 5)
    r.peak_ratios = {ix.name: 0.5 for ix in limits.indices}
    r.peak_ratios["carbody_accel_lateral"] = 3.0
    o = outcome("x", r, limits, 80.0, default_braking(), lt)
    assert o.safe and o.comfort_ratio == 3.0 and o.worst_ratio == 0.5
    r.peak_ratios["wheel_unloading"] = math.nan
    assert not outcome("x", r, limits, 80.0, default_braking(), lt).safe
    r.peak_ratios["wheel_unloading"] = 1.01
    o = outcome("x", r, limits, 80.0, default_braking(), lt)
    assert not o.safe and o.worst_index == "wheel_unloading"


def _row(w, none_safe, thr, model, best):
    def p(safe, stopped, lost=0.0):
        return {"safe": safe, "stopped": stopped, "lost_time_s": lost}

    return {
        "scenario": {"motion": "m", "pga_g": 0.1, "speed_kmh": 300.0, "warning_s": w},
        "policies": {"none": p(none_safe, False), "threshold": p(*thr), "model": p(*model),
                     "best": p(*best)},
    }  # fmt: skip


def test_the_table_counts_as_defined():
    rows = [
        # line speed safe: the threshold's stop is unneeded, the model proceeds
        _row(0.0, True, (True, True, 480.0), (True, False, 0.0), (True, False, 0.0)),
        # unsafe at line speed, a slower speed safe: the threshold stops too late
        _row(10.0, False, (False, True, 480.0), (True, False, 20.0), (True, False, 15.0)),
        # nothing possible is safe: unsafe, but not avoidably
        _row(0.0, False, (False, True, 480.0), (False, True, 480.0), (False, False, 5.0)),
    ]
    s = summarize(rows)
    t, m, b = (s["overall"][k] for k in ("threshold", "model", "best"))
    assert (t["unsafe"], t["avoidably_unsafe"], t["unnecessary_stops"], t["stops"]) == (2, 1, 1, 3)
    assert (m["unsafe"], m["avoidably_unsafe"], m["unnecessary_stops"]) == (1, 0, 0)
    assert m["lost_time_s_mean"] == pytest.approx(500 / 3) and m["lost_time_s_worst"] == 480.0
    assert b["lost_time_s_mean"] == pytest.approx(20 / 3)
    assert s["by_warning_s"]["10"]["threshold"]["avoidably_unsafe"] == 1
    g = s["goals"]
    assert g["model_never_avoidably_unsafe"]["met"]
    assert g["model_unnecessary_stops_at_most_a_fifth_of_the_thresholds"]["met"]
    assert not g["model_lost_time_within_25_percent_of_best"]["met"]
    assert g["model_safe_where_threshold_unsafe_and_best_safe"] == {
        "met": True,
        "scenarios": 1,
        "model_unsafe": [],
    }
    text = format_table(s)
    assert "warning time 10 s" in text and "MISSED model lost time within 25 percent" in text


def test_the_models_reliability_during_an_alert_is_counted_per_warning_time():
    rows = [
        _row(0.0, True, (True, True, 480.0), (True, False, 0.0), (True, False, 0.0))
        for _ in range(3)
    ]
    known = ((0.5, 1.0), (0.1, 3.0), (None, None))  # the last: no alert reached
    for row, (share, after) in zip(rows, known, strict=True):
        row["policies"]["model"].update(
            reliability_known_share=share, reliability_known_after_s=after
        )
    spoken = summarize(rows)["model_reliability"]["0"]
    assert spoken == {
        "scenarios": 3,
        "with_an_alert": 2,
        "known_share_mean": pytest.approx(0.3),
        "known_within_2_s": 1,
    }
    assert "30 % of the responses during an alert" in format_table(summarize(rows))


def test_a_cell_puts_its_warning_station_up_the_line():
    from tstbi_ros.evaluate.policies import alert_times, quiet_after_s, scenario_doc
    from tstbi_ros.groundmotion.scenario import build_scenario
    from tstbi_ros.model.crossing import crossing_setup

    m = load_matrix(quick=True)
    for key in m.scenarios():
        if key.motion == "site_II" and key.pga_g == 0.2:
            sc = build_scenario(scenario_doc(m, key), source=key.label)
            ids = [st.station_id for st in sc.stations]
            peaks = sc.input_peaks()
            # the lateral peak where the motion arrives first; the others are the same motion
            # delayed (by fractions of a sample: interpolated)
            assert peaks[ids[0]]["y"] == pytest.approx(0.2 * 9.80665, rel=1e-9)
            assert all(p["y"] == pytest.approx(0.2 * 9.80665, rel=2e-3) for p in peaks.values())
            first_any, first_accel = alert_times(sc, 0.40)
            quiet = quiet_after_s(sc, 0.1)
            start = crossing_setup(sc, key.speed_kmh).start_m
            if key.warning_s == 5.0:
                assert ids[0] == "EW15" and sc.stations[0].chainage_m == -15_000.0
                assert start == pytest.approx(-5.0 - 300 / 3.6 * 5.0)
                # the up-line station alerts within the first seconds of its motion, ~5 s
                # before the motion reaches the bridge
                assert first_any < 3.0 and first_any <= first_accel < 5.0
            else:
                assert ids == ["GM00", "GM08", "GM15"] and start == -5.0
            assert 10.0 < quiet <= sc.n_samples / sc.sample_rate_hz


def test_the_command_refuses_a_bad_matrix_before_it_runs(tmp_path):
    from conftest import tstbi

    f = tmp_path / "m.toml"
    f.write_text("[grid]\nspeeds = [300]\n")
    r = tstbi("evaluate", "policy", "--matrix", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 3 and f"{f} [grid]: unknown key 'speeds'" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()
    r = tstbi("evaluate", "policy", "--workers", "0", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--workers must be >= 1" in r.stderr


def test_a_reduce_speeds_target_is_reached_where_the_train_control_reaches_it():
    from tstbi_ros.control.braking import TrainControl
    from tstbi_ros.evaluate.policies import reaches_before

    b = default_braking()
    v0, start, t_order = 300 / 3.6, -838.0, 1.4
    for target_kmh in (260.0, 220.0, 100.0):
        train = TrainControl(b, start, v0)
        train.advise(0.0, AdvisoryLevel.PROCEED, math.nan)
        t = 0.0
        while train.v > target_kmh / 3.6 + 1e-9:
            t += 0.01
            if abs(t - t_order) < 0.005:
                train.advise(t_order, AdvisoryLevel.REDUCE_SPEED, target_kmh / 3.6)
            train.advance(t)
        x_at_target = train.x
        assert reaches_before(x_at_target + 2.0, start, v0, t_order, target_kmh / 3.6, b)
        assert not reaches_before(x_at_target - 2.0, start, v0, t_order, target_kmh / 3.6, b)
