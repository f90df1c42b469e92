"""``tstbi pipeline``: the whole pipeline on real processes, recorded, summarised
(:mod:`tstbi_ros.pipeline`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_DATA, EXIT_USAGE


def register(sub) -> None:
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
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
