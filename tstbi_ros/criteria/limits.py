"""Limit sets: for each running-safety or comfort index its limit and evaluation rule,
loaded from ``data/safety/limits.toml`` (or a file of the same form) and validated once.

Indices (Zeng et al. 2015 Table 6, Zhang et al. 2010 eqs. 12-13, Gong et al. 2020 eq. 15):
- ``derailment_factor`` Q/P per wheel;
- ``wheel_unloading`` dP/P_st = (P_st - P) / P_st per wheel;
- ``wheelset_lateral_force`` |H| per wheelset, limit 0.85 (10 + P_st/3) kN (Prud'homme) with
  P_st the static wheelset load in kN: 53.83 kN at 160 kN, 49.87 kN at 146 kN;
- ``carbody_accel_vertical`` / ``carbody_accel_lateral`` per car (comfort only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tstbi_ros.criteria.errors import SafetyConfigError
from tstbi_ros.datafiles import load_packaged, load_toml, reject_unknown, require

INDEX_NAMES = (
    "derailment_factor",
    "wheel_unloading",
    "wheelset_lateral_force",
    "carbody_accel_vertical",
    "carbody_accel_lateral",
)
RULES = ("filtered_sliding_mean", "filtered", "sliding_mean", "lowpass", "peak")
# the rules the model evaluates at its step (model/measurement.py) and the indices they exist for
MODEL_RULES = {
    "filtered_sliding_mean": ("derailment_factor", "wheelset_lateral_force"),
    "filtered": ("wheel_unloading",),
}
_UNITS = {
    "derailment_factor": "1",
    "wheel_unloading": "1",
    "wheelset_lateral_force": "N",
    "carbody_accel_vertical": "m/s^2",
    "carbody_accel_lateral": "m/s^2",
}


@dataclass(frozen=True)
class IndexLimit:
    """One index of a limit set. ``limit`` is the fixed limit (NaN for the Prud'homme form,
    see :meth:`limits_for`); ``window_m`` for the sliding means, ``cutoff_hz`` for the
    low-passes. The ``filtered*`` rules are computed by the model at its step
    (``model.measurement``); the response says how, and must agree with the rule."""

    name: str
    unit: str
    rule: str
    limit: float = math.nan
    window_m: float = math.nan
    cutoff_hz: float = math.nan
    comfort_only: bool = False
    prudhomme_factor: float = math.nan
    prudhomme_constant_kn: float = math.nan
    prudhomme_divisor: float = math.nan

    def limits_for(self, static_load_n: np.ndarray) -> np.ndarray:
        """Limit per channel; for the Prud'homme form from the static wheelset loads (N)."""
        if math.isnan(self.limit):
            p_kn = np.asarray(static_load_n, dtype=float) / 1e3
            return (
                self.prudhomme_factor
                * (self.prudhomme_constant_kn + p_kn / self.prudhomme_divisor)
                * 1e3
            )
        return np.full(np.shape(static_load_n), self.limit)


@dataclass(frozen=True)
class LimitSet:
    name: str
    description: str
    indices: tuple[IndexLimit, ...]

    def index(self, name: str) -> IndexLimit:
        for ix in self.indices:
            if ix.name == name:
                return ix
        raise KeyError(name)


def _positive(table: dict, key: str, where: str) -> float:
    return float(require(table, key, where, positive=True, error=SafetyConfigError))


def _index(name: str, table: object, where: str) -> IndexLimit:
    if not isinstance(table, dict):
        raise SafetyConfigError(f"{where}: expected a table")
    allowed = {"limit", "unit", "rule", "window_m", "cutoff_hz", "comfort_only"}
    if name == "wheelset_lateral_force":
        allowed |= {"prudhomme_factor", "prudhomme_constant_kn", "prudhomme_divisor"}
    reject_unknown(table, allowed, where, SafetyConfigError)
    unit = table.get("unit")
    if unit != _UNITS[name]:
        raise SafetyConfigError(f"{where}: unit = {unit!r}; {name} is in {_UNITS[name]!r}")
    rule = table.get("rule", "peak")
    if rule not in RULES:
        raise SafetyConfigError(f"{where}: rule = {rule!r}; expected one of {', '.join(RULES)}")
    if rule in MODEL_RULES and name not in MODEL_RULES[rule]:
        raise SafetyConfigError(
            f"{where}: rule = {rule!r} exists for {', '.join(MODEL_RULES[rule])} only"
        )
    kw: dict = {"name": name, "unit": unit, "rule": rule}
    if rule in ("sliding_mean", "filtered_sliding_mean"):
        kw["window_m"] = _positive(table, "window_m", where)
    if rule in ("lowpass", "filtered", "filtered_sliding_mean"):
        kw["cutoff_hz"] = _positive(table, "cutoff_hz", where)
    if "limit" in table:
        kw["limit"] = _positive(table, "limit", where)
    elif name == "wheelset_lateral_force" and "prudhomme_factor" in table:
        for key in ("prudhomme_factor", "prudhomme_constant_kn", "prudhomme_divisor"):
            kw[key] = _positive(table, key, where)
    else:
        raise SafetyConfigError(f"{where}: missing key 'limit'")
    comfort = table.get("comfort_only", False)
    if not isinstance(comfort, bool):
        raise SafetyConfigError(f"{where}: comfort_only = {comfort!r} must be true or false")
    kw["comfort_only"] = comfort
    return IndexLimit(**kw)


def load_limit_set(name: str = "default", path: Path | str | None = None) -> LimitSet:
    """The limit set ``name`` from ``path`` (default: the packaged ``limits.toml``)."""
    source = str(path) if path else "tstbi_ros/data/safety/limits.toml"
    doc = load_toml(path) if path else load_packaged("safety/limits.toml")
    if name not in doc:
        raise SafetyConfigError(
            f"{source}: unknown limit set {name!r}; the file has {', '.join(sorted(doc))}"
        )
    table = doc[name]
    where = f"{source} [{name}]"
    if not isinstance(table, dict):
        raise SafetyConfigError(f"{where}: expected a table")
    reject_unknown(table, {"description", *INDEX_NAMES}, where, SafetyConfigError)
    missing = [n for n in INDEX_NAMES if n not in table]
    if missing:
        raise SafetyConfigError(f"{where}: missing index {missing[0]!r}")
    indices = tuple(_index(n, table[n], f"{where}.{n}") for n in INDEX_NAMES)
    return LimitSet(name, str(table.get("description", "")), indices)
