"""``tstbi bench --peaks``: the peak indices of whole crossings over records, lateral PGA and
train speed, as the safety node evaluates them (the default limit set's rules) - the README's
table of peaks.

Each case: the 8-car consist on the default bridge (15 x 32 m, slab track, 20 m piers), German
low-disturbance irregularity (seed 1), the record's three components scaled so that the
cross-line (lateral) component peaks at the given PGA, the same motion at every support,
starting as the train enters the bridge; the whole passage. Cases run on local processes
(one per core).
"""

from __future__ import annotations

import itertools
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tstbi_ros import jsonout

RECORDS = ("elcentro1940", "lomaprieta1989", "sanfernando1971")
PGAS_G = (0.05, 0.1, 0.2, 0.3)
SPEEDS_KMH = (200.0, 300.0, 350.0)
COLUMNS = (
    ("derailment_factor", "Q/P"),
    ("wheel_unloading", "unloading"),
    ("wheelset_lateral_force_n", "H (kN)"),
    ("girder_disp_lateral_m", "girder v (mm)"),
)


def _case(args: tuple[str, float, float]) -> dict:
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from tstbi_ros.groundmotion.scenario_file import write_scenario
    from tstbi_ros.model.simulation import DEFAULT_DT_S, RESPONSE_INTERVAL_S, steps_per
    from tstbi_ros.simulate import run_scenario

    record, pga_g, speed = args
    with tempfile.TemporaryDirectory() as tmp:
        sc = write_scenario(Path(tmp), "@" + record, None)
        r = run_scenario(
            {
                "train": {"speed_kmh": speed},
                "ground_motion": {"kind": "uniform", "scenario": str(sc), "pga_g": pga_g},
                "simulation": {"output_every": steps_per(RESPONSE_INTERVAL_S, DEFAULT_DT_S)},
            }
        )
    ev, raw = r.summary["evaluated"], r.summary["peaks"]
    climbing = any(c.any() for c in r.histories["evaluated_climbing"])
    return {
        "record": record,
        "pga_g": pga_g,
        "speed_kmh": speed,
        "climbing": bool(climbing),
        "evaluated": {k: ev[k] for k, _ in COLUMNS},
        "raw": {k: raw[k] for k, _ in COLUMNS},
    }


def run_peaks_bench(as_json: bool = False, workers: int | None = None) -> int:
    cases = [(r, p, v) for r in RECORDS for v in SPEEDS_KMH for p in PGAS_G]
    t0 = time.perf_counter()
    from tstbi_ros.progress import bar

    with (
        ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool,
        bar(len(cases), "peak table", "case") as b,
    ):
        rows = []
        for row in pool.map(_case, cases):
            rows.append(row)
            b.update(1)
    wall = time.perf_counter() - t0
    monotone = {}
    for r in RECORDS:
        for v in SPEEDS_KMH:
            series = [x for x in rows if x["record"] == r and x["speed_kmh"] == v]
            for k, _ in COLUMNS:
                vals = [x["evaluated"][k] for x in series]
                monotone[f"{r} {v:g} km/h {k}"] = all(
                    b >= a * (1 - 1e-9) for a, b in itertools.pairwise(vals)
                )
    result = {"cases": rows, "monotone_in_pga": monotone, "wall_s": wall}
    if as_json:
        print(jsonout.dumps(result))
        return 0
    print("| record | km/h | PGA (g, lateral) | " + " | ".join(c for _, c in COLUMNS) + " |")
    print("|---|---|---|" + "---|" * len(COLUMNS))
    for x in rows:
        ev = x["evaluated"]
        cells = [
            f"{ev['derailment_factor']:.3f}{' c' if x['climbing'] else ''}",
            f"{ev['wheel_unloading']:.3f}",
            f"{ev['wheelset_lateral_force_n'] / 1e3:.1f}",
            f"{ev['girder_disp_lateral_m'] * 1e3:.2f}",
        ]
        print(
            f"| {x['record']} | {x['speed_kmh']:g} | {x['pga_g']:g} | " + " | ".join(cells) + " |"
        )
    print("c: a wheel climbed (unloaded under flange force): Q/P counted at its limit")
    bad = [k for k, ok in monotone.items() if not ok]
    print(f"monotone in PGA: {len(monotone) - len(bad)} of {len(monotone)} series")
    for k in bad:
        print(f"  not monotone: {k}")
    print(f"{len(rows)} crossings in {wall:.0f} s")
    return 0
