"""miniSEED and SAC through obspy.

Network data are counts unless a response was removed. The caller declares the unit of the
samples (``units='m/s^2'``, ``'gal'``... when the file holds acceleration in that unit);
``units='counts'`` is refused: remove the response first (obspy ``Trace.remove_response``).
Gaps (several traces of one channel) are kept as QUALITY_GAP samples (NaN), never filled.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tstbi_ros.codes import Quality
from tstbi_ros.groundmotion.errors import GroundMotionError, RecordError
from tstbi_ros.groundmotion.record import QUALITY_GAP, Component
from tstbi_ros.groundmotion.units import to_mps2


def read_seismic(path: Path | str, *, units: str | None) -> Component:
    path = Path(path)
    if units is None:
        raise RecordError(
            path,
            "miniSEED/SAC samples have no unit in the file: declare it "
            "(e.g. units='m/s^2' or 'gal'); counts need their response "
            "removed first",
        )
    if units.strip().lower() == "counts":
        raise RecordError(path, "samples in counts: remove the instrument response first")
    try:
        factor = to_mps2(units)
    except GroundMotionError as exc:
        raise RecordError(path, str(exc)) from None
    import obspy

    try:
        stream = obspy.read(str(path))
    except Exception as exc:  # obspy raises many types for unreadable files
        raise RecordError(path, f"not a readable miniSEED/SAC file: {exc}") from None
    channels = {tr.id for tr in stream}
    if len(channels) != 1:
        raise RecordError(
            path, f"holds {len(channels)} channels {sorted(channels)}; give one file per component"
        )
    stream.sort(keys=["starttime"])
    first = stream[0]
    dt = float(first.stats.delta)
    if not (math.isfinite(dt) and dt > 0):
        raise RecordError(path, f"sample interval {dt} s must be > 0")
    for tr in stream:
        if abs(float(tr.stats.delta) - dt) > 1e-9 * dt:
            raise RecordError(path, f"sample interval changes from {dt} s to {tr.stats.delta} s")
    end = stream[-1].stats.endtime
    n = round((end - first.stats.starttime) / dt) + 1
    samples = np.full(n, np.nan)
    quality = np.full(n, QUALITY_GAP, np.uint8)
    for tr in stream:
        i0 = round((tr.stats.starttime - first.stats.starttime) / dt)
        data = np.asarray(tr.data, dtype=np.float64) * factor
        samples[i0 : i0 + data.size] = data
        quality[i0 : i0 + data.size] = 0
    if not np.all(np.isfinite(samples[quality == Quality.OK])):
        bad = int(np.flatnonzero(~np.isfinite(samples) & (quality == Quality.OK))[0])
        raise RecordError(path, f"non-finite sample at index {bad}")
    cha = first.stats.channel or ""
    orient = cha[-1:].upper()
    azimuth = {"N": 0.0, "1": 0.0, "E": 90.0, "2": 90.0}.get(orient)
    return Component(
        station=first.stats.station or path.stem,
        component=cha or path.stem,
        dt_s=dt,
        accel_mps2=samples,
        source=str(path),
        original_units=units,
        start_time=first.stats.starttime.datetime,
        azimuth_deg=azimuth,
        vertical=orient == "Z",
        quality=quality,
    )
