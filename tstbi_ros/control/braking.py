"""A train's longitudinal answer to speed advisories: constant deceleration braking after a
brake build-up delay, clocked by the model time (so a closed loop replays deterministically
given the advisories' model times).

- PROCEED, CAUTION: hold the speed (traction is not modelled: a train resumes speed under
  dispatch's instruction, not on its own);
- REDUCE_SPEED: service braking (default 0.5 m/s^2) down to the target; with the target
  still pending, service braking until it is known;
- STOP: emergency braking (default 1.0 m/s^2) to a stand.
A change of level takes ``delay_s`` to act (the brake's build-up or release). Through that
delay a train already braking keeps braking as before (REDUCE_SPEED -> STOP: the service rate
until the emergency brake applies): only a first application, from a train not braking,
starts from no braking.
Open loop: the speed stays constant whatever is advised.

The rates come from one source, ``data/control/braking.toml`` (:func:`default_braking`): the
train node's parameters default to them and the look-ahead's what-ifs assume them (or the
rates a train node says it brakes at, in its TrainStates).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.datafiles import DataFileError, from_table, load_packaged, load_toml, reject_unknown

PROCEED, CAUTION, REDUCE_SPEED, STOP = AdvisoryLevel


@dataclass(frozen=True)
class BrakingParams:
    service_mps2: float
    emergency_mps2: float
    delay_s: float  # from the advisory to full braking effort
    open_loop: bool = False

    def __post_init__(self) -> None:
        for name in ("service_mps2", "emergency_mps2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"braking {name} = {v} m/s^2 must be > 0")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ValueError(f"braking delay_s = {self.delay_s} s must be >= 0")


@dataclass(frozen=True)
class _BrakingTable:
    service_mps2: float
    emergency_mps2: float
    delay_s: float


def load_braking(path: Path | str | None = None) -> BrakingParams:
    """The braking of ``path`` (a TOML with a [braking] table), or the packaged one."""
    source = str(path) if path else "tstbi_ros/data/control/braking.toml"
    doc = load_toml(path) if path else load_packaged("control/braking.toml")
    reject_unknown(doc, {"braking"}, source)
    t = from_table(
        _BrakingTable,
        doc.get("braking"),
        f"{source} [braking]",
        ranges={"delay_s": (-math.inf, 60.0)},
    )
    try:
        return BrakingParams(t.service_mps2, t.emergency_mps2, t.delay_s)
    except ValueError as exc:
        raise DataFileError(f"{source} [braking]: {exc}") from None


@functools.cache
def default_braking() -> BrakingParams:
    """The packaged braking (read once)."""
    return load_braking()


def open_loop_braking() -> BrakingParams:
    """The packaged rates, the speed kept whatever is advised."""
    return replace(default_braking(), open_loop=True)


def braking_change_note(braking: BrakingParams | None, what_ifs: bool) -> str:
    """What to say when a train's TrainStates start saying other braking ('' if nothing):
    none said (the what-ifs assume the packaged rates), or rates not the packaged ones that
    the what-ifs (when they run) take instead."""
    if braking is None:
        return (
            "the train does not say its braking: the what-ifs assume the packaged rates "
            "(data/control/braking.toml)"
        )
    if braking != default_braking() and what_ifs:
        return (
            f"the train brakes at {braking.service_mps2:g} / {braking.emergency_mps2:g} "
            f"m/s^2 after {braking.delay_s:g} s, not the packaged rates: the what-ifs take "
            "the train's"
        )
    return ""


class TrainControl:
    def __init__(self, params: BrakingParams, chainage_m: float, speed_mps: float) -> None:
        if not (math.isfinite(speed_mps) and speed_mps >= 0):
            raise ValueError(f"initial speed {speed_mps} m/s must be finite and >= 0")
        self.p = params
        self.x = chainage_m
        self.v = speed_mps
        self.a = 0.0
        self.t = 0.0
        self.level = CAUTION
        self.target = math.nan
        self._since = 0.0  # model time the current advisory was taken up
        # through the delay of a change: the level and target before it, if it was braking
        self._before: tuple[AdvisoryLevel, float] | None = None

    def advise(self, t_s: float, level: int, target_speed_mps: float) -> None:
        """Take up an advisory at model time t_s (a new level starts the brake delay, through
        which a braking train keeps its braking; a new REDUCE_SPEED target does not: the
        brakes are already applied)."""
        if level != self.level:
            t = max(t_s, self.t)
            braking = self._decel(t) > 0
            self._before = (self.level, self.target) if braking else None
            self._since = t
        self.level, self.target = AdvisoryLevel(level), target_speed_mps

    def _rule(self, level: AdvisoryLevel, target: float) -> float:
        """The deceleration ``level`` asks for at the current speed (m/s^2)."""
        if level == STOP:
            return self.p.emergency_mps2 if self.v > 0 else 0.0
        if level == REDUCE_SPEED and (not math.isfinite(target) or self.v > target):
            return self.p.service_mps2
        return 0.0

    def _decel(self, t: float) -> float:
        if self.p.open_loop:
            return 0.0
        if t < self._since + self.p.delay_s:
            return 0.0 if self._before is None else self._rule(*self._before)
        return self._rule(self.level, self.target)

    def advance(self, t_s: float, max_step_s: float = 0.01) -> None:
        """Integrate to model time t_s (sub-steps of at most ``max_step_s``)."""
        while self.t < t_s - 1e-12:
            dt = min(max_step_s, t_s - self.t)
            d = self._decel(self.t)
            v_new = max(self.v - d * dt, 0.0)
            level, target = self.level, self.target
            if self._before is not None and self.t < self._since + self.p.delay_s:
                level, target = self._before  # braking as before the change, for now
            if level == REDUCE_SPEED and math.isfinite(target) and d > 0:
                v_new = max(v_new, min(target, self.v))
            self.x += 0.5 * (self.v + v_new) * dt
            self.a = (v_new - self.v) / dt
            self.v = v_new
            self.t += dt


@dataclass(frozen=True)
class BrakingPlan:
    """The train from (t_now, x_now, v_now): the speed held for ``delay_s``, then braking at
    ``decel_mps2`` down to ``target_mps``, then held - a REDUCE_SPEED from a train not yet
    braking, in closed form (the look-ahead's what-ifs follow it; :class:`TrainControl`
    steps the same, tests/safety/test_closed_loop.py)."""

    t_now: float
    x_now: float
    v_now: float
    target_mps: float
    decel_mps2: float
    delay_s: float

    def _phases(self) -> list[tuple[float, float, float]]:
        """(start time, start speed, acceleration) of each phase."""
        t1 = self.t_now + self.delay_s
        dv = max(self.v_now - self.target_mps, 0.0)
        t2 = t1 + dv / self.decel_mps2
        return [
            (self.t_now, self.v_now, 0.0),
            (t1, self.v_now, -self.decel_mps2),
            (t2, self.v_now - dv, 0.0),
        ]

    def position_at(self, t: float) -> float:
        x = self.x_now
        ph = self._phases()
        for k, (ts, vs, a) in enumerate(ph):
            te = ph[k + 1][0] if k + 1 < len(ph) else math.inf
            if t <= ts:
                break
            d = min(t, te) - ts
            x += vs * d + 0.5 * a * d * d
        return x

    def time_at(self, x: float) -> float:
        """When the leading axle reaches chainage x (inf: never; before now: now)."""
        if x <= self.x_now:
            return self.t_now
        ph = self._phases()
        for k, (ts, vs, a) in enumerate(ph):
            te = ph[k + 1][0] if k + 1 < len(ph) else math.inf
            xs = self.position_at(ts)
            xe = self.position_at(te) if math.isfinite(te) else math.inf
            if x > xe:
                continue
            if a == 0.0:
                return ts + (x - xs) / vs if vs > 0 else math.inf
            disc = vs * vs + 2 * a * (x - xs)
            return ts + (-vs + math.sqrt(max(disc, 0.0))) / a
        return math.inf

    def profile(self, t0: float) -> tuple[np.ndarray, np.ndarray]:
        """The speed as (times, speeds) from ``t0`` (what-if time 0) for :class:`TrainPath`."""
        pts = [(max(ts - t0, 0.0), vs) for ts, vs, _ in self._phases()]
        ph = self._phases()
        v_t0 = ph[0][1]
        for ts, vs, a in ph:
            if ts <= t0:
                v_t0 = vs + a * (t0 - ts)
        pts = [(0.0, v_t0)] + [(t, v) for t, v in pts if t > 0.0]
        return np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
