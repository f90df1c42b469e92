"""Compare a replay's outputs with a bag's recorded ones, topic by topic.

- ``/speed_advisory``: the sequence exactly (level, model time, target speed, latched,
  causes); the reason text is reported when it differs, never decides.
- ``/safety_indices``: per model time, each index's value and peak within
  ``index_of_limit`` x its limit, its reliability within ``reliability``; limits, validity
  and the advisory named exactly.
- ``/train_response``: per model time, speed and chainage, the wheel and wheelset forces within
  ``force_of_static_load`` x the mean static wheel load; the status exactly.
- ``/train_state``: in order, chainage and speed.

A message present in one run only is a divergence at its model time. For each topic the diff
says the first divergence (model time), the worst field and by how much (recorded, replayed,
the excess over its tolerance)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tstbi_ros.bag.reader import BagReader
from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.datafiles import DataFileError, from_table, load_packaged, load_toml
from tstbi_ros.replay.run_spec import OUTPUT_TOPICS
from tstbi_ros.ros.convert import seconds as stamp_seconds

FORCE_FIELDS = ("wheel_vertical_force_n", "wheel_lateral_force_n", "wheelset_lateral_force_n")


@dataclass(frozen=True)
class Tolerance:
    index_of_limit: float
    reliability: float
    force_of_static_load: float
    speed_mps: float
    chainage_m: float


def load_tolerance(path: Path | str | None = None) -> Tolerance:
    """The packaged ``data/replay/tolerance.toml`` or the given file."""
    doc = load_packaged("replay/tolerance.toml") if path is None else load_toml(Path(path))
    where = f"{path or 'packaged replay/tolerance.toml'} [tolerance]"
    if "tolerance" not in doc:
        raise DataFileError(f"{where}: missing table")
    return from_table(Tolerance, doc["tolerance"], where)


@dataclass
class TopicDiff:
    topic: str
    recorded: int
    replayed: int
    first_divergence_s: float = math.nan  # model time of the first difference; NaN: none
    worst_field: str = ""
    worst_recorded: object = None
    worst_replayed: object = None
    worst_excess: float = 0.0  # |difference| / tolerance (inf for an exact field)
    notes: list[str] = field(default_factory=list)

    @property
    def agrees(self) -> bool:
        return math.isnan(self.first_divergence_s) and self.recorded == self.replayed

    def diverged(self, t_s: float, name: str, recorded, replayed, excess: float) -> None:
        if math.isnan(self.first_divergence_s) or t_s < self.first_divergence_s:
            self.first_divergence_s = t_s
        if excess > self.worst_excess or not self.worst_field:
            self.worst_field, self.worst_excess = name, excess
            self.worst_recorded, self.worst_replayed = recorded, replayed

    def as_dict(self) -> dict:
        return {
            "topic": self.topic,
            "agrees": self.agrees,
            "recorded": self.recorded,
            "replayed": self.replayed,
            "first_divergence_s": self.first_divergence_s,
            "worst_field": self.worst_field,
            "worst_recorded": _plain(self.worst_recorded),
            "worst_replayed": _plain(self.worst_replayed),
            "worst_excess": self.worst_excess,
            "notes": self.notes,
        }

    def line(self) -> str:
        if self.agrees:
            return f"{self.topic}: agrees ({self.recorded} messages)"
        text = f"{self.topic}: DIFFERS ({self.recorded} recorded, {self.replayed} replayed)"
        if not math.isnan(self.first_divergence_s):
            excess = (
                "exact field"
                if math.isinf(self.worst_excess)
                else f"{self.worst_excess:.3g} x its tolerance"
            )
            text += (
                f"; first divergence at model time {self.first_divergence_s:.3f} s; worst "
                f"{self.worst_field}: recorded {_show(self.worst_recorded)}, replayed "
                f"{_show(self.worst_replayed)} ({excess})"
            )
        return text


def _plain(v):
    if isinstance(v, float | np.floating):
        return float(v)
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def _show(v) -> str:
    if isinstance(v, float | np.floating):
        return f"{float(v):.6g}"
    return repr(v)


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def read_outputs(bag: Path) -> dict[str, list]:
    """The output topics of ``bag``, deserialized, in recorded order."""
    from rclpy.serialization import deserialize_message

    from tstbi_ros.ros.msgtypes import message_class

    reader = BagReader(bag)
    out: dict[str, list] = {t: [] for t in OUTPUT_TOPICS}
    present = [t for t in OUTPUT_TOPICS if t in reader.topics]
    classes = {t: message_class(reader.topics[t].type) for t in present}
    for m in reader.messages(present):
        out[m.topic].append(deserialize_message(m.data, classes[m.topic]))
    return out


def _close(d: TopicDiff, t: float, name: str, a: float, b: float, tol: float) -> None:
    if math.isnan(a) and math.isnan(b):
        return
    diff = abs(a - b)
    if not diff <= tol:  # (NaN against a number: a difference)
        d.diverged(t, name, a, b, diff / tol if math.isfinite(diff) else math.inf)


def _exact(d: TopicDiff, t: float, name: str, a, b) -> None:
    if not _same(a, b):
        d.diverged(t, name, a, b, math.inf)


def _by_time(d: TopicDiff, rec: list, rep: list) -> list[tuple[float, object, object]]:
    """Messages paired by model time (to the microsecond: a time summed step by step may
    differ in its last bit)."""
    ra = {round(float(m.model_time_s), 6): m for m in rec}
    rb = {round(float(m.model_time_s), 6): m for m in rep}
    for t in sorted(set(ra) ^ set(rb)):
        which = "recorded" if t in ra else "replayed"
        d.diverged(t, "model_time_s", t if t in ra else None, t if t in rb else None, math.inf)
        if len(d.notes) < 5:
            d.notes.append(f"a message at model time {t:.3f} s only in the {which} run")
    return [(t, ra[t], rb[t]) for t in sorted(set(ra) & set(rb))]


def compare_advisories(rec: list, rep: list) -> TopicDiff:
    d = TopicDiff("/speed_advisory", len(rec), len(rep))
    for i in range(max(len(rec), len(rep))):
        a = rec[i] if i < len(rec) else None
        b = rep[i] if i < len(rep) else None
        if a is None or b is None:
            m = a if a is not None else b
            which = "recorded" if a is not None else "replayed"
            d.diverged(float(m.model_time_s), "sequence", _adv(a), _adv(b), math.inf)
            d.notes.append(f"advisory #{m.sequence} only in the {which} run: {_adv(m)}")
            continue
        t = float(a.model_time_s) if math.isfinite(a.model_time_s) else 0.0
        for name in ("sequence", "level", "model_time_s", "target_speed_mps", "latched"):
            va, vb = getattr(a, name), getattr(b, name)
            if not _same(va, vb):
                d.diverged(t, f"#{a.sequence} {name}", _adv(a), _adv(b), math.inf)
                break
        else:
            if list(a.causes) != list(b.causes):
                d.diverged(t, f"#{a.sequence} causes", list(a.causes), list(b.causes), math.inf)
            elif a.reason != b.reason:
                d.notes.append(f"#{a.sequence} reason: {a.reason!r} -> {b.reason!r}")
    return d


def _adv(m) -> str | None:
    if m is None:
        return None
    level = AdvisoryLevel(m.level).name if m.level in set(AdvisoryLevel) else m.level
    target = "" if math.isnan(m.target_speed_mps) else f" {m.target_speed_mps * 3.6:.1f} km/h"
    return f"#{m.sequence} {level}{target} at {m.model_time_s:.3f} s"


def compare_indices(rec: list, rep: list, tol: Tolerance) -> TopicDiff:
    d = TopicDiff("/safety_indices", len(rec), len(rep))
    for t, a, b in _by_time(d, rec, rep):
        for name in ("valid", "advisory_sequence", "limit_set"):
            _exact(d, t, name, getattr(a, name), getattr(b, name))
        ia = {ix.name: ix for ix in a.indices}
        ib = {ix.name: ix for ix in b.indices}
        _exact(d, t, "index names", sorted(ia), sorted(ib))
        for name in sorted(set(ia) & set(ib)):
            x, y = ia[name], ib[name]
            _exact(d, t, f"{name}.limit", x.limit, y.limit)
            scale = tol.index_of_limit * (abs(x.limit) if x.limit else 1.0)
            _close(d, t, f"{name}.value", x.value, y.value, scale)
            _close(d, t, f"{name}.peak_value", x.peak_value, y.peak_value, scale)
            _close(d, t, f"{name}.reliability", x.reliability, y.reliability, tol.reliability)
    return d


def compare_responses(rec: list, rep: list, tol: Tolerance) -> TopicDiff:
    d = TopicDiff("/train_response", len(rec), len(rep))
    for t, a, b in _by_time(d, rec, rep):
        _exact(d, t, "status", a.status, b.status)
        _close(d, t, "speed_mps", a.speed_mps, b.speed_mps, tol.speed_mps)
        _close(d, t, "train_chainage_m", a.train_chainage_m, b.train_chainage_m, tol.chainage_m)
        static = np.asarray(a.wheel_static_load_n, dtype=float)
        scale = tol.force_of_static_load * (float(static.mean()) if static.size else 1.0)
        for name in FORCE_FIELDS:
            x = np.asarray(getattr(a, name), dtype=float)
            y = np.asarray(getattr(b, name), dtype=float)
            if x.shape != y.shape:
                _exact(d, t, f"{name} length", x.size, y.size)
                continue
            if x.size:
                k = int(np.nanargmax(np.abs(x - y))) if np.isfinite(x - y).any() else 0
                _close(d, t, f"{name}[{k}]", float(x[k]), float(y[k]), scale)
    return d


def compare_states(rec: list, rep: list, tol: Tolerance) -> TopicDiff:
    d = TopicDiff("/train_state", len(rec), len(rep))
    for a, b in zip(rec, rep, strict=False):
        t = stamp_seconds(a.header.stamp)  # (model time in lockstep)
        _close(d, t, "chainage_m", a.chainage_m, b.chainage_m, tol.chainage_m)
        _close(d, t, "speed_mps", a.speed_mps, b.speed_mps, tol.speed_mps)
    if len(rec) != len(rep):
        longer = rec if len(rec) > len(rep) else rep
        m = longer[min(len(rec), len(rep))]
        t = stamp_seconds(m.header.stamp)
        d.diverged(t, "message count", len(rec), len(rep), math.inf)
    return d


def compare_outputs(recorded: dict[str, list], replayed: dict[str, list], tol: Tolerance):
    """One :class:`TopicDiff` per output topic."""
    return [
        compare_advisories(recorded["/speed_advisory"], replayed["/speed_advisory"]),
        compare_indices(recorded["/safety_indices"], replayed["/safety_indices"], tol),
        compare_responses(recorded["/train_response"], replayed["/train_response"], tol),
        compare_states(recorded["/train_state"], replayed["/train_state"], tol),
    ]
