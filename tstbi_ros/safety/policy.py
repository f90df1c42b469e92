"""The advisory policy's configuration: thresholds, hysteresis, hold time, fail-safe levels,
look-ahead and the optional alert rules, from ``data/safety/policy.toml`` (or a file of the
same form), validated once."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.criteria.errors import SafetyConfigError
from tstbi_ros.datafiles import from_table, load_packaged, load_toml, reject_unknown

PROCEED, CAUTION, REDUCE_SPEED, STOP = AdvisoryLevel  # the levels, by name
LEVEL_NAMES = tuple(level.name for level in AdvisoryLevel)
ALERT_TRIGGERS = ("p_wave", "accel_threshold", "intensity", "any")


def level_of(name: str, where: str) -> int:
    if name not in LEVEL_NAMES:
        raise SafetyConfigError(
            f"{where}: level {name!r}; expected one of {', '.join(LEVEL_NAMES)}"
        )
    return LEVEL_NAMES.index(name)


@dataclass(frozen=True)
class IndexThresholds:
    caution_ratio: float
    reduce_ratio: float
    stop_ratio: float
    predicted_caution_ratio: float
    predicted_reduce_ratio: float
    reliability_caution: float
    reliability_target: float
    hysteresis: float
    hold_s: float


@dataclass(frozen=True)
class StopRelease:
    quiet_window_s: float
    subsided_pga_mps2: float


@dataclass(frozen=True)
class FailSafe:
    waiting: int
    response_timeout_s: float
    ground_motion_timeout_s: float
    alert_active_s: float
    simulator_degraded: int
    simulator_diverged: int
    simulator_silent: int
    simulator_silent_during_alert: int
    ground_motion_stale: int
    ground_motion_stale_during_alert: int
    invalid_response: int
    invalid_train_state: int
    unknown_limit_set: int
    ground_motion_invalid: int
    ground_motion_invalid_during_alert: int
    ground_motion_max_age_s: float
    ground_motion_conflict: int
    ground_motion_conflict_during_alert: int
    conflict_refuses_ack_s: float
    train_state_timeout_s: float
    train_state_silent: int
    train_state_silent_during_alert: int
    assessment_pending: int
    assessment_s: float
    reliability_unknown_during_alert: int
    safety_failed: int


@dataclass(frozen=True)
class Lookahead:
    enabled: bool
    horizon_s: float
    warmup_s: float
    forecast_window_s: float
    step_kmh: float
    min_speed_kmh: float
    margin: float
    duty_cycle: float
    period_s: float
    approach_lead_m: float
    max_window_s: float
    research_growth: float


@dataclass(frozen=True)
class AlertRule:
    trigger: str
    min_pga_mps2: float
    min_jma_intensity: float
    level: int


@dataclass(frozen=True)
class PolicyConfig:
    indices: IndexThresholds
    stop_release: StopRelease
    fail_safe: FailSafe
    lookahead: Lookahead
    alert_rules: tuple[AlertRule, ...]


def _table(doc: dict, key: str, where: str) -> dict:
    t = doc.get(key)
    if not isinstance(t, dict):
        raise SafetyConfigError(f"{where}: missing table [{key}]")
    return t


def _build(cls, t: dict, where: str, ranges: dict[str, tuple[float, float]]):
    """One policy table through the package's one table validator (levels by name)."""
    levels = {f.name: level_of for f in fields(cls) if f.type in ("int", int)}
    return from_table(cls, t, where, ranges=ranges, parsers=levels, error=SafetyConfigError)


def load_policy(path: Path | str | None = None) -> PolicyConfig:
    source = str(path) if path else "tstbi_ros/data/safety/policy.toml"
    doc = load_toml(path) if path else load_packaged("safety/policy.toml")
    reject_unknown(
        doc,
        {"indices", "stop_release", "fail_safe", "lookahead", "alert_rules"},
        source,
        SafetyConfigError,
    )
    unit = (0.0, 1.0)
    ix = _build(
        IndexThresholds,
        _table(doc, "indices", source),
        f"{source} [indices]",
        {"reliability_caution": unit, "reliability_target": unit, "hysteresis": unit},
    )
    if not ix.caution_ratio <= ix.reduce_ratio <= ix.stop_ratio:
        raise SafetyConfigError(
            f"{source} [indices]: caution_ratio <= reduce_ratio <= stop_ratio is violated "
            f"({ix.caution_ratio}, {ix.reduce_ratio}, {ix.stop_ratio})"
        )
    if ix.reliability_target > ix.reliability_caution:
        raise SafetyConfigError(
            f"{source} [indices]: reliability_target = {ix.reliability_target} must not "
            f"exceed reliability_caution = {ix.reliability_caution}"
        )
    rules = []
    raw_rules = doc.get("alert_rules", [])
    if not isinstance(raw_rules, list):
        raise SafetyConfigError(f"{source}: alert_rules must be an array of tables")
    for i, r in enumerate(raw_rules):
        where = f"{source} [[alert_rules]] #{i + 1}"
        if not isinstance(r, dict):
            raise SafetyConfigError(f"{where}: expected a table")
        reject_unknown(
            r,
            {"enabled", "trigger", "min_pga_mps2", "min_jma_intensity", "level"},
            where,
            SafetyConfigError,
        )
        if not isinstance(r.get("enabled", True), bool):
            raise SafetyConfigError(f"{where}: enabled = {r['enabled']!r} must be true/false")
        if r.get("trigger") not in ALERT_TRIGGERS:
            raise SafetyConfigError(
                f"{where}: trigger = {r.get('trigger')!r}; "
                f"expected one of {', '.join(ALERT_TRIGGERS)}"
            )
        pga = r.get("min_pga_mps2", 0.0)
        jma = r.get("min_jma_intensity", -math.inf)
        for key, v in (("min_pga_mps2", pga), ("min_jma_intensity", jma)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
                raise SafetyConfigError(f"{where}: {key} = {v!r} must be a number")
        rule = AlertRule(
            r["trigger"], float(pga), float(jma), level_of(str(r.get("level")), where)
        )
        if r.get("enabled", True):  # a disabled rule is still checked: it may be switched on
            rules.append(rule)
    return PolicyConfig(
        ix,
        _build(StopRelease, _table(doc, "stop_release", source), f"{source} [stop_release]", {}),
        _build(FailSafe, _table(doc, "fail_safe", source), f"{source} [fail_safe]", {}),
        _build(
            Lookahead,
            _table(doc, "lookahead", source),
            f"{source} [lookahead]",
            {"margin": (0.0, 1.0), "duty_cycle": (0.0, 1.0)},
        ),
        tuple(rules),
    )
