"""What a dispatcher of the whole line is shown of each train: its advisory in force and its
state, read fail-safe. A train the monitor has heard no advisory from, whose advisory writer
is no longer live (the safety node exited or missed its lease), or whose advisory could not
be verified or understood, shows STOP with the reason - what its own train node does
(``tstbi_ros.ros.train``) - and never PROCEED. The ROS node is ``tstbi_ros.ros.line_monitor``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tstbi_ros.codes import AdvisoryLevel

OK, WARN, ERROR = 0, 1, 2  # severities (the diagnostic_msgs levels)


@dataclass
class TrainView:
    """The newest of one train as received (times on the monitor's monotonic clock, s)."""

    train_id: str
    level: int | None = None  # the advisory in force; None: none received
    target_mps: float = math.nan
    reason: str = ""
    sequence: int = 0
    advisory_at: float = math.nan
    live: bool = False  # a live writer of its advisory topic is matched
    problem: str = ""  # why the newest advisory was not taken ('' : it was)
    chainage_m: float = math.nan
    speed_mps: float = math.nan
    state_at: float = math.nan

    def advise(self, level: int, target_mps: float, reason: str, sequence: int, now: float):
        """An advisory received and verified."""
        if level not in tuple(AdvisoryLevel):
            self.problem = f"advisory #{sequence} has unknown level {level}"
            return
        self.level, self.target_mps, self.reason = level, target_mps, reason
        self.sequence, self.advisory_at, self.problem = sequence, now, ""

    def shown(self) -> tuple[int, str]:
        """(level, reason) the line shows for this train: STOP where it is not known."""
        if self.problem:
            return AdvisoryLevel.STOP, f"{self.problem}: treat as STOP"
        if self.level is None:
            return AdvisoryLevel.STOP, "no advisory received yet: treat as STOP"
        if not self.live:
            return AdvisoryLevel.STOP, (
                "no live advisory writer (the safety node is gone): treat as STOP; "
                f"last: {AdvisoryLevel(self.level).name} #{self.sequence}"
            )
        return self.level, self.reason


def line_health(views: list[TrainView]) -> tuple[int, str]:
    """(severity, one line) of the line: ERROR when a train shows STOP, WARN when one shows
    REDUCE_SPEED or CAUTION, else OK; the line names the trains at each level."""
    if not views:
        return ERROR, "no trains to watch"
    by_level: dict[int, list[str]] = {}
    for v in views:
        by_level.setdefault(int(v.shown()[0]), []).append(v.train_id)
    worst = max(by_level)
    severity = ERROR if worst == AdvisoryLevel.STOP else WARN if worst > 0 else OK
    text = "; ".join(
        f"{AdvisoryLevel(level).name} {', '.join(ids)}"
        for level, ids in sorted(by_level.items(), reverse=True)
    )
    return severity, text
