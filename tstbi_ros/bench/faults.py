"""``tstbi bench --faults``: how fast the fail-safe reactions are, on this machine.

The tests check that each reaction happens; this measures how long it takes (a test that
asserted a time would fail on a slower or busier machine while the property holds):

- ``sigterm_exit_s``: each node, started on its own and ready, from SIGTERM to its exit
  (README: within 1 s);
- ``train_stop_after_safety_kill_s``: a train node beside a safety node; the safety node
  SIGKILLed; until the train node says its advisory writer's liveliness is lost and brakes
  (the lease is 1 s);
- ``launcher_stop_after_simulator_kill_s``: ``tstbi pipeline`` on its default, its simulator
  SIGKILLed 0.5 s after the first alert; the time the launcher reports between the death and
  the rest stopped, and the wall time from the kill to that line (README: within 3 s).
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import tempfile
import time
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.bench.common import TSTBI, ros_environment

READY = {
    "ground_motion": "wave passage",
    "safety": "until the pipeline is healthy",
    "train": "braking",
    "recorder": "recording",
    "simulator": "responses every",
}
GUARD_S = 600.0  # a hang guard for every wait (an empty numba cache: ~40 s)


class _Node:
    def __init__(self, kind: str, log: Path, *params: str) -> None:
        self.log = log
        self._fh = open(log, "w")  # noqa: SIM115
        args = [*TSTBI, "node", kind, "--ros-args"]
        for p in params:
            args += ["-p", p]
        self.p = subprocess.Popen(args, stdout=self._fh, stderr=subprocess.STDOUT)

    def wait_text(self, text: str) -> float:
        """Wait for ``text`` in the log; the monotonic time it was seen."""
        deadline = time.monotonic() + GUARD_S
        while text not in self.log.read_text():
            if self.p.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"{text!r} not seen:\n{self.log.read_text()[-2000:]}")
            time.sleep(0.005)
        return time.monotonic()

    def close(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait(GUARD_S)
        self._fh.close()


def _sigterm_exit_s(tmp: Path, kind: str) -> float:
    params = [f"output:={json.dumps(str(tmp / f'bag-{time.monotonic_ns()}'))}"]
    node = _Node(kind, tmp / f"{kind}.log", *(params if kind == "recorder" else []))
    try:
        node.wait_text(READY[kind])
        time.sleep(0.5)
        t0 = time.monotonic()
        node.p.send_signal(signal.SIGTERM)
        node.p.wait(GUARD_S)
        return time.monotonic() - t0
    finally:
        node.close()


def _train_stop_after_safety_kill_s(tmp: Path) -> float:
    safety = _Node("safety", tmp / "safety.log", "lookahead_mode:=none")
    train = _Node("train", tmp / "train.log")
    try:
        safety.wait_text(READY["safety"])
        train.wait_text(READY["train"])
        time.sleep(1.0)  # matched
        t0 = time.monotonic()
        safety.p.kill()
        return train.wait_text("advisory publisher is lost") - t0
    finally:
        safety.close()
        train.close()


def _launcher_after_simulator_kill(tmp: Path) -> dict:
    proc = subprocess.Popen(
        [*TSTBI, "pipeline", "--out", str(tmp / "run")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    pid, killed_at, reported, ended = None, None, None, None
    assert proc.stdout is not None
    for line in proc.stdout:
        m = re.search(r"started simulator \(simulator\), pid (\d+)", line)
        if m:
            pid = int(m.group(1))
        if pid and killed_at is None and "EARTHQUAKE ALERT" in line:
            time.sleep(0.5)
            killed_at = time.monotonic()
            subprocess.run(["kill", "-9", str(pid)], check=False)
        m = re.search(r"stopped the rest (\S+) s after its death", line)
        if m and killed_at is not None:
            reported, ended = float(m.group(1)), time.monotonic()
    proc.wait(GUARD_S)
    return {
        "reported_s": reported,
        "kill_to_stopped_s": None if ended is None or killed_at is None else ended - killed_at,
    }


def run_faults_bench(as_json: bool = False, runs: int = 3) -> int:
    result: dict = {"runs": runs, "sigterm_exit_s": {}, "train_stop_after_safety_kill_s": []}
    with tempfile.TemporaryDirectory(prefix="tstbi-faults-") as tmp_name:
        tmp = Path(tmp_name)
        ros_environment(89, tmp)
        for kind in READY:
            result["sigterm_exit_s"][kind] = [_sigterm_exit_s(tmp, kind) for _ in range(runs)]
        for _ in range(runs):
            result["train_stop_after_safety_kill_s"].append(_train_stop_after_safety_kill_s(tmp))
        result["launcher_stop_after_simulator_kill"] = _launcher_after_simulator_kill(tmp)
    worst = max(max(v) for v in result["sigterm_exit_s"].values())
    result["sigterm_exit_worst_s"] = worst
    if as_json:
        print(jsonout.dumps(result))
        return 0
    print(f"fail-safe reaction times, {runs} runs each (s)")
    for kind, times in result["sigterm_exit_s"].items():
        print(f"  {kind:<14} SIGTERM -> exit   " + " ".join(f"{t:.2f}" for t in times))
    print(
        "  train STOP after the safety node's SIGKILL (liveliness, lease 1 s)   "
        + " ".join(f"{t:.2f}" for t in result["train_stop_after_safety_kill_s"])
    )
    la = result["launcher_stop_after_simulator_kill"]
    print(
        "  launcher: the rest stopped after the simulator's SIGKILL under tstbi pipeline: "
        f"{la['reported_s']} s (its report), {la['kill_to_stopped_s']} s from the kill"
    )
    return 0
