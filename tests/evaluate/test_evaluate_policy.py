"""``tstbi evaluate policy --quick``: the machinery over the quick matrix (8 scenarios, every
policy run by the closed loop), its outputs, and the headline: the model's advice is never
unsafe where a possible decision was safe, on a subset with such a decision in it."""

from __future__ import annotations

import json

import pytest
from conftest import tstbi

pytestmark = pytest.mark.slow  # 8 scenarios x 4 policies: `make test`, not `make test-fast`


# ~110 s of one core alone, ~200 s here beside the suite's other workers, ~350 s beside a
# CPU-bound process: its hang guards are 10 x that
@pytest.mark.timeout(3600)
def test_the_quick_matrix_and_its_headline(tmp_path):
    out = tmp_path / "ev"
    # one worker: the suite's own workers are the parallelism
    r = tstbi(
        "evaluate", "policy", "--quick", "--workers", "1", "--json", "--out", str(out),
        timeout=3000.0,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    summary = json.loads(r.stdout)
    rows = json.loads((out / "scenarios.json").read_text())["scenarios"]
    assert len(rows) == 8 and summary["overall"]["model"]["scenarios"] == 8
    for row in rows:
        p = row["policies"]
        assert set(p) == {"none", "threshold", "model", "best"}
        assert p["none"]["lost_time_s"] == pytest.approx(0.0, abs=1e-6)
        assert not p["none"]["stopped"] and p["none"]["leave_speed_kmh"] == pytest.approx(300.0)
        # the best in hindsight is at least as safe as line speed, and when line speed is
        # safe it is line speed
        if p["none"]["safe"]:
            assert p["best"]["action"] == "line speed"
        assert p["best"]["worst_ratio"] <= p["none"]["worst_ratio"] or p["best"]["safe"]
        # the threshold stops at its alert where there is one, and never otherwise
        assert p["threshold"]["stopped"] == (row["threshold_alert_s"] is not None)
    # the headline is tested where it can fail: a cell where line speed is unsafe and a
    # possible decision safe (site II at 0.3 g with 5 s of warning: 260 km/h)
    decisive = [
        r for r in rows if not r["policies"]["none"]["safe"] and r["policies"]["best"]["safe"]
    ]
    assert decisive, [(r["scenario"], r["policies"]["best"]["action"]) for r in rows]
    assert all(r["policies"]["model"]["safe"] for r in decisive), decisive
    by_w = summary["by_warning_s"]
    assert set(by_w) == {"0", "5"}
    assert summary["overall"]["model"]["avoidably_unsafe"] == 0, summary["overall"]
    assert summary["goals"]["model_never_avoidably_unsafe"]["met"]
    # how often the model's reliability spoke during an alert: with a station 5 s up the
    # line it does (the recorded motion ahead reaches the end of the crossing), without
    # warning time almost never
    spoken = summary["model_reliability"]
    assert spoken["5"]["with_an_alert"] == 4 and spoken["5"]["known_share_mean"] > 0.1
    assert spoken["0"]["known_share_mean"] < spoken["5"]["known_share_mean"]
    for row in rows:
        share = row["policies"]["model"]["reliability_known_share"]
        assert share is None or 0.0 <= share <= 1.0
    page = (out / "report.html").read_text()
    assert "Decision quality" in page and page.count("data:image/png;base64,") == 4
