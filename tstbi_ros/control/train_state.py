"""What a receiver of a TrainState checks before it believes it (ROS-free).

A state is believed when its train id is the receiver's, its chainage and speed are finite,
its speed is in [0, the consist's maximum x 1.2] (``model.vehicle.max_train_speed_mps``) and
its stamp is fresh (not older than ``max_age_s`` on the receiver's clock, nor in its future
by more than that). Otherwise the receiver keeps its last trusted state and says why.
"""

from __future__ import annotations

import math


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
    """Why the state is not believed; '' if it is."""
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
