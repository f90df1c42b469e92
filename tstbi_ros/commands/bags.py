"""``tstbi bags list|make``: the regression suite of ``bags/suite.toml``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_DATA, EXIT_OK, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("bags", help="the regression suite of bags/suite.toml")
    bags_sub = p.add_subparsers(dest="bags_command", required=True)
    q = bags_sub.add_parser("list", help="the suite's bags and what each shows")
    q.add_argument("--suite", default="bags/suite.toml", help="the suite file (TOML)")
    q = bags_sub.add_parser("make", help="make (or remake) bags: inputs, then a blessed replay")
    q.add_argument("names", nargs="*", help="bags to make (default: all)")
    q.add_argument("--suite", default="bags/suite.toml", help="the suite file (TOML)")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
