"""Fast DDS shared-memory ports that would hang a node's start, found and removed.

A participant opens a shared-memory port segment (``/dev/shm/fastrtps_port<N>``) for its
input; a process killed while it created one leaves the file at 0 bytes, never initialised,
and the next participant that picks the same port spins for ever in boost.interprocess's
open-or-create (measured here: a node's start hung over 100 s inside rclpy's ``Node()``;
``fastdds shm clean`` reported 0 zombie ports). Such a file is removed, with its mutex,
before a node starts: only when it is empty, older than ``min_age_s`` (its creator is not
still at work), owned by this user and held open by no process.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

SHM = Path("/dev/shm")


def _held_open() -> set[str]:
    """Every path some readable process holds open."""
    held: set[str] = set()
    for fd_dir in Path("/proc").glob("[0-9]*/fd"):
        try:
            for fd in fd_dir.iterdir():
                try:
                    held.add(os.readlink(fd))
                except OSError:
                    continue
        except OSError:
            continue
    return held


def remove_half_created_ports(min_age_s: float = 10.0, shm: Path = SHM) -> list[str]:
    """Remove the never-initialised port segments (see the module doc); their names."""
    try:
        candidates = [
            (p, st)
            for p in shm.glob("fastrtps_port*")
            if not p.name.endswith("_el")
            and (st := p.stat()).st_size == 0
            and st.st_uid == os.getuid()
            and time.time() - st.st_mtime > min_age_s
        ]
    except OSError:
        return []
    if not candidates:
        return []
    held, removed = _held_open(), []
    for port, _st in candidates:
        if str(port) in held:
            continue
        try:
            port.unlink()
        except OSError:
            continue
        (shm / f"sem.{port.name}_mutex").unlink(missing_ok=True)
        removed.append(port.name)
    return removed
