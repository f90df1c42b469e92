"""First-passage reliability from running estimates (Vanmarcke; seed 000 eq. 35)."""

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
    assert fp.nu0[0] == pytest.approx(5.0, rel=0.15)  # mean up-crossings of a 5 Hz process


def test_reliability_against_counted_first_passages():
    """Vanmarcke's first-passage reliability vs the fraction of 5 s segments of a long
    Gaussian sample that never cross the barrier (Poisson crossings, clumped in a narrow-band
    process, would be too pessimistic: the estimate must lie between the two)."""
    t, x = _narrowband(1.0, 3.0, 3000.0, seed=3)
    fp = FirstPassage(1, tau_s=1e6)  # the whole record
    for ti, xi in zip(t, x, strict=True):
        fp.update(ti, np.array([xi]))
    b, seg = 2.5, 5.0
    n = int(seg * 200)
    segments = x[: x.size // n * n].reshape(-1, n)
    survived = float(np.mean(segments.max(axis=1) < b))
    crossings = np.sum((x[:-1] < b) & (x[1:] >= b)) / t[-1]
    r_pred, _ = fp.reliability(np.array([b]), None, seg)
    assert math.exp(-crossings * seg) < r_pred
    assert r_pred == pytest.approx(survived, abs=0.1)


def test_reliability_is_unknown_first_and_falls_with_sigma():
    fp = FirstPassage(2, tau_s=1.0, min_time_s=0.5)
    fp.update(0.0, np.zeros(2))
    assert math.isnan(fp.reliability(np.ones(2), -np.ones(2), 5.0)[0])
    t, small = _narrowband(0.1, 4.0, 5.0)
    _, big = _narrowband(0.4, 4.0, 5.0, seed=1)
    for ti, a, b in zip(t[1:], small[1:], big[1:], strict=True):
        fp.update(ti, np.array([a, b]))
    _, per = fp.reliability(np.ones(2), -np.ones(2), 5.0)
    assert per[0] > 0.999 and per[1] < per[0]
    total, per = fp.reliability(np.ones(2), -np.ones(2), 5.0)
    assert total == pytest.approx(per.prod())
    assert fp.reliability(np.ones(2), -np.ones(2), 0.0)[0] == 1.0  # nothing left to cross
    # a mean over the barrier: failure is certain
    fp2 = FirstPassage(1, min_time_s=0.0)
    for k in range(10):
        fp2.update(0.01 * k, np.array([2.0 + 0.01 * (-1) ** k]))
    assert fp2.reliability(np.array([1.0]), None, 1.0)[0] == 0.0
    ext = fp.expected_extreme(5.0, two_sided=True)
    assert ext[1] > ext[0] > 0
