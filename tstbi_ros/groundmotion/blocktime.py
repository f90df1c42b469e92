"""The times a receiver checks on a GroundMotion block before it takes it (ROS-free).

- the header stamp (the block's publication) is fresh on the receiver's clock: not older than
  ``max_age_s`` on arrival, nor further than that in its future - a buffered or replayed feed
  does not pass as live (a lockstep replay, on the sample clock, skips this);
- the block's ``first_sample_time`` is its station's epoch (taken from the station's first
  block) plus ``first_sample_index / sample_rate`` within half a sample: a block whose time
  and index disagree says two different things about where its samples belong.

A block that fails either is invalid: its samples are not used (the gap rule) and the station
is not trusted for the recovery hold.
"""

from __future__ import annotations

import math


class BlockClock:
    def __init__(self, sample_rate_hz: float, max_age_s: float) -> None:
        self.fs = sample_rate_hz
        self.max_age_s = max_age_s
        self.epoch_s: dict[str, float] = {}  # station -> time of its sample 0 (record clock)

    def problem(
        self,
        station_id: str,
        first_sample_index: int,
        first_sample_time_s: float,
        age_s: float | None,
    ) -> str:
        """Why the block's times are not believed ('' if they are). ``age_s``: now minus the
        header stamp on the receiver's clock (None: not checked, a lockstep replay)."""
        if age_s is not None:
            if not math.isfinite(age_s) or age_s > self.max_age_s:
                return f"header stamp {age_s:.2f} s old on arrival (stale)"
            if age_s < -self.max_age_s:
                return f"header stamp {-age_s:.2f} s in the future"
        if not math.isfinite(first_sample_time_s):
            return f"first_sample_time {first_sample_time_s} s not finite"
        epoch = self.epoch_s.get(station_id)
        implied = first_sample_time_s - first_sample_index / self.fs
        if epoch is None:
            self.epoch_s[station_id] = implied
            return ""
        off = implied - epoch
        if abs(off) > 0.5 / self.fs:
            return (
                f"first_sample_time {first_sample_time_s:.3f} s is {off:+.3f} s off the "
                f"station's epoch + index / rate (sample {first_sample_index})"
            )
        return ""
