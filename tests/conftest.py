"""Test environment: loopback-only DDS discovery, a ROS domain per test worker, logs in tmp.

Set before anything imports rclpy, and inherited by every process the tests start.

Timeouts here are hang guards, never speed checks: ``HANG_S`` is well over ten times what the
slowest single step of any test (a whole ``tstbi`` command, a node's start-up, an advisory
following input already sent) takes on a 2-vCPU machine from an empty numba cache with
other work beside it, so a slow machine makes a test slower, never red. Speed is measured by
``tstbi bench``.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import settings

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
import contextlib

from tstbi_ros.ros.env import ensure_localhost_discovery

ensure_localhost_discovery()  # and the loopback-only Fast DDS profile, for every process
_worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
_offset = int(_worker[2:]) if _worker[2:].isdigit() else 0
# One domain per pytest-xdist worker, 60..99: clear of the demo's domain (17, which the
# Makefile exports) and of Fast DDS's ephemeral-port range (> ~101). Always set, so that two
# workers, or the suite and a demo, never see each other's topics. A second suite on the same
# machine takes another base (TSTBI_TEST_DOMAIN_BASE=20: domains 20..59).
_base = int(os.environ.get("TSTBI_TEST_DOMAIN_BASE", "60"))
if not (_base >= 0 and _base + 39 <= 101) or _base <= 17 < _base + 40:
    raise SystemExit(f"TSTBI_TEST_DOMAIN_BASE={_base}: base..base+39 must be in 0..101 without 17")
os.environ["ROS_DOMAIN_ID"] = str(_base + (_offset % 40))
os.environ["ROS_LOG_DIR"] = tempfile.mkdtemp(prefix=f"tstbi-roslog-{_worker}-")
os.environ["PYTHONUNBUFFERED"] = "1"

REPO = Path(__file__).resolve().parents[1]
TSTBI = [sys.executable, "-m", "tstbi_ros"]

# The hang guard of every wait in the suite (s). The slowest single step is ~110 s (the
# early-warning closed loop on one core); ten times the usual ones (node start-up 1-4 s,
# ~30 s on an empty numba cache; a pipeline run 20-60 s) and more.
HANG_S = float(os.environ.get("TSTBI_TEST_HANG_S", "900"))  # lower it to debug a hang

# Property-based tests draw the same cases on every run of the suite (a reader bug found by a
# new draw failed one CI run while the change under test was sound); to explore new cases,
# TSTBI_HYPOTHESIS=explore (each run draws afresh, and a failure prints its reproducer).
settings.register_profile("suite", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("TSTBI_HYPOTHESIS", "suite"))


def pytest_configure(config: pytest.Config) -> None:
    """Before any test, in the controlling process only (pytest-xdist's workers start after
    it): compile the kernels and build the default modal basis into the on-disk caches, once,
    so that the workers and the node processes they start load them instead of each
    compiling the same code at the same time (~40 s of a core each on an empty cache)."""
    if hasattr(config, "workerinput") or config.option.collectonly:
        return
    from tstbi_ros.warmup import warm_caches

    warm_caches()


def wait_until(predicate, what: str, timeout: float = HANG_S, poll_s: float = 0.02):
    """Poll ``predicate`` until it returns something true (returned), or fail naming ``what``
    after ``timeout`` (a hang guard)."""
    deadline = time.monotonic() + timeout
    while True:
        got = predicate()
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout:.0f} s")
        time.sleep(poll_s)


def tstbi(*args: str, timeout: float = HANG_S, check: bool = False) -> subprocess.CompletedProcess:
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

    def wait(self, timeout: float = HANG_S) -> int:
        try:
            return self.p.wait(timeout)
        finally:
            self._fh.close()

    def stop(self, timeout: float = HANG_S) -> int:
        self.signal(signal.SIGINT)
        return self.wait(timeout)

    def output(self) -> str:
        return self.log.read_text()

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(HANG_S)
        self._fh.close()


def wait_for_text(proc: Proc, text: str, timeout: float = HANG_S) -> None:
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
    for proc in procs:  # asked first: a node killed while it creates its DDS participant
        proc.signal(signal.SIGTERM)  # leaves a shared-memory port that hangs the next one
    for proc in procs:
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.p.wait(2.0)
        proc.kill()


def watchdog_policy(folder: Path, seconds: float) -> Path:
    """The packaged advisory policy with its wall-clock watchdogs (a response, a block or a
    train state not seen for that long; a response stamped that long ago) at ``seconds``,
    written into ``folder``."""
    from importlib.resources import files

    text = (files("tstbi_ros") / "data/safety/policy.toml").read_text()
    for key in ("response_timeout_s", "ground_motion_timeout_s", "train_state_timeout_s"):
        text, n = re.subn(rf"^{key} = [0-9.]+", f"{key} = {seconds:.1f}", text, flags=re.M)
        assert n == 1, key
    path = Path(folder) / f"policy_watchdogs_{seconds:g}s.toml"
    path.write_text(text)
    return path


def sample_clocked_policy(tmp_path: Path) -> Path:
    """The packaged policy with the watchdogs at 30 s: for a test of what the samples decide,
    on a loaded machine that delays a feeder, or the node, past 0.5 s (a stale STOP latched
    there is no decision of the samples'). The watchdogs are tested at 3 s (a test that
    stops feeding) and at their packaged values by the pipeline's tests."""
    return watchdog_policy(tmp_path, 30.0)


@pytest.fixture
def keys(tmp_path):
    """A key folder for the default stations, train T1 and the operator disp-1."""
    from tstbi_ros.security.keys import create_keys

    folder = tmp_path / "keys"
    create_keys(folder, stations=["GM00", "GM08", "GM15"], trains=["T1"], operators=["disp-1"])
    return folder


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The end-to-end (slow) tests first, in their modules' order: the workers start on the
    long ones and share out the short ones at the end, instead of one worker finishing a
    two-minute test alone while the others are idle."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(scope="session", autouse=True)
def clean_shared_memory():
    """Tests kill nodes with SIGKILL, which leaves Fast DDS shared-memory segments behind:
    the half-created ports that would hang a participant's start are removed first (as every
    node does, ``tstbi_ros.ros.shm``); the zombie ones (``fastdds shm clean`` leaves live
    ones alone) at the end."""
    from tstbi_ros.ros.shm import remove_half_created_ports

    remove_half_created_ports()
    yield
    fastdds = Path(sys.executable).with_name("fastdds")
    if fastdds.exists():
        subprocess.run(
            [str(fastdds), "shm", "clean"], capture_output=True, timeout=HANG_S, check=False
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
