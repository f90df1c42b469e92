"""The reliability's forecast during an alert: the variance's growth with the ground motion
(safety/growth.py), the ground motion at the bridge it is driven by (safety/ground.py), and
the monitor that drives it (safety/indices.py)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.growth import (
    ENVELOPE_TAU_S,
    MAX_EXTRAPOLATION,
    Growth,
    SlowestMode,
    energy_ahead,
    growth_step,
    warm_up,
)
from tstbi_ros.safety.reliability import FirstPassage


def test_the_slowest_modes_memory_and_bandwidth_are_an_oscillators():
    mode = SlowestMode(1.0, 0.05)
    assert mode.memory_s == pytest.approx(1.0 / (4 * math.pi * 0.05))  # 1 / (2 zeta omega)
    assert mode.bandwidth_hz == pytest.approx(2 * math.pi * 0.05)


def test_the_energy_follows_a_step_of_the_drive_through_both_memories():
    """A unit step of the squared drive through the envelope (tau_e) and the energy memory
    (T_m, the mode's where the spectrum says nothing): E(t) = 1 - (T e^(-t/T) - tau_e
    e^(-t/tau_e)) / (T - tau_e), the cascade of two first-order lags."""
    mode = SlowestMode(0.5, 0.1)  # T_m = 1.59 s
    dt, seconds, m = 0.001, 6.0, 61
    drive = np.ones((1, round(seconds / dt)))
    out = np.empty((1, m))
    no_power = np.zeros((1, 3))
    energy_ahead(
        np.zeros(1),
        np.zeros(1),
        no_power,
        np.ones(3),
        np.ones(3),
        drive,
        dt,
        dt / ENVELOPE_TAU_S,
        mode.memory_s,
        m,
        out,
    )
    t = np.linspace(0.0, seconds, m)
    big, tau = mode.memory_s, ENVELOPE_TAU_S
    exact = 1 - (big * np.exp(-t / big) - tau * np.exp(-t / tau)) / (big - tau)
    assert out[0] == pytest.approx(exact, abs=2e-3)


def _growth(baseline, energy, variance):
    g = Growth(1, pooled=False)
    g.dt = 0.01
    g.baseline = np.array([baseline])
    g.energy = np.array([energy])
    g.env = np.array([energy])
    g.energy_avg = np.array([[energy, energy]])
    return g, np.array([[variance, variance]])


def test_the_variance_ahead_is_the_baseline_plus_the_sensitivity_times_the_energy():
    """Estimates of many degrees of freedom: kappa = (v - sigma0^2) / E, and ahead
    sigma^2 = sigma0^2 + kappa E(t + s), E following the forecast drive."""
    g, variances = _growth(0.25, 1.0, 1.25)  # kappa = 1
    ahead = np.full(5000, 4.0)  # the drive rises fourfold and stays
    path, why = g.variance_ahead(
        variances,
        np.array([1e6, 1e6]),
        np.array([1e3]),
        np.array([0.0]),
        ahead,
        0.01,
        np.zeros((1, 3)),
        np.ones(3),
        np.ones(3),
        41,
    )
    assert why == ""
    assert path[0, 0] == pytest.approx(1.25, rel=1e-3)  # now
    assert path[0, -1] == pytest.approx(0.25 + 4.0, rel=2e-2)  # 50 s later: steady
    assert np.all(np.diff(path[0]) >= -1e-12)  # rising with the drive


def test_the_kernels_compiled_at_warm_up_serve_every_drive():
    """A drive per channel and a drive ahead per channel reach the kernels as the writable
    arrays warm_up compiled for: no new compilation inside a response's evaluation."""
    warm_up()
    before = (len(growth_step.signatures), len(energy_ahead.signatures))
    g = Growth(2, pooled=False)
    bank = np.zeros((2, 3)), np.ones(3), np.ones(3)
    for drive in (1.0, np.array([1.0, 2.0])):
        g.step(drive, np.zeros(2), 0.005, np.array([0.01, 0.1]), *bank)
    g.variance_ahead(
        np.ones((2, 2)), np.full(2, 1e6), np.full(2, 1e3), np.zeros(2), np.ones((2, 50)),
        0.01, *bank, 5,
    )  # fmt: skip
    assert (len(growth_step.signatures), len(energy_ahead.signatures)) == before


def test_few_degrees_of_freedom_raise_the_sensitivity():
    g, variances = _growth(0.25, 1.0, 1.25)
    args = (np.array([0.0]), np.full(100, 1.0), 0.01, np.zeros((1, 3)), np.ones(3), np.ones(3))
    many, _ = g.variance_ahead(variances, np.array([1e6, 1e6]), np.array([1e3]), *args, 41)
    few, _ = g.variance_ahead(variances, np.array([1.0, 0.5]), np.array([2.0]), *args, 41)
    assert few[0, -1] > 2 * many[0, -1]


def test_a_drive_far_beyond_what_the_response_has_answered_is_unknown():
    g, variances = _growth(0.25, 0.01, 0.26)
    path, why = g.variance_ahead(
        variances,
        np.array([1e6, 1e6]),
        np.array([1e3]),
        np.array([0.0]),
        np.full(500, 2 * MAX_EXTRAPOLATION * 0.01),
        0.01,
        np.zeros((1, 3)),
        np.ones(3),
        np.ones(3),
        41,
    )
    assert np.isnan(path).all() and "exceeds what the responses have answered" in why
    g.energy_avg[:] = 0.0
    _, why = g.variance_ahead(
        variances,
        np.array([1e6, 1e6]),
        np.array([1e3]),
        np.array([0.0]),
        np.ones(5),
        0.01,
        np.zeros((1, 3)),
        np.ones(3),
        np.ones(3),
        41,
    )
    assert why == "no response has felt the ground motion at the bridge yet"


def test_a_pooled_sensitivity_is_the_largest_of_the_channels_that_felt_the_drive():
    g = Growth(3, pooled=True)
    g.dt = 0.01
    g.energy_avg = np.array([[1.0, 1.0], [1.0, 1.0], [0.0, 0.0]])  # the third: off the bridge
    variances = np.array([[1.5, 1.5], [3.0, 3.0], [0.2, 0.2]])
    kappa = g.sensitivity(variances, np.array([1e6, 1e6]), np.full(3, 1e3))
    assert kappa == pytest.approx([3.0, 3.0, 3.0], rel=1e-3)


def test_a_driven_estimator_says_why_it_cannot_forecast_yet():
    fp = FirstPassage(1, driven=True)
    rel, _ = fp.forecast_reliability(np.ones(1), -np.ones(1), 5.0, np.ones(10))
    assert math.isnan(rel) and fp.forecast_problem == "too little data yet"
    with pytest.raises(RuntimeError, match="driven"):
        FirstPassage(1).forecast_reliability(np.ones(1), None, 5.0, np.ones(10))


def _records(fs=100.0):
    rec = StationRecords([("UP", -9000.0), ("B", 0.0)], fs, wave_delays_s=(0.0, 3.0))
    n = int(10 * fs)
    rng = np.random.default_rng(4)
    motion = rng.standard_normal((n, 3))
    for sid, delay in (("UP", 0.0), ("B", 3.0)):
        shifted = np.zeros((n, 3))
        k = int(delay * fs)
        shifted[k:] = motion[: n - k]
        for first in range(0, n, 10):
            blk = shifted[first : first + 10]
            rec.add(sid, first, blk[:, 0], blk[:, 1], blk[:, 2])
    return rec, motion


def test_the_drive_at_the_bridge_is_the_squared_lateral_and_vertical_acceleration():
    rec, motion = _records()
    support = np.array([0.0, 32.0])
    k = 700  # B's sample 700 is UP's 400
    assert rec.drive_at(k / 100.0, support) == pytest.approx(
        motion[400, 1] ** 2 + motion[400, 2] ** 2
    )


def test_the_drive_ahead_is_recorded_up_the_line_or_unknown():
    """B has recorded up to 9.99 s; UP's record, 3 s ahead by the wave passage, covers B's
    motion to 12.99 s: 2 s ahead of 10 s are recorded, 4 s are not."""
    rec, motion = _records()
    support = np.array([0.0])
    ahead, reach = rec.drive_ahead(9.99, 2.0, support, 0.05)
    assert reach == pytest.approx(2.0)  # all of the 2 s asked for
    shifted = motion[700:900, 1] ** 2 + motion[700:900, 2] ** 2  # B's 10.00-11.99 s
    assert ahead.size == 40
    assert ahead == pytest.approx(shifted.reshape(40, 5).mean(axis=1))
    none, reach = rec.drive_ahead(9.99, 4.0, support, 0.05)
    assert none is None and reach == pytest.approx(3.0, abs=0.02)


def test_the_monitor_drives_a_channel_only_while_it_is_on_the_bridge():
    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.safety.indices import SafetyMonitor

    offsets = np.array([0.0, -2.5, -17.5, -20.0])  # one car, four wheelsets
    m = SafetyMonitor(
        load_limit_set(), 100.0, 20.0, axle_offsets_m=offsets, mode=SlowestMode(3.0, 0.03)
    )
    m._offsets = {
        "wheel_unloading": m._channel_offsets("wheel_unloading", 8, 1),
        "carbody_accel_lateral": m._channel_offsets("carbody_accel_lateral", 1, 1),
    }
    assert m._offsets["carbody_accel_lateral"] == pytest.approx([-10.0])
    on = m._on_bridge("wheel_unloading", [10.0])[0]
    assert on.tolist() == [1, 1, 1, 1, 0, 0, 0, 0]  # the front two wheelsets are on
    assert m._on_bridge("carbody_accel_lateral", [5.0, 15.0]).tolist() == [[0.0], [1.0]]


def test_the_bridges_slowest_driven_mode():
    from tstbi_ros.safety.indices import slowest_seismic_mode

    modal = SimpleNamespace(
        omega=2 * np.pi * np.array([0.5, 3.0, 4.0]),
        participation=np.array([[1e-6, 0.0], [1.0, 0.5], [0.8, 0.1]]),
        zeta=0.03,
    )
    mode = slowest_seismic_mode(modal)  # the 0.5 Hz mode is not driven by the supports
    assert (mode.frequency_hz, mode.damping_ratio) == pytest.approx((3.0, 0.03))
