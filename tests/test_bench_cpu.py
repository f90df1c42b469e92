"""Where the CPU goes: processes named by their role in a run, their shares of the machine
read from /proc, and a background load that ends with its block."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from tstbi_ros.bench.cpu import CpuShares, background_load, role


def test_roles_from_command_lines():
    assert role("/v/python -m tstbi_ros node safety --ros-args -p x:=1", "pipeline") == "safety"
    spawn = "/v/python -B -c from multiprocessing.spawn import spawn_main; spawn_main(7)"
    assert role(spawn, "safety") == "lookahead"
    assert role(spawn, "recorder") == "recorder child"
    assert role("/v/python -m tstbi_ros --quiet pipeline --scenario x", "") == "pipeline"
    assert role("/usr/bin/sh -c true", "pipeline") == "pipeline"


def test_a_busy_child_takes_its_share_and_the_load_ends_with_its_block():
    # 1 s of CPU, then alive and idle long enough for a sample to see all of it
    code = (
        "import time\nt = time.process_time()\n"
        "while time.process_time() - t < 1.0: pass\ntime.sleep(1.0)\n"
    )
    root = subprocess.Popen([sys.executable, "-c", code])
    shares = CpuShares(root.pid, period_s=0.05)
    root.wait()
    got = shares.stop()
    cpu_s = sum(got.values()) * shares.wall_s * (os.cpu_count() or 1)
    assert 0.9 <= cpu_s < 1.5, (got, shares.wall_s)  # its second (in 10 ms ticks) and start
    with background_load(2) as pids:
        assert len(pids) == 2 and all(Path(f"/proc/{p}").exists() for p in pids)
    time.sleep(0.05)
    assert not any(Path(f"/proc/{p}/stat").exists() for p in pids)
