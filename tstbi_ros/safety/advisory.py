"""The advisory state machine: conditions in, graded advisories out.

Each :class:`Condition` demands a level with the raising thresholds (``level``) and with the
clearing thresholds (``hold_level``, at least ``level``): the gap between them is the
hysteresis. Escalation to the highest demanded level is immediate (and so is a lower
REDUCE_SPEED target); de-escalation, to the highest ``hold_level``, only after every
condition has stayed below the current level for ``hold_s``. A STOP latches: it holds until
dispatch acknowledges its sequence number while the ground motion has subsided; after that
it de-escalates like any level. A REDUCE_SPEED whose target is the instant table's
(cause ``instant_table``) is provisional: once no condition of that cause remains (the
what-ifs have answered) the advisory is replaced at once by what the other conditions hold
(at least CAUTION, from which the hold time runs to PROCEED), its target theirs (higher or
lower), not the lower of the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from tstbi_ros.safety.policy import CAUTION, LEVEL_NAMES, PROCEED, REDUCE_SPEED, STOP

INSTANT_CAUSE = "instant_table"  # a provisional target (the PEM table's) the what-ifs replace
REPLACED_REASON = (
    "the instant table's target no longer stands (the what-ifs have answered, or the alert "
    "has ended) and nothing else asks for a reduction: PROCEED after the hold time"
)


@dataclass(frozen=True)
class Condition:
    level: int
    hold_level: int
    cause: str  # machine-readable: an index name, a trigger, a fail-safe key
    reason: str  # for people
    target_speed_mps: float = math.nan  # for REDUCE_SPEED; NaN: pending


@dataclass(frozen=True)
class Advisory:
    level: int
    target_speed_mps: float  # NaN: none (PROCEED, CAUTION) or pending; 0 for STOP
    reason: str
    causes: tuple[str, ...]
    sequence: int
    latched: bool
    t_s: float

    @property
    def level_name(self) -> str:
        return LEVEL_NAMES[self.level]


class AdvisoryPolicy:
    def __init__(self, hold_s: float, initial: Condition) -> None:
        self.hold_s = hold_s
        self._hold_since: float | None = None
        self.current = Advisory(
            initial.level, math.nan, initial.reason, (initial.cause,), 0, False, math.nan
        )
        self.t_s = math.nan

    def _advise(
        self,
        t_s: float,
        level: int,
        conds: list[Condition],
        latched: bool,
        replacing: bool = False,
    ) -> Advisory:
        """``replacing``: the advisory in force was provisional; its target does not carry
        over (unless no condition gives one)."""
        if level == STOP:
            target = 0.0
        elif level == REDUCE_SPEED:
            targets = [c.target_speed_mps for c in conds if math.isfinite(c.target_speed_mps)]
            target = min(targets) if targets else math.nan
            old = self.current
            carried = not (replacing and targets)
            if carried and old.level == REDUCE_SPEED and math.isfinite(old.target_speed_mps):
                target = (
                    min(target, old.target_speed_mps)
                    if math.isfinite(target)
                    else (old.target_speed_mps)
                )
        else:
            target = math.nan
        reason = "; ".join(dict.fromkeys(c.reason for c in conds)) or "all indices within limits"
        causes = tuple(dict.fromkeys(c.cause for c in conds))
        self.current = Advisory(
            level, target, reason, causes, self.current.sequence + 1, latched, t_s
        )
        self._hold_since = None
        return self.current

    def update(self, t_s: float, conditions: list[Condition]) -> Advisory | None:
        """The new advisory if it changed, else None."""
        self.t_s = t_s
        cur = self.current
        raise_level = max((c.level for c in conditions), default=PROCEED)
        keep_level = max((c.hold_level for c in conditions), default=PROCEED)
        if raise_level > cur.level:
            at = [c for c in conditions if c.level == raise_level]
            return self._advise(t_s, raise_level, at, raise_level == STOP)
        if INSTANT_CAUSE in cur.causes and all(c.cause != INSTANT_CAUSE for c in conditions):
            # the provisional target is superseded: what the other conditions hold, now
            # (at least CAUTION: from there to PROCEED the hold time runs, as without a table)
            level = min(max(keep_level, CAUTION), cur.level)
            at = [c for c in conditions if c.hold_level >= level]
            at = at or [Condition(level, level, "instant_replaced", REPLACED_REASON)]
            return self._advise(t_s, level, at, False, replacing=True)
        if raise_level == cur.level == REDUCE_SPEED:
            at = [c for c in conditions if c.level == REDUCE_SPEED]
            targets = [c.target_speed_mps for c in at if math.isfinite(c.target_speed_mps)]
            if targets and (
                not math.isfinite(cur.target_speed_mps) or min(targets) < cur.target_speed_mps
            ):
                return self._advise(t_s, REDUCE_SPEED, at, False)
        if cur.latched or keep_level >= cur.level:
            self._hold_since = None
            return None
        if self._hold_since is None:
            self._hold_since = t_s
            return None
        if t_s - self._hold_since < self.hold_s:
            return None
        at = [c for c in conditions if c.hold_level == keep_level and keep_level > PROCEED]
        return self._advise(t_s, keep_level, at, False)

    def acknowledge(
        self, sequence: int, subsided: bool, why_not: str, operator: str, refused: str = ""
    ):
        """(accepted, message, new advisory or None): release a latched STOP. ``why_not`` says
        why the ground motion has not subsided; ``refused``, if given, is the driver's own
        reason to refuse (the whole message)."""
        cur = self.current
        if not cur.latched:
            return False, f"no latched STOP (the advisory in force is {cur.level_name})", None
        if sequence != cur.sequence:
            return (
                False,
                f"sequence {sequence} is not the latched STOP's ({cur.sequence})",
                None,
            )
        if refused:
            return False, refused, None
        if not subsided:
            return False, f"the ground motion has not subsided: {why_not}", None
        self.current = replace(
            cur,
            latched=False,
            sequence=cur.sequence + 1,
            reason=f"STOP acknowledged by {operator or 'dispatch'}; {cur.reason}",
            t_s=self.t_s,
        )
        self._hold_since = None
        return (
            True,
            "latch released; the STOP clears after the hold time if nothing demands it",
            (self.current),
        )
