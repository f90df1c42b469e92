"""miniSEED and SAC through ObsPy: one file may hold one channel or a station's three.

Channels are grouped by NET.STA.LOC; a file holding channels of several stations (or
locations) is refused. A component's orientation comes from the inventory's azimuth and dip
where one is given, else from a SAC file's CMPAZ / CMPINC, else from the channel code's last
letter (Z up, N, E; 1 and 2 need one of the others: their azimuths are the sensor's own).

Units. Network data are counts unless a response was removed:

- ``units='m/s^2'``, ``'gal'``, ``'g'``...: the file holds acceleration in that unit.
- ``units='counts'`` with a StationXML ``inventory``: ObsPy removes the instrument response
  to acceleration (``Trace.remove_response(output='ACC')``) with the pre-filter
  ``prefilter_hz`` (default :data:`DEFAULT_PREFILTER`: a cosine taper from 0.02 to 0.05 Hz and
  from 0.8 to 0.95 of the Nyquist frequency, so that no band outside the sensor's is
  amplified) and no water level (the pre-filter bounds the band instead).
  Counts without an inventory are refused.

Gaps (several traces of one channel) are kept as QUALITY_GAP samples (NaN), never filled.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from tstbi_ros.codes import Quality
from tstbi_ros.groundmotion.errors import GroundMotionError, RecordError
from tstbi_ros.groundmotion.record import QUALITY_GAP, Component
from tstbi_ros.groundmotion.units import to_mps2

# Pre-filter corners for response removal: (f1, f2) Hz, (f3, f4) as fractions of Nyquist.
DEFAULT_PREFILTER = (0.02, 0.05, 0.8, 0.95)
_ORIENTATION_AZIMUTH = {"N": 0.0, "E": 90.0}


def prefilter_corners(prefilter: tuple[float, ...], dt_s: float) -> tuple[float, ...]:
    """The four pre-filter corners in Hz for samples at ``dt_s``."""
    f1, f2, r3, r4 = prefilter
    nyquist = 0.5 / dt_s
    return (f1, f2, r3 * nyquist, r4 * nyquist)


def read_seismic(path: Path | str, *, units: str | None, **kwargs) -> Component:
    """The one channel of a miniSEED/SAC file (see :func:`read_seismic_components`)."""
    comps = read_seismic_components(path, units=units, **kwargs)
    if len(comps) != 1:
        raise RecordError(
            Path(path),
            f"holds {len(comps)} channels ({', '.join(c.component for c in comps)}); "
            "read it as a station (read_components)",
        )
    return comps[0]


def read_seismic_components(
    path: Path | str,
    *,
    units: str | None,
    inventory: Path | str | None = None,
    prefilter: tuple[float, ...] = DEFAULT_PREFILTER,
    station: str | None = None,
    several: bool = False,
) -> list[Component]:
    """Every channel of one station's miniSEED/SAC file, as components in m/s^2.

    A file holding several stations (NET.STA.LOC) is refused unless ``station`` picks one
    (``STA``, or ``NET.STA.LOC`` where a station has several locations) or ``several`` takes
    them all (``tstbi gm info``: each reported)."""
    path = Path(path)
    if units is None:
        raise RecordError(
            path,
            "miniSEED/SAC samples have no unit in the file: declare it "
            "(units = 'm/s^2', 'gal'...; or 'counts' with a StationXML inventory)",
        )
    counts = units.strip().lower() == "counts"
    if counts and inventory is None:
        raise RecordError(
            path, "samples in counts: give the StationXML inventory that removes the response"
        )
    factor = 1.0
    if not counts:
        try:
            factor = to_mps2(units)
        except GroundMotionError as exc:
            raise RecordError(path, str(exc)) from None
    import warnings

    import obspy

    try:
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            stream = obspy.read(str(path))
    except Exception as exc:  # obspy raises many types for unreadable files
        raise RecordError(path, f"not a readable miniSEED/SAC file: {exc}") from None
    for w in said:
        # libmseed reads a file cut inside a record up to the cut and warns: part of the
        # record would pass as the whole (exit 0 with half the samples) - refused, naming it
        text = str(w.message)
        if "Unexpected end of file" in text or "truncated" in text.lower():
            offset = re.search(r"offset (\d+)", text)
            where = f" (the record at byte {offset.group(1)})" if offset else ""
            raise RecordError(
                path,
                f"cut inside a record{where}: the file ends before its last record does; "
                f"obspy: {text.strip()}",
            )
    inv = _read_inventory(Path(inventory)) if inventory is not None else None
    groups = sorted({(tr.stats.network, tr.stats.station, tr.stats.location) for tr in stream})
    names = [".".join(g) for g in groups]
    if station is not None:
        picked = [g for g, n in zip(groups, names, strict=True) if station in (g[1], n)]
        if len(picked) != 1:
            raise RecordError(
                path,
                f"station {station!r} "
                + ("names several: give NET.STA.LOC" if picked else "is not in the file")
                + f"; it holds {names}",
            )
        groups = picked
    elif len(groups) != 1 and not several:
        raise RecordError(
            path,
            f"holds channels of {len(groups)} stations {names}; pick one (--station, or "
            "station = '...' in a scenario) or give one station per file",
        )
    out = []
    for group in groups:
        own = [
            tr for tr in stream if (tr.stats.network, tr.stats.station, tr.stats.location) == group
        ]
        channels = sorted({tr.stats.channel for tr in own})
        for cha in channels:
            traces = obspy.Stream([tr for tr in own if tr.stats.channel == cha])
            comp = _channel(path, traces, units, factor, inv, inventory, prefilter)
            if len(channels) > 1 or len(groups) > 1:  # name the channel where one file has several
                comp = replace(comp, source=f"{path} ({traces[0].id})")
            out.append(comp)
    return out


def _read_inventory(path: Path):
    import obspy

    try:
        return obspy.read_inventory(str(path))
    except Exception as exc:
        raise RecordError(path, f"not a readable StationXML inventory: {exc}") from None


def _sensitivity_only(inv, tr, inventory: Path) -> float | None:
    """The sensitivity (counts per m/s^2) where the inventory gives ``tr``'s channel only an
    InstrumentSensitivity (no response stages; it must be from acceleration), else None."""
    try:
        resp = inv.get_response(tr.id, tr.stats.starttime)
    except Exception as exc:
        raise RecordError(
            inventory, f"no response for {tr.id} at {tr.stats.starttime}: {exc}"
        ) from None
    if resp.response_stages:
        return None
    sens = resp.instrument_sensitivity
    if sens is None or not sens.value:
        raise RecordError(inventory, f"{tr.id}: neither response stages nor a sensitivity")
    unit = (sens.input_units or "").upper()
    if unit not in ("M/S**2", "M/S/S", "M/S2"):
        raise RecordError(
            inventory,
            f"{tr.id}: sensitivity from {sens.input_units!r}; an acceleration record needs "
            "M/S**2 (an instrument with only a sensitivity is not deconvolved)",
        )
    return float(sens.value)


def channel_orientation(trace, inv) -> tuple[float | None, bool]:
    """(azimuth_deg or None, vertical) of a channel: the inventory's azimuth and dip where it
    has them, else a SAC file's CMPAZ / CMPINC, else the channel code's last letter (Z and 3
    up, N north, E east; 1 and 2 have no azimuth of their own: None, so that rotating them
    asks for an inventory). Raises GroundMotionError for a channel pointing neither
    horizontally nor up."""
    cha = trace.stats.channel or ""
    code = cha[-1:].upper()
    if inv is not None:
        try:
            o = inv.get_orientation(trace.id, trace.stats.starttime)
        except Exception:
            o = None
        if o and o.get("dip") is not None and o.get("azimuth") is not None:
            dip = float(o["dip"])
            if abs(abs(dip) - 90.0) < 1.0:
                if dip > 0:  # SEED: dip +90 points down
                    raise GroundMotionError(
                        f"channel {trace.id}: dip +90 deg (positive down) is not supported"
                    )
                return None, True
            if abs(dip) < 1.0:
                return float(o["azimuth"]) % 360.0, False
            raise GroundMotionError(
                f"channel {trace.id}: dip {dip:g} deg is neither horizontal nor vertical"
            )
    sac = trace.stats.get("sac")
    if sac is not None and "cmpaz" in sac and "cmpinc" in sac:
        inc = float(sac["cmpinc"])  # from up: 0 vertical up, 90 horizontal
        if abs(inc) < 1.0:
            return None, True
        if abs(inc - 90.0) < 1.0:
            return float(sac["cmpaz"]) % 360.0, False
        raise GroundMotionError(
            f"channel {trace.id}: SAC CMPINC {inc:g} deg is neither horizontal nor up"
        )
    if code in ("Z", "3"):
        return None, True
    return _ORIENTATION_AZIMUTH.get(code), False


def _channel(path, traces, units, factor, inv, inventory, prefilter) -> Component:
    traces.sort(keys=["starttime"])
    first = traces[0]
    dt = float(first.stats.delta)
    if not (math.isfinite(dt) and dt > 0):
        raise RecordError(path, f"channel {first.id}: sample interval {dt} s must be > 0")
    for tr in traces:
        if abs(float(tr.stats.delta) - dt) > 1e-9 * dt:
            raise RecordError(
                path,
                f"channel {first.id}: sample interval changes from {dt} s to {tr.stats.delta} s",
            )
    if inv is not None and units.strip().lower() == "counts":
        corners = prefilter_corners(prefilter, dt)
        how = "response removed"
        for tr in traces:
            tr.data = tr.data.astype(np.float64)
            gain = _sensitivity_only(inv, tr, Path(inventory))
            if gain is not None:
                tr.data = tr.data / gain  # the flat band's gain: no stages to deconvolve
                how = "sensitivity removed"
                continue
            try:
                tr.remove_response(inventory=inv, output="ACC", pre_filt=corners, water_level=None)
            except Exception as exc:
                raise RecordError(
                    Path(inventory),
                    f"no usable response for {tr.id} at {tr.stats.starttime}: {exc}",
                ) from None
        original = f"counts ({how} with {Path(inventory).name})"
    else:
        original = units
    end = traces[-1].stats.endtime
    n = round((end - first.stats.starttime) / dt) + 1
    samples = np.full(n, np.nan)
    quality = np.full(n, QUALITY_GAP, np.uint8)
    for tr in traces:
        i0 = round((tr.stats.starttime - first.stats.starttime) / dt)
        with np.errstate(invalid="ignore", over="ignore"):  # refused below, naming the index
            data = np.asarray(tr.data, dtype=np.float64) * factor
        samples[i0 : i0 + data.size] = data
        quality[i0 : i0 + data.size] = 0
    if not np.all(np.isfinite(samples[quality == Quality.OK])):
        bad = int(np.flatnonzero(~np.isfinite(samples) & (quality == Quality.OK))[0])
        raise RecordError(path, f"channel {first.id}: non-finite sample at index {bad}")
    try:
        azimuth, vertical = channel_orientation(first, inv)
    except GroundMotionError as exc:
        raise RecordError(path, str(exc)) from None
    return Component(
        station=first.stats.station or path.stem,
        component=first.stats.channel or path.stem,
        dt_s=dt,
        accel_mps2=samples,
        source=str(path),
        original_units=original,
        start_time=first.stats.starttime.datetime,
        azimuth_deg=azimuth,
        vertical=vertical,
        quality=quality,
    )
