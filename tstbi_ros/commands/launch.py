"""``tstbi launch FILE``: start the nodes of a launch file (:mod:`tstbi_ros.ros.launcher`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("launch", help="start the nodes of a launch file")
    p.add_argument("config", type=Path, help="launch file (TOML): the nodes and their parameters")
    p.add_argument(
        "--single-process", action="store_true", help="all nodes in one process and one executor"
    )
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
