"""The ``tstbi`` command: one module per command in :mod:`tstbi_ros.commands`, each with
``register(subparsers)`` and ``run(args, extra)``.

Exit codes: 0 success; 1 a node or run failed; 2 bad command line, configuration or
parameter; 3 bad input data (a bag or record file that cannot be read).
"""

from __future__ import annotations

import argparse
import sys

from tstbi_ros.commands import (
    bag,
    bags,
    bench,
    check,
    closed_loop,
    demo,
    evaluate,
    gm,
    keys,
    launch,
    line,
    modes,
    node,
    pem,
    pipeline,
    play,
    record,
    replay,
    report,
    simulate,
    warm,
)
from tstbi_ros.exitcodes import EXIT_OK

# in the order `tstbi --help` lists them
COMMANDS = (
    node,
    launch,
    record,
    play,
    bag,
    report,
    replay,
    bags,
    gm,
    modes,
    keys,
    warm,
    simulate,
    pipeline,
    closed_loop,
    check,
    pem,
    evaluate,
    line,
    demo,
    bench,
)


def _version() -> str:
    """The installed distribution's version (pyproject.toml is its one source)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tstbi_ros")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tstbi",
        description="tstbi: railway earthquake safety on a bridge - ground motion, the "
        "train-track-bridge model and the safety advice as ROS 2 nodes, and their tools.",
        epilog="Exit codes: 0 success; 1 a node or run failed; 2 bad command line, "
        "configuration or parameter; 3 bad input data.",
    )
    parser.add_argument("--version", action="version", version=f"tstbi_ros {_version()}")
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress bars (they show only on a terminal anyway)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, extra = argv[:i], argv[i:]
    ns = build_parser().parse_args(argv)
    if ns.quiet:
        from tstbi_ros.progress import set_quiet

        set_quiet(True)
    try:
        return ns.func(ns, extra)
    except KeyboardInterrupt:
        return EXIT_OK
