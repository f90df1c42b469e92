"""K-NET / KiK-net ASCII files (NIED).

17 header lines (``Origin Time``, ``Station Code``, ``Record Time``, ``Sampling Freq(Hz)``,
``Dir.``, ``Scale Factor  2000(gal)/8388608``, ``Max. Acc. (gal)``...), then integer counts.
acc = counts x scale (gal), minus the mean (the counts carry an offset), as NIED documents.
The first sample is 15 s before ``Record Time``: the K-NET / KiK-net data logger adds a 15 s
delay to the record time (NIED; ObsPy's reader applies the same), and times are JST (UTC + 9 h).
"""

from __future__ import annotations

import math
import re
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from tstbi_ros.groundmotion.errors import RecordError
from tstbi_ros.groundmotion.record import Component

HEADER_LINES = 17
LOGGER_DELAY = timedelta(seconds=15)  # added to the record time by the data logger
_SCALE = re.compile(r"^\s*([0-9.eE+-]+)\s*\(gal\)\s*/\s*([0-9.eE+-]+)\s*$")
_DIRECTIONS = {
    "N-S": (0.0, False),
    "E-W": (90.0, False),
    "U-D": (None, True),
    "1": (0.0, False),
    "2": (90.0, False),
    "3": (None, True),
    "4": (0.0, False),
    "5": (90.0, False),
    "6": (None, True),
}
JST = timedelta(hours=9)  # K-NET times are Japan Standard Time


def _header(path: Path, lines: list[str]) -> dict[str, tuple[str, int]]:
    fields: dict[str, tuple[str, int]] = {}
    for number, line in enumerate(lines[:HEADER_LINES], start=1):
        key, value = line[:18].strip(), line[18:].strip()
        fields[key] = (value, number)
    for required in ("Station Code", "Sampling Freq(Hz)", "Dir.", "Scale Factor"):
        if required not in fields:
            raise RecordError(path, f"K-NET header field {required!r} missing")
    return fields


def read_knet(path: Path | str) -> Component:
    path = Path(path)
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise RecordError(path, f"cannot read: {exc.strerror}") from None
    if len(lines) <= HEADER_LINES:
        raise RecordError(
            path, f"truncated: {len(lines)} lines, no samples after the {HEADER_LINES}-line header"
        )
    fields = _header(path, lines)
    rate_text, rate_line = fields["Sampling Freq(Hz)"]
    try:
        rate = float(rate_text.lower().replace("hz", ""))
    except ValueError:
        raise RecordError(
            path, f"Sampling Freq(Hz) not numeric: {rate_text!r}", rate_line
        ) from None
    if not (math.isfinite(rate) and rate > 0):
        raise RecordError(path, f"Sampling Freq(Hz) = {rate} must be > 0", rate_line)
    scale_text, scale_line = fields["Scale Factor"]
    m = _SCALE.match(scale_text)
    if not m:
        raise RecordError(path, f"Scale Factor {scale_text!r} is not 'N(gal)/M'", scale_line)
    try:
        numerator, denominator = float(m.group(1)), float(m.group(2))
    except ValueError:
        raise RecordError(
            path, f"Scale Factor {scale_text!r}: N and M must be numbers", scale_line
        ) from None
    if not (math.isfinite(numerator) and math.isfinite(denominator) and denominator != 0):
        raise RecordError(
            path, f"Scale Factor {scale_text!r}: N(gal)/M needs a finite N and M != 0", scale_line
        )
    scale = numerator / denominator
    if not (math.isfinite(scale) and scale > 0):
        raise RecordError(
            path, f"Scale Factor {scale_text!r} = {scale} gal is not > 0", scale_line
        )
    direction, dir_line = fields["Dir."]
    if direction not in _DIRECTIONS:
        raise RecordError(
            path, f"unknown direction {direction!r} (expected N-S, E-W, U-D)", dir_line
        )
    counts: list[float] = []
    for number, line in enumerate(lines[HEADER_LINES:], start=HEADER_LINES + 1):
        for token in line.split():
            try:
                counts.append(float(int(token)))
            except ValueError:
                raise RecordError(path, f"not an integer count: {token!r}", number) from None
    if not counts:
        raise RecordError(path, "no samples after the header")
    gal = np.asarray(counts) * scale
    gal -= gal.mean()
    start = None
    if "Record Time" in fields:
        try:
            local = datetime.strptime(fields["Record Time"][0], "%Y/%m/%d %H:%M:%S")
            start = (local - LOGGER_DELAY - JST).replace(tzinfo=UTC)
        except ValueError:
            raise RecordError(
                path,
                f"Record Time {fields['Record Time'][0]!r} is not 'YYYY/MM/DD hh:mm:ss'",
                fields["Record Time"][1],
            ) from None
    duration = fields.get("Duration Time(s)")
    if duration:
        try:
            expected = float(duration[0]) * rate
        except ValueError:
            raise RecordError(
                path, f"Duration Time(s) not numeric: {duration[0]!r}", duration[1]
            ) from None
        if len(counts) < expected - rate:  # NIED pads to whole lines; missing seconds = cut
            raise RecordError(
                path,
                f"truncated: {len(counts)} samples, Duration Time(s) "
                f"{duration[0]} at {rate:g} Hz implies {expected:.0f}",
            )
    azimuth, vertical = _DIRECTIONS[direction]
    return Component(
        station=fields["Station Code"][0],
        component=direction,
        dt_s=1.0 / rate,
        accel_mps2=gal * 0.01,
        source=str(path),
        original_units="gal",
        start_time=start,
        azimuth_deg=azimuth,
        vertical=vertical,
    )
