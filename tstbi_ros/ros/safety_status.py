"""The safety node's health on ``/diagnostics``: ERROR without a limit set, with two writers of
ground motion or without a working look-ahead (its process or a worker died); WARN on
untrusted input, an alert that has waited over :data:`LATE_ANSWER_S` for a what-if begun
after it, bad messages, or no authentication."""

from __future__ import annotations

import math

from tstbi_ros.ros.diagnostics import ERROR, OK, WARN, Status

LATE_ANSWER_S = 1.0  # an alert waiting this long for a what-if begun after it: WARN


def safety_status(node) -> Status:
    """The status, its message and its values (the module docstring says when which)."""
    with node.lock:
        d, la = node.decider, node.lookahead
        last = la.last_answer if la else (math.nan, math.nan)
        adv = d.policy.current
        wait = d.answer_wait_s(node._now())  # (the decision loop's clock)
        values: dict[str, object] = {
            "answer_wait_s": round(wait, 3),
            "advisory": adv.level_name,
            "advisory_sequence": adv.sequence,
            "reason": adv.reason,
            "model_time_s": d.model_time,
            "lookahead": "off"
            if node.lookahead is None
            else ("searching" if d.lookahead_busy else "idle"),
            "bad_messages": node.faults.summary() or "none",
            "lookahead_answers": la.answers if la else 0,
            # wall time (s since the epoch) and target of the newest search's answer
            "lookahead_last_answer_s": f"{last[0]:.3f}",
            "lookahead_last_target_kmh": last[1] * 3.6,
            "instant_table": node.core.instant_line,
            "authentication": node.auth.describe(),
        }
        conflicts = node.records.conflicts()
        if node.limit_error:
            return ERROR, f"no limit set: {node.limit_error}", values
        if conflicts:
            values["ground_motion_writers"] = node.gm_writers
            return (
                ERROR,
                "ground motion from two writers: "
                + "; ".join(f"{k}: {v}" for k, v in sorted(conflicts.items()))
                + f" (writers of {node.params['ground_motion_topic']}: {node.gm_writers})",
                values,
            )
        dead = la.problem() if la else ""
        if dead:
            return ERROR, f"no look-ahead: {dead}", values
        if d.response_problem:
            return WARN, f"TrainResponse not trusted: {d.response_problem}", values
        wait = d.answer_wait_s(node._now())
        values["answer_wait_s"] = round(wait, 3)
        if wait > LATE_ANSWER_S:
            return (
                WARN,
                f"advising {adv.level_name}; no what-if answer {wait:.1f} s after the alert",
                values,
            )
        if node.faults.counts:
            return WARN, f"bad messages: {node.faults.summary()}", values
        if not node.auth.enabled:
            return WARN, f"advising {adv.level_name}; {node.auth.describe()}", values
        return OK, f"advising {adv.level_name}", values
