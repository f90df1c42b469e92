"""Instant advice: at an earthquake alert the safety loop reads the bridge's PEM table
(:mod:`tstbi_ros.randomvib.table`) for a REDUCE_SPEED target at once, while the look-ahead's
what-ifs compute; the first what-if answer begun after the alert replaces it.

The table is looked up with the train's speed and the largest lateral (cross-line) ground
acceleration any station has recorded up to the model's time (the sample clock) - the table's
PGA is the lateral component's, as the papers' - for the bridge's site class ('' when
unknown: the lowest reliability of every class). Its target is the highest tabulated speed
meeting the policy's target reliability; no tabulated speed, or a PGA beyond the table: the
look-ahead's lowest candidate speed.
"""

from __future__ import annotations

from dataclasses import dataclass

from tstbi_ros.criteria.limits import LimitSet
from tstbi_ros.randomvib.table import (
    SITES,
    InstantAnswer,
    InstantTable,
    TableError,
    instant_target,
    load_table,
    mismatch,
)


@dataclass(frozen=True)
class InstantAdvice:
    table: InstantTable
    site: str  # the bridge's site class; '' unknown (the lowest of every class)
    reliability_target: float
    floor_mps: float  # the look-ahead's lowest candidate speed

    def answer(self, speed_mps: float, pga_lateral_mps2: float) -> InstantAnswer | None:
        return instant_target(
            self.table,
            self.site,
            speed_mps,
            pga_lateral_mps2,
            self.reliability_target,
            self.floor_mps,
        )


def load_instant_advice(
    choice: str,
    *,
    cars: list[str],
    limits: LimitSet,
    site: str,
    reliability_target: float,
    floor_mps: float,
) -> tuple[InstantAdvice | None, str]:
    """(the advice or None, a line for the log). ``choice``: 'none' (off), 'default' (the
    packaged table when it was made for this train, bridge and limit set; otherwise none, said
    why) or a table file's path (it must be for them: :class:`TableError` otherwise, as a bad
    site class)."""
    if choice == "none":
        return None, "instant table: off"
    if site and site not in SITES:
        raise TableError(f"site_class = {site!r}: one of {', '.join(SITES)} or '' (unknown)")
    try:
        table = load_table(None if choice == "default" else choice)
    except TableError as exc:
        if choice == "default":
            return None, f"instant table: none ({exc})"
        raise
    why = mismatch(table, cars, limits)
    if why:
        if choice == "default":
            return None, f"instant table: the packaged one is not used: {why}"
        raise TableError(f"instant table {table.source}: not for this train: {why}")
    if site and site not in table.sites:
        raise TableError(
            f"instant table {table.source}: no site class {site!r} (it has {table.sites})"
        )
    advice = InstantAdvice(table, site, reliability_target, floor_mps)
    return advice, (
        f"instant table {table.source} (sha256 {table.sha256[:12]}): site "
        f"{site or 'unknown (the lowest of every class)'}, "
        f"{table.speeds_kmh[0]:g}-{table.speeds_kmh[-1]:g} km/h, 0-{table.pga_g[-1]:g} g lateral"
    )
