"""``tstbi demo``: the demo on its embedded default (:mod:`tstbi_ros.demo`)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the demo on its embedded default")
    p.add_argument("--out", default="out/demo", help="output folder")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.demo import run_demo

    return run_demo(Path(ns.out))
