"""The instant-advice table: superposition (one irregularity crossing and one earthquake
crossing per site give every PGA) equals the direct PEM case; the packaged table is the one
for the default train, bridge and limits, intact, and says what the paper's trends say."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import tstbi

from tstbi_ros.criteria.limits import load_limit_set
from tstbi_ros.randomvib.pem import PemCase, index_reliability, integrate_case
from tstbi_ros.randomvib.table import (
    TABLE_INDICES,
    TableSpec,
    build_table,
    load_table,
    mismatch,
)
from tstbi_ros.safety.policy import load_policy

TINY = dict(
    cars=("motor", "trailer"),
    irregularity_bins=8,
    ground_bins=8,
    ground_dense_bins=8,
    seconds=2.5,
)


def test_superposition_gives_the_direct_case_at_every_pga(tmp_path):
    spec = TableSpec(speeds_kmh=(300.0,), pga_g=(0.0, 0.05, 0.15), sites=("II",), **TINY)
    table = build_table(spec)
    for j, pga in enumerate(spec.pga_g):
        case = PemCase(speed_kmh=300.0, site="II", pga_g=pga, **TINY)
        model, red, _, _ = integrate_case(case, selected={})
        direct = index_reliability(model, red.moments[1], red.times_s, "default", TABLE_INDICES)
        for k, ix in enumerate(TABLE_INDICES):
            assert table.reliability[0, k, 0, j] == pytest.approx(
                min(direct[ix].values()), rel=1e-9, abs=1e-12
            ), (ix, pga)
    # R falls with PGA
    r = table.reliability[0, :, 0, :]
    assert np.all(np.diff(r, axis=1) <= 1e-12)
    table.write(tmp_path / "t.json")
    back = load_table(tmp_path / "t.json")
    np.testing.assert_array_equal(back.reliability, table.reliability)
    assert mismatch(back, ["motor", "trailer"], load_limit_set()) == ""


def test_the_packaged_table_is_intact_for_the_default_train_and_follows_the_trends():
    table = load_table()  # its hash checked
    assert mismatch(table, list(table.inputs["cars"]), load_limit_set()) == ""
    assert len(table.inputs["cars"]) == 8 and table.inputs["sites"] == ["I", "II", "III"]
    target = load_policy().indices.reliability_target
    assert table.inputs["reliability_target"] == target
    speeds = table.target_speeds_kmh(target)  # (sites, pga)
    for s in range(len(table.sites)):
        # the highest speed meeting the target never rises with PGA (NaN: none)
        v = np.where(np.isnan(speeds[s]), 0.0, speeds[s])
        assert np.all(np.diff(v) <= 0), (table.sites[s], speeds[s])
        assert v[0] == table.speeds_kmh[-1]  # without an earthquake every speed meets it
    # every reliability falls (or holds) with PGA at every speed
    r = np.nan_to_num(table.reliability, nan=0.0)
    assert np.all(np.diff(r, axis=3) <= 1e-9)


def test_the_table_command_writes_a_table_the_safety_loop_reads(tmp_path):
    """``tstbi pem --table --quick``: the command's path (worker processes, the file, the hash
    it prints) on a small table."""
    path = tmp_path / "table.json"
    out = tstbi("pem", "--table", "--quick", "--workers", "2", "--out", str(path), "--json",
                check=True)  # fmt: skip
    doc = json.loads(out.stdout)
    table = load_table(path)
    assert doc["sha256"] == table.sha256 and doc["crossings"] == 2 * (1 + 1)
    assert list(doc["target_speed_kmh"]["II"]) == ["0", "0.1", "0.2"]
    assert mismatch(table, ["motor", "trailer"], load_limit_set()) == ""
