"""``tstbi node NAME``: run one node (``--list`` names them, ``--help`` gives its parameters)."""

from __future__ import annotations

import argparse
import sys

from tstbi_ros.exitcodes import EXIT_OK, EXIT_USAGE


def register(sub) -> None:
    p = sub.add_parser(
        "node", help="run one node: tstbi node NAME --ros-args -p key:=value", add_help=False
    )
    p.add_argument("name", nargs="?", help="the node kind (--list names them)")
    p.add_argument("--list", action="store_true", help="list the nodes")
    p.add_argument(
        "-h", "--help", action="store_true", help="this help; with NAME: the node's parameters"
    )
    p.set_defaults(func=run, print_help=p.print_help)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.ros.nodes import NODE_KINDS, run_node

    if ns.help:
        if not ns.name:
            ns.print_help()
            return EXIT_OK
        from tstbi_ros.ros.nodes import node_class
        from tstbi_ros.ros.params import describe_parameters

        if ns.name not in NODE_KINDS:
            print(f"error: no node {ns.name!r}; nodes: {', '.join(sorted(NODE_KINDS))}")
            return EXIT_USAGE
        cls = node_class(ns.name)
        print(f"tstbi node {ns.name} --ros-args -p NAME:=VALUE ...\n")
        print(((cls.__module__ and sys.modules[cls.__module__].__doc__) or "").strip() + "\n")
        print(describe_parameters(cls.PARAMETERS))
        return EXIT_OK
    if ns.list or not ns.name:
        print("\n".join(sorted(NODE_KINDS)))
        return EXIT_OK if ns.list else EXIT_USAGE
    return run_node(ns.name, extra)
