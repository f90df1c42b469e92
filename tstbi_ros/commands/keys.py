"""``tstbi keys create``: the authentication keys of the nodes and operators."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_OK, EXIT_USAGE


def register(sub) -> None:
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
    q.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
