"""``tstbi warm``: compile the kernels and build the modal bases into the caches."""

from __future__ import annotations

import argparse

from tstbi_ros.exitcodes import EXIT_OK


def register(sub) -> None:
    p = sub.add_parser(
        "warm",
        help="compile the kernels and build the default modal basis into the on-disk caches "
        "now (a fresh machine's first run otherwise spends ~40 s of a core on them)",
    )
    p.add_argument("--force", action="store_true", help="warm them even if warmed already")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    from tstbi_ros.numba_cache import kernel_cache_dir
    from tstbi_ros.warmup import warm_caches

    times = warm_caches(force=ns.force)
    where = kernel_cache_dir().parent
    if not times:
        print(f"the caches in {where} are warm already (--force to warm them again)")
    else:
        print(
            f"caches in {where} warmed: " + ", ".join(f"{k} {v:.1f} s" for k, v in times.items())
        )
    return EXIT_OK
