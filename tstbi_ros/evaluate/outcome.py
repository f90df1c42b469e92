"""What one crossing under one policy came to: safe or not, stopped or not, the speed on
leaving the bridge, and the time lost against line speed.

- **safe**: every running-safety index (derailment factor, wheel unloading, lateral wheelset
  force: EN 14363 quantities as the safety node evaluates them) at or below its limit over
  the run. The car-body accelerations are ride comfort: reported, never counted as unsafe
  (as the advisory policy treats them).
- **time lost** over ``distance_m`` from the train's start, against running it at line speed:
  the run as simulated; then, off the bridge, the braking the train was still following
  (a STOP to a stand, a REDUCE_SPEED to its target); a train that stood still waits
  ``restart_s`` (dispatch's acknowledgement and the restart, counted from the end of the
  shaking); back to line speed at ``accel_mps2``; the rest at line speed. Traction is not
  modelled in the run itself (``control.braking``): a train slowed on the bridge
  accelerates only after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.control.braking import BrakingParams
from tstbi_ros.criteria.limits import LimitSet
from tstbi_ros.evaluate.matrix import LostTime
from tstbi_ros.safety.closed_loop import ClosedLoopResult


@dataclass(frozen=True)
class Outcome:
    action: str  # what the train did: "line speed", "STOP at 3.45 s", "advised", ...
    peak_ratios: dict[str, float]  # index -> peak / limit over the run
    safe: bool
    worst_index: str  # the running-safety index nearest its limit (or furthest over)
    worst_ratio: float
    comfort_ratio: float  # the larger car-body acceleration's peak / limit
    stopped: bool  # stood still (or was braking to a stand when the run ended)
    leave_speed_kmh: float | None  # speed as the last axle left the bridge; None: it did not
    lost_time_s: float
    end_s: float  # model time the run ended
    wall_s: float = 0.0  # its compute time here
    # during an alert: the share of responses with every running-safety reliability known
    # (NaN: no alert reached), and how long after the alert's motion reached the bridge the
    # first was (NaN: never; negative: before)
    reliability_known_share: float = math.nan
    reliability_known_after_s: float = math.nan

    def row(self) -> dict:
        return {
            "action": self.action,
            "safe": self.safe,
            "worst_index": self.worst_index,
            "worst_ratio": self.worst_ratio,
            "comfort_ratio": self.comfort_ratio,
            "stopped": self.stopped,
            "leave_speed_kmh": self.leave_speed_kmh,
            "lost_time_s": self.lost_time_s,
            "end_s": self.end_s,
            "wall_s": self.wall_s,
            "peak_ratios": self.peak_ratios,
            "reliability_known_share": _num(self.reliability_known_share),
            "reliability_known_after_s": _num(self.reliability_known_after_s),
        }


def _num(v: float) -> float | None:
    return v if math.isfinite(v) else None


def lost_time_s(
    result: ClosedLoopResult, line_speed_mps: float, braking: BrakingParams, lt: LostTime
) -> tuple[float, bool]:
    """(time lost over ``lt.distance_m`` against line speed, whether the train stood still)."""
    v0 = line_speed_mps
    t = float(result.t_s[-1]) if result.t_s.size else 0.0
    x = result.end_m
    v = result.final_speed_mps if result.speed_mps.size else v0
    stood = bool(result.speed_mps.size and result.speed_mps.min() == 0.0)
    level, target = result.train_level, result.train_target_mps
    # the braking it still follows, off the bridge
    if level == AdvisoryLevel.STOP and v > 0:
        t += v / braking.emergency_mps2
        x += v * v / (2 * braking.emergency_mps2)
        v, stood = 0.0, True
    elif level == AdvisoryLevel.REDUCE_SPEED and math.isfinite(target) and target < v:
        t += (v - target) / braking.service_mps2
        x += (v * v - target * target) / (2 * braking.service_mps2)
        v = target
    if stood:
        t += lt.restart_s
    if v < v0:
        t += (v0 - v) / lt.accel_mps2
        x += (v0 * v0 - v * v) / (2 * lt.accel_mps2)
    goal = result.start_m + lt.distance_m
    t += (goal - x) / v0  # negative if the run itself went past the goal: counted back
    return t - lt.distance_m / v0, stood


def outcome(
    action: str,
    result: ClosedLoopResult,
    limits: LimitSet,
    line_speed_mps: float,
    braking: BrakingParams,
    lt: LostTime,
) -> Outcome:
    """The outcome of one run (:func:`~tstbi_ros.safety.closed_loop.run_closed_loop`)."""
    comfort = {ix.name for ix in limits.indices if ix.comfort_only}
    running = {k: v for k, v in result.peak_ratios.items() if k not in comfort}
    if not running:
        raise ValueError("the run evaluated no running-safety index")
    worst = max(running, key=lambda k: running[k])
    # NaN (never evaluated) is not "within the limit"
    safe = all(math.isfinite(r) and r <= 1.0 for r in running.values())
    lost, stood = lost_time_s(result, line_speed_mps, braking, lt)
    return Outcome(
        action=action,
        peak_ratios=dict(result.peak_ratios),
        safe=safe,
        worst_index=worst,
        worst_ratio=running[worst],
        comfort_ratio=max((v for k, v in result.peak_ratios.items() if k in comfort), default=0.0),
        stopped=stood,
        leave_speed_kmh=result.final_speed_mps * 3.6 if result.crossed else None,
        lost_time_s=lost,
        end_s=float(result.t_s[-1]) if result.t_s.size else 0.0,
        reliability_known_share=(
            result.reliability_known / result.alert_responses
            if result.alert_responses
            else math.nan
        ),
        reliability_known_after_s=result.reliability_first_known_s - result.alert_reached_s,
    )
