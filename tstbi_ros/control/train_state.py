"""What a receiver of a TrainState checks before it believes it (ROS-free): the one rule the
simulator and the safety node apply.

A state is believed when its train id is the receiver's, its chainage and speed are finite,
its speed is in [0, the consist's maximum x 1.2] (``model.vehicle.max_train_speed_mps``), its
stamp is fresh (not older than ``max_age_s`` on the receiver's clock, nor in its future by
more than that), and it follows from the last believed state: its model time does not go
back, and its chainage is where the two speeds carry the train over the model time between
them (trapezoid rule) within ``position_tolerance_m``. Model time, not the stamps: the train
node is clocked by the responses, so when the model runs slower than real time the stamps
(wall clock) are further apart than the positions (the rule on stamps raised "chainage
jumped -250 m" at every state of a lagging run). Otherwise the receiver keeps its last
believed state and says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

POSITION_TOLERANCE_M = 5.0  # a TrainState further than this from its own kinematics jumped


def train_state_problem(
    train_id: str,
    expected_train_id: str,
    chainage_m: float,
    speed_mps: float,
    age_s: float,
    *,
    max_speed_mps: float,
    max_age_s: float,
) -> str:
    """Why the state alone is not believed; '' if it is."""
    if train_id != expected_train_id:
        return f"train_id {train_id!r} is not {expected_train_id!r}"
    if not (math.isfinite(speed_mps) and math.isfinite(chainage_m)):
        return f"speed {speed_mps} m/s, chainage {chainage_m} m not finite"
    if speed_mps < 0:
        return f"speed {speed_mps} m/s is negative"
    if speed_mps > max_speed_mps:
        return (
            f"speed {speed_mps:.4g} m/s ({speed_mps * 3.6:.4g} km/h) is above the consist's "
            f"limit {max_speed_mps:.4g} m/s ({max_speed_mps * 3.6:.0f} km/h)"
        )
    if not math.isfinite(age_s) or age_s > max_age_s:
        return f"header stamp {age_s:.2f} s old (stale)"
    if age_s < -max_age_s:
        return f"header stamp {-age_s:.2f} s in the future"
    return ""


@dataclass(frozen=True)
class BelievedState:
    model_time_s: float
    chainage_m: float
    speed_mps: float


class TrainStateCheck:
    """The check of a stream of TrainStates: each alone (:func:`train_state_problem`), and
    against the last believed one on model time."""

    def __init__(
        self,
        expected_train_id: str,
        *,
        max_speed_mps: float,
        max_age_s: float,
        position_tolerance_m: float = POSITION_TOLERANCE_M,
    ) -> None:
        self.expected_train_id = expected_train_id
        self.max_speed_mps = max_speed_mps
        self.max_age_s = max_age_s
        self.position_tolerance_m = position_tolerance_m
        self.last: BelievedState | None = None

    def check(
        self,
        train_id: str,
        chainage_m: float,
        speed_mps: float,
        model_time_s: float,
        age_s: float,
    ) -> str:
        """Why this state is not believed ('' if it is; it becomes the last believed)."""
        problem = train_state_problem(
            train_id,
            self.expected_train_id,
            chainage_m,
            speed_mps,
            age_s,
            max_speed_mps=self.max_speed_mps,
            max_age_s=self.max_age_s,
        )
        if not problem and not math.isfinite(model_time_s):
            problem = f"model_time_s {model_time_s} s not finite"
        if not problem and self.last is not None:
            problem = self._follows(chainage_m, speed_mps, model_time_s)
        if not problem:
            self.last = BelievedState(model_time_s, chainage_m, speed_mps)
        return problem

    def _follows(self, chainage_m: float, speed_mps: float, model_time_s: float) -> str:
        last = self.last
        assert last is not None
        dt = model_time_s - last.model_time_s
        if dt < 0:
            return f"model time went back from {last.model_time_s:.3f} s to {model_time_s:.3f} s"
        expected = 0.5 * (speed_mps + last.speed_mps) * dt
        jump = chainage_m - last.chainage_m - expected
        if abs(jump) > self.position_tolerance_m:
            return (
                f"chainage jumped {jump:+.1f} m against the speed over {dt:.3f} s of model "
                f"time ({last.chainage_m:.1f} -> {chainage_m:.1f} m)"
            )
        return ""
