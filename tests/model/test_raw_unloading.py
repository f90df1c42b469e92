"""Raw (per-step) wheel unloading separates the PGA levels where the track alone does not lift
a wheel (200 km/h): the README's peaks table, its raw column (issue 12 item 5). At 300 km/h and
above it is at lift-off from the irregularity alone (tests/model/test_wheel_load_scatter.py)."""

from __future__ import annotations

import pytest

from tstbi_ros.bench.peaks import _case

pytestmark = pytest.mark.slow


def test_raw_unloading_rises_with_the_lateral_pga_at_200_kmh():
    cases = [_case(("elcentro1940", pga, 200.0)) for pga in (0.05, 0.1, 0.2)]
    raw = [c["raw"]["wheel_unloading"] for c in cases]
    evaluated = [c["evaluated"]["wheel_unloading"] for c in cases]
    assert raw[0] < 1.0, raw  # no wheel lifts off
    assert raw[0] + 0.01 < raw[1] and raw[1] + 0.02 < raw[2], raw  # 0.636 / 0.659 / 0.702
    assert all(r > e for r, e in zip(raw, evaluated, strict=True))  # the filter lowers the peak
    assert evaluated[0] < evaluated[1] < evaluated[2]
