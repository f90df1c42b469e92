"""``tstbi closed-loop``: the decision loop without ROS, on the same core as the
nodes (:mod:`tstbi_ros.safety.closed_loop`)."""

from __future__ import annotations

import argparse
import sys

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser(
        "closed-loop",
        help="the pipeline's crossing without ROS: open vs closed loop, decisions at once",
    )
    p.add_argument("--record", help="a record file or @embedded (default: El Centro 1940)")
    p.add_argument(
        "--pga", type=float, help="scale the lateral component to this peak acceleration (g)"
    )
    p.add_argument("--speed", type=float, default=300.0, help="train speed (km/h)")
    p.add_argument(
        "--scenario",
        default="ground_motion",
        help="packaged scenario: ground_motion (default) or early_warning",
    )
    p.add_argument("--no-lookahead", action="store_true", help="REDUCE_SPEED targets pending")
    p.add_argument(
        "--no-instant-table", action="store_true", help="without the packaged instant table"
    )
    p.add_argument(
        "--brake-from", type=float, help="oracle: emergency braking from this model time (s)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    import math

    from tstbi_ros.groundmotion.scenario import format_input_peaks
    from tstbi_ros.safety.closed_loop import compare_loops

    if ns.speed <= 0 or (ns.pga is not None and ns.pga <= 0):
        print("tstbi closed-loop: --speed and --pga must be > 0", file=sys.stderr)
        return EXIT_USAGE
    pga = ns.pga if (ns.pga is not None or ns.record) else 0.3
    res = compare_loops(
        ns.record,
        pga,
        ns.speed,
        scenario=ns.scenario,
        lookahead=not ns.no_lookahead,
        brake_from_s=ns.brake_from if ns.brake_from is not None else math.inf,
        instant_table=not ns.no_instant_table,
    )
    if ns.json:
        print(jsonout.dumps(res))
        return 0
    print(
        f"scenario {res['scenario']}: {res['record']}{f' at {pga:g} g' if pga else ''}, "
        f"{ns.speed:g} km/h from {res['start_m']:.0f} m"
        + (f" ({res['approach_length_m']:.0f} m of approach)" if res["approach_length_m"] else "")
        + "; decisions at once (no compute latency)"
        + (f"; emergency braking ordered at {ns.brake_from:g} s" if ns.brake_from else "")
    )
    print(format_input_peaks(res["input_peak_mps2"]))
    print(res["instant_table"])
    for name in ("open_loop", "closed_loop"):
        r = res[name]
        instant = {i["model_time_s"]: i["target_kmh"] for i in r["instant"]}
        print(
            f"{name.replace('_', ' ')}: until model time {r['end_s']:.2f} s, speed at the end "
            f"{r['final_speed_kmh']:.1f} km/h"
        )
        for la in r["lookaheads"]:
            tried = ", ".join(
                f"{w['speed_kmh']:.0f} km/h {'safe' if w['safe'] else 'unsafe'} "
                f"({100 * w['peak_ratio']:.0f} %)"
                for w in la["what_ifs"]
            )
            table = instant.get(la["model_time_s"])
            print(
                f"  look-ahead t {la['model_time_s']:6.2f} s at {la['speed_kmh']:.0f} km/h: "
                f"target {la['target_kmh']:.0f} km/h [{tried}]"
                + (f"; instant table {table:.0f} km/h" if table is not None else "")
            )
        for a in r["advisories"]:
            tgt = a["target_speed_kmh"]
            tgt = "" if math.isnan(tgt) else f" -> {tgt:.0f} km/h"
            print(f"  t {a['model_time_s']:6.2f} s  {a['level']}{tgt}: {a['reason']}")
    print(f"{'peak / limit':<26}{'open loop':>10}{'closed loop':>13}")
    for k, v in res["open_loop"]["peak_ratios"].items():
        c = res["closed_loop"]["peak_ratios"][k]
        print(f"{k:<26}{100 * v:>9.1f}%{100 * c:>12.1f}%")
    return 0
