"""``tstbi bench --decision``: the model's decision in time, measured as the pipeline makes it.

Runs ``tstbi pipeline`` (every node a process, real time, closed loop) on the default demo
and on the early-warning scenario at 0.225 g lateral (``EARLY_WARNING_PGA_G``), ``runs``
times each, and reads each run's bag:

- ``time_to_target_s``: wall time from the first earthquake alert (its publication stamp) to
  the first advisory that carries a look-ahead target (a REDUCE_SPEED with a finite target
  not the instant table's, or a STOP with the cause ``lookahead``: no candidate is safe) -
  the decision the physics gives, and how late; NaN when none came;
- ``time_to_instant_target_s``: the same to the first REDUCE_SPEED with the instant table's
  target (cause ``instant_table``; NaN when the table did not speak: the what-ifs answered
  first, or the train's speed met its target);
- ``time_to_first_answer_s``, ``first_answer_target_kmh``, ``searches_answered``: when the
  first search begun after the alert answered (from the safety node's log lines, stamped by
  ROS; without a log, from ``/diagnostics``, which carry each answer's wall time and target),
  what it said (NaN from the log), and how many answered in the run - a search whose answer
  changes no advisory (the current speed judged safe) has no advisory to carry it;
- ``peaks``: each safety index's peak over its limit (``peak_over_limit``), and
  ``within_limits`` (every one below 1) for the early-warning runs;
- ``relaxed_before_answer``: an advisory after the first alert lower than the one before it,
  before the first search answered (a restriction relaxed with no model answer in hand);
- ``cpu_share``: each process role's share of the machine over the run (``bench/cpu.py``:
  ``safety``, ``lookahead``, ``simulator``, ``recorder``, ``pipeline``, ...);
- ``advisories``: the restrictive advisories, with their model times.

``--background-load N`` runs everything twice, quiet and with N CPU-bound processes at nice 0
started before each run and ended after it, and prints both in one JSON
(``{"quiet": ..., "background_load_N": ...}``).

The JSON is ``{"demo": [run, ...], "early_warning": [run, ...], "max_time_to_target_s": ...,
"early_warning_within_limits": "k/N", "max": {...}}``: ``max_time_to_target_s`` is the demo's
largest over its runs (null when a run had none), ``max`` gives per scenario the largest
``time_to_target_s`` and peak ratio over the runs.
"""

from __future__ import annotations

import itertools
import math
import subprocess
import tempfile
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.bench.common import TSTBI, ros_environment
from tstbi_ros.bench.cpu import CpuShares, background_load
from tstbi_ros.safety.advisory import INSTANT_CAUSE

SAFETY = ("derailment_factor", "wheel_unloading", "wheelset_lateral_force")
# The early-warning runs' lateral PGA: the issue's case (0.3 g on the record's larger, along-
# line component). The decisions taken at once (`tstbi closed-loop --scenario early_warning
# --pga 0.225`) keep the train within every limit (H 84 %); at the scenario's 0.3 g lateral
# not even emergency braking from the 1.40 s alert does more than H 95.5 %, and the model's
# decisions at once end at H 103 %.
EARLY_WARNING_PGA_G = 0.225


def answer_times(log: Path) -> list[tuple[float, float]]:
    """(wall time answered, wall time begun) of every look-ahead search in a pipeline's log:
    the safety node's "look-ahead at model t ... in N s" lines, stamped by ROS."""
    out = []
    for line in log.read_text(errors="replace").splitlines():
        if "[safety]" not in line or "look-ahead at model t" not in line:
            continue
        try:
            stamp = float(line.split("[")[3].split("]")[0])
            took = float(line.rsplit(" in ", 1)[1].split()[0])
        except (IndexError, ValueError):
            continue
        out.append((stamp, stamp - took))
    return out


def measure_run(bag: Path, answers_logged: list[tuple[float, float]] | None = None) -> dict:
    """The decision figures of one recorded pipeline run; ``answers_logged``: the searches'
    (answered, begun) wall times from its log (:func:`answer_times`), which time the first
    answer begun after the alert exactly (``/diagnostics`` at 1 Hz can miss one)."""
    from rosbags.highlevel import AnyReader

    alert_at = math.nan
    target_at = instant_at = math.nan
    advisories = []
    levels: list[tuple[float, int]] = []  # (stamp, level) of every advisory after the alert
    answers: dict[int, dict] = {}  # the safety node's look-ahead answers, by count
    last = None
    with AnyReader([bag]) as reader:
        topics = {"/earthquake_alert", "/speed_advisory", "/safety_indices", "/diagnostics"}
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns) if conns else ():
            m = reader.deserialize(raw, conn.msgtype)
            stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            if conn.topic == "/earthquake_alert":
                if math.isnan(alert_at):
                    alert_at = stamp
            elif conn.topic == "/speed_advisory":
                if math.isfinite(alert_at):
                    levels.append((stamp, int(m.level)))
                if m.level >= 2:
                    advisories.append(
                        {
                            "level": int(m.level),
                            "model_time_s": float(m.model_time_s),
                            "target_kmh": float(m.target_speed_mps) * 3.6,
                            "reason": m.reason,
                        }
                    )
                # a target comes from the look-ahead (its STOP has the cause "lookahead") or,
                # until it answers, from the instant table (cause "instant_table")
                instant = INSTANT_CAUSE in list(m.causes)
                has_target = m.level == 2 and math.isfinite(m.target_speed_mps)
                no_speed = m.level == 3 and "lookahead" in list(m.causes)
                if math.isnan(target_at) and ((has_target and not instant) or no_speed):
                    target_at = stamp
                if math.isnan(instant_at) and has_target and instant:
                    instant_at = stamp
            elif conn.topic == "/diagnostics":
                for st in m.status:
                    kv = {v.key: v.value for v in st.values}
                    if st.name.startswith("safety: ") and kv.get("lookahead_answers", "0") != "0":
                        answers.setdefault(int(kv["lookahead_answers"]), kv)
            else:
                last = m
    first = answers.get(min(answers)) if answers else None
    answered_at = float(first["lookahead_last_answer_s"]) if first else math.inf
    first_target = float(first["lookahead_last_target_kmh"]) if first else math.nan
    if answers_logged is not None:  # the first search begun after the alert, from the log
        # (begun is the answer's stamp less its logged duration, to 10 ms)
        after = sorted(a for a, begun in answers_logged if begun >= alert_at - 0.01)
        answered_at = after[0] if after else math.inf
        first_target = math.nan
    before = [lv for at, lv in levels if at < answered_at]  # before the model's first answer
    relaxed = any(b < a for a, b in itertools.pairwise(before))
    peaks = {}
    if last is not None:
        for ix in last.indices:
            if ix.name in SAFETY and ix.peak_limit > 0:
                peaks[ix.name] = ix.peak_value / ix.peak_limit
    return {
        "time_to_target_s": target_at - alert_at,
        "time_to_instant_target_s": instant_at - alert_at,
        "time_to_first_answer_s": answered_at - alert_at
        if math.isfinite(answered_at)
        else math.nan,
        "first_answer_target_kmh": first_target,
        "searches_answered": max(answers) if answers else 0,
        "peak_over_limit": peaks,
        "within_limits": bool(peaks) and all(v < 1.0 for v in peaks.values()),
        "relaxed_before_answer": relaxed,
        "advisories": advisories,
    }


def _pipeline_run(scenario: str, folder: Path, load: int) -> tuple[int, dict[str, float]]:
    """One ``tstbi pipeline`` run with ``load`` busy processes beside it: its exit status
    and each process role's share of the machine (:class:`~tstbi_ros.bench.cpu.CpuShares`)."""
    pga = ["--pga", str(EARLY_WARNING_PGA_G)] if scenario == "early_warning" else []
    cmd = [*TSTBI, "--quiet", "pipeline", "--scenario", scenario, *pga, "--out", str(folder)]
    folder.mkdir(parents=True, exist_ok=True)
    with background_load(load), (folder / "pipeline.log").open("w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        shares = CpuShares(proc.pid)
        try:
            code = proc.wait(timeout=900)
        finally:
            cpu = shares.stop()
            if proc.poll() is None:
                proc.kill()
    return code, cpu


def _failure(folder: Path) -> list[str]:
    """What a failed run said last: its RUN FAILED, ERROR and exit lines (the log goes with
    the bench's temporary folder)."""
    lines = (folder / "pipeline.log").read_text(errors="replace").splitlines()
    said = [ln for ln in lines if "RUN FAILED" in ln or "ERROR" in ln or "[launch]" in ln]
    return (said or lines)[-12:]


def _runs(runs: int, load: int, tmp: Path, as_json: bool) -> dict:
    """The demo and the early-warning pipeline, ``runs`` times each, ``load`` busy processes
    beside each run; per run its figures and CPU shares, then the worst over the runs."""
    out: dict = {"background_load": load, "demo": [], "early_warning": []}
    for k in range(runs):
        for scenario in ("ground_motion", "early_warning"):
            key = "demo" if scenario == "ground_motion" else "early_warning"
            folder = tmp / f"load{load}-{key}{k}"
            code, cpu = _pipeline_run(scenario, folder, load)
            run: dict = {"run": k, "exit": code}
            if code != 0:
                run["failure"] = _failure(folder)
            if (folder / "bag").exists():
                run.update(measure_run(folder / "bag", answer_times(folder / "pipeline.log")))
            run["cpu_share"] = {name: round(v, 4) for name, v in cpu.items()}
            out[key].append(run)
            if not as_json:
                print(_line(key, run) + f" [background load {load}]")
                for line in run.get("failure", []):
                    print(f"    {line}")
    out["max"] = {
        key: {
            "time_to_target_s": _worst(r.get("time_to_target_s") for r in out[key]),
            "time_to_first_answer_s": _worst(r.get("time_to_first_answer_s") for r in out[key]),
            "peak_over_limit": {
                name: _worst(r.get("peak_over_limit", {}).get(name) for r in out[key])
                for name in SAFETY
            },
            "relaxed_before_answer_runs": sum(
                bool(r.get("relaxed_before_answer")) for r in out[key]
            ),
        }
        for key in ("demo", "early_warning")
    }
    within = sum(bool(r.get("within_limits")) for r in out["early_warning"])
    out["max"]["early_warning"]["within_limits_runs"] = within
    out["max_time_to_target_s"] = out["max"]["demo"]["time_to_target_s"]
    out["early_warning_within_limits"] = f"{within}/{len(out['early_warning'])}"
    return out


def run_decision_bench(as_json: bool = False, runs: int = 5, background_load: int = 0) -> int:
    """The quiet runs, and with ``background_load`` N > 0 the same runs again with N busy
    processes beside each (``{"quiet": ..., "background_load_N": ...}`` in one JSON)."""
    with tempfile.TemporaryDirectory(prefix="tstbi-decision-") as tmp:
        ros_environment(61, Path(tmp))
        loads = [0] + ([background_load] if background_load > 0 else [])
        results = {load: _runs(runs, load, Path(tmp), as_json) for load in loads}
    out = (
        results[0]
        if background_load <= 0
        else {
            "quiet": results[0],
            f"background_load_{background_load}": results[background_load],
        }
    )
    if as_json:
        print(jsonout.dumps(out))
    else:
        for load, res in results.items():
            for key, m in res["max"].items():
                peaks = ", ".join(f"{n} {100 * v:.0f} %" for n, v in m["peak_over_limit"].items())
                print(
                    f"max {key} [background load {load}]: time to target "
                    f"{m['time_to_target_s']:.2f} s, to the first answer "
                    f"{m['time_to_first_answer_s']:.2f} s; relaxed before an answer in "
                    f"{m['relaxed_before_answer_runs']} runs; peaks {peaks}"
                )
    ok = all(
        r["exit"] == 0
        for res in results.values()
        for k in ("demo", "early_warning")
        for r in res[k]
    )
    return 0 if ok else 1


def _worst(values) -> float:
    """The largest of the values; NaN (never came) when any is missing or NaN: a run whose
    decision never came is the worst case."""
    vals = [math.nan if v is None else float(v) for v in values]
    if not vals or any(math.isnan(v) for v in vals):
        return math.nan
    return max(vals)


def _line(key: str, run: dict) -> str:
    peaks = ", ".join(f"{n} {100 * v:.0f} %" for n, v in run.get("peak_over_limit", {}).items())
    return (
        f"{key} run {run['run']}: exit {run['exit']}, time to target "
        f"{run.get('time_to_target_s', math.nan):.2f} s (instant table's "
        f"{run.get('time_to_instant_target_s', math.nan):.2f} s), first answer after "
        f"{run.get('time_to_first_answer_s', math.nan):.2f} s "
        f"({run.get('first_answer_target_kmh', math.nan):.0f} km/h, "
        f"{run.get('searches_answered', 0)} answered), peaks {peaks}"
        + (f", within limits {run['within_limits']}" if key == "early_warning" else "")
    )
