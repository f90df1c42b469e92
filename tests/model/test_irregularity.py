"""German irregularity samples: seeded, their variance equals the spectrum's integral over
the band, and each wheel reads its own point."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from tstbi_ros.model.irregularity import german_spectra, sample_irregularity


def test_variance_matches_spectrum_over_band():
    spectra = german_spectra("low")
    lo, hi = 2 * np.pi / 80.0, 2 * np.pi / 1.0
    variances = []
    for seed in range(30):
        s = sample_irregularity(2000.0, seed=seed)
        variances.append(
            [s.vertical_m.var(), s.alignment_m.var(), s.cross_level_rad.var(), s.gauge_m.var()]
        )
    measured = np.mean(variances, axis=0)
    expected = [
        quad(f, lo, hi, limit=200)[0]
        for f in (spectra.vertical, spectra.alignment, spectra.cross_level, spectra.gauge)
    ]
    assert measured == pytest.approx(expected, rel=0.08)
    # the low-disturbance vertical profile: a few millimetres RMS over 1-80 m
    assert 0.5e-3 < np.sqrt(expected[0]) < 5e-3


def test_seeded_and_read_at_each_wheel():
    a = sample_irregularity(500.0, seed=3)
    b = sample_irregularity(500.0, seed=3)
    c = sample_irregularity(500.0, seed=4)
    assert np.array_equal(a.vertical_m, b.vertical_m)
    assert not np.array_equal(a.vertical_m, c.vertical_m)
    # a wheel 2.5 m behind reads, 2.5 m later, exactly what the one ahead read
    x = np.array([100.0, 97.5])
    first = a.at(x)
    later = a.at(x + 2.5)
    assert later[:, 1] == pytest.approx(first[:, 0])
    zl, zr, yl, yr = a.rail_profiles(np.array([120.0]), 0.7465)
    _zv, _ya, theta, g = a.at(np.array([120.0]))
    assert zl - zr == pytest.approx(2 * 0.7465 * theta) and yl - yr == pytest.approx(g)
