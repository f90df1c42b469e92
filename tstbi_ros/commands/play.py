"""``tstbi play``: republish a bag (the player node), with its stored QoS."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros.exitcodes import EXIT_DATA, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser("play", help="republish a bag")
    p.add_argument("bag", type=Path, help="bag folder (rosbag2 layout) or .mcap file")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--rate", type=float, default=1.0, help="speed factor")
    group.add_argument(
        "--fast", action="store_true", help="as fast as subscribers acknowledge, losing none"
    )
    p.add_argument("--topics", nargs="+", help="play only these topics (default: all)")
    p.add_argument(
        "--allow-truncated", action="store_true", help="play what a truncated bag still holds"
    )
    p.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=100.0,
        help="publish /clock with the bag's time at up to HZ per second of bag time (100)",
    )
    p.add_argument("--start-offset", type=float, default=0.0, help="skip the first S seconds")
    p.add_argument(
        "--loop",
        type=int,
        nargs="?",
        const=0,
        default=1,
        help="play N times (without N: until stopped); /clock keeps increasing",
    )
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.bag.errors import BagError
    from tstbi_ros.bag.reader import BagReader
    from tstbi_ros.ros.msgtypes import message_class
    from tstbi_ros.ros.nodes import run_node
    from tstbi_ros.ros.params import parameter_arguments

    try:  # validate here, so a bad bag or a type not installed is a data error, said clearly
        reader = BagReader(ns.bag)
        for info in reader.topics.values():
            message_class(info.type)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    if reader.truncated:
        expected = reader.metadata.message_count if reader.metadata else None
        missing = (
            f"{expected - reader.message_count} of {expected} messages are missing"
            if expected and expected > reader.message_count
            else "how many messages are missing is unknown (no complete metadata)"
        )
        print(
            f"warning: {ns.bag} is truncated: {missing}; `tstbi bag reindex {ns.bag}` "
            "restores its index",
            file=sys.stderr,
        )
        if not ns.allow_truncated:
            print("error: not playing a truncated bag (use --allow-truncated)", file=sys.stderr)
            return EXIT_DATA
    params = {
        "bag": str(ns.bag),
        "rate": float(ns.rate),
        "fast": ns.fast,
        "topics": list(ns.topics or []),
        "clock_hz": float(ns.clock or 0.0),
        "start_offset_s": float(ns.start_offset),
        "loops": int(ns.loop),
    }
    if ns.clock is not None and ns.clock <= 0:
        print("tstbi play: --clock HZ must be > 0", file=sys.stderr)
        return EXIT_USAGE
    if ns.start_offset < 0 or ns.loop < 0:
        print("tstbi play: --start-offset and --loop must be >= 0", file=sys.stderr)
        return EXIT_USAGE
    return run_node("player", ["--ros-args", *parameter_arguments(params)])
