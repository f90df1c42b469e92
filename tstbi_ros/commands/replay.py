"""``tstbi replay --check|--bless``: a regression bag replayed in lockstep and compared
(:mod:`tstbi_ros.replay`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_DATA


def register(sub) -> None:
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
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
