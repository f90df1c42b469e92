"""``tstbi evaluate policy``: the decision-quality matrix (``tstbi_ros.evaluate``)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_DATA, EXIT_OK, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="decision quality over a matrix of scenarios")
    ev = p.add_subparsers(dest="evaluate_command", required=True)
    q = ev.add_parser(
        "policy",
        help="the advisory policy against the 40 gal threshold, line speed and the best "
        "action in hindsight",
    )
    q.add_argument("--matrix", type=Path, help="a matrix TOML (default: the packaged one)")
    q.add_argument("--quick", action="store_true", help="the matrix's [quick] subset")
    q.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes")
    q.add_argument("--scheduler", default="", help="a dask.distributed scheduler address")
    q.add_argument("--json", action="store_true", help="print the summary as JSON")
    q.add_argument("--out", type=Path, default=Path("out/evaluate"), help="output folder")
    q.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str] | None = None) -> int:
    from tstbi_ros import jsonout
    from tstbi_ros.datafiles import DataFileError
    from tstbi_ros.evaluate.matrix import load_matrix
    from tstbi_ros.evaluate.run import run_matrix, write_outputs
    from tstbi_ros.evaluate.summary import format_table, summarize
    from tstbi_ros.progress import bar
    from tstbi_ros.randomvib.sweep import sweep_executor

    if ns.workers < 1:
        print("tstbi evaluate policy: --workers must be >= 1", file=sys.stderr)
        return EXIT_USAGE
    try:
        matrix = load_matrix(ns.matrix, quick=ns.quick)
    except DataFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    n = len(matrix.scenarios())
    where = f"dask {ns.scheduler}" if ns.scheduler else f"{ns.workers} local processes"
    print(f"{n} scenarios x 4 policies on {where}", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        with sweep_executor(ns.workers, ns.scheduler) as ex, bar(n, "scenarios", "scenario") as b:
            rows = run_matrix(matrix, ex, b.update)
    except DataFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    wall = time.perf_counter() - t0
    summary = summarize(rows)
    paths = write_outputs(ns.out, matrix, rows, summary, wall, where)
    if ns.json:
        print(jsonout.dumps(summary))
    else:
        print(format_table(summary))
        print(f"{n} scenarios in {wall:.0f} s on {where}; " + ", ".join(map(str, paths)))
    return EXIT_OK
