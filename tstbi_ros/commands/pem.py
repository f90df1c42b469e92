"""``tstbi pem``: the pseudo-excitation method: one case, a sweep, the instant table, a check
(:mod:`tstbi_ros.randomvib`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_FAILED, EXIT_OK, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser(
        "pem",
        help="random vibration by the pseudo-excitation method: a case, a Monte Carlo check, "
        "a sweep",
    )
    p.add_argument("--speed", type=float, default=300.0, help="train speed (km/h)")
    p.add_argument("--site", default="II", help="site class I, II or III (Zeng et al. 2015)")
    p.add_argument("--pga", type=float, default=0.15, help="lateral PGA (g); 0: no earthquake")
    p.add_argument("--pier-height", type=float, default=None, help="pier height (m)")
    p.add_argument("--cars", default="", help="car kinds front to back, comma separated")
    p.add_argument("--no-irregularity", action="store_true", help="the earthquake alone")
    p.add_argument("--check-mc", action="store_true", help="PEM against Monte Carlo")
    p.add_argument(
        "--quick",
        action="store_true",
        help="one case or a sweep at the reduced resolution (16 irregularity and ground bins, "
        "3 s); with --check-mc the reduced Monte Carlo case; with --table a small table "
        "(2 cars, 2.5 s, 2 speeds)",
    )
    p.add_argument("--paths", type=int, default=None, help="Monte Carlo sample paths")
    p.add_argument(
        "--sweep",
        choices=("speed", "pga", "pier-height"),
        default=None,
        help="sweep the PEM sigmas over this parameter of the case",
    )
    p.add_argument(
        "--table",
        action="store_true",
        help="the instant-advice table (speed x lateral PGA x site class) of the bridge and "
        "consist; --out names the file",
    )
    p.add_argument(
        "--zeng2015",
        action="store_true",
        help="Zeng et al. 2015 Tables 4-5 reproduced (site II, 0.15 g, 150-410 km/h) and set "
        "beside the paper's: PSD peaks, dominant frequencies, the transfers that are free of "
        "the PSD convention; --quick: 2 speeds at a reduced resolution",
    )
    p.add_argument("--limit-set", default="default", help="the table's limit set")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes")
    p.add_argument("--scheduler", default="", help="a dask.distributed scheduler address")
    p.add_argument("--out", default="", help="output folder")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def _pem_cars(ns: argparse.Namespace) -> tuple[str, ...] | None:
    """``--cars K,K``: the car kinds front to back (None: the consist file's)."""
    return tuple(c.strip() for c in ns.cars.split(",") if c.strip()) if ns.cars else None


def _pem_case(ns: argparse.Namespace):
    """The case the options name; ``--quick``: at the Monte Carlo check's reduced resolution
    and duration (a check of the machinery, not figures to quote)."""
    from dataclasses import replace

    from tstbi_ros.randomvib.montecarlo import QUICK_CASE
    from tstbi_ros.randomvib.pem import PemCase

    cars = _pem_cars(ns)
    case = PemCase(
        speed_kmh=ns.speed,
        site=ns.site,
        pga_g=ns.pga,
        pier_height_m=ns.pier_height,
        cars=cars,
        irregularity=not ns.no_irregularity,
    )
    if not ns.quick:
        return case
    q = QUICK_CASE
    return replace(
        case,
        irregularity_bins=q.irregularity_bins,
        ground_bins=q.ground_bins,
        ground_dense_bins=q.ground_dense_bins,
        seconds=q.seconds,
    )


def _pem_check(ns: argparse.Namespace) -> int:
    from tstbi_ros.randomvib.montecarlo import check_monte_carlo

    res = check_monte_carlo(quick=ns.quick, paths=ns.paths).summary()
    if ns.json:
        print(jsonout.dumps(res))
    else:
        w = res["worst"]
        print(
            f"PEM vs {res['paths']} Monte Carlo paths on the same linear model: largest relative "
            f"difference of sigma {res['max_rel_err']:.4f} ({w['response']} #{w['channel']} at "
            f"{w['time_s']:.2f} s), sampling error {res['sampling_rel_err']:.4f}, allowed "
            f"{res['allowed_rel_err']:.4f}: {'PASS' if res['passed'] else 'FAIL'}"
        )
        for k, v in res["per_channel"].items():
            print(f"  {k}: {v:.4f}")
    return EXIT_OK if res["passed"] else EXIT_FAILED


def _pem_single(ns: argparse.Namespace) -> int:
    from tstbi_ros.randomvib.pem import run_pem, write_outputs

    res = run_pem(_pem_case(ns))
    summary = res.summary()
    if ns.out:
        written = write_outputs(res, ns.out)
    if ns.json:
        print(jsonout.dumps(summary))
        return EXIT_OK
    c = summary["case"]
    print(
        f"PEM: {c['speed_kmh']:g} km/h, site {c['site']}, lateral PGA {c['pga_g']:g} g, "
        f"{summary['columns']} pseudo-excitations, {summary['seconds_run']:.1f} s"
    )
    for index, by_kind in summary["reliability"].items():
        text = ", ".join(f"{k} {v:.4f}" for k, v in by_kind.items())
        print(f"  reliability {index}: {text} (largest sigma {summary['max_sigma'][index]:.4g})")
    for name, spec in summary["spectra"].items():
        print(f"  {name}: dominant {spec['dominant_hz']:.2f} Hz, PSD peak {spec['peak_psd']:.3g}")
    bands = summary["irregularity_wavelengths_m"]
    print(
        "  irregularity wavelengths {:g}-{:g} m (Zeng et al. 2015); the core and the node "
        "sample {:g}-{:g} m".format(*bands["pem"], *bands["core_and_node"])
    )
    if ns.out:
        print(f"written: {', '.join(str(p) for p in written)}")
    return EXIT_OK


def _pem_sweep(ns: argparse.Namespace) -> int:
    import time

    from tstbi_ros.progress import bar
    from tstbi_ros.randomvib.sweep import (
        plot_sweep,
        run_sweep,
        sweep_cases,
        sweep_executor,
        write_csv,
    )

    cases = sweep_cases(ns.sweep, _pem_case(ns))
    out = Path(ns.out or f"out/pem-{ns.sweep}")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with (
        sweep_executor(ns.workers, ns.scheduler) as ex,
        bar(len(cases), f"pem sweep {ns.sweep}", "case") as b,
    ):
        rows = run_sweep(cases, ex, b.update)
    elapsed = time.perf_counter() - t0
    csv_path = out / f"sweep_{ns.sweep}.csv"
    write_csv(rows, csv_path)
    pngs = plot_sweep(ns.sweep, rows, out)
    doc = {"sweep": ns.sweep, "cases": len(rows), "seconds": elapsed, "csv": str(csv_path),
           "plots": [str(p) for p in pngs], "rows": rows}  # fmt: skip
    (out / f"sweep_{ns.sweep}.json").write_text(jsonout.dumps(doc))
    if ns.json:
        print(jsonout.dumps({k: v for k, v in doc.items() if k != "rows"}))
    else:
        print(f"{len(rows)} cases in {elapsed:.0f} s -> {csv_path}, {', '.join(map(str, pngs))}")
    return EXIT_OK


def _pem_zeng2015(ns: argparse.Namespace) -> int:
    """Tables 4-5 of Zeng et al. 2015 reproduced (``randomvib/reconcile.py``)."""
    import time

    from tstbi_ros.progress import bar
    from tstbi_ros.randomvib.reconcile import reproduce_case, reproduction_cases, summarise
    from tstbi_ros.randomvib.sweep import sweep_executor

    cases = reproduction_cases(quick=ns.quick)
    t0 = time.perf_counter()
    with (
        sweep_executor(ns.workers, ns.scheduler) as ex,
        bar(len(cases), "Zeng et al. 2015 Tables 4-5", "crossing") as b,
    ):
        futures = [ex.submit(reproduce_case, c) for c in cases]
        rows = []
        for fut in futures:
            rows.append(fut.result())
            b.update(1)
    doc = {"cases": len(rows), "quick": ns.quick, "seconds": time.perf_counter() - t0,
           "summary": summarise(rows), "rows": rows}  # fmt: skip
    if ns.out:
        out = Path(ns.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "zeng2015_tables_4_5.json").write_text(jsonout.dumps(doc))
    if ns.json:
        print(jsonout.dumps(doc))
        return EXIT_OK
    print(_zeng2015_text(doc))
    return EXIT_OK


def _zeng2015_text(doc: dict) -> str:
    from tstbi_ros.randomvib.reconcile import CONVENTIONS

    def rng(v: list[float], fmt: str) -> str:
        a, b = (format(x, fmt) for x in v)
        return a if a == b else f"{a}-{b}"

    s = doc["summary"]
    lines = [
        f"Zeng et al. 2015 Tables 4-5 (case A), site II, DBGA 0.15 g: {doc['cases']} crossings "
        f"in {doc['seconds']:.0f} s{' (quick: not figures to quote)' if doc['quick'] else ''}",
        "  quantity: DVF ours | paper (Hz); PSD peak ours (one-sided per Hz) | paper (as "
        "printed); ratio",
    ]
    for name, q in s["quantities"].items():
        lines.append(
            f"  {name}: {rng(q['ours_hz'], '.2f')} | {rng(q['paper_hz'], '.2f')} Hz; "
            f"{rng(q['ours_peak'], '.3g')} | {rng(q['paper_peak'], '.3g')}; "
            f"x{rng(q['ratio'], '.3g')}"
        )
    lines.append("  transfers (free of the PSD convention where both PSDs are one source's):")
    for name, t in s["transfers"].items():
        if name.startswith("track"):
            text = ", ".join(f"{c} x{rng(t[c], '.3g')}" for c in CONVENTIONS)
            lines.append(f"  {name}: ours / paper if the paper's PSD is {text}")
            continue
        line = f"  {name}: ours {rng(t['ours'], '.3g')}, paper {rng(t['paper'], '.3g')}, "
        line += f"ratio x{rng(t['ratio'], '.3g')}"
        if "ours_equivalent_damping" in t:
            by = t["paper_equivalent_damping_by_convention"]
            line += (
                f"; single-mode damping ours {rng(t['ours_equivalent_damping'], '.3f')}, "
                f"the paper's {rng(t['paper_equivalent_damping'], '.3f')} (its input and "
                f"output of one convention) to {rng(by['two-sided per rad/s'], '.3f')} (its "
                "output two-sided per rad/s against an input one-sided per Hz)"
            )
        lines.append(line)
    return "\n".join(lines)


QUICK_TABLE: dict[str, Any] = {
    "speeds_kmh": (250.0, 300.0),
    "pga_g": (0.0, 0.1, 0.2),
    "sites": ("II",),
    "cars": ("motor", "trailer"),
    "irregularity_bins": 8,
    "ground_bins": 8,
    "ground_dense_bins": 8,
    "seconds": 2.5,
}


def _pem_table(ns: argparse.Namespace) -> int:
    """The instant-advice table of the bridge and consist (``randomvib/table.py``)."""
    import math
    from dataclasses import replace

    from tstbi_ros.progress import bar
    from tstbi_ros.randomvib.sweep import sweep_executor
    from tstbi_ros.randomvib.table import TableSpec, build_table
    from tstbi_ros.safety.policy import load_policy

    spec = TableSpec(
        cars=_pem_cars(ns),
        pier_height_m=ns.pier_height,
        limit_set=ns.limit_set,
        reliability_target=load_policy().indices.reliability_target,
    )
    if ns.quick:  # a check of the machinery, not a table to advise on
        spec = replace(spec, **QUICK_TABLE)
    cases = spec.cases()
    out = Path(ns.out or "out/pem-table/instant_table.json")
    with (
        sweep_executor(ns.workers, ns.scheduler) as ex,
        bar(len(cases), "instant table", "crossing") as b,
    ):
        table = build_table(spec, ex, b.update)
    digest = table.write(out)
    targets = table.target_speeds_kmh(spec.reliability_target)
    doc = {
        "table": str(out),
        "sha256": digest,
        "crossings": len(cases),
        "seconds": table.seconds,
        "target_speed_kmh": {
            site: dict(zip((f"{g:g}" for g in table.pga_g), targets[s].tolist(), strict=True))
            for s, site in enumerate(table.sites)
        },
    }
    if ns.json:
        print(jsonout.dumps(doc))
        return EXIT_OK
    print(f"instant table {out} (sha256 {digest[:12]}): {len(cases)} crossings")
    for s, site in enumerate(table.sites):
        row = ", ".join(
            f"{g:g} g {'-' if math.isnan(v) else f'{v:.0f}'}"
            for g, v in zip(table.pga_g, targets[s], strict=True)
        )
        print(f"  site {site}: highest speed meeting R >= {spec.reliability_target}: {row}")
    return EXIT_OK


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    """Random vibration by PEM: one case, the Monte Carlo check, or a sweep."""
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.randomvib.pem import DivergedCase

    for name, value, lo, hi in (
        ("--speed", ns.speed, 1.0, 500.0),
        ("--pga", ns.pga, 0.0, 1.0),
        ("--pier-height", ns.pier_height if ns.pier_height is not None else 20.0, 2.0, 200.0),
    ):
        if not (lo <= value <= hi):
            print(f"tstbi pem: {name} {value} is outside {lo}-{hi}", file=sys.stderr)
            return EXIT_USAGE
    try:
        if ns.check_mc:
            return _pem_check(ns)
        if ns.sweep:
            return _pem_sweep(ns)
        if ns.table:
            return _pem_table(ns)
        if ns.zeng2015:
            return _pem_zeng2015(ns)
        return _pem_single(ns)
    except (DataFileError, ValueError) as e:
        print(f"tstbi pem: {e}", file=sys.stderr)
        return EXIT_USAGE
    except DivergedCase as e:
        print(f"tstbi pem: {e}", file=sys.stderr)
        return EXIT_FAILED
