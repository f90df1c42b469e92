"""Two-column text / CSV: time (s) and acceleration, with the unit declared.

A header line may name the unit (``time,acc (g)``: the unit in parentheses of the second
column), or the caller passes ``units``; one of the two is required, and both must agree.
Time must increase by a constant step (to 0.1 %). Comment lines start with ``#``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from tstbi_ros.groundmotion.errors import GroundMotionError, RecordError
from tstbi_ros.groundmotion.record import Component
from tstbi_ros.groundmotion.units import to_mps2

_UNIT_IN_HEADER = re.compile(r"\(([^)]+)\)\s*$")


def read_text(
    path: Path | str,
    *,
    units: str | None = None,
    station: str | None = None,
    component: str | None = None,
) -> Component:
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(path, f"cannot read as text: {exc}") from None
    header_unit = None
    times: list[float] = []
    accs: list[float] = []
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        tokens = [t for t in re.split(r"[,;\s]+", line) if t]
        if not tokens:  # separators only: an empty row
            continue
        if not times and not accs and not _is_number(tokens[0]):
            m = _UNIT_IN_HEADER.search(line)
            header_unit = m.group(1) if m else None
            continue
        if len(tokens) != 2:
            raise RecordError(
                path,
                f"expected 2 columns (time, acceleration), found {len(tokens)}: {line!r}",
                number,
            )
        try:
            t, a = float(tokens[0]), float(tokens[1])
        except ValueError:
            bad = tokens[0] if not _is_number(tokens[0]) else tokens[1]
            raise RecordError(path, f"not a number: {bad!r}", number) from None
        if not (math.isfinite(t) and math.isfinite(a)):
            raise RecordError(path, f"non-finite value in {line!r}", number)
        times.append(t)
        accs.append(a)
    unit = units or header_unit
    if unit is None:
        raise RecordError(
            path,
            "unknown units: name them in the header ('time,acc (g)') "
            "or pass units (g, gal, m/s^2)",
        )
    if units and header_unit and to_mps2(units) != to_mps2(header_unit):
        raise RecordError(path, f"header says {header_unit!r} but units={units!r} was given", 1)
    try:
        factor = to_mps2(unit)
    except GroundMotionError as exc:
        raise RecordError(path, str(exc)) from None
    if len(times) < 2:
        raise RecordError(path, f"{len(times)} samples: need at least 2")
    steps = np.diff(times)
    dt = float(np.median(steps))
    if not dt > 0:
        raise RecordError(path, f"time step dt = {dt} s must be > 0")
    off = np.flatnonzero(np.abs(steps - dt) > 1e-3 * dt)
    if off.size:
        i = int(off[0])
        raise RecordError(
            path,
            f"time step {steps[i]:g} s at t = {times[i + 1]:g} s differs "
            f"from dt = {dt:g} s (uneven sampling)",
        )
    return Component(
        station=station or path.stem,
        component=component or "acc",
        dt_s=dt,
        accel_mps2=np.asarray(accs) * factor,
        source=str(path),
        original_units=unit,
    )


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True
