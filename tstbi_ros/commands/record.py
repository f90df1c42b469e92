"""``tstbi record``: record topics to a rosbag2 MCAP bag (the recorder node)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("record", help="record topics to a rosbag2 MCAP bag")
    p.add_argument("-o", "--output", type=Path, required=True, help="bag folder to create")
    p.add_argument("topics", nargs="*", help="topics (default: all)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.ros.nodes import run_node
    from tstbi_ros.ros.params import parameter_arguments

    params = {"output": str(ns.output), "topics": list(ns.topics), "overwrite": ns.overwrite}
    if Path(ns.output).exists() and not ns.overwrite:
        print(
            f"error: {ns.output}: already exists; refusing to overwrite a bag (use --overwrite)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    user = extra[1:]  # the user's own --ros-args
    return run_node("recorder", ["--ros-args", *parameter_arguments(params), *user])
