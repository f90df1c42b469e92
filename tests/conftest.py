"""Test environment: loopback-only DDS discovery, a ROS domain of our own, logs in tmp.

Set before anything imports rclpy, and inherited by every process the tests start.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
from tstbi_ros.ros.env import ensure_localhost_discovery

ensure_localhost_discovery()  # and the loopback-only Fast DDS profile, for every process
_worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
_offset = int(_worker[2:]) if _worker[2:].isdigit() else 0
# 60..99: clear of the demo's domain (17) and of Fast DDS's ephemeral-port range (> ~101).
os.environ.setdefault("ROS_DOMAIN_ID", str(60 + (_offset % 40)))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="tstbi-roslog-"))
os.environ["PYTHONUNBUFFERED"] = "1"

REPO = Path(__file__).resolve().parents[1]
TSTBI = [sys.executable, "-m", "tstbi_ros"]


def tstbi(*args: str, timeout: float = 60.0, check: bool = False) -> subprocess.CompletedProcess:
    """Run ``tstbi ARGS`` to completion as a separate process."""
    result = subprocess.run(
        [*TSTBI, *args], capture_output=True, text=True, timeout=timeout, cwd=REPO, check=False
    )
    if check and result.returncode != 0:
        raise AssertionError(
            f"tstbi {' '.join(args)} exited {result.returncode}\n{result.stdout}\n{result.stderr}"
        )
    return result


class Proc:
    """A background ``tstbi`` process whose output goes to a file (no pipe to fill up)."""

    def __init__(self, args: list[str], log: Path) -> None:
        self.args = args
        self.log = log
        self._fh = open(log, "w")  # noqa: SIM115
        self.p = subprocess.Popen(
            [*TSTBI, *args],
            stdout=self._fh,
            stderr=subprocess.STDOUT,
            cwd=REPO,
            start_new_session=True,
        )

    def signal(self, sig: int) -> None:
        if self.p.poll() is None:
            self.p.send_signal(sig)

    def wait(self, timeout: float = 30.0) -> int:
        try:
            return self.p.wait(timeout)
        finally:
            self._fh.close()

    def stop(self, timeout: float = 20.0) -> int:
        self.signal(signal.SIGINT)
        return self.wait(timeout)

    def output(self) -> str:
        return self.log.read_text()

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(10)
        self._fh.close()


def wait_for_text(proc: Proc, text: str, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in proc.output():
            return
        if proc.p.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"{text!r} not seen from tstbi {' '.join(proc.args)}:\n{proc.output()}")


@pytest.fixture
def spawn(tmp_path):
    """Start background tstbi processes; anything still running is killed at teardown."""
    procs: list[Proc] = []

    def start(*args: str) -> Proc:
        proc = Proc(list(args), tmp_path / f"proc{len(procs)}.log")
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        proc.kill()


@pytest.fixture(scope="session", autouse=True)
def clean_shared_memory():
    """Tests kill nodes with SIGKILL, which leaves Fast DDS shared-memory segments behind:
    remove the zombie ones (``fastdds shm clean`` leaves live ones alone) at the end."""
    yield
    fastdds = Path(sys.executable).with_name("fastdds")
    if fastdds.exists():
        subprocess.run(
            [str(fastdds), "shm", "clean"], capture_output=True, timeout=60, check=False
        )


def read_messages(bag: Path, topic: str, raw: bool = False) -> list:
    """The messages of ``topic`` in a bag, read by rosbags (an independent reader): decoded
    objects, or the CDR bytes with ``raw``."""
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, data in reader.messages(connections=conns):
            out.append(bytes(data) if raw else reader.deserialize(data, conn.msgtype))
    return out
