"""``tstbi pipeline`` end to end (separate processes, recorded, read back by rosbags): El
Centro at 0.3 g and 300 km/h reduces speed or stops; the weak K-NET record never goes above
CAUTION and gives PROCEED once the pipeline is healthy."""

from __future__ import annotations

import json

import pytest
from conftest import read_messages, sample_clocked_policy, tstbi

pytestmark = pytest.mark.slow  # end to end: `make test`, not `make test-fast`


def _refuse(name):
    raise ValueError(f"summary.json is not standard JSON: {name}")


def _run(tmp_path, *args):
    out = tmp_path / "run"
    r = tstbi("pipeline", *args, "--out", str(out))
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    advisories = read_messages(out / "bag", "/speed_advisory")
    return out, r.stdout, advisories


def test_el_centro_reduces_speed_or_stops(tmp_path):
    out, log, adv = _run(tmp_path)
    levels = [a.level for a in adv]
    assert levels[0] == 1  # CAUTION until healthy, never PROCEED first
    assert max(levels) >= 2, log[-3000:]
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_refuse)
    assert any(a["level"] in ("REDUCE_SPEED", "STOP") for a in summary["advisories"])
    assert summary["input_peak_mps2"]["GM00"]["y"] == pytest.approx(0.3 * 9.80665, rel=1e-6)
    # every topic is in the bag
    topics = {m for m in ("/ground_motion", "/train_response", "/safety_indices", "/train_state")}
    for t in topics:
        assert read_messages(out / "bag", t), t
    assert "advisory timeline" in log
    page = out / "report" / "report.html"  # the run report, written and named by the pipeline
    assert f"report: {page}" in log and "Verdict" in page.read_text()
    # a second reader decodes every message of every topic from the bag's own schemas
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = (out / "bag").glob("*.mcap")
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        counts: dict[str, int] = {}
        for _, channel, _, _ in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        total = reader.get_summary().statistics.message_count
    assert sum(counts.values()) == total and {"/speed_advisory", "/train_response"} <= set(counts)
    # every node reports its health on /diagnostics, at 1 Hz and on change
    diags = [st for m in read_messages(out / "bag", "/diagnostics") for st in m.status]
    roles = {st.name for st in diags}
    for name in ("ground_motion", "simulator", "safety", "train"):
        mine = [st for st in diags if st.name.startswith(f"{name}: ")]
        assert len(mine) >= 3, (name, roles)
        assert all(st.level in (0, 1, 2) and st.message and st.values for st in mine)
    safety_diag = [st for st in diags if st.name.startswith("safety: ")]
    keys = {kv.key for kv in safety_diag[-1].values}
    assert {"advisory", "reason", "lookahead", "bad_messages"} <= keys
    # the recorded earthquake becomes a regression bag: its run is in the bag, a lockstep
    # replay takes its outputs (--bless), and a second replay gives them again (--check)
    r = tstbi("replay", str(out / "bag"), "--bless")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    r = tstbi("replay", str(out / "bag"), "--check")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "the replay agrees with the record" in r.stdout


def test_weak_knet_record_never_above_caution(tmp_path):
    # what the samples decide: a node late on a loaded machine would read a stale response
    # as STOP (the watchdogs at their packaged values: the El Centro run and test_faults)
    policy = sample_clocked_policy(tmp_path)
    _out, log, adv = _run(tmp_path, "--record", "@knet_test", "--policy", str(policy))
    levels = [a.level for a in adv]
    assert max(levels) <= 1, [(a.level, a.reason) for a in adv]
    assert levels[0] == 1 and 0 in levels  # PROCEED once healthy, not before
    assert "x and z are zero" in log  # a single-component record, said in the log


def test_the_core_loop_decides_as_the_pipeline(tmp_path):
    """The closed loop without ROS (``tstbi closed-loop``) is the same core: on the default
    crossing its first REDUCE_SPEED or STOP comes at the model time the pipeline's does (the
    instant table off: what it sends before the what-ifs answer depends on how long they take
    on this machine)."""
    from tstbi_ros.safety.closed_loop import compare_loops

    policy = sample_clocked_policy(tmp_path)  # what the samples decide (a stale STOP is not)
    _out, _log, adv = _run(tmp_path, "--open-loop", "--no-instant-table", "--policy", str(policy))
    first = next(a for a in adv if a.level >= 2)
    core = compare_loops(lookahead=False)["open_loop"]["advisories"]
    first_core = next(a for a in core if a["level"] in ("REDUCE_SPEED", "STOP"))
    assert abs(first.model_time_s - first_core["model_time_s"]) < 0.05, (first, first_core)
    assert ("REDUCE_SPEED", "STOP")[first.level - 2] == first_core["level"]


def test_the_dispatch_client_sees_its_stop_refused_during_shaking_and_released_after(tmp_path):
    """The packaged `release` scenario beside examples/dispatch_client.py, authenticated: the
    STOP (H over its limit at ~2.9 s) is refused while the ground shakes ("has not
    subsided"), accepted once every station has been quiet for the policy's window, and the
    advisory de-escalates below STOP; when the pipeline ends, the client says the safety node
    is gone and exits 1. (Watchdogs at 30 s: a loaded runner's lapse is another STOP.)"""
    import subprocess
    import sys
    import time

    from conftest import HANG_S, REPO, TSTBI

    out = tmp_path / "run"
    pipeline = subprocess.Popen(
        [
            *TSTBI,
            "pipeline",
            "--scenario",
            "release",
            "--speed",
            "120",
            "--duration",
            "30",
            "--policy",
            str(sample_clocked_policy(tmp_path)),
            "--out",
            str(out),
        ],
        stdout=open(tmp_path / "pipeline.log", "w"),  # noqa: SIM115 (closed at exit)
        stderr=subprocess.STDOUT,
        cwd=REPO,
    )
    log = tmp_path / "client.jsonl"
    try:
        key = out / "keys" / "operator-dispatch.key"
        end = time.monotonic() + HANG_S
        while not key.is_file() and pipeline.poll() is None and time.monotonic() < end:
            time.sleep(0.1)
        assert key.is_file(), (tmp_path / "pipeline.log").read_text()[-3000:]
        with open(log, "w") as fh:
            client = subprocess.run(
                [
                    sys.executable,
                    str(REPO / "examples" / "dispatch_client.py"),
                    "--ack-after",
                    "1",
                    "--timeout",
                    str(HANG_S),
                    "--keys",
                    str(out / "keys"),
                    "--operator",
                    "dispatch",
                ],
                stdout=fh,
                stderr=subprocess.STDOUT,
                cwd=REPO,
                timeout=HANG_S,
                check=False,
            )
        assert pipeline.wait(HANG_S) == 0, (tmp_path / "pipeline.log").read_text()[-3000:]
    finally:
        if pipeline.poll() is None:
            pipeline.kill()
    text = log.read_text()
    assert client.returncode == 1 and "the safety node is gone" in text, text[-3000:]
    events = [json.loads(ln) for ln in text.splitlines() if ln.startswith("{")]
    assert not [e for e in events if e["event"] == "unauthenticated"], text[-3000:]
    acks = [e for e in events if e["event"] == "ack"]
    refused = [a for a in acks if not a["accepted"]]
    accepted = [a for a in acks if a["accepted"]]
    assert refused and all("has not subsided" in a["message"] for a in refused), acks
    assert any("peak" in a["message"] and "gal" in a["message"] for a in refused), refused
    assert accepted, [a["message"] for a in refused[-3:]]
    after = [
        e
        for e in events
        if e["event"] == "advisory" and e["sequence"] > accepted[0]["now"]["sequence"]
    ]
    assert any(e["level"] != "STOP" for e in after), [(e["level"], e["reason"]) for e in after]
    assert not after or not after[-1]["latched"]
