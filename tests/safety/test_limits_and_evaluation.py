"""Limit sets (values and validation) and the evaluation rules."""

import math

import numpy as np
import pytest

from tstbi_ros.criteria.errors import SafetyConfigError
from tstbi_ros.criteria.limits import IndexLimit, load_limit_set
from tstbi_ros.safety.evaluation import Evaluator, IrregularSamplingError, evaluate_history


def test_default_limits_are_the_seeds():
    ls = load_limit_set()
    assert ls.index("derailment_factor").limit == 0.8
    assert ls.index("wheel_unloading").limit == 0.6
    assert load_limit_set("zeng2015").index("wheel_unloading").limit == 0.65
    h = ls.index("wheelset_lateral_force")
    got = h.limits_for(np.array([160e3, 146e3]))  # Zeng et al. 2015 Table 6: 53.83 and 49.87 kN
    assert got == pytest.approx([53.833e3, 49.867e3], abs=5.0)
    assert ls.index("carbody_accel_lateral").comfort_only
    assert ls.index("carbody_accel_vertical").limit == 1.30


def test_unknown_limit_set_and_bad_values_are_named(tmp_path):
    from importlib import resources

    with pytest.raises(SafetyConfigError, match=r"unknown limit set 'nope'.*default"):
        load_limit_set("nope")
    text = (resources.files("tstbi_ros") / "data/safety/limits.toml").read_text()
    f = tmp_path / "limits.toml"
    f.write_text(text.replace("limit = 0.8                # Zhang et al. 2010", "limit = -0.8 #"))
    with pytest.raises(
        SafetyConfigError, match=r"limits.toml \[default\].derailment_factor: limit = -0.8"
    ):
        load_limit_set("default", f)
    f.write_text(text.replace('unit = "N"', 'unit = "kN"', 1))
    with pytest.raises(SafetyConfigError, match="unit = 'kN'; wheelset_lateral_force is in 'N'"):
        load_limit_set("default", f)
    f.write_text(text.replace('rule = "filtered_sliding_mean"', 'rule = "rms"', 1))
    with pytest.raises(SafetyConfigError, match="rule = 'rms'; expected one of"):
        load_limit_set("default", f)
    f.write_text(text.replace('rule = "filtered"', 'rule = "filtered_sliding_mean"', 1))
    with pytest.raises(SafetyConfigError, match="exists for derailment_factor, wheelset_lat"):
        load_limit_set("default", f)
    f.write_text("[x.derailment_factor]\nlimit = 0.8\nunit = '1'\n")
    with pytest.raises(SafetyConfigError, match=r"\[x\]: missing index 'wheel_unloading'"):
        load_limit_set("x", f)


def _rule(kind, **kw):
    return IndexLimit("derailment_factor", "1", kind, limit=0.8, **kw)


def test_sliding_mean_is_over_distance_travelled():
    ev = Evaluator(_rule("sliding_mean", window_m=2.0), 1)
    # 0.5 m between samples: the window holds the newest sample and those < 2 m behind it
    xs = np.arange(10) * 0.5
    vals = np.array([0, 0, 0, 0, 4.0, 0, 0, 0, 0, 0])
    out = [
        float(ev.update(0.01 * i, x, [v])[0])
        for i, (x, v) in enumerate(zip(xs, vals, strict=True))
    ]
    assert out[4] == pytest.approx(1.0)  # 4 samples in (x - 2, x]: 0, 0, 0, 4
    assert out[7] == pytest.approx(1.0) and out[8] == 0.0
    # a standing train: the window is capped in time (1 s), not grown for ever
    ev = Evaluator(_rule("sliding_mean", window_m=2.0), 1, max_window_s=0.1)
    out = [float(ev.update(0.01 * i, 0.0, [float(i == 0)])[0]) for i in range(30)]
    assert out[5] > 0 and out[15] == 0.0


def test_single_sample_spike_is_attenuated_but_a_sustained_exceedance_is_not():
    t = np.arange(400) * 0.005
    x = 83.0 * t
    spike = np.zeros((t.size, 1))
    spike[200] = 2.0
    sustained = np.where((t > 0.8) & (t < 1.0), 1.0, 0.0)[:, None]
    rule = _rule("sliding_mean", window_m=2.0)
    assert evaluate_history(rule, t, x, spike).max() < 0.5
    assert evaluate_history(rule, t, x, sustained).max() == pytest.approx(1.0)


def test_lowpass_passes_slow_and_removes_fast():
    fs = 200.0
    t = np.arange(2000) / fs
    rule = IndexLimit("carbody_accel_lateral", "m/s^2", "lowpass", limit=1.0, cutoff_hz=10.0)
    slow = np.sin(2 * np.pi * 1.0 * t)[:, None]
    fast = np.sin(2 * np.pi * 60.0 * t)[:, None]
    assert np.abs(evaluate_history(rule, t, t, slow)[400:]).max() == pytest.approx(1.0, abs=0.02)
    assert np.abs(evaluate_history(rule, t, t, fast)[400:]).max() < 0.05
    ev = Evaluator(rule, 1)
    ev.update(0.0, 0.0, [0.0])
    ev.update(0.005, 0.0, [0.0])
    with pytest.raises(IrregularSamplingError, match=r"designed for 5\.000 ms"):
        ev.update(0.02, 0.0, [0.0])


def test_peak_rule_is_the_identity():
    ev = Evaluator(_rule("peak"), 3)
    assert list(ev.update(0.0, 0.0, [1.0, math.pi, -2.0])) == [1.0, math.pi, -2.0]


def test_every_limit_and_policy_file_error_is_a_safety_config_error(tmp_path):
    """An unknown key, a missing table or a bad number in a limits or policy file raises the
    safety core's own error (the safety node says it in every advisory and stays up, safe)."""
    from tstbi_ros.safety.policy import load_policy

    limits = tmp_path / "limits.toml"
    limits.write_text('[default]\ndescription = "x"\ncolour = "red"\n')
    with pytest.raises(SafetyConfigError, match="unknown key 'colour'"):
        load_limit_set("default", limits)
    policy = tmp_path / "policy.toml"
    policy.write_text("[indices]\nhold_s = 3.0\nwobble = 1\n")
    with pytest.raises(SafetyConfigError, match="unknown key 'wobble'"):
        load_policy(policy)
