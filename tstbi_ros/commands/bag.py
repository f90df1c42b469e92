"""``tstbi bag info|reindex``: what a bag holds; rebuild the summary of a crashed one."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.exitcodes import EXIT_DATA, EXIT_OK


def register(sub) -> None:
    p = sub.add_parser("bag", help="inspect or repair bags")
    bag_sub = p.add_subparsers(dest="bag_command", required=True)
    q = bag_sub.add_parser("info", help="topics, types, counts, duration, start/end")
    q.add_argument("bag", type=Path, help="bag folder (rosbag2 layout) or .mcap file")
    q.add_argument("--json", action="store_true", help="as one JSON object")
    q = bag_sub.add_parser("reindex", help="rebuild summary and metadata of a crashed bag")
    q.add_argument("bag", type=Path, help="bag folder whose MCAP file lost its summary")
    p.set_defaults(func=run)


def _iso(ns_time: int) -> str:
    from tstbi_ros.utc import iso_utc_ns

    return iso_utc_ns(ns_time)


def bag_summary(reader) -> dict:
    scans = reader.scans
    return {
        "path": str(reader.path),
        "files": [str(s.path) for s in scans],
        "complete": not reader.truncated,
        "truncated_at_byte": [s.truncated_at for s in scans if s.truncated_at is not None],
        "message_count": reader.message_count,
        "start_ns": reader.start_ns,
        "end_ns": reader.end_ns,
        "duration_s": (reader.end_ns - reader.start_ns) * 1e-9,
        "topics": [
            {"name": t.name, "type": t.type, "count": t.message_count, "type_hash": t.type_hash}
            for t in reader.topics.values()
        ],
    }


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.bag.errors import BagError
    from tstbi_ros.bag.reader import BagReader
    from tstbi_ros.bag.reindex import reindex

    try:
        reader = reindex(ns.bag) if ns.bag_command == "reindex" else BagReader(ns.bag)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    summary = bag_summary(reader)
    if getattr(ns, "json", False):
        print(jsonout.dumps(summary))
        return EXIT_OK
    print(f"Bag:        {summary['path']}")
    print(f"Files:      {', '.join(Path(f).name for f in summary['files'])}")
    if reader.truncated:
        print(
            f"State:      TRUNCATED (read up to byte {summary['truncated_at_byte']}; "
            "`tstbi bag reindex` restores it)"
        )
    print(f"Duration:   {summary['duration_s']:.3f} s")
    if reader.message_count:
        print(f"Start:      {_iso(reader.start_ns)} ({reader.start_ns} ns)")
        print(f"End:        {_iso(reader.end_ns)} ({reader.end_ns} ns)")
    print(f"Messages:   {summary['message_count']}")
    print("Topics:")
    width = max((len(t["name"]) for t in summary["topics"]), default=0)
    for t in summary["topics"]:
        print(f"  {t['name']:<{width}}  {t['type']:<32} {t['count']:>8} msgs")
    return EXIT_OK
