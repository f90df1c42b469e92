"""A train's longitudinal answer to speed advisories: constant deceleration braking after a
brake build-up delay, clocked by the model time (so a closed loop replays deterministically
given the advisories' model times).

- PROCEED, CAUTION: hold the speed (traction is not modelled: a train resumes speed under
  dispatch's instruction, not on its own);
- REDUCE_SPEED: service braking (default 0.5 m/s^2) down to the target; with the target
  still pending, service braking until it is known;
- STOP: emergency braking (default 1.0 m/s^2) to a stand.
Open loop: the speed stays constant whatever is advised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tstbi_ros.codes import AdvisoryLevel

PROCEED, CAUTION, REDUCE_SPEED, STOP = AdvisoryLevel


@dataclass(frozen=True)
class BrakingParams:
    service_mps2: float = 0.5
    emergency_mps2: float = 1.0
    delay_s: float = 0.5  # from the advisory to full braking effort
    open_loop: bool = False

    def __post_init__(self) -> None:
        for name in ("service_mps2", "emergency_mps2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"braking {name} = {v} m/s^2 must be > 0")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ValueError(f"braking delay_s = {self.delay_s} s must be >= 0")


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

    def advise(self, t_s: float, level: int, target_speed_mps: float) -> None:
        """Take up an advisory at model time t_s (a new level starts the brake delay; a new
        REDUCE_SPEED target does not: the brakes are already applied)."""
        if level != self.level:
            self._since = max(t_s, self.t)
        self.level, self.target = AdvisoryLevel(level), target_speed_mps

    def _decel(self, t: float) -> float:
        if self.p.open_loop or t < self._since + self.p.delay_s:
            return 0.0
        if self.level == STOP:
            return self.p.emergency_mps2 if self.v > 0 else 0.0
        if self.level == REDUCE_SPEED and (not math.isfinite(self.target) or self.v > self.target):
            return self.p.service_mps2
        return 0.0

    def advance(self, t_s: float, max_step_s: float = 0.01) -> None:
        """Integrate to model time t_s (sub-steps of at most ``max_step_s``)."""
        while self.t < t_s - 1e-12:
            dt = min(max_step_s, t_s - self.t)
            d = self._decel(self.t)
            v_new = max(self.v - d * dt, 0.0)
            if self.level == REDUCE_SPEED and math.isfinite(self.target) and d > 0:
                v_new = max(v_new, min(self.target, self.v))
            self.x += 0.5 * (self.v + v_new) * dt
            self.a = (v_new - self.v) / dt
            self.v = v_new
            self.t += dt
