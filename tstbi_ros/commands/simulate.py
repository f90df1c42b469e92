"""``tstbi simulate``: one crossing of the bridge, its time histories and peaks
(:mod:`tstbi_ros.simulate`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_FAILED, EXIT_OK, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("simulate", help="one crossing of the bridge: time histories, peaks")
    p.add_argument("scenario", type=Path, help="simulation scenario TOML (see README)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
