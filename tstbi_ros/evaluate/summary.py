"""The decision-quality table: per policy, over the matrix and per warning time, how often
it was unsafe, unsafe where a possible decision was safe, stopped a train that line speed
would have kept within every limit, and how much time it lost; and the goals it is held to.
"""

from __future__ import annotations

import math
from typing import Any

from tstbi_ros.evaluate.policies import POLICIES


def _stats(rows: list[dict], policy: str) -> dict[str, Any]:
    unsafe = avoidable = unnecessary = stops = 0
    lost = []
    for r in rows:
        p, best, none = r["policies"][policy], r["policies"]["best"], r["policies"]["none"]
        unsafe += not p["safe"]
        avoidable += (not p["safe"]) and best["safe"]
        unnecessary += p["stopped"] and none["safe"]
        stops += p["stopped"]
        lost.append(p["lost_time_s"])
    return {
        "scenarios": len(rows),
        "unsafe": unsafe,
        "avoidably_unsafe": avoidable,
        "unnecessary_stops": unnecessary,
        "stops": stops,
        "lost_time_s_mean": sum(lost) / len(lost) if lost else math.nan,
        "lost_time_s_worst": max(lost) if lost else math.nan,
    }


def summarize(rows: list[dict]) -> dict[str, Any]:
    """The table (``overall`` and ``by_warning_s``) and the goals, each with its figures."""
    warnings = sorted({r["scenario"]["warning_s"] for r in rows})
    overall = {p: _stats(rows, p) for p in POLICIES}
    by_warning = {
        f"{w:g}": {
            p: _stats([r for r in rows if r["scenario"]["warning_s"] == w], p) for p in POLICIES
        }
        for w in warnings
    }
    m, t, b = overall["model"], overall["threshold"], overall["best"]
    saved_by_best = [
        r
        for r in rows
        if r["scenario"]["warning_s"] > 0
        and not r["policies"]["threshold"]["safe"]
        and r["policies"]["best"]["safe"]
    ]
    missed = [r for r in saved_by_best if not r["policies"]["model"]["safe"]]
    lost_gap = (
        (m["lost_time_s_mean"] - b["lost_time_s_mean"]) / b["lost_time_s_mean"]
        if b["lost_time_s_mean"] > 0
        else (0.0 if m["lost_time_s_mean"] <= 0 else math.inf)
    )
    goals = {
        "model_never_avoidably_unsafe": {
            "met": m["avoidably_unsafe"] == 0,
            "avoidably_unsafe": m["avoidably_unsafe"],
        },
        "model_unnecessary_stops_at_most_a_fifth_of_the_thresholds": {
            "met": m["unnecessary_stops"] <= 0.2 * t["unnecessary_stops"],
            "model": m["unnecessary_stops"],
            "threshold": t["unnecessary_stops"],
        },
        "model_lost_time_within_25_percent_of_best": {
            "met": lost_gap <= 0.25,
            "model_mean_s": m["lost_time_s_mean"],
            "best_mean_s": b["lost_time_s_mean"],
            "excess": lost_gap,
        },
        "model_safe_where_threshold_unsafe_and_best_safe": {
            "met": not missed,
            "scenarios": len(saved_by_best),
            "model_unsafe": [_label(r) for r in missed],
        },
    }
    return {
        "overall": overall,
        "by_warning_s": by_warning,
        "goals": goals,
        "model_reliability": reliability_spoken(rows),
    }


def reliability_spoken(rows: list[dict]) -> dict[str, Any]:
    """How often the model policy's reliability was known during an alert, per warning
    time: the mean share of alert-time responses with every running-safety index's
    reliability known, and in how many scenarios it was known within 2 s of the alert's
    motion reaching the bridge."""
    out: dict[str, Any] = {}
    for w in sorted({r["scenario"]["warning_s"] for r in rows}):
        model = [r["policies"]["model"] for r in rows if r["scenario"]["warning_s"] == w]
        shares = [
            m["reliability_known_share"]
            for m in model
            if m.get("reliability_known_share") is not None
        ]
        after = [m.get("reliability_known_after_s") for m in model]
        out[f"{w:g}"] = {
            "scenarios": len(model),
            "with_an_alert": len(shares),
            "known_share_mean": sum(shares) / len(shares) if shares else None,
            "known_within_2_s": sum(1 for a in after if a is not None and a <= 2.0),
        }
    return out


def _label(r: dict) -> str:
    s = r["scenario"]
    return f"{s['motion']} {s['pga_g']:g} g {s['speed_kmh']:g} km/h W {s['warning_s']:g} s"


def format_table(summary: dict[str, Any]) -> str:
    """The table as text: one line per policy, overall then per warning time; the goals."""
    head = (
        f"{'policy':<10} {'n':>4} {'unsafe':>7} {'avoidably':>10} {'unneeded':>9} "
        f"{'stops':>6} {'lost mean s':>12} {'lost worst s':>13}"
    )
    lines = []

    def block(title: str, table: dict) -> None:
        lines.append(title)
        lines.append(head)
        for p in POLICIES:
            s = table[p]
            lines.append(
                f"{p:<10} {s['scenarios']:>4} {s['unsafe']:>7} {s['avoidably_unsafe']:>10} "
                f"{s['unnecessary_stops']:>9} {s['stops']:>6} {s['lost_time_s_mean']:>12.1f} "
                f"{s['lost_time_s_worst']:>13.1f}"
            )

    block("all scenarios", summary["overall"])
    for w, table in summary["by_warning_s"].items():
        block(f"warning time {w} s", table)
    lines.append("the model's reliability during an alert (every running-safety index known):")
    for w, r in summary.get("model_reliability", {}).items():
        share = r["known_share_mean"]
        lines.append(
            f"  warning {w} s: {'-' if share is None else f'{100 * share:.0f} %'} of the "
            f"responses during an alert, known within 2 s of its motion reaching the bridge in "
            f"{r['known_within_2_s']} of {r['with_an_alert']} scenarios with an alert"
        )
    lines.append("goals:")
    for name, g in summary["goals"].items():
        figures = ", ".join(f"{k} {v}" for k, v in g.items() if k != "met")
        lines.append(f"  {'MET ' if g['met'] else 'MISSED'} {name.replace('_', ' ')}: {figures}")
    return "\n".join(lines)
