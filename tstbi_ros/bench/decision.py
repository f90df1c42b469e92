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
  first search answered (the safety node's ``/diagnostics`` carry each answer's wall time and
  target), what it said, and how many answered in the run - a search whose answer changes no
  advisory (the current speed judged safe) has no advisory to carry it;
- ``peaks``: each safety index's peak over its limit (``peak_over_limit``), and
  ``within_limits`` (every one below 1) for the early-warning runs;
- ``advisories``: the restrictive advisories, with their model times.

The JSON is ``{"demo": [run, ...], "early_warning": [run, ...], "max_time_to_target_s": ...,
"early_warning_within_limits": "k/N", "max": {...}}``: ``max_time_to_target_s`` is the demo's
largest over its runs (null when a run had none), ``max`` gives per scenario the largest
``time_to_target_s`` and peak ratio over the runs.
"""

from __future__ import annotations

import math
import subprocess
import tempfile
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.bench.common import TSTBI, ros_environment
from tstbi_ros.safety.advisory import INSTANT_CAUSE

SAFETY = ("derailment_factor", "wheel_unloading", "wheelset_lateral_force")
# The early-warning runs' lateral PGA: the issue's case (0.3 g on the record's larger, along-
# line component). The decisions taken at once (`tstbi closed-loop --scenario early_warning
# --pga 0.225`) keep the train within every limit (H 84 %); at the scenario's 0.3 g lateral
# not even emergency braking from the 1.40 s alert does more than H 95.5 %, and the model's
# decisions at once end at H 103 %.
EARLY_WARNING_PGA_G = 0.225


def measure_run(bag: Path) -> dict:
    """The decision figures of one recorded pipeline run."""
    from rosbags.highlevel import AnyReader

    alert_at = math.nan
    target_at = instant_at = math.nan
    advisories = []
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
    peaks = {}
    if last is not None:
        for ix in last.indices:
            if ix.name in SAFETY and ix.peak_limit > 0:
                peaks[ix.name] = ix.peak_value / ix.peak_limit
    return {
        "time_to_target_s": target_at - alert_at,
        "time_to_instant_target_s": instant_at - alert_at,
        "time_to_first_answer_s": float(first["lookahead_last_answer_s"]) - alert_at
        if first
        else math.nan,
        "first_answer_target_kmh": float(first["lookahead_last_target_kmh"])
        if first
        else math.nan,
        "searches_answered": max(answers) if answers else 0,
        "peak_over_limit": peaks,
        "within_limits": bool(peaks) and all(v < 1.0 for v in peaks.values()),
        "advisories": advisories,
    }


def run_decision_bench(as_json: bool = False, runs: int = 5) -> int:
    out: dict = {"demo": [], "early_warning": []}
    with tempfile.TemporaryDirectory(prefix="tstbi-decision-") as tmp:
        ros_environment(61, Path(tmp))
        for k in range(runs):
            for scenario in ("ground_motion", "early_warning"):
                key = "demo" if scenario == "ground_motion" else "early_warning"
                folder = Path(tmp) / f"{key}{k}"
                pga = ["--pga", str(EARLY_WARNING_PGA_G)] if key == "early_warning" else []
                r = subprocess.run(
                    [
                        *TSTBI,
                        "--quiet",
                        "pipeline",
                        "--scenario",
                        scenario,
                        *pga,
                        "--out",
                        str(folder),
                    ],
                    capture_output=True,
                    text=True,
                    timeout=900,
                    check=False,
                )
                run = {"run": k, "exit": r.returncode}
                if (folder / "bag").exists():
                    run.update(measure_run(folder / "bag"))
                out[key].append(run)
                if not as_json:
                    print(_line(key, run))
    out["max"] = {
        key: {
            "time_to_target_s": _worst(r.get("time_to_target_s") for r in out[key]),
            "time_to_first_answer_s": _worst(r.get("time_to_first_answer_s") for r in out[key]),
            "peak_over_limit": {
                name: _worst(r.get("peak_over_limit", {}).get(name) for r in out[key])
                for name in SAFETY
            },
        }
        for key in ("demo", "early_warning")
    }
    within = sum(bool(r.get("within_limits")) for r in out["early_warning"])
    out["max"]["early_warning"]["within_limits_runs"] = within
    out["max_time_to_target_s"] = out["max"]["demo"]["time_to_target_s"]
    out["early_warning_within_limits"] = f"{within}/{len(out['early_warning'])}"
    if as_json:
        print(jsonout.dumps(out))
    else:
        for key, m in out["max"].items():
            peaks = ", ".join(f"{n} {100 * v:.0f} %" for n, v in m["peak_over_limit"].items())
            print(
                f"max {key}: time to target {m['time_to_target_s']:.2f} s, to the first "
                f"answer {m['time_to_first_answer_s']:.2f} s; peaks {peaks}"
            )
    return 0 if all(r["exit"] == 0 for key in ("demo", "early_warning") for r in out[key]) else 1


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
