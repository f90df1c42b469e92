"""Where the CPU goes during a benchmark run, and a load beside it.

:class:`CpuShares` samples the process tree under a root process from ``/proc`` (user +
system time of each process, every ``period_s``: a process that exits between two samples
loses at most that much) and names each process by its role: a node by its kind
(``tstbi node safety`` -> ``safety``), the look-ahead's processes (spawned by the safety
node) ``lookahead``, the root itself by the command it runs. The shares are of the machine's
whole capacity (wall time x cores): 1.0 is every core busy for the whole run.

:func:`background_load` starts N CPU-bound processes at nice 0 (a busy loop each), as a
second job on the machine would be, and ends them after the run.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def _stat(pid: int) -> tuple[int, float] | None:
    """(parent pid, user + system seconds) of ``pid``; None once it has gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[1]), (int(fields[11]) + int(fields[12])) * _TICK_S


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def role(cmdline: str, parent_role: str) -> str:
    """A process's role in a run, from its command line and its parent's role."""
    words = cmdline.split()
    if "node" in words and words.index("node") + 1 < len(words):
        return words[words.index("node") + 1]
    if "multiprocessing" in cmdline:
        return "lookahead" if parent_role in ("safety", "lookahead") else f"{parent_role} child"
    if "tstbi_ros" in cmdline and len(words) > 2:
        commands = [w for w in words[words.index("tstbi_ros") + 1 :] if not w.startswith("-")]
        return commands[0] if commands else "tstbi"
    return parent_role or (words[0].rsplit("/", 1)[-1] if words else "?")


class CpuShares:
    """The CPU seconds of every process under ``root`` (and ``root``), by role."""

    def __init__(self, root: int, period_s: float = 0.25) -> None:
        self.root = root
        self.period_s = period_s
        self.cpu: dict[int, float] = {}  # pid -> newest cumulative CPU seconds
        self.roles: dict[int, str] = {}
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self.wall_s = 0.0
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _sample(self) -> None:
        stats = {}
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                st = _stat(int(d.name))
                if st is not None:
                    stats[int(d.name)] = st
        tree = {self.root}
        grew = True
        while grew:  # the descendants of root
            new = {pid for pid, (ppid, _) in stats.items() if ppid in tree} - tree
            tree |= new
            grew = bool(new)
        for pid in sorted(tree):
            if pid not in stats:
                continue
            ppid, cpu = stats[pid]
            # named again at every sample: between fork and exec a spawned process still
            # has its parent's command line (the look-ahead read as the safety node)
            cmd = _cmdline(pid)
            if cmd:
                self.roles[pid] = role(cmd, self.roles.get(ppid, ""))
            self.cpu[pid] = cpu

    def _run(self) -> None:
        while not self._stop.is_set():
            self._sample()
            self._stop.wait(self.period_s)

    def stop(self) -> dict[str, float]:
        """Each role's share of the machine over the run (summed over its processes)."""
        self._stop.set()
        self._thread.join()
        self.wall_s = time.monotonic() - self._t0
        capacity = max(self.wall_s, 1e-9) * (os.cpu_count() or 1)
        shares: dict[str, float] = {}
        for pid, cpu in self.cpu.items():
            name = self.roles.get(pid, "?")
            shares[name] = shares.get(name, 0.0) + cpu / capacity
        return dict(sorted(shares.items(), key=lambda kv: -kv[1]))


@contextlib.contextmanager
def background_load(n: int) -> Iterator[list[int]]:
    """``n`` CPU-bound processes at nice 0 for the duration of the block (their pids)."""
    procs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
        for _ in range(n)
    ]
    try:
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.kill()
            p.wait()
