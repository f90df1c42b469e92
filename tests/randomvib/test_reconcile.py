"""Our PEM beside Zeng et al. 2015 Tables 4-5: the paper's figures as read, the transfers that
are free of the PSD convention, and where the factor between the two lies (the ground -> girder
amplification; the train's response to the girder agrees)."""

from __future__ import annotations

import math

import pytest

from tstbi_ros.commands.pem import _zeng2015_text
from tstbi_ros.datafiles import DataFileError
from tstbi_ros.randomvib import reconcile
from tstbi_ros.randomvib.reconcile import (
    equivalent_damping,
    ground_psd_per_hz,
    load_paper_tables,
    reproduce_case,
    reproduction_cases,
    single_mode_amplification,
    summarise,
)

BRIDGE_DAMPING = 0.03  # data/model/bridge.toml damping_ratio


@pytest.fixture(scope="module")
def row_310():
    """One quick crossing of the reproduction (310 km/h, 2 cars, 5 s, 16 bins)."""
    case = reproduction_cases(quick=True)[1]
    assert case.speed_kmh == 310.0
    return reproduce_case(case)


def test_the_papers_tables_are_read_as_printed():
    t = load_paper_tables()
    assert (t.site, t.dbga_g, t.s0_m2_s3) == ("II", 0.15, pytest.approx(0.0364))
    assert [r.speed_kmh for r in t.rows] == [float(v) for v in range(150, 411, 20)]
    r = t.row(310.0)
    assert r.girder_lateral == (3.01, 2.25e-01)
    assert r.carbody_lateral_dvf2 == (3.13, 9.57e-03)
    assert r.carbody_vertical_dvf1 == (0.94, 7.89e-03)
    with pytest.raises(ValueError, match="no 300 km/h"):
        t.row(300.0)


def test_a_malformed_reference_file_names_the_key(monkeypatch):
    doc = {
        "site": "II",
        "dbga_g": 0.15,
        "s0_cm2_s3": 364.0,
        "girder": {"150": [5.34, 0.15, 2.98]},
        "motor_carbody": {"150": [1.0] * 8},
    }
    monkeypatch.setattr(reconcile, "load_packaged", lambda _: doc)
    with pytest.raises(DataFileError, match=r"zeng2015_psd.toml \[girder\]: 150 = .*4 positive"):
        load_paper_tables()


def test_single_mode_amplification_and_its_inverse():
    """(1 + 4 z^2) / (4 z^2): 278.8 at 3 % damping; the inverse gives the damping back."""
    assert single_mode_amplification(0.03) == pytest.approx(278.78, rel=1e-4)
    for z in (0.01, 0.03, 0.1, 0.3):
        assert equivalent_damping(single_mode_amplification(z)) == pytest.approx(z)
    assert math.isnan(equivalent_damping(0.5))


def test_the_papers_girder_implies_a_heavily_damped_bridge_under_table_2s_input():
    """Convention-free: the paper's girder PSD over Table 2's ground PSD (its S0 as printed) at
    the girder's DVF is 3.8-4.6 laterally at every speed, which a single mode gives at 26-30 %
    damping; even read two-sided per rad/s against an input one-sided per Hz (the most
    favourable of the four conventions) it needs 6.6-7.3 %."""
    t = load_paper_tables()
    for r in t.rows:
        f, peak = r.girder_lateral
        amp = peak / ground_psd_per_hz(t.site, f, vertical=False, s0_m2_s3=t.s0_m2_s3)
        assert 3.8 <= amp <= 4.7, (r.speed_kmh, amp)
        assert 0.26 <= equivalent_damping(amp) <= 0.30
        assert 0.066 <= equivalent_damping(amp * 4 * math.pi) <= 0.073


def test_our_bridge_amplifies_the_ground_as_its_3_percent_mode(row_310):
    """Our girder's lateral PSD over our ground PSD at the DVF: a mode of the bridge file's 3 %
    damping (lateral: the pier-girder mode near 3.1 Hz; vertical: the span's first mode, whose
    mid-span participation 4 / pi raises the amplification by (4 / pi)^2)."""
    lateral = row_310["transfers"]["ground_to_girder_lateral"]
    assert lateral["ours_equivalent_damping"] == pytest.approx(BRIDGE_DAMPING, abs=0.005)
    vertical = row_310["transfers"]["ground_to_girder_vertical"]
    amp = vertical["ours"] / (4 / math.pi) ** 2
    assert equivalent_damping(amp) == pytest.approx(BRIDGE_DAMPING, abs=0.005)
    # so the factor between the girders is the amplification's: 60-85x laterally
    assert 60 <= lateral["ratio"] <= 85


def test_the_trains_response_to_the_girder_is_the_papers(row_310):
    """Girder -> motor car body at the bridge's frequency (DVF2), both PSDs of one source: ours
    within a factor of 2.2 of the paper's, laterally and vertically; the dominant frequencies
    within 0.25 Hz (lateral) and 0.6 Hz (vertical: our girder's 5.65 Hz mode, the paper's 5.3)."""
    for axis in ("lateral", "vertical"):
        ratio = row_310["transfers"][f"girder_to_carbody_{axis}"]["ratio"]
        assert 1 / 2.2 <= ratio <= 2.2, (axis, ratio)
    q = row_310["quantities"]
    assert abs(q["girder_lateral"]["ours_hz"] - q["girder_lateral"]["paper_hz"]) <= 0.25
    assert (
        abs(q["carbody_lateral_dvf2"]["ours_hz"] - q["carbody_lateral_dvf2"]["paper_hz"]) <= 0.25
    )
    assert abs(q["girder_vertical"]["ours_hz"] - q["girder_vertical"]["paper_hz"]) <= 0.6
    assert 0.7 <= q["carbody_vertical_dvf1"]["ours_hz"] <= 1.1


def test_the_summary_and_its_printout(row_310):
    doc = {"cases": 1, "quick": True, "seconds": 1.0, "summary": summarise([row_310])}
    text = _zeng2015_text(doc)
    assert "girder_lateral" in text and "single-mode damping ours" in text
    assert "two-sided per Hz" in text and "quick: not figures to quote" in text
