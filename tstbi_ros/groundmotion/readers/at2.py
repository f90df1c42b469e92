"""PEER NGA ``.AT2`` acceleration files.

Four header lines (title; event, date, station, component; ``ACCELERATION TIME SERIES IN UNITS
OF G``; then ``NPTS=   5372, DT=   .0100 SEC`` or the older ``5372   0.0100   NPTS, DT``),
then the samples, several per line. Strict: the sample count must equal NPTS.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from tstbi_ros.groundmotion.errors import GroundMotionError, RecordError
from tstbi_ros.groundmotion.record import Component
from tstbi_ros.groundmotion.units import to_mps2

_NEW = re.compile(r"NPTS\s*=\s*([^,\s]+)\s*,\s*DT\s*=\s*([^\s,]+)", re.IGNORECASE)
_OLD = re.compile(r"^\s*(\S+)\s+(\S+)\s+NPTS\s*,\s*DT", re.IGNORECASE)
_UNITS = re.compile(r"UNITS\s+OF\s+([A-Z/0-9^*]+)", re.IGNORECASE)


def _orientation(component: str) -> tuple[float | None, bool]:
    """Azimuth (deg from north) and vertical flag of a PEER component label."""
    label = component.strip().upper()
    if label in {"UP", "DWN", "DOWN", "UD", "V", "VER", "VERT", "Z"} or label.endswith(
        ("UP", "DWN")
    ):
        return None, True
    digits = re.search(r"(\d{1,3})$", label)
    if digits:
        return float(digits.group(1)) % 360.0, False
    named = {"N": 0.0, "NS": 0.0, "E": 90.0, "EW": 90.0, "S": 180.0, "W": 270.0}
    return named.get(label), False


def read_at2(path: Path | str) -> Component:
    path = Path(path)
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise RecordError(path, f"cannot read: {exc.strerror}") from None
    if len(lines) < 4:
        raise RecordError(path, f"truncated: {len(lines)} lines, an AT2 header has 4")
    meta = [s.strip() for s in lines[1].split(",")]
    station = meta[2] if len(meta) >= 4 else meta[0]
    component = meta[-1] if meta else ""
    unit_match = _UNITS.search(lines[2])
    if not unit_match:
        raise RecordError(path, f"no 'UNITS OF ...' in the header: {lines[2].strip()!r}", 3)
    unit = unit_match.group(1)
    try:
        factor = to_mps2(unit)
    except GroundMotionError as exc:
        raise RecordError(path, str(exc), 3) from None
    header = _NEW.search(lines[3]) or _OLD.search(lines[3])
    if not header:
        raise RecordError(
            path,
            f"expected 'NPTS= n, DT= dt SEC' or 'n dt NPTS, DT', found {lines[3].strip()!r}",
            4,
        )
    try:
        npts = int(float(header.group(1)))
        dt = float(header.group(2))
    except ValueError:
        raise RecordError(path, f"NPTS/DT not numeric: {header.group(0)!r}", 4) from None
    if not (math.isfinite(dt) and dt > 0):
        raise RecordError(path, f"DT = {dt} s must be > 0", 4)
    if npts <= 0:
        raise RecordError(path, f"NPTS = {npts} must be > 0", 4)
    values: list[float] = []
    for number, line in enumerate(lines[4:], start=5):
        for token in line.replace(",", " ").split():
            try:
                value = float(token)
            except ValueError:
                raise RecordError(path, f"not a number: {token!r}", number) from None
            if not math.isfinite(value):
                raise RecordError(path, f"non-finite sample {token!r}", number)
            values.append(value)
    if len(values) != npts:
        raise RecordError(
            path,
            f"NPTS = {npts} in the header but {len(values)} samples in the file"
            + (" (truncated?)" if len(values) < npts else ""),
        )
    azimuth, vertical = _orientation(component)
    return Component(
        station=station,
        component=component,
        dt_s=dt,
        accel_mps2=np.asarray(values) * factor,
        source=str(path),
        original_units=unit.lower(),
        azimuth_deg=azimuth,
        vertical=vertical,
    )
