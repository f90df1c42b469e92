"""First-passage reliability from running estimates (Vanmarcke; Zeng et al. 2015 eq. 35)."""

import math

import numpy as np
import pytest

from tstbi_ros.safety.reliability import FirstPassage


def _narrowband(sigma, f_hz, seconds, fs=200.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fs)) / fs
    # a sum of close frequencies: Gaussian, narrow band around f_hz
    freqs = f_hz * (1 + 0.05 * rng.standard_normal(40))
    ph = rng.uniform(0, 2 * np.pi, 40)
    x = np.sum(np.sin(2 * np.pi * freqs[:, None] * t + ph[:, None]), axis=0)
    return t, sigma * x / np.sqrt(20.0)


def test_estimates_of_a_stationary_process():
    t, x = _narrowband(0.1, 5.0, 60.0)
    fp = FirstPassage(1, tau_s=20.0)
    for ti, xi in zip(t, x, strict=True):
        fp.update(ti, np.array([xi]))
    assert fp.std[0] == pytest.approx(0.1, rel=0.15)
    nu0, q, _ = fp.spectral()
    assert nu0[0] == pytest.approx(5.0, rel=0.05)  # mean up-crossings of a 5 Hz process
    # Vanmarcke's q of this process (5 % frequency spread) is ~0.05; the bank's leakage
    # keeps the estimate at ~0.13, the conservative side (the Cartwright-Longuet-Higgins
    # epsilon from the rates of maxima read 0.74 for a narrow-band process)
    assert 0.05 < q[0] < 0.2


def test_bandwidth_of_an_sdof_response_is_vanmarckes_q():
    """White noise through a 2 Hz oscillator of damping 0.05: q = sqrt(1 - l1^2 / (l0 l2))
    of its spectrum (Welch) against the running estimate."""
    from scipy import signal

    from tstbi_ros.safety.calibration import Case, sample_paths

    x = sample_paths(Case("narrow", False, True, 3.0), 1, 600.0, np.random.default_rng(2))[:, 0]
    f, s = signal.welch(x, 100.0, nperseg=8192)
    w = 2 * np.pi * f
    l0, l1, l2 = (np.trapezoid(w**k * s, f) for k in range(3))
    q_true = math.sqrt(1 - l1 * l1 / (l0 * l2))
    fp = FirstPassage(1, tau_s=1e6)
    for k, v in enumerate(x):
        fp.update(k / 100.0, np.array([v]))
    _, q, _ = fp.spectral()
    assert 0.2 < q_true < 0.35
    assert q_true <= q[0] < q_true + 0.08


def test_reliability_against_counted_first_passages():
    """Vanmarcke's first-passage reliability vs the fraction of 5 s segments of a long
    Gaussian sample that never cross the barrier (Poisson crossings, clumped in a narrow-band
    process, would be too pessimistic): the point estimate (no confidence bound) within 0.1
    of the count; with the bound below it, above Poisson."""
    t, x = _narrowband(1.0, 3.0, 3000.0, seed=3)
    fp = FirstPassage(1, tau_s=1e6)  # the whole record
    fp_point = FirstPassage(1, tau_s=1e6, bounded=False)
    for ti, xi in zip(t, x, strict=True):
        fp.update(ti, np.array([xi]))
        fp_point.update(ti, np.array([xi]))
    b, seg = 2.5, 5.0
    n = int(seg * 200)
    segments = x[: x.size // n * n].reshape(-1, n)
    survived = float(np.mean(segments.max(axis=1) < b))
    crossings = np.sum((x[:-1] < b) & (x[1:] >= b)) / t[-1]
    bounded, _ = fp.reliability(np.array([b]), None, seg)
    point, _ = fp_point.reliability(np.array([b]), None, seg)
    assert math.exp(-crossings * seg) < bounded < point
    assert point == pytest.approx(survived, abs=0.1) and bounded < survived


def test_reliability_is_unknown_first_and_falls_with_sigma():
    fp = FirstPassage(2, tau_s=1.0, min_time_s=0.5)
    fp.update(0.0, np.zeros(2))
    assert math.isnan(fp.reliability(np.ones(2), -np.ones(2), 5.0)[0])
    t, small = _broadband(0.1, 12.0)
    _, big = _broadband(0.4, 12.0, seed=1)
    total = math.nan
    for ti, a, b in zip(t[1:], small[1:], big[1:], strict=True):
        fp.update(ti, np.array([a, b]))
        if ti < 1.5:  # the long estimate has too few degrees of freedom yet
            assert math.isnan(fp.reliability(np.ones(2), -np.ones(2), 5.0)[0])
    total, per = fp.reliability(np.ones(2), -np.ones(2), 5.0)
    assert per[0] > 0.999 and per[1] < per[0]
    assert total == pytest.approx(per.prod())
    assert fp.reliability(np.ones(2), -np.ones(2), 0.0)[0] == 1.0  # nothing left to cross
    # a mean over the barrier: failure is certain
    fp2 = FirstPassage(1, min_time_s=0.0)
    t2, x2 = _broadband(0.01, 12.0)
    for ti, xi in zip(t2, x2, strict=True):
        fp2.update(ti, np.array([2.0 + xi]))
    assert fp2.reliability(np.array([1.0]), None, 1.0)[0] == 0.0
    ext = fp.expected_extreme(5.0, two_sided=True)
    assert ext[1] > ext[0] > 0


def _broadband(sigma, seconds, fs=200.0, seed=0):
    """White noise low-passed at 20 Hz (Butterworth, 4th order), standard deviation sigma."""
    from scipy import signal

    x = signal.sosfilt(
        signal.butter(4, 20.0, fs=fs, output="sos"),
        np.random.default_rng(seed).standard_normal(int(seconds * fs) + 400),
    )[400:]
    return np.arange(x.size) / fs, sigma * x / x.std()


def test_too_few_degrees_of_freedom_is_unknown():
    """A narrow-band process (5 % spread about 3 Hz) over 12 s: the long estimate's degrees of
    freedom 2 B_e T stay under the minimum, so its reliability stays unknown (NaN), never a
    number read from a few cycles."""
    from tstbi_ros.safety.reliability import MIN_DOF

    t, x = _narrowband(1.0, 3.0, 12.0)
    fp = FirstPassage(1, tau_s=1.0)
    for ti, xi in zip(t, x, strict=True):
        fp.update(ti, np.array([xi]))
    _, _, b_e = fp.spectral()
    assert 2 * b_e[0] * 11.0 < MIN_DOF
    assert math.isnan(fp.reliability(np.array([2.5]), None, 5.0)[0])


def test_modulated_forecast_sees_the_rise():
    """The evolutionary form: told the modulation g(t) (a rise to full strength at 8 s), the
    estimate at 4 s forecasts the full-strength phase and reads a lower reliability than the
    stationary estimate from the same samples."""
    g = lambda t: np.clip(np.asarray(t) / 8.0, 0.0, 1.0)  # noqa: E731
    t, y = _broadband(1.0, 4.0)
    x = g(t) * y
    plain, told = FirstPassage(1, 1.0), FirstPassage(1, 1.0, modulation=g)
    for ti, xi in zip(t, x, strict=True):
        plain.update(ti, np.array([xi]))
        told.update(ti, np.array([xi]))
    b = np.array([3.0])
    r_plain, r_told = plain.reliability(b, -b, 5.0)[0], told.reliability(b, -b, 5.0)[0]
    assert math.isfinite(r_told) and r_told < r_plain
    # the stationary variance behind the modulation: ~1, not the ~1/4 seen over the rise
    assert told.bounded_variance()[0] > 0.8 > 0.5 > plain.bounded_variance()[0]


def test_the_safety_monitor_runs_the_calibrated_estimator():
    """The node's reliability is the estimator ``tstbi check reliability`` finds conservative:
    the bound (z, the minimum of degrees of freedom), for every index; so it starts unknown."""
    from tests.safety.test_processing_contract import _sample
    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.safety import reliability as rel
    from tstbi_ros.safety.indices import SafetyMonitor

    m = SafetyMonitor(load_limit_set(), 480.0, 25.0)
    states = m.update(_sample())
    assert {fp.z for fp in m._fp.values()} == {rel.CONFIDENCE_Z}
    assert {fp.min_dof for fp in m._fp.values()} == {rel.MIN_DOF}
    assert all(math.isnan(s.reliability) for s in states)
