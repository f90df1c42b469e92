"""The evaluated wheel-force channels (model/measurement.py): the low-pass against scipy, the
2 m means over distance against closed forms, the Q/P floor and climbing rule, and peaks that
do not depend on when a run's responses are sampled."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from tstbi_ros.groundmotion.scenario_file import write_scenario
from tstbi_ros.model.measurement import (
    MeasurementConfig,
    load_measurement,
    measure_step,
    new_state,
    reset_peaks,
)
from tstbi_ros.model.train import build_consist
from tstbi_ros.simulate import run_scenario

DT = 2e-4
P_ST = 7.0e4


def _run(p, q, dx, flags=None, cfg=None):
    """Feed (T, n_w) forces; returns the values and the extremes after every step."""
    cfg = cfg or MeasurementConfig()
    n_w = p.shape[1]
    st = new_state(cfg, DT, np.full(n_w, P_ST), p[0], q[0])
    values, peaks = [], []
    flags = np.zeros(p.shape, np.uint8) if flags is None else flags
    for k in range(p.shape[0]):
        measure_step(p[k], q[k], flags[k], float(dx[k]), st)
        values.append(st.value.copy())
        peaks.append(st.peak.copy())
        reset_peaks(st)
    return np.array(values), np.array(peaks), st


def test_packaged_processing_is_en14363s():
    cfg = load_measurement()
    assert (cfg.lowpass_hz, cfg.order, cfg.window_m, cfg.wheel_load_floor) == (20.0, 4, 2.0, 0.05)


def test_lowpass_is_scipys_butterworth_started_at_rest():
    rng = np.random.default_rng(1)
    n = 3000
    p = P_ST + 5e3 * rng.standard_normal((n, 2))
    q = 2e3 * rng.standard_normal((n, 2))
    cfg = MeasurementConfig()
    st = new_state(cfg, DT, np.full(2, P_ST), p[0], q[0])
    lp = []
    for k in range(n):
        measure_step(p[k], q[k], np.zeros(2, np.uint8), 0.016, st)
        lp.append(st.lp.copy())
    sos = signal.butter(4, 20.0, "lowpass", fs=1 / DT, output="sos")
    zi = signal.sosfilt_zi(sos)[:, :, None] * np.concatenate([p[0], q[0]])[None, None, :]
    want, _ = signal.sosfilt(sos, np.hstack([p, q]), axis=0, zi=zi)
    assert np.allclose(np.array(lp), want, rtol=1e-12, atol=1e-6)


def test_sliding_mean_over_distance_is_the_window_mean():
    """A lateral force slow enough to pass the 20 Hz filter, sin(k x) along the track at
    300 km/h: its 2 m mean is sin(k x) sinc(k W / 2) shifted back by W / 2 (closed form)."""
    v = 300 / 3.6
    n = 20000
    x = v * DT * np.arange(1, n + 1)
    k = 2 * math.pi / 40.0  # 40 m wavelength: 2.1 Hz at 300 km/h
    q = np.repeat((1e4 * np.sin(k * x))[:, None], 2, axis=1)
    p = np.full((n, 2), P_ST)
    values, _, _ = _run(p, q, np.full(n, v * DT))
    gain = _response(k * v / (2 * math.pi))  # the low-pass at 2.1 Hz (gain, phase)
    w = 2.0
    want = (
        1e4
        / P_ST
        * abs(gain)
        * np.sin(k * (x - w / 2) + np.angle(gain))
        * math.sin(k * w / 2)
        / (k * w / 2)
    )
    assert np.abs(values[5000:, 0] - want[5000:]).max() < 2e-3 * 1e4 / P_ST
    # H_2m is the sum of the wheelset's two wheels
    h_want = 2 * P_ST * want
    assert np.abs(values[5000:, 2] - h_want[5000:]).max() < 2e-3 * 2e4


def _response(f_hz: float) -> complex:
    sos = signal.butter(4, 20.0, "lowpass", fs=1 / DT, output="sos")
    _, h = signal.sosfreqz(sos, worN=[f_hz], fs=1 / DT)
    return complex(h[0])


def test_a_standing_train_averages_over_time():
    n = 10000
    q = np.zeros((n, 2))
    q[-2000:] = 7e3  # the last 0.4 s
    values, _, _ = _run(np.full((n, 2), P_ST), q, np.zeros(n))
    # the window holds max_window_s = 1 s of steps: the time mean of the low-passed Q / P
    sos = signal.butter(4, 20.0, "lowpass", fs=1 / DT, output="sos")
    q_lp = signal.sosfilt(sos, q[:, 0])
    assert values[-1, 0] == pytest.approx(q_lp[-5000:].mean() / P_ST, rel=1e-3)


def test_unloaded_wheel_under_flange_force_has_a_large_qp_and_climbs():
    """Q/P uses max(P, 5 % P_st): a wheel off the tread with 20.4 kN of flange force reads
    20.4 / 3.5 = 5.8, not 0; and it is flagged climbing once its low-passed load is under the
    floor, 33 ms on (the 4th-order 20 Hz filter's step response)."""
    n = 3000
    p = np.full((n, 2), P_ST)
    q = np.zeros((n, 2))
    flags = np.zeros((n, 2), np.uint8)
    p[1000:, 0] = 0.0
    q[1000:, 0] = 20.4e3
    flags[1000:, 0] = 3
    values, peaks, _ = _run(p, q, np.full(n, 0.016), flags)
    assert values[-1, 0] == pytest.approx(20.4e3 / (0.05 * P_ST), rel=1e-3)
    assert values[-1, 1] == pytest.approx(0.0, abs=1e-9)
    st = new_state(MeasurementConfig(), DT, np.full(2, P_ST), p[0], q[0])
    first = None
    for k in range(n):
        measure_step(p[k], q[k], flags[k], 0.016, st)
        if first is None and st.climbing[0]:
            first = k
    assert st.climbing.tolist() == [1, 0]
    sos = signal.butter(4, 20.0, "lowpass", fs=1 / DT, output="sos")
    p_lp = signal.sosfilt(sos, p[:, 0] - P_ST) + P_ST  # at rest on P_ST
    assert first == int(np.argmax(p_lp < 0.05 * P_ST))
    assert (first - 1000) * DT == pytest.approx(0.033, abs=1e-3)
    # the unloading channel is one-sided, its extreme the largest value
    assert peaks[-1, 3] == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("dt", [2e-4, 1e-3])
def test_climbing_needs_the_unloaded_flange_contact_to_last(dt):
    """At 0.2 and 1 ms: flange contact with the wheel loaded is not climbing; a wheel bouncing
    off the tread (no load with its flange in contact for 5 ms of every 20 ms) lands again each
    time and does not climb; one unloaded under flange force for 10 ms does not, for 50 ms
    does; the same at both steps."""
    cfg = MeasurementConfig()

    def flagged(unloaded, flag=1, load=0.0):
        st = new_state(cfg, dt, np.full(2, P_ST), np.full(2, P_ST), np.zeros(2))
        for off in unloaded:
            p = np.array([load if off else P_ST, P_ST])
            measure_step(p, np.array([1e4, 0.0]), np.array([flag, 0], np.uint8), 0.02, st)
        return bool(st.climbing[0])

    def steps(seconds):
        return round(seconds / dt)

    bounce = ([True] * steps(0.005) + [False] * steps(0.015)) * 20
    assert not flagged(bounce)
    assert not flagged([True] * steps(0.01))
    assert flagged([True] * steps(0.05))
    assert flagged([True] * steps(0.05), flag=3)
    # a step down to 20 % stays over the floor though the Butterworth overshoots (11 %)
    assert not flagged([True] * steps(0.2), load=0.2 * P_ST)
    assert not flagged([True] * steps(0.2), flag=0)  # tread contact only: no flange force


def _crossing(every: int, record="lomaprieta1989", pga=0.2, speed=350.0, tmp=None, dt_s=2e-4):
    sc = write_scenario(tmp, "@" + record, None)
    return run_scenario(
        {
            "train": {"cars": ["motor", "trailer"], "speed_kmh": speed},
            "ground_motion": {"kind": "uniform", "scenario": str(sc), "pga_g": pga},
            "simulation": {"output_every": every, "dt_s": dt_s},
        }
    )


@pytest.fixture(scope="module")
def loma_prieta(tmp_path_factory):
    """Loma Prieta 0.2 g lateral at 350 km/h, two cars: wheels lift off under flange force."""
    return _crossing(25, tmp=tmp_path_factory.mktemp("lp"))


def test_evaluated_peaks_do_not_depend_on_the_sampling(loma_prieta, tmp_path):
    """The same run sampled every 10, 25 and 37 steps (2, 5, 7.4 ms): the evaluated peaks of
    the summary agree within 1 % (each response carries its channels' extremes since the last);
    the peaks of the sampled raw forces do not."""
    runs = [loma_prieta, _crossing(10, tmp=tmp_path), _crossing(37, tmp=tmp_path)]
    for name in ("derailment_factor", "wheel_unloading", "wheelset_lateral_force_n"):
        got = [r.summary["evaluated"][name] for r in runs]
        assert max(got) <= 1.01 * min(got), (name, got)


def test_a_lift_off_under_flange_force_reads_a_large_qp_the_same_at_either_step(
    loma_prieta, tmp_path
):
    """The review's case (Loma Prieta, 350 km/h, two cars), where Q/P read 0 for wheels under
    5 % of their static load with the flange against the rail: such lift-offs happen at the
    sampled steps, the raw Q/P there is Q / (5 % P_st), never 0, and the evaluated channels
    count them through the floored low-passed load. They are brief bounces (the low-passed load
    stays over half the static load), so no wheel is flagged climbing - at 0.2 ms as at 1 ms,
    whose evaluated peaks agree within 0.5 % (the raw dips themselves are resolved only by the
    finer step)."""
    h = loma_prieta.histories
    p_st = build_consist(["motor", "trailer"]).static_wheel_loads()
    p_n, q_n = np.asarray(h["p_n"]), np.asarray(h["q_n"])
    lift_off = (p_n < 0.05 * p_st) & np.isin(np.asarray(h["contact"]), [1, 3])
    assert lift_off.any(), "the case should have a wheel off its load under flange force"
    raw_qp = np.abs(q_n[lift_off]) / (0.05 * np.broadcast_to(p_st, p_n.shape)[lift_off])
    assert raw_qp.max() > 1.0
    assert loma_prieta.summary["peaks"]["derailment_factor"] > 0.8
    coarse = _crossing(5, tmp=tmp_path, dt_s=1e-3)
    for run in (loma_prieta, coarse):
        assert not np.asarray(run.histories["evaluated_climbing"]).any()
        assert run.summary["evaluated"]["wheel_unloading"] < 0.5
    for name in ("derailment_factor", "wheel_unloading", "wheelset_lateral_force_n"):
        fine, rough = (r.summary["evaluated"][name] for r in (loma_prieta, coarse))
        assert rough == pytest.approx(fine, rel=5e-3), name
