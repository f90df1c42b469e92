"""``tstbi modes``: natural frequencies of the bridge with its track."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_OK, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("modes", help="natural frequencies of the bridge with its track")
    p.add_argument(
        "--json", action="store_true", help="a list of {frequency_hz, direction, component}"
    )
    p.add_argument("--count", type=int, default=30, help="how many of the lowest modes")
    p.add_argument("--bridge", type=Path, help="bridge TOML (default: the embedded one)")
    p.add_argument("--track", type=Path, help="track TOML (default: the embedded one)")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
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
    rows: list[dict[str, Any]] = [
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
