"""The ``tstbi`` command.

Exit codes: 0 success; 1 a node or run failed; 2 bad command line, configuration or
parameter; 3 bad input data (a bag or record file that cannot be read).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_DATA, EXIT_FAILED, EXIT_OK, EXIT_USAGE


def _ros_args(params: dict) -> list[str]:
    args = ["--ros-args"]
    for key, value in params.items():
        args += ["-p", f"{key}:={json.dumps(value)}"]
    return args


def _cmd_node(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.ros.nodes import NODE_KINDS, run_node

    if ns.help:
        if not ns.name:
            ns.print_help()
            return EXIT_OK
        from tstbi_ros.ros.nodes import node_class
        from tstbi_ros.ros.params import describe_parameters

        if ns.name not in NODE_KINDS:
            print(f"error: no node {ns.name!r}; nodes: {', '.join(sorted(NODE_KINDS))}")
            return EXIT_USAGE
        cls = node_class(ns.name)
        print(f"tstbi node {ns.name} --ros-args -p NAME:=VALUE ...\n")
        print(((cls.__module__ and sys.modules[cls.__module__].__doc__) or "").strip() + "\n")
        print(describe_parameters(cls.PARAMETERS))
        return EXIT_OK
    if ns.list or not ns.name:
        print("\n".join(sorted(NODE_KINDS)))
        return EXIT_OK if ns.list else EXIT_USAGE
    return run_node(ns.name, extra)


def _cmd_launch(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.ros.launch_config import LaunchConfigError, load_launch_config, with_keys_dir
    from tstbi_ros.ros.launcher import Launcher, run_single_process
    from tstbi_ros.ros.nodes import NODE_KINDS, node_class
    from tstbi_ros.ros.params import ParameterError, validate_parameters

    def declares_keys(kind: str) -> bool:
        return any(p.name == "keys_dir" for p in node_class(kind).PARAMETERS)

    try:
        config = with_keys_dir(load_launch_config(ns.config, set(NODE_KINDS)), declares_keys)
        for spec in config.nodes:  # every parameter checked before any node starts
            validate_parameters(
                f"{config.source}: node {spec.name!r} ({spec.kind})",
                node_class(spec.kind).PARAMETERS,
                spec.parameters,
            )
    except (LaunchConfigError, ParameterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if ns.single_process:
        return run_single_process(config)
    return Launcher(config).run()


def _cmd_record(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.ros.nodes import run_node

    params = {"output": str(ns.output), "topics": list(ns.topics), "overwrite": ns.overwrite}
    if Path(ns.output).exists() and not ns.overwrite:
        print(
            f"error: {ns.output}: already exists; refusing to overwrite a bag (use --overwrite)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    return run_node("recorder", _ros_args(params) + extra[1:])  # extra: the user's --ros-args


def _cmd_play(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.bag.errors import BagError
    from tstbi_ros.bag.reader import BagReader
    from tstbi_ros.ros.msgtypes import message_class
    from tstbi_ros.ros.nodes import run_node

    try:  # validate here, so a bad bag or a type not installed is a data error, said clearly
        reader = BagReader(ns.bag)
        for info in reader.topics.values():
            message_class(info.type)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    if reader.truncated:
        expected = reader.metadata.message_count if reader.metadata else None
        missing = (
            f"{expected - reader.message_count} of {expected} messages are missing"
            if expected and expected > reader.message_count
            else "how many messages are missing is unknown (no complete metadata)"
        )
        print(
            f"warning: {ns.bag} is truncated: {missing}; `tstbi bag reindex {ns.bag}` "
            "restores its index",
            file=sys.stderr,
        )
        if not ns.allow_truncated:
            print("error: not playing a truncated bag (use --allow-truncated)", file=sys.stderr)
            return EXIT_DATA
    params = {
        "bag": str(ns.bag),
        "rate": float(ns.rate),
        "fast": ns.fast,
        "topics": list(ns.topics or []),
        "clock_hz": float(ns.clock or 0.0),
        "start_offset_s": float(ns.start_offset),
        "loops": int(ns.loop),
    }
    if ns.clock is not None and ns.clock <= 0:
        print("tstbi play: --clock HZ must be > 0", file=sys.stderr)
        return EXIT_USAGE
    if ns.start_offset < 0 or ns.loop < 0:
        print("tstbi play: --start-offset and --loop must be >= 0", file=sys.stderr)
        return EXIT_USAGE
    return run_node("player", _ros_args(params))


def _iso(ns_time: int) -> str:
    from tstbi_ros.utc import iso_utc_ns

    return iso_utc_ns(ns_time)


def bag_summary(reader) -> dict:
    scans = reader.scans
    return {
        "path": str(reader.path),
        "files": [str(s.path) for s in scans],
        "complete": not reader.truncated,
        "truncated_at_byte": [s.truncated_at for s in scans if s.truncated_at is not None],
        "message_count": reader.message_count,
        "start_ns": reader.start_ns,
        "end_ns": reader.end_ns,
        "duration_s": (reader.end_ns - reader.start_ns) * 1e-9,
        "topics": [
            {"name": t.name, "type": t.type, "count": t.message_count, "type_hash": t.type_hash}
            for t in reader.topics.values()
        ],
    }


def _cmd_bag(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.bag.errors import BagError
    from tstbi_ros.bag.reader import BagReader
    from tstbi_ros.bag.reindex import reindex

    try:
        reader = reindex(ns.bag) if ns.bag_command == "reindex" else BagReader(ns.bag)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    summary = bag_summary(reader)
    if getattr(ns, "json", False):
        print(jsonout.dumps(summary))
        return EXIT_OK
    print(f"Bag:        {summary['path']}")
    print(f"Files:      {', '.join(Path(f).name for f in summary['files'])}")
    if reader.truncated:
        print(
            f"State:      TRUNCATED (read up to byte {summary['truncated_at_byte']}; "
            "`tstbi bag reindex` restores it)"
        )
    print(f"Duration:   {summary['duration_s']:.3f} s")
    if reader.message_count:
        print(f"Start:      {_iso(reader.start_ns)} ({reader.start_ns} ns)")
        print(f"End:        {_iso(reader.end_ns)} ({reader.end_ns} ns)")
    print(f"Messages:   {summary['message_count']}")
    print("Topics:")
    width = max((len(t["name"]) for t in summary["topics"]), default=0)
    for t in summary["topics"]:
        print(f"  {t['name']:<{width}}  {t['type']:<32} {t['count']:>8} msgs")
    return EXIT_OK


def _cmd_gm(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.groundmotion.embedded import embedded_files
    from tstbi_ros.groundmotion.errors import GroundMotionError
    from tstbi_ros.groundmotion.readers import read_components
    from tstbi_ros.groundmotion.report import component_summary, station_summaries

    files: list[Path] = []
    try:
        for name in ns.files:
            files.extend(embedded_files(name[1:]) if name.startswith("@") else [Path(name)])
        components = [
            c
            for f in files
            for c in read_components(
                f, units=ns.units, inventory=ns.inventory, station=ns.station, several=True
            )
        ]
    except GroundMotionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    if ns.gm_command == "plot":
        from tstbi_ros.groundmotion.plot import plot_components

        print(plot_components(components, Path(ns.output), arias=ns.arias, spectrum=ns.spectrum))
        return EXIT_OK
    summaries = [component_summary(c) for c in components]
    stations = station_summaries(components)
    for s in summaries + stations:
        for text in s["warnings"]:
            where = s.get("file") or f"station {s['station']}"
            print(f"warning: {where}: {text}", file=sys.stderr)
    if ns.json:
        print(jsonout.dumps({"components": summaries, "stations": stations}))
        return EXIT_OK
    print("(PGA, Arias and JMA intensity of each record with its mean removed; times in UTC)")
    for s in summaries:
        print(f"{s['file']}")
        print(
            f"  station {s['station']}, component {s['component']} ({s['orientation']}), "
            f"units in file: {s['original_units']}"
        )
        print(f"  {s['samples']} samples, dt {s['dt_s']:g} s, duration {s['duration_s']:.4g} s")
        start = s["start_time"]
        print(f"  start {start}" if start else "  start time: not in the file")
        if s["gaps"]:
            print(
                f"  {len(s['gaps'])} gap(s), {s['gap_samples']} samples missing (NaN, flagged "
                "GAP; not integrated):"
            )
            for g in s["gaps"]:
                at = f", {g['start_utc']}" if g["start_utc"] else ""
                print(
                    f"    {g['samples']} samples ({g['duration_s']:g} s) from sample "
                    f"{g['first_sample']} (t {g['start_s']:g} s{at})"
                )
        else:
            print("  no gaps")
        print(
            f"  PGA {s['pga_mps2']:.4g} m/s^2 = {s['pga_g']:.4g} g; Arias intensity "
            f"{s['arias_intensity_mps']:.4g} m/s; JMA intensity (this component) "
            f"{s['jma_intensity']:.2f} [{s['jma_class']}]; mean removed "
            f"{s['mean_removed_mps2']:.3g} m/s^2"
        )
        for text in s["warnings"]:
            print(f"  WARNING: {text}")
    for st in stations:
        print(
            f"station {st['station']}: JMA instrumental intensity (3 components) "
            f"{st['jma_intensity']:.2f} [{st['jma_class']}]"
        )
        for text in st["warnings"]:
            print(f"  WARNING: {text}")
    return EXIT_OK


def _cmd_keys(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.security.errors import KeyFileError
    from tstbi_ros.security.keys import create_keys

    def names(text: str) -> list[str]:
        return [n.strip() for n in text.split(",") if n.strip()]

    stations = names(ns.stations)
    if not stations:
        from tstbi_ros.groundmotion.scenario import load_layout

        stations = [s.station_id for s in load_layout(ns.scenario or None).stations]
    try:
        written = create_keys(
            ns.dir, stations=stations, trains=names(ns.trains), operators=names(ns.operators)
        )
    except KeyFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    for path in written:
        print(path)
    print(
        f"{len(written)} keys in {ns.dir} (0600): give the folder to the nodes as keys_dir, "
        "each operator's file to that operator only"
    )
    return EXIT_OK


def _cmd_warm(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.numba_cache import kernel_cache_dir
    from tstbi_ros.warmup import warm_caches

    times = warm_caches(force=ns.force)
    where = kernel_cache_dir().parent
    if not times:
        print(f"the caches in {where} are warm already (--force to warm them again)")
    else:
        print(
            f"caches in {where} warmed: " + ", ".join(f"{k} {v:.1f} s" for k, v in times.items())
        )
    return EXIT_OK


def _cmd_modes(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.model.modes import natural_modes
    from tstbi_ros.model.params import load_bridge, load_track
    from tstbi_ros.model.structure import build_structure

    try:
        structure = build_structure(load_bridge(ns.bridge), load_track(ns.track))
    except DataFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    modes = natural_modes(structure, ns.count)
    rows = [
        {
            "frequency_hz": round(m.frequency_hz, 4),
            "direction": m.direction,
            "component": m.component,
            "energy_shares": {k: round(v, 3) for k, v in sorted(m.energy_shares.items())},
        }
        for m in modes
    ]
    if ns.json:
        print(jsonout.dumps(rows))
        return EXIT_OK
    print(f"{structure.n_dofs} DOFs; the {len(rows)} lowest modes")
    print(f"{'#':>3} {'f (Hz)':>9}  {'direction':<10} {'component':<9} kinetic energy shares")
    for i, r in enumerate(rows, 1):
        shares = ", ".join(f"{k} {v:.2f}" for k, v in r["energy_shares"].items())
        print(
            f"{i:>3} {r['frequency_hz']:>9.3f}  {r['direction']:<10} {r['component']:<9} {shares}"
        )
    return EXIT_OK


def _cmd_simulate(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.groundmotion.errors import GroundMotionError
    from tstbi_ros.model.simulation import DivergedError
    from tstbi_ros.simulate import simulate_file

    try:
        result = simulate_file(ns.scenario, ns.out)
    except (DataFileError, GroundMotionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except DivergedError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    s = result.summary
    print(jsonout.dumps(s))
    print(f"wrote {Path(ns.out) / 'time_histories.npz'} and {Path(ns.out) / 'summary.json'}")
    return EXIT_OK


def _cmd_check(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.safety.calibration import calibration

    if ns.paths < 100:
        print("tstbi check reliability: --paths must be >= 100", file=sys.stderr)
        return EXIT_USAGE
    res = calibration(n_paths=ns.paths, quick=ns.quick)
    if ns.json:
        print(jsonout.dumps(res))
        return EXIT_OK
    print(f"{res['estimator']}; {res['paths_per_case']} paths per case, horizon 5 s")

    def signed(v: float | None) -> str:
        return "none (no bin >= 0.9)" if v is None else f"{v:+.4f}"

    for case in res["cases"]:
        print(f"{case['case']}: {case['unknown']} of {case['predictions']} predictions unknown")
        for b in case["bins"]:
            lo, hi = b["interval95"]
            print(
                f"  predicted R in [{b['bin'][0]:.3g}, {b['bin'][1]:.3g}): "
                f"mean {b['predicted']:.4f}, survived {b['observed']:.4f} "
                f"[{lo:.4f}, {hi:.4f}] of {b['count']}"
            )
    print(
        f"worst margin (observed - predicted, bins >= 0.9): {signed(res['worst_margin'])}; "
        f"against the 95 % upper bound {signed(res['worst_margin_upper95'])}"
        f" ({'conservative' if res['conservative'] else 'NOT conservative'})"
    )
    print(
        "for information, modulated processes without their modulation function: worst "
        f"margin {signed(res['modulation_unknown_worst_margin'])}"
    )
    pt = res["point_estimate"]
    print(
        f"the point estimate (no bound; the safety node runs the {res['node_estimator']} "
        f"estimator): worst margin {signed(pt['worst_margin'])}, against the 95 % upper bound "
        f"{signed(pt['worst_margin_upper95'])}"
    )
    return EXIT_OK


def _pem_cars(ns: argparse.Namespace) -> tuple[str, ...] | None:
    """``--cars K,K``: the car kinds front to back (None: the consist file's)."""
    return tuple(c.strip() for c in ns.cars.split(",") if c.strip()) if ns.cars else None


def _pem_case(ns: argparse.Namespace):
    from tstbi_ros.randomvib.pem import PemCase

    cars = _pem_cars(ns)
    return PemCase(
        speed_kmh=ns.speed,
        site=ns.site,
        pga_g=ns.pga,
        pier_height_m=ns.pier_height,
        cars=cars,
        irregularity=not ns.no_irregularity,
    )


def _cmd_pem(ns: argparse.Namespace, extra: list[str]) -> int:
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
        return _pem_single(ns)
    except (DataFileError, ValueError) as e:
        print(f"tstbi pem: {e}", file=sys.stderr)
        return EXIT_USAGE
    except DivergedCase as e:
        print(f"tstbi pem: {e}", file=sys.stderr)
        return EXIT_FAILED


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


QUICK_TABLE = {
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


def _cmd_demo(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.demo import run_demo

    return run_demo(Path(ns.out))


def _cmd_report(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.report import write_report

    bag = Path(ns.bag)
    if not bag.exists():
        print(f"error: {bag}: no such bag", file=sys.stderr)
        return EXIT_DATA
    try:
        page = write_report(bag, Path(ns.output))
    except Exception as exc:  # rosbags raises its own types for unreadable bags
        print(f"error: {bag}: cannot be read as a bag: {exc}", file=sys.stderr)
        return EXIT_DATA
    print(page)
    return EXIT_OK


def _cmd_replay(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.replay.check import parse_overrides, replay
    from tstbi_ros.replay.run_spec import ReplayError

    bag = Path(ns.bag)
    if not bag.is_dir():
        print(f"error: {bag}: no such bag folder", file=sys.stderr)
        return EXIT_DATA
    log = (lambda text: print(text, file=sys.stderr)) if ns.json else print
    try:
        code, summary = replay(
            bag,
            bless=ns.bless,
            tolerance=ns.tolerance,
            overrides=parse_overrides(ns.param or []),
            keep=ns.keep,
            out=log,
        )
    except (ReplayError, DataFileError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    if ns.json:
        print(jsonout.dumps(summary))
    return code


def _cmd_bags(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.replay.run_spec import ReplayError
    from tstbi_ros.replay.suite import load_suite, make_bag

    suite_file = Path(ns.suite)
    try:
        suite = load_suite(suite_file)
    except DataFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    if ns.bags_command == "list":
        for b in suite:
            print(f"{b.name:<22} {b.shows}")
        return EXIT_OK
    known = {b.name: b for b in suite}
    unknown = [n for n in ns.names if n not in known]
    if unknown:
        print(f"error: {suite_file}: no bag {', '.join(unknown)}", file=sys.stderr)
        return EXIT_USAGE
    try:
        for name in ns.names or list(known):
            make_bag(known[name], suite_file.parent)
    except (ReplayError, DataFileError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    return EXIT_OK


def _cmd_pipeline(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.pipeline import run_pipeline

    if (
        ns.speed <= 0
        or (ns.pga is not None and ns.pga <= 0)
        or (ns.duration is not None and not ns.duration > 0)
    ):
        print("tstbi pipeline: --speed, --pga and --duration must be > 0", file=sys.stderr)
        return EXIT_USAGE
    safety_params: dict[str, str] = {}
    if ns.no_instant_table:
        safety_params["instant_table"] = "none"
    if ns.policy is not None:
        from tstbi_ros.safety.policy import load_policy

        try:
            load_policy(ns.policy)  # refused here, before any node starts
        except DataFileError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_DATA
        safety_params["policy_file"] = str(ns.policy.resolve())
    return run_pipeline(
        Path(ns.out),
        record=ns.record,
        pga_g=ns.pga,
        speed_kmh=ns.speed,
        open_loop=ns.open_loop,
        scenario_name=ns.scenario,
        safety_params=safety_params or None,
        duration_s=ns.duration,
    )


def _cmd_closed_loop(ns: argparse.Namespace, extra: list[str]) -> int:
    import math

    from tstbi_ros.groundmotion.scenario import format_input_peaks
    from tstbi_ros.safety.closed_loop import compare_loops

    if ns.speed <= 0 or (ns.pga is not None and ns.pga <= 0):
        print("tstbi closed-loop: --speed and --pga must be > 0", file=sys.stderr)
        return EXIT_USAGE
    pga = ns.pga if (ns.pga is not None or ns.record) else 0.3
    res = compare_loops(
        ns.record,
        pga,
        ns.speed,
        scenario=ns.scenario,
        lookahead=not ns.no_lookahead,
        brake_from_s=ns.brake_from if ns.brake_from is not None else math.inf,
        instant_table=not ns.no_instant_table,
    )
    if ns.json:
        print(jsonout.dumps(res))
        return 0
    print(
        f"scenario {res['scenario']}: {res['record']}{f' at {pga:g} g' if pga else ''}, "
        f"{ns.speed:g} km/h from {res['start_m']:.0f} m"
        + (f" ({res['approach_length_m']:.0f} m of approach)" if res["approach_length_m"] else "")
        + "; decisions at once (no compute latency)"
        + (f"; emergency braking ordered at {ns.brake_from:g} s" if ns.brake_from else "")
    )
    print(format_input_peaks(res["input_peak_mps2"]))
    print(res["instant_table"])
    for name in ("open_loop", "closed_loop"):
        r = res[name]
        instant = {i["model_time_s"]: i["target_kmh"] for i in r["instant"]}
        print(
            f"{name.replace('_', ' ')}: until model time {r['end_s']:.2f} s, speed at the end "
            f"{r['final_speed_kmh']:.1f} km/h"
        )
        for la in r["lookaheads"]:
            tried = ", ".join(
                f"{w['speed_kmh']:.0f} km/h {'safe' if w['safe'] else 'unsafe'} "
                f"({100 * w['peak_ratio']:.0f} %)"
                for w in la["what_ifs"]
            )
            table = instant.get(la["model_time_s"])
            print(
                f"  look-ahead t {la['model_time_s']:6.2f} s at {la['speed_kmh']:.0f} km/h: "
                f"target {la['target_kmh']:.0f} km/h [{tried}]"
                + (f"; instant table {table:.0f} km/h" if table is not None else "")
            )
        for a in r["advisories"]:
            tgt = a["target_speed_kmh"]
            tgt = "" if math.isnan(tgt) else f" -> {tgt:.0f} km/h"
            print(f"  t {a['model_time_s']:6.2f} s  {a['level']}{tgt}: {a['reason']}")
    print(f"{'peak / limit':<26}{'open loop':>10}{'closed loop':>13}")
    for k, v in res["open_loop"]["peak_ratios"].items():
        c = res["closed_loop"]["peak_ratios"][k]
        print(f"{k:<26}{100 * v:>9.1f}%{100 * c:>12.1f}%")
    return 0


def _cmd_bench(ns: argparse.Namespace, extra: list[str]) -> int:
    if ns.live:
        from tstbi_ros.bench.live import run_live_bench

        return run_live_bench(as_json=ns.json, seconds=ns.seconds or 20.0)
    if ns.faults:
        from tstbi_ros.bench.faults import run_faults_bench

        return run_faults_bench(as_json=ns.json, runs=ns.runs)
    if ns.memory:
        from tstbi_ros.bench.memory import run_memory_bench

        return run_memory_bench(as_json=ns.json, seconds=ns.seconds)
    if ns.decision:
        from tstbi_ros.bench.decision import run_decision_bench

        return run_decision_bench(as_json=ns.json, runs=ns.runs)
    if ns.peaks:
        from tstbi_ros.bench.peaks import run_peaks_bench

        return run_peaks_bench(as_json=ns.json)
    if ns.stream:
        from tstbi_ros.bench.stream import run_stream_bench

        return run_stream_bench(as_json=ns.json, seconds=ns.seconds)
    if ns.pipeline:
        from tstbi_ros.bench.pipeline import run_pipeline_bench

        return run_pipeline_bench(
            as_json=ns.json,
            seconds=ns.seconds,
            block_samples=ns.block_samples,
            lookahead=ns.lookahead,
            lookahead_workers=ns.lookahead_workers,
        )
    if not ns.transport:
        from tstbi_ros.bench.model import run_model_bench

        return run_model_bench(as_json=ns.json, dt_s=ns.dt)
    from tstbi_ros.bench.transport import run_transport_bench

    return run_transport_bench(as_json=ns.json, seconds=ns.seconds)


def _version() -> str:
    """The installed distribution's version (pyproject.toml is its one source)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tstbi_ros")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tstbi",
        description="tstbi: railway earthquake safety on a bridge - ground motion, the "
        "train-track-bridge model and the safety advice as ROS 2 nodes, and their tools.",
        epilog="Exit codes: 0 success; 1 a node or run failed; 2 bad command line, "
        "configuration or parameter; 3 bad input data.",
    )
    parser.add_argument("--version", action="version", version=f"tstbi_ros {_version()}")
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress bars (they show only on a terminal anyway)",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser(
        "node", help="run one node: tstbi node NAME --ros-args -p key:=value", add_help=False
    )
    p.add_argument("name", nargs="?", help="the node kind (--list names them)")
    p.add_argument("--list", action="store_true", help="list the nodes")
    p.add_argument(
        "-h", "--help", action="store_true", help="this help; with NAME: the node's parameters"
    )
    p.set_defaults(func=_cmd_node, print_help=p.print_help)

    p = sub.add_parser("launch", help="start the nodes of a launch file")
    p.add_argument("config", type=Path, help="launch file (TOML): the nodes and their parameters")
    p.add_argument(
        "--single-process", action="store_true", help="all nodes in one process and one executor"
    )
    p.set_defaults(func=_cmd_launch)

    p = sub.add_parser("record", help="record topics to a rosbag2 MCAP bag")
    p.add_argument("-o", "--output", type=Path, required=True, help="bag folder to create")
    p.add_argument("topics", nargs="*", help="topics (default: all)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    p.set_defaults(func=_cmd_record)

    p = sub.add_parser("play", help="republish a bag")
    p.add_argument("bag", type=Path, help="bag folder (rosbag2 layout) or .mcap file")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--rate", type=float, default=1.0, help="speed factor")
    group.add_argument(
        "--fast", action="store_true", help="as fast as subscribers acknowledge, losing none"
    )
    p.add_argument("--topics", nargs="+", help="play only these topics (default: all)")
    p.add_argument(
        "--allow-truncated", action="store_true", help="play what a truncated bag still holds"
    )
    p.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=100.0,
        help="publish /clock with the bag's time at up to HZ per second of bag time (100)",
    )
    p.add_argument("--start-offset", type=float, default=0.0, help="skip the first S seconds")
    p.add_argument(
        "--loop",
        type=int,
        nargs="?",
        const=0,
        default=1,
        help="play N times (without N: until stopped); /clock keeps increasing",
    )
    p.set_defaults(func=_cmd_play)

    p = sub.add_parser("bag", help="inspect or repair bags")
    bag_sub = p.add_subparsers(dest="bag_command", required=True)
    q = bag_sub.add_parser("info", help="topics, types, counts, duration, start/end")
    q.add_argument("bag", type=Path, help="bag folder (rosbag2 layout) or .mcap file")
    q.add_argument("--json", action="store_true", help="as one JSON object")
    q = bag_sub.add_parser("reindex", help="rebuild summary and metadata of a crashed bag")
    q.add_argument("bag", type=Path, help="bag folder whose MCAP file lost its summary")
    p.set_defaults(func=_cmd_bag)

    p = sub.add_parser(
        "report",
        help="a run report: PNG plots and one self-contained HTML page from a bag",
    )
    p.add_argument("bag", type=Path, help="a run's bag folder")
    p.add_argument("-o", "--output", type=Path, required=True, help="folder to write into")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser(
        "replay",
        help="run a regression bag's inputs through the nodes in lockstep and compare "
        "(--check) or rewrite (--bless) its outputs",
    )
    p.add_argument("bag", type=Path, help="regression bag folder (its inputs and outputs)")
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="compare with the recorded outputs")
    mode.add_argument("--bless", action="store_true", help="rewrite the bag's outputs")
    p.add_argument("--tolerance", type=Path, help="tolerance TOML (default: the packaged one)")
    p.add_argument(
        "--param",
        action="append",
        metavar="NODE.KEY=VALUE",
        help="override a node parameter of the bag's run (simulator, safety, train)",
    )
    p.add_argument("--keep", type=Path, help="keep the replay's outputs and log in this folder")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("bags", help="the regression suite of bags/suite.toml")
    bags_sub = p.add_subparsers(dest="bags_command", required=True)
    q = bags_sub.add_parser("list", help="the suite's bags and what each shows")
    q.add_argument("--suite", default="bags/suite.toml", help="the suite file (TOML)")
    q = bags_sub.add_parser("make", help="make (or remake) bags: inputs, then a blessed replay")
    q.add_argument("names", nargs="*", help="bags to make (default: all)")
    q.add_argument("--suite", default="bags/suite.toml", help="the suite file (TOML)")
    p.set_defaults(func=_cmd_bags)

    p = sub.add_parser("gm", help="ground-motion records: info, plot")
    gm_sub = p.add_subparsers(dest="gm_command", required=True)
    for name, text in (
        ("info", "samples, dt, PGA, Arias and JMA intensity per component"),
        ("plot", "PNG of the components"),
    ):
        q = gm_sub.add_parser(name, help=text)
        q.add_argument(
            "files",
            nargs="+",
            help="record files (AT2, K-NET, miniSEED/SAC, CSV); @NAME for an "
            "embedded record (e.g. @elcentro1940, @knet_test)",
        )
        q.add_argument(
            "--units", help="units of text/miniSEED/SAC samples (g, gal, m/s^2, counts)"
        )
        q.add_argument(
            "--inventory",
            type=Path,
            help="StationXML for miniSEED/SAC in counts: ObsPy removes the response to "
            "acceleration (pre-filter 0.02-0.05 Hz and 0.8-0.95 of Nyquist; an inventory "
            "with only a sensitivity: the sensitivity removed)",
        )
        q.add_argument(
            "--station",
            help="the station of a miniSEED/SAC file holding several (STA or NET.STA.LOC); "
            "default: every station, each reported",
        )
        if name == "info":
            q.add_argument("--json", action="store_true", help="as one JSON object")
        else:
            q.add_argument("-o", "--output", default="out/gm.png", help="PNG to write")
            q.add_argument(
                "--arias", action="store_true", help="add the Husid plot (Arias build-up)"
            )
            q.add_argument(
                "--spectrum",
                action="store_true",
                help="add the 5 %%-damped pseudo-acceleration response spectrum",
            )
    p.set_defaults(func=_cmd_gm)

    p = sub.add_parser("modes", help="natural frequencies of the bridge with its track")
    p.add_argument(
        "--json", action="store_true", help="a list of {frequency_hz, direction, component}"
    )
    p.add_argument("--count", type=int, default=30, help="how many of the lowest modes")
    p.add_argument("--bridge", type=Path, help="bridge TOML (default: the embedded one)")
    p.add_argument("--track", type=Path, help="track TOML (default: the embedded one)")
    p.set_defaults(func=_cmd_modes)

    p = sub.add_parser("keys", help="authentication keys for the nodes and operators")
    q = p.add_subparsers(dest="keys_command", required=True).add_parser(
        "create",
        help="write a new key per station source, train (its safety node) and operator into "
        "DIR (files 0600; existing keys are never overwritten)",
    )
    q.add_argument("dir", type=Path, help="the key folder (created 0700)")
    q.add_argument(
        "--stations",
        default="",
        help="station ids, comma separated (default: the stations of --scenario)",
    )
    q.add_argument(
        "--scenario", default="", help="ground-motion scenario TOML (default: the embedded one)"
    )
    q.add_argument("--trains", default="T1", help="train ids, comma separated")
    q.add_argument("--operators", default="dispatch", help="operator names, comma separated")
    q.set_defaults(func=_cmd_keys)

    p = sub.add_parser(
        "warm",
        help="compile the kernels and build the default modal basis into the on-disk caches "
        "now (a fresh machine's first run otherwise spends ~40 s of a core on them)",
    )
    p.add_argument("--force", action="store_true", help="warm them even if warmed already")
    p.set_defaults(func=_cmd_warm)

    p = sub.add_parser("simulate", help="one crossing of the bridge: time histories, peaks")
    p.add_argument("scenario", type=Path, help="simulation scenario TOML (see README)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "pipeline", help="one crossing: ground motion, simulator, safety, train, recorder"
    )
    p.add_argument("--record", help="a record file or @embedded (default: El Centro 1940)")
    p.add_argument(
        "--pga", type=float, help="scale the lateral component to this peak acceleration (g)"
    )
    p.add_argument("--speed", type=float, default=300.0, help="train speed (km/h)")
    p.add_argument("--open-loop", action="store_true", help="the train keeps its speed")
    p.add_argument(
        "--scenario",
        default="ground_motion",
        help="packaged scenario: ground_motion (default), early_warning, or release (a "
        "shaking that subsides: a STOP dispatch can release)",
    )
    p.add_argument(
        "--duration",
        type=float,
        help="model time to run (s; default: until the train has crossed at its speed)",
    )
    p.add_argument(
        "--no-instant-table", action="store_true", help="the safety node without its PEM table"
    )
    p.add_argument(
        "--policy",
        type=Path,
        help="advisory policy TOML for the safety node (default: the packaged policy.toml)",
    )
    p.add_argument("--out", required=True, help="output folder (bag, summary.json)")
    p.set_defaults(func=_cmd_pipeline)

    p = sub.add_parser(
        "closed-loop",
        help="the pipeline's crossing without ROS: open vs closed loop, decisions at once",
    )
    p.add_argument("--record", help="a record file or @embedded (default: El Centro 1940)")
    p.add_argument(
        "--pga", type=float, help="scale the lateral component to this peak acceleration (g)"
    )
    p.add_argument("--speed", type=float, default=300.0, help="train speed (km/h)")
    p.add_argument(
        "--scenario",
        default="ground_motion",
        help="packaged scenario: ground_motion (default) or early_warning",
    )
    p.add_argument("--no-lookahead", action="store_true", help="REDUCE_SPEED targets pending")
    p.add_argument(
        "--no-instant-table", action="store_true", help="without the packaged instant table"
    )
    p.add_argument(
        "--brake-from", type=float, help="oracle: emergency braking from this model time (s)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_closed_loop)

    p = sub.add_parser("check", help="calibration checks of the safety core")
    check_sub = p.add_subparsers(dest="check_command", required=True)
    q = check_sub.add_parser(
        "reliability",
        help="Monte Carlo calibration of the online first-passage reliability",
    )
    q.add_argument("--paths", type=int, default=2000, help="sample paths per case")
    q.add_argument("--quick", action="store_true", help="one barrier level (3 sigma)")
    q.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_check)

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
        help="the reduced Monte Carlo case; with --table a small table (2 cars, 2.5 s, 2 speeds)",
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
    p.add_argument("--limit-set", default="default", help="the table's limit set")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes")
    p.add_argument("--scheduler", default="", help="a dask.distributed scheduler address")
    p.add_argument("--out", default="", help="output folder")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_pem)

    from tstbi_ros.commands import evaluate

    evaluate.register(sub)

    p = sub.add_parser("demo", help="run the demo on its embedded default")
    p.add_argument("--out", default="out/demo", help="output folder")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser(
        "bench", help="benchmarks that print their figures (default: the reference scenario)"
    )
    p.add_argument(
        "--transport",
        action="store_true",
        help="cross-process GroundMotion latency and recorder throughput",
    )
    p.add_argument(
        "--pipeline",
        action="store_true",
        help="ground_motion -> simulator -> subscriber (and -> safety) latency at 200 Hz",
    )
    p.add_argument(
        "--memory", action="store_true", help="the simulator node's RSS over a long run"
    )
    p.add_argument(
        "--peaks",
        action="store_true",
        help="evaluated peak indices over records x lateral PGA x speed (the README's table)",
    )
    p.add_argument(
        "--decision",
        action="store_true",
        help="the demo and the early-warning pipeline, N runs each: time from the alert to "
        "the look-ahead's target, peaks over the limits, within limits",
    )
    p.add_argument(
        "--faults",
        action="store_true",
        help="fail-safe reaction times: each node's exit after SIGTERM, the train's STOP after "
        "the safety node's SIGKILL, the launcher's stop after the simulator's",
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="a SeedLink feed of 512-byte Steim-2 records on loopback: last sample -> block "
        "latency, and a server killed or silent mid-stream (noticed after, gaps in time)",
    )
    p.add_argument(
        "--runs", type=int, default=5, help="--decision, --faults: runs of each scenario"
    )
    p.add_argument(
        "--lookahead",
        choices=("process", "blocking", "none"),
        default="process",
        help="--pipeline: the safety node's look-ahead mode",
    )
    p.add_argument(
        "--lookahead-workers",
        type=int,
        default=0,
        help="--pipeline: the safety node's lookahead_workers (0: its default, the cores "
        "left; 2 or more: the parallel pool)",
    )
    p.add_argument(
        "--block-samples",
        type=int,
        default=1,
        help="--pipeline: samples per GroundMotion block (default 1)",
    )
    p.add_argument(
        "--stream",
        action="store_true",
        help="real-time pacing of the 3-station ground-motion stream (drift)",
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="length of the run (default 10 s transport, 60 s stream, 20 s live)",
    )
    p.add_argument(
        "--dt",
        type=float,
        default=None,
        help="the reference scenario's time step (s; default: the model's, 1 ms)",
    )
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, extra = argv[:i], argv[i:]
    ns = build_parser().parse_args(argv)
    if ns.quiet:
        from tstbi_ros.progress import set_quiet

        set_quiet(True)
    try:
        return ns.func(ns, extra)
    except KeyboardInterrupt:
        return EXIT_OK
