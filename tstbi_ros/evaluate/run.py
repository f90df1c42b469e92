"""``tstbi evaluate policy``: the matrix run on local processes or a dask cluster, its rows
and table written to ``--out`` (``scenarios.json``, ``summary.json``, ``report.html``).

The modal bases the cells need (one per approach length) are built first, one task each, so
that no two workers build the same one; every cell is then one task that crosses its
scenario under every policy (``evaluate.policies``).
"""

from __future__ import annotations

import concurrent.futures as cf
import time
from pathlib import Path
from typing import Any

from tstbi_ros.evaluate.matrix import Matrix, ScenarioKey


def _approach(matrix: Matrix, key: ScenarioKey) -> float | None:
    from tstbi_ros.evaluate.policies import scenario_doc
    from tstbi_ros.groundmotion.scenario import build_scenario
    from tstbi_ros.model.crossing import crossing_setup

    sc = build_scenario(scenario_doc(matrix, key), source=key.label)
    return crossing_setup(sc, key.speed_kmh).approach_length_m


def _build_basis(approach_m: float | None) -> float:
    from tstbi_ros.model.basis import default_modal

    t0 = time.perf_counter()
    default_modal(None, None, approach_m)
    return time.perf_counter() - t0


def _cell(matrix: Matrix, key: ScenarioKey) -> dict[str, Any]:
    from tstbi_ros.evaluate.policies import evaluate_scenario

    return evaluate_scenario(matrix, key)


def run_matrix(matrix: Matrix, executor: cf.Executor, progress=None) -> list[dict[str, Any]]:
    """Every cell's row, in the matrix's order. ``progress(n)`` after each cell."""
    keys = matrix.scenarios()
    first = {(k.speed_kmh, k.warning_s): k for k in keys}
    approaches = {_approach(matrix, k) for k in first.values()}
    for built in cf.as_completed([executor.submit(_build_basis, a) for a in approaches]):
        built.result()
    futures = {executor.submit(_cell, matrix, k): i for i, k in enumerate(keys)}
    rows: list[dict[str, Any] | None] = [None] * len(keys)
    for f in cf.as_completed(futures):
        rows[futures[f]] = f.result()
        if progress:
            progress(1)
    return [r for r in rows if r is not None]


def write_outputs(
    out: Path, matrix: Matrix, rows: list[dict], summary: dict, wall_s: float, workers: str
) -> list[Path]:
    """scenarios.json, summary.json and report.html in ``out``."""
    from tstbi_ros import jsonout
    from tstbi_ros.evaluate.report import write_report

    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "matrix": matrix.source,
        "motions": [m.name for m in matrix.motions],
        "pga_g": list(matrix.pga_g),
        "speed_kmh": list(matrix.speed_kmh),
        "warning_s": list(matrix.warning_s),
        "threshold_gal": matrix.threshold_gal,
        "lost_time": vars(matrix.lost_time),
        "wall_s": wall_s,
        "workers": workers,
    }
    paths = [out / "scenarios.json", out / "summary.json"]
    paths[0].write_text(jsonout.dumps({"meta": meta, "scenarios": rows}) + "\n")
    paths[1].write_text(jsonout.dumps({"meta": meta, **summary}) + "\n")
    paths.append(write_report(out, matrix, rows, summary, meta))
    return paths
