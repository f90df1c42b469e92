"""``tstbi check``: calibration checks of the safety core (the reliability estimator)."""

from __future__ import annotations

import argparse
import sys

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_OK, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("check", help="calibration checks of the safety core")
    check_sub = p.add_subparsers(dest="check_command", required=True)
    q = check_sub.add_parser(
        "reliability",
        help="Monte Carlo calibration of the online first-passage reliability",
    )
    q.add_argument("--paths", type=int, default=2000, help="sample paths per case")
    q.add_argument("--quick", action="store_true", help="one barrier level (3 sigma)")
    q.add_argument("--json", action="store_true", help="print the result as JSON")
    q.add_argument(
        "--crossings",
        type=int,
        default=0,
        metavar="N",
        help="also N TSTBI crossings per PGA (site II at 0.3 and 0.4 g, 300 km/h, a station "
        "10 s up the line): the node's reliability against the model's own exceedances",
    )
    q.add_argument("--workers", type=int, default=1, help="processes for the crossings")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.safety.calibration import calibration

    if ns.paths < 100:
        print("tstbi check reliability: --paths must be >= 100", file=sys.stderr)
        return EXIT_USAGE
    if ns.crossings < 0 or ns.workers < 1:
        print("tstbi check reliability: --crossings must be >= 0, --workers >= 1", file=sys.stderr)
        return EXIT_USAGE
    res = calibration(n_paths=ns.paths, quick=ns.quick)
    if ns.crossings:
        from tstbi_ros.evaluate.reliability_check import tstbi_calibration

        res["crossings"] = tstbi_calibration(ns.crossings, workers=ns.workers)
    if ns.json:
        print(jsonout.dumps(res))
        return EXIT_OK
    print(f"{res['estimator']}; {res['paths_per_case']} paths per case, horizon 5 s")

    def signed(v: float | None) -> str:
        return "none (no bin >= 0.9)" if v is None else f"{v:+.4f}"

    for case in res["cases"]:
        print(f"{case['case']}: {case['unknown']} of {case['predictions']} predictions unknown")
        for b in case["bins"]:
            lo, hi = b["interval95"]
            print(
                f"  predicted R in [{b['bin'][0]:.3g}, {b['bin'][1]:.3g}): "
                f"mean {b['predicted']:.4f}, survived {b['observed']:.4f} "
                f"[{lo:.4f}, {hi:.4f}] of {b['count']}"
            )
    print(
        f"worst margin (observed - predicted, bins >= 0.9): {signed(res['worst_margin'])}; "
        f"against the 95 % upper bound {signed(res['worst_margin_upper95'])}"
        f" ({'conservative' if res['conservative'] else 'NOT conservative'})"
    )
    print(
        "for information, modulated processes without their modulation function: worst "
        f"margin {signed(res['modulation_unknown_worst_margin'])}"
    )
    ri = res["rising"]
    print(
        f"during an alert, driven by the ground motion ({len(ri['cases'])} rising, stepped and "
        "decaying cases, forecast by a recorded lead or a predicted level): worst margin "
        f"{signed(ri['worst_margin'])}, against the 95 % upper bound "
        f"{signed(ri['worst_margin_upper95'])}"
    )
    for key, share in ri["declined"].items():
        print(f"  {key}: {100 * share:.0f} % of predictions declined")
    print(
        "  for information, forecast by persistence (the recent level): worst margin "
        f"{signed(ri['persistence_worst_margin'])}"
    )
    if "crossings" in res:
        _print_crossings(res["crossings"], signed)
    pt = res["point_estimate"]
    print(
        f"the point estimate (no bound; the safety node runs the {res['node_estimator']} "
        f"estimator): worst margin {signed(pt['worst_margin'])}, against the 95 % upper bound "
        f"{signed(pt['worst_margin_upper95'])}"
    )
    return EXIT_OK


def _print_crossings(cr: dict, signed) -> None:
    print(
        f"TSTBI crossings ({cr['crossings']}: site {cr['site_class']}, "
        f"{'/'.join(f'{p:g}' for p in cr['pga_g'])} g, {cr['speed_kmh']:g} km/h, a station "
        f"{cr['warning_s']:g} s up the line; every {cr['predict_every_s']:g} s of the alert):"
    )
    for row in cr["indices"] + [cr["pooled"]]:
        print(f"  {row['case']}: {row['unknown']} of {row['predictions']} predictions unknown")
        for b in row["bins"]:
            lo, hi = b["interval95"]
            print(
                f"    predicted R in [{b['bin'][0]:.3g}, {b['bin'][1]:.3g}): mean "
                f"{b['predicted']:.4f}, survived {b['observed']:.4f} [{lo:.4f}, {hi:.4f}] of "
                f"{b['count']}"
            )
    print(
        f"  worst margin {signed(cr['worst_margin'])}, against the 95 % upper bound "
        f"{signed(cr['worst_margin_upper95'])}; known within 2 s of the alert's motion "
        f"reaching the bridge in {cr['known_within_2_s']} of {cr['crossings']}"
    )
