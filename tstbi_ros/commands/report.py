"""``tstbi report``: the HTML run report of a bag (:mod:`tstbi_ros.report`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_DATA, EXIT_OK


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="a run report: PNG plots and one self-contained HTML page from a bag",
    )
    p.add_argument("bag", type=Path, help="a run's bag folder")
    p.add_argument("-o", "--output", type=Path, required=True, help="folder to write into")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
