"""``tstbi line``: a whole line (:mod:`tstbi_ros.line`) - its file checked, and where each
train meets each bridge, in which ROS namespace."""

from __future__ import annotations

import argparse
import sys

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_DATA, EXIT_OK


def register(sub) -> None:
    p = sub.add_parser("line", help="a line of bridges, stations and trains: its plan")
    actions = p.add_subparsers(dest="line_action", required=True)
    plan = actions.add_parser(
        "plan",
        help="check a line file and print its bridges, stations and trains, and per train the "
        "bridges it meets (distance, time at line speed, the stations in each bridge's frame) "
        "and its namespace",
    )
    plan.add_argument("line", nargs="?", default=None, help="a line TOML (default: packaged)")
    plan.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.set_defaults(func=run)


def plan_doc(line) -> dict:
    from tstbi_ros.line.plan import meetings, namespace

    return {
        "name": line.name,
        "source": line.source,
        "length_m": line.length_m,
        "bridges": [
            {
                "id": b.bridge_id,
                "start_m": b.start_m,
                "end_m": b.end_m,
                "spans": b.spans,
                "span_length_m": b.span_length_m,
                "pier_height_m": b.pier_height_m,
                "bearing_lateral_stiffness_n_per_m": b.bearing_lateral_stiffness_n_per_m,
                "file": b.bridge_file,
            }
            for b in line.bridges
        ],
        "stations": [{"id": s.station_id, "chainage_m": s.chainage_m} for s in line.stations],
        "trains": [
            {
                "id": t.train_id,
                "namespace": namespace(t),
                "start_m": t.start_m,
                "speed_kmh": t.speed_kmh,
                "direction": "up" if t.direction > 0 else "down",
                "cars": list(t.cars),
                "length_m": t.length_m,
                "meets": [
                    {
                        "bridge": m.bridge.bridge_id,
                        "distance_m": m.distance_m,
                        "eta_s": m.eta_s,
                        "stations_local_m": dict(m.stations),
                    }
                    for m in meetings(line, t)
                ],
            }
            for t in line.trains
        ],
    }


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.line.line_file import load_line

    try:
        line = load_line(ns.line)
    except DataFileError as exc:
        print(f"tstbi line: {exc}", file=sys.stderr)
        return EXIT_DATA
    doc = plan_doc(line)
    if ns.json:
        print(jsonout.dumps(doc))
        return EXIT_OK
    print(f"line {line.name!r} ({line.source}): {line.length_m / 1000:g} km")
    for b in doc["bridges"]:
        print(
            f"  bridge {b['id']}: {b['start_m']:g}-{b['end_m']:g} m, {b['spans']} x "
            f"{b['span_length_m']:g} m spans, piers {b['pier_height_m']:g} m"
        )
    print("  stations: " + ", ".join(f"{s['id']} {s['chainage_m']:g} m" for s in doc["stations"]))
    for t in doc["trains"]:
        print(
            f"  train {t['id']} ({t['namespace']}): from {t['start_m']:g} m {t['direction']} "
            f"the line at {t['speed_kmh']:g} km/h, {t['length_m']:.1f} m"
        )
        for m in t["meets"]:
            frame = m["stations_local_m"]
            behind = min(frame.items(), key=lambda p: p[1])  # the farthest up the train's way
            print(
                f"    meets {m['bridge']} in {m['distance_m']:g} m ({m['eta_s']:.1f} s); in its "
                "frame (-0.5 to 10 km): "
                + ", ".join(f"{sid} {x:g} m" for sid, x in frame.items() if -500 <= x <= 1e4)
                + f"; up the line {behind[0]} {behind[1]:g} m"
            )
    return EXIT_OK
