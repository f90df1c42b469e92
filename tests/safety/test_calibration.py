"""``tstbi check reliability``: the Monte Carlo calibration of the online reliability, its
binomial intervals, its processes and its JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import tstbi
from scipy import stats

from tstbi_ros.safety.calibration import Case, bin_results, sample_paths, wilson


def test_wilson_interval_closed_form():
    lo, hi = wilson(90, 100)
    p, n, z = 0.9, 100, 1.96
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert (lo, hi) == pytest.approx((centre - half, centre + half))
    assert wilson(0, 10)[0] == pytest.approx(0.0, abs=1e-12) and wilson(10, 10)[1] == 1.0


@pytest.mark.parametrize("band", ["narrow", "broad"])
def test_sample_paths_are_gaussian_with_unit_sigma(band):
    x = sample_paths(Case(band, False, True, 3.0), 400, 10.0, np.random.default_rng(1))
    assert x.std() == pytest.approx(1.0, rel=1e-9)
    assert abs(stats.skew(x.ravel())) < 0.05 and abs(stats.kurtosis(x.ravel())) < 0.1
    m = sample_paths(Case(band, True, True, 3.0), 400, 10.0, np.random.default_rng(1))
    assert np.abs(m[:50]).max() < 0.1 * np.abs(m[300:500]).max()  # the modulation's rise


def test_bins_count_every_prediction():
    pairs = [(0.2, False), (0.95, True), (0.995, True), (0.9999, False), (0.9999, True)]
    rows = bin_results(pairs)
    assert sum(r["count"] for r in rows) == len(pairs)
    top = rows[-1]
    assert top["bin"] == [0.999, 1.0] and top["observed"] == 0.5 and top["count"] == 2


def test_check_reliability_json():
    doc = json.loads(tstbi("check", "reliability", "--quick", "--paths", "200", "--json").stdout)
    assert len(doc["cases"]) == 8 and doc["paths_per_case"] == 200
    assert len(doc["modulation_unknown"]) == 4
    for case in doc["cases"]:
        assert 0 <= case["unknown"] <= case["predictions"] == 200 * 5
        assert sum(b["count"] for b in case["bins"]) == case["predictions"] - case["unknown"]
        for b in case["bins"]:
            lo, hi = b["interval95"]
            assert lo <= b["observed"] <= hi and b["count"] > 0
    assert "conservative" in doc
    rising = doc["rising"]
    assert len(rising["cases"]) == 18 and len(rising["persistence"]) == 6
    assert {p["case"] for p in rising["pooled"]} == {
        f"{r} {f}"
        for r in ("broad", "narrow", "two-mode")
        for f in ("lead", "predicted", "persistence")
    }
    assert all(0.0 <= v <= 1.0 for v in rising["declined"].values())


def test_a_rising_case_is_quiet_then_shakes_under_its_envelope():
    from tstbi_ros.safety.calibration import ONSET_S, RisingCase, rising_envelope, rising_paths

    t = np.array([-1.0, 0.0, 2.5, 5.0, 9.0])
    assert rising_envelope("ramp-2-5", t).tolist() == [0.0, 1.0, 1.5, 2.0, 2.0]
    assert rising_envelope("step-3", t).tolist() == [0.0, 1.0, 1.0, 3.0, 3.0]
    assert rising_envelope("saragoni-hart", np.array([4.0]))[0] == pytest.approx(1.0)
    x, drive = rising_paths(
        RisingCase("broad", "step-3", "lead", True, 3.0),
        400,
        ONSET_S + 8.0,
        np.random.default_rng(2),
    )
    fs = 100
    quiet = x[: int(ONSET_S * fs)]
    loud = x[int((ONSET_S + 4) * fs) :]
    assert quiet.std() == pytest.approx(0.5, rel=0.05)  # the stationary part alone
    assert loud.std() == pytest.approx(math.sqrt(0.25 + 9.0), rel=0.05)
    assert drive[: int(ONSET_S * fs)].max() == 0.0


@pytest.mark.slow
def test_calibration_is_conservative_where_the_policy_acts():
    """The full calibration (40 cases, 2000 paths): in every bin of predicted R >= 0.9 the
    observed survival is at or above the prediction within its 95 % interval; the broad-band
    cases (the wheel forces' kind) are predicted, not all declined."""
    doc = json.loads(tstbi("check", "reliability", "--json").stdout)
    assert doc["conservative"] is True and doc["worst_margin_upper95"] >= 0.0
    broad = [c for c in doc["cases"] if c["case"].startswith("broad")]
    assert all(c["unknown"] < c["predictions"] for c in broad)
    assert sum(b["count"] for c in broad for b in c["bins"] if b["bin"][0] >= 0.99) > 1000
    # during an alert, driven by the ground motion: conservative where a station up the line
    # records the motion ahead, and it speaks there on broad-band responses; persistence alone
    # (no forecast) would not be
    rising = doc["rising"]
    assert rising["conservative"] is True and rising["worst_margin_upper95"] >= 0.0
    lead = next(p for p in rising["pooled"] if p["case"] == "broad lead")
    assert sum(b["count"] for b in lead["bins"] if b["bin"][0] >= 0.99) > 1000
    assert rising["declined"]["broad lead"] < 0.2
    assert rising["persistence_worst_margin"] < 0.0
