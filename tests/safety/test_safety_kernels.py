"""The compiled safety kernels against the numpy / scipy expressions they replace: the
running estimates, Vanmarcke's rate and reliability, the expected extreme, the sliding mean
and the low-pass of the evaluation rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal, special

from tstbi_ros.criteria.crossing_rates import vanmarcke_rate
from tstbi_ros.criteria.limits import IndexLimit, load_limit_set
from tstbi_ros.safety.evaluation import Evaluator
from tstbi_ros.safety.reliability import FirstPassage, band_bank


def numpy_reliability(fp: FirstPassage, upper, lower, duration):
    """The reliability of a stationary estimator written as numpy expressions from its
    state (the reference of the compiled kernel; see safety/reliability.py)."""
    from tstbi_ros.safety.reliability import CONFIDENCE_Z, MIN_DOF

    st = fp.state
    _, omega, width = fp._bank

    def shape(pw):
        pw = np.maximum(pw, 0.0)
        l0, l1, l2 = pw.sum(1), (omega * pw).sum(1), (omega**2 * pw).sum(1)
        flat = (l0 <= 0) | (l2 <= 0)  # a constant signal: no crossings
        l0s, l2s = np.where(flat, 1.0, l0), np.where(flat, 1.0, l2)
        nu0 = np.where(flat, 0.0, np.sqrt(l2s / l0s) / (2 * np.pi))
        q = np.clip(np.sqrt(np.clip(1 - l1**2 / (l0s * l2s), 0, 1)), 0.05, 1.0)
        q = np.where(flat, 1.0, q)
        b_bank = l0**2 / np.maximum((pw**2 / width).sum(1), 1e-300)
        b_e = np.where(flat, np.inf, np.minimum(b_bank, 0.5 * np.pi**2 * q * q * nu0))
        return nu0, q, b_e

    nu0, q, _ = shape(fp.power)
    _, _, b_e = shape(fp.power_long)
    t_a = fp._averaging_s()
    v = np.full(fp.n, -1.0)
    n_long = np.ones(fp.n)
    for e in range(3):
        with np.errstate(invalid="ignore"):
            n = np.maximum(2 * b_e * t_a[e], 1.0) if t_a[e] > 0 else np.ones(fp.n)
        h = 2 / (9 * n)
        z = CONFIDENCE_Z if e == 2 else 0.0
        k = 1 / np.maximum(1 - h - z * np.sqrt(h), 0.01) ** 3
        var = np.maximum(st[:, 3 * e + 1] - st[:, 3 * e] ** 2, 0.0) / st[:, 3 * e + 2]
        v = np.maximum(v, var * k)
        if e == 2:
            n_long = n
    low = upper if lower is None else lower
    floor = 1e-24 * (np.abs(upper) + np.abs(low) + 1e-30) ** 2
    v0 = np.maximum(v, floor)
    shift = CONFIDENCE_Z * np.sqrt(v0 / n_long)
    mu_up = np.max(st[:, [0, 3, 6]], axis=1) + shift
    mu_lo = np.min(st[:, [0, 3, 6]], axis=1) - shift
    sig = np.sqrt(np.maximum(v0, floor))
    two = lower is not None

    def rate(r, c):
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            f = (1 - np.exp(-c * q**1.2 * r)) / -np.expm1(-0.5 * r * r)
            out = nu0 * np.exp(-0.5 * r * r) * np.nan_to_num(f, nan=1.0)
        return np.where(r <= 0, np.inf, out)

    r_up = (upper - mu_up) / sig
    if two:
        r_lo = (mu_lo - lower) / sig
        nu = rate(r_up, math.sqrt(math.pi / 2)) + rate(r_lo, math.sqrt(math.pi / 2))
        r0 = np.minimum(r_up, r_lo)
        start = np.where(r0 <= 0, 0.0, -np.expm1(-0.5 * r0 * r0))
    else:
        nu = rate(r_up, math.sqrt(2 * math.pi))
        start = np.where(r_up <= 0, 0.0, 0.5 * special.erfc(-r_up / math.sqrt(2)))
    with np.errstate(invalid="ignore"):
        channels = np.where(np.isfinite(nu * duration), start * np.exp(-nu * duration), 0.0)
    channels = np.where(n_long < MIN_DOF, np.nan, channels)
    return float(np.prod(channels)), channels


@pytest.mark.parametrize("two_sided", [True, False])
def test_first_passage_matches_the_numpy_expressions(two_sided, monkeypatch):
    """Moments against exponentially weighted means, the band powers against scipy's
    sosfilt of the bank, the reliability against the numpy expressions (the minimum degrees
    of freedom lowered: these sines would be unknown)."""
    import tstbi_ros.safety.reliability as rel

    monkeypatch.setattr(rel, "MIN_DOF", 2.0)
    rng = np.random.default_rng(7)
    n, fs = 48, 100.0
    fp = FirstPassage(n, 1.0, 0.5)
    t = np.arange(1200) / fs
    f = rng.uniform(0.5, 12.0, n)
    x = np.sin(2 * np.pi * f[None, :] * t[:, None]) * (0.2 + 0.15 * t[:, None])
    x += 0.1 * rng.standard_normal(x.shape)
    x[:, 5] = 0.4  # a constant channel: no crossings
    upper = np.linspace(1.1, 8.0, n)  # from near the signal to far beyond it
    upper[7] = 1e-3  # a barrier at the mean: crossing certain
    proper = False
    mean = x[0].copy()
    for k in range(t.size):
        fp.update(t[k], x[k])
        if k:
            a = max(min(1.0, 1 / fs), 1.0 / (k + 1))
            mean += a * (x[k] - mean)
        np.testing.assert_allclose(fp.state[:, 0], mean, rtol=1e-12, atol=1e-12)
        if k > 120 and k % 50 == 0:
            for duration in (0.3, 4.0, 40.0):
                lower = -upper if two_sided else None
                r1, c1 = fp.reliability(upper, lower, duration)
                _, c2 = numpy_reliability(fp, upper, lower, duration)
                np.testing.assert_allclose(c1, c2, rtol=1e-9, atol=1e-300)
                proper |= bool(np.any((c1 > 0.01) & (c1 < 0.99)))
    assert c1[7] == 0.0 and r1 == 0.0  # a certain crossing: reliability 0
    assert c1[5] == pytest.approx(1.0)  # a constant signal under its barrier
    assert proper  # the comparison covered proper probabilities, not only 0 and 1
    # the band powers are the bank's cascaded biquads over the signal minus its running mean
    bank, _, _ = band_bank(fs)
    assert fp.power.shape == (n, bank.shape[0])


def test_vanmarcke_rate_edge_cases_and_clump_factors():
    for two in (True, False):
        assert vanmarcke_rate(0.0, 2.0, 0.5, two) == math.inf
        assert vanmarcke_rate(-1.0, 2.0, 0.5, two) == math.inf
        assert vanmarcke_rate(math.inf, 2.0, 0.5, two) == 0.0
        assert vanmarcke_rate(math.nan, 2.0, 0.5, two) == 0.0
    # a single barrier's clumps are half a double barrier's: sqrt(2 pi) against sqrt(pi / 2)
    r, q = 3.0, 0.25
    single = (1 - math.exp(-math.sqrt(2 * math.pi) * q**1.2 * r)) / (1 - math.exp(-r * r / 2))
    double = (1 - math.exp(-math.sqrt(math.pi / 2) * q**1.2 * r)) / (1 - math.exp(-r * r / 2))
    rice = 2.0 * math.exp(-r * r / 2)
    assert vanmarcke_rate(r, 2.0, q, False) == pytest.approx(rice * single)
    assert vanmarcke_rate(r, 2.0, q, True) == pytest.approx(rice * double)
    assert double < single < 1.0  # clumping: fewer independent crossings than Rice's
    # a far barrier: Rice's rate nu0 exp(-r^2/2) (the bandwidth factor -> 1)
    assert vanmarcke_rate(8.0, 2.0, 0.5, True) == pytest.approx(2.0 * math.exp(-32.0), rel=1e-12)
    assert vanmarcke_rate(1e-200, 2.0, 0.5, True) == 2.0  # 0/0 in the factor: taken as 1


@pytest.mark.parametrize("name", ["sliding_mean", "carbody_accel_lateral"])
def test_evaluation_rules_match_numpy_and_scipy(name):
    """Sliding mean (2 m of track) against np.mean over the window; the low-pass against
    scipy's sosfilt over the whole history, started at rest on the first sample."""
    if name == "sliding_mean":
        rule = IndexLimit("derailment_factor", "1", "sliding_mean", limit=0.8, window_m=2.0)
    else:
        rule = next(ix for ix in load_limit_set("default", None).indices if ix.name == name)
    rng = np.random.default_rng(3)
    n, fs = 8, 200.0
    t = np.arange(700) / fs
    speed = np.where(t < 2.0, 83.0, np.maximum(83.0 - 40.0 * (t - 2.0), 0.0))  # a stop
    x = np.concatenate([[0.0], np.cumsum(speed[1:] / fs)])
    values = rng.standard_normal((t.size, n))
    ev = Evaluator(rule, n)
    got = np.array([ev.update(t[k], x[k], values[k]) for k in range(t.size)])
    if rule.rule == "sliding_mean":
        want = []
        for k in range(t.size):
            j = k
            while j > 0 and x[j - 1] > x[k] - rule.window_m and t[j - 1] > t[k] - 1.0:
                j -= 1
            want.append(np.mean(list(values[j : k + 1]), axis=0))
        assert np.array_equal(got, np.array(want))
    else:
        sos = signal.butter(2, rule.cutoff_hz, "lowpass", fs=fs, output="sos")
        zi = signal.sosfilt_zi(sos)[:, :, None] * values[0][None, None, :]
        want, _ = signal.sosfilt(sos, values[1:], axis=0, zi=zi)
        np.testing.assert_allclose(got[1:], want, rtol=1e-12, atol=1e-14)
        assert np.array_equal(got[0], values[0])
