"""Two trains, each with its own node set under /trains/<id>, on one ground-motion stream
(`examples/two_trains_launch.toml`, real processes): the same node names live in two
namespaces, and a simulator killed in one train's set stops that train and ends nothing
else - the other train's simulator runs to the stream's end, the shared nodes go on; the
line monitor shows both trains, STOP for any it cannot vouch for."""

from __future__ import annotations

import math
import re
import subprocess
import time

import pytest
from conftest import HANG_S, REPO, TSTBI, read_messages

pytestmark = pytest.mark.slow


def test_a_dead_simulator_stops_its_own_train_and_not_the_other(tmp_path):
    proc = subprocess.Popen(
        [*TSTBI, "launch", str(REPO / "examples" / "two_trains_launch.toml")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=tmp_path,
    )
    lines, pid, killed = [], None, False
    for line in proc.stdout:
        lines.append(line)
        m = re.search(r"started trains/T1/simulator \(simulator\), pid (\d+)", line)
        if m:
            pid = int(m.group(1))
        if pid and not killed and "EARTHQUAKE ALERT" in line:
            time.sleep(0.5)
            subprocess.run(["kill", "-9", str(pid)], check=False)
            killed = True
    code = proc.wait(HANG_S)
    log = "".join(lines)
    assert killed and code == 1, log[-3000:]  # a node failed: said in the exit code
    assert (
        "node trains/T1/simulator was killed by SIGKILL at" in log
        and "the rest of trains/T1 and the other namespaces go on" in log
    ), log[-3000:]
    assert "required node ground_motion finished; stopped the rest" in log, log[-3000:]
    assert "[launch] node trains/T2/simulator" not in log  # it ended as it should: cleanly
    bag = tmp_path / "out" / "two_trains" / "bag"
    t1 = read_messages(bag, "/trains/T1/speed_advisory")
    stop = next(a for a in t1 if a.level == 3 and a.latched)
    assert any(w in stop.reason for w in ("no TrainResponse for", "no GroundMotion for"))
    assert {a.train_id for a in t1} == {"T1"}
    assert all(a.level != 0 for a in t1 if a.sequence >= stop.sequence)  # never PROCEED after
    t1_resp = read_messages(bag, "/trains/T1/train_response")
    t2_resp = read_messages(bag, "/trains/T2/train_response")
    assert t2_resp[-1].model_time_s > t1_resp[-1].model_time_s + 5.0  # T2 ran on, to the end
    assert t2_resp[-1].model_time_s >= 11.9
    assert {a.train_id for a in read_messages(bag, "/trains/T2/speed_advisory")} == {"T2"}
    # the line monitor's view: both trains in every message, T1's STOP shown as sent and
    # never PROCEED after it, T2's advisories as T2's safety node sent them
    line = read_messages(bag, "/line/status")
    assert line and all([t.train_id for t in m.trains] == ["T1", "T2"] for m in line)
    t1_seen = [m.trains[0] for m in line]
    first = next(i for i, t in enumerate(t1_seen) if t.advisory_sequence >= stop.sequence)
    assert all(t.level != 0 for t in t1_seen[first:]), [t.reason for t in t1_seen[first:]]
    assert t1_seen[first].level == 3
    t2_sent = {(a.sequence, a.level) for a in read_messages(bag, "/trains/T2/speed_advisory")}
    t2_seen = [m.trains[1] for m in line if math.isfinite(m.trains[1].advisory_age_s)]
    t2_shown = {(t.advisory_sequence, t.level) for t in t2_seen if t.advisory_live}
    assert t2_shown and t2_shown <= t2_sent
    unknown = [t for m in line for t in m.trains]
    unknown = [t for t in unknown if not t.advisory_live or not math.isfinite(t.advisory_age_s)]
    assert all(t.level == 3 and "treat as STOP" in t.reason for t in unknown)
    assert any(math.isfinite(t.chainage_m) and t.speed_mps > 0 for t in t2_seen)
