"""Ground-motion scenarios: the motion at every station along the line, ready to stream.

A scenario (TOML) names the reference motion (a record, embedded or from files, or a
synthetic Clough-Penzien motion), how it is processed and scaled, how it varies in space
(uniform, wave passage, conditional simulation), and the stations by chainage:

```toml
[stream]
sample_rate_hz = 200.0     # rate of the published stream (Hz); records are resampled to it
block_samples = 10         # samples per GroundMotion block
lead_in_s = 0.0            # quiet (zero) samples before the motion
tail_s = 0.0               # quiet (zero) samples after it (the ground at rest: a STOP may
                           # be acknowledged then)
line_azimuth_deg = 0.0     # azimuth of the line's +x, clockwise from north

[source]
kind = "record"            # "record" or "synthetic"
record = "elcentro1940"    # an embedded record, or files = ["NS.AT2", "EW.AT2", "UD.AT2"]
                           # (a miniSEED/SAC file may hold all three: files = ["ST.mseed"])
units = "m/s^2"            # miniSEED/SAC and unlabelled text: the unit of the samples;
                           # "counts" needs inventory = "station.xml" (StationXML): ObsPy
                           # removes the response to acceleration, pre-filtered by
prefilter = [0.02, 0.05, 0.8, 0.95]  # Hz, Hz, fraction of Nyquist, fraction of Nyquist
length = "shortest"        # "strict" or "shortest" when components differ in length
baseline = "mean"          # "mean", "linear", "none"
highpass_hz = 0.05         # optional zero-phase high-pass
scale_pga_g = 0.3          # optional (records and synthetic motions): PGA of the component
                           # named by scale_component;
                           # or intensity_class = "VII" (Zhang et al. 2010 Table 3, each component)
scale_component = "lateral"  # "lateral" (default: the cross-line y, as the papers scale),
                           # "max_horizontal" (larger of x, y) or "each" (x and y each)
scale_vertical_pga_g = 0.2 # optional: the vertical's own peak (default: y's factor)

[spatial]
kind = "wave_passage"      # "uniform", "wave_passage", "conditional"
apparent_velocity_mps = 3000.0
angle_deg = 0.0            # direction of propagation relative to the line
seed = 1                   # conditional simulation

[[station]]
id = "A0"
chainage_m = 0.0
soil = "firm"              # conditional simulation: firm, medium, soft

[[station]]                # a station may bring a motion of its own (no spatial model then)
id = "B1"
chainage_m = 900.0
source = { kind = "synthetic", site_class = "III", dbga_g = 0.3, seed = 4 }
```
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tstbi_ros.codes import Quality
from tstbi_ros.datafiles import DataFileError, load_packaged, load_toml, reject_unknown, require
from tstbi_ros.groundmotion.embedded import embedded_files
from tstbi_ros.groundmotion.errors import GroundMotionError
from tstbi_ros.groundmotion.processing import (
    SCALE_COMPONENTS,
    assemble_motion,
    baseline_correct,
    component_peaks,
    g_to_mps2,
    resample,
    scale_components,
    scale_to_pga,
)
from tstbi_ros.groundmotion.readers import DEFAULT_PREFILTER, read_components
from tstbi_ros.groundmotion.record import StationMotion
from tstbi_ros.groundmotion.spatial import (
    SupportSite,
    conditional_simulation,
    delay,
    load_soils,
    wave_passage_delays,
)
from tstbi_ros.groundmotion.synthetic import synthetic_motion
from tstbi_ros.groundmotion.units import STANDARD_GRAVITY_MPS2


@dataclass(frozen=True)
class StationStream:
    """One station's samples for the stream (line frame, m/s^2) at ``sample_rate_hz``."""

    station_id: str
    chainage_m: float
    motion: StationMotion


@dataclass(frozen=True)
class Scenario:
    sample_rate_hz: float
    block_samples: int
    stations: tuple[StationStream, ...]
    notes: tuple[str, ...]
    source: str
    # arrival delay of the motion at each station (s, from the earliest) where the stations
    # share one motion passing along the line (wave passage); None where they do not
    wave_delays_s: tuple[float, ...] | None = None

    def input_peaks(self) -> dict[str, dict[str, float]]:
        """Peak |a| (m/s^2) per station and component (x along the line, y lateral, z up)."""
        return {st.station_id: component_peaks(st.motion) for st in self.stations}

    @property
    def n_samples(self) -> int:
        """Samples of the longest station stream (stations may differ in length)."""
        return max(st.motion.n for st in self.stations)


def format_input_peaks(peaks: dict[str, dict[str, float]]) -> str:
    """One line: the input peaks per station, x (along the line) / y (lateral) / z (up), in g."""
    g = STANDARD_GRAVITY_MPS2
    parts = [
        f"{sid} {p['x'] / g:.3f}/{p['y'] / g:.3f}/{p['z'] / g:.3f}" for sid, p in peaks.items()
    ]
    return "input peaks x/y/z (g): " + ", ".join(parts)


_STREAM_KEYS = {"sample_rate_hz", "block_samples", "lead_in_s", "tail_s", "line_azimuth_deg"}
_SOURCE_KEYS = {
    "kind",
    "record",
    "files",
    "units",
    "inventory",
    "prefilter",
    "length",
    "baseline",
    "highpass_hz",
    "scale_pga_g",
    "scale_component",
    "scale_vertical_pga_g",
    "intensity_class",
    "site_class",
    "dbga_g",
    "duration_s",
    "seed",
}
_SPATIAL_KEYS = {"kind", "apparent_velocity_mps", "angle_deg", "seed", "alpha", "smoothing_lines"}
_STATION_KEYS = {"id", "chainage_m", "soil", "source"}


def _reference_motion(
    src: dict, where: str, rate_hz: float, azimuth: float, base_dir: Path
) -> StationMotion:
    kind = require(src, "kind", where, str)
    if kind == "synthetic":
        motion = synthetic_motion(
            site=require(src, "site_class", where, str, default="II"),
            dbga_g=float(require(src, "dbga_g", where, default=0.15)),
            duration_s=float(require(src, "duration_s", where, positive=True, default=20.0)),
            dt_s=1.0 / rate_hz,
            seed=int(require(src, "seed", where, int, default=0)),
        )
    elif kind == "record":
        motion = _record_motion(src, where, rate_hz, azimuth, base_dir)
    else:
        raise DataFileError(f"{where}: kind = {kind!r} is not 'record' or 'synthetic'")
    return _scaled(motion, src, where)


def _record_motion(
    src: dict, where: str, rate_hz: float, azimuth: float, base_dir: Path
) -> StationMotion:
    if ("record" in src) == ("files" in src):
        raise DataFileError(f"{where}: give exactly one of 'record' (embedded) or 'files'")
    if "record" in src:
        paths = embedded_files(require(src, "record", where, str))
    else:
        files = require(src, "files", where, list)
        paths = [p if Path(p).is_absolute() else base_dir / p for p in map(Path, files)]
    units = src.get("units")
    inventory = src.get("inventory")
    if inventory is not None:
        inventory = Path(require(src, "inventory", where, str))
        inventory = inventory if inventory.is_absolute() else base_dir / inventory
    prefilter = tuple(
        float(v) for v in require(src, "prefilter", where, list, default=list(DEFAULT_PREFILTER))
    )
    f1, f2, r3, r4 = (prefilter + (0.0,) * 4)[:4]
    if len(prefilter) != 4 or not (0 <= f1 < f2 and 0 < r3 < r4 <= 1):
        raise DataFileError(
            f"{where}: prefilter = {list(prefilter)} must be [f1_hz, f2_hz, r3, r4] with "
            "0 <= f1 < f2 (Hz) and 0 < r3 < r4 <= 1 (fractions of the Nyquist frequency)"
        )
    comps = [
        c
        for p in paths
        for c in read_components(p, units=units, inventory=inventory, prefilter=prefilter)
    ]
    method = require(src, "baseline", where, str, default="mean")
    hp = src.get("highpass_hz")
    comps = [resample(baseline_correct(c, method, hp), rate_hz) for c in comps]
    length = require(src, "length", where, str, default="strict")
    if length not in ("strict", "shortest"):
        raise DataFileError(f"{where}: length = {length!r} is not 'strict' or 'shortest'")
    return assemble_motion(comps, line_azimuth_deg=azimuth, length=length)


def _scaled(motion: StationMotion, src: dict, where: str) -> StationMotion:
    """The motion scaled as [source] asks (scale_pga_g or intensity_class), or as it is."""
    if "scale_pga_g" in src and "intensity_class" in src:
        raise DataFileError(f"{where}: give scale_pga_g or intensity_class, not both")
    if ("scale_component" in src or "scale_vertical_pga_g" in src) and "scale_pga_g" not in src:
        raise DataFileError(f"{where}: scale_component / scale_vertical_pga_g need scale_pga_g")
    if "scale_pga_g" in src:
        component = require(src, "scale_component", where, str, default="lateral")
        if component not in SCALE_COMPONENTS:
            raise DataFileError(
                f"{where}: scale_component = {component!r} is not one of "
                f"{', '.join(SCALE_COMPONENTS)}"
            )
        vertical = src.get("scale_vertical_pga_g")
        motion = scale_to_pga(
            motion,
            g_to_mps2(require(src, "scale_pga_g", where, positive=True)),
            component,
            None
            if vertical is None
            else g_to_mps2(require(src, "scale_vertical_pga_g", where, positive=True)),
        )
    elif "intensity_class" in src:
        name = require(src, "intensity_class", where, str)
        table = load_packaged("groundmotion/intensity_scaling.toml")["class"]
        if name not in table:
            raise DataFileError(
                f"{where}: intensity_class {name!r} is not one of "
                f"{', '.join(table)} (Zhang et al. 2010 Table 3)"
            )
        motion = scale_components(motion, tuple(table[name]["peaks_mps2"]))
    return motion


def build_scenario(
    doc: dict[str, Any], source: str = "<scenario>", base_dir: Path | None = None
) -> Scenario:
    """Validate a scenario document and compute every station's motion."""
    base_dir = base_dir or Path.cwd()
    reject_unknown(doc, {"stream", "source", "spatial", "station"}, source)
    stream = doc.get("stream", {})
    reject_unknown(stream, _STREAM_KEYS, f"{source} [stream]")
    rate = float(
        require(stream, "sample_rate_hz", f"{source} [stream]", positive=True, default=200.0)
    )
    block = int(
        require(stream, "block_samples", f"{source} [stream]", int, positive=True, default=10)
    )
    lead_in = float(require(stream, "lead_in_s", f"{source} [stream]", default=0.0))
    if lead_in < 0:
        raise DataFileError(f"{source} [stream]: lead_in_s = {lead_in} must be >= 0")
    tail = float(require(stream, "tail_s", f"{source} [stream]", default=0.0))
    if tail < 0:
        raise DataFileError(f"{source} [stream]: tail_s = {tail} must be >= 0")
    azimuth = float(require(stream, "line_azimuth_deg", f"{source} [stream]", default=0.0))
    src = doc.get("source")
    if not isinstance(src, dict):
        raise DataFileError(f"{source}: missing table [source]")
    reject_unknown(src, _SOURCE_KEYS, f"{source} [source]")
    try:
        ref = _reference_motion(src, f"{source} [source]", rate, azimuth, base_dir)
    except GroundMotionError as exc:
        raise DataFileError(f"{source} [source]: {exc}") from None
    stations = doc.get("station") or []
    if not stations:
        raise DataFileError(f"{source}: no [[station]]")
    ids, chainages, soils_named = [], [], []
    for i, st in enumerate(stations):
        where = f"{source} [[station]] #{i + 1}"
        reject_unknown(st, _STATION_KEYS, where)
        ids.append(require(st, "id", where, str))
        chainages.append(float(require(st, "chainage_m", where)))
        soils_named.append(require(st, "soil", where, str, default="firm"))
    if len(set(ids)) != len(ids):
        raise DataFileError(f"{source}: station ids are not unique: {ids}")
    spatial = doc.get("spatial", {"kind": "uniform"})
    reject_unknown(spatial, _SPATIAL_KEYS, f"{source} [spatial]")
    kind = require(spatial, "kind", f"{source} [spatial]", str, default="uniform")
    notes = list(ref.notes)
    dt = 1.0 / rate
    series = [ref.stacked() for _ in ids]
    if kind == "conditional":
        if np.any(ref.quality):
            raise DataFileError(
                f"{source} [spatial]: conditional simulation needs a record without gaps"
            )
        soils, alpha = load_soils()
        for name in soils_named:
            if name not in soils:
                raise DataFileError(f"{source}: soil {name!r} is not one of {', '.join(soils)}")
        alpha = float(
            require(spatial, "alpha", f"{source} [spatial]", positive=True, default=alpha)
        )
        rng = np.random.default_rng(
            int(require(spatial, "seed", f"{source} [spatial]", int, default=0))
        )
        sites = [SupportSite(c, soils[s]) for c, s in zip(chainages, soils_named, strict=True)]
        lines = int(require(spatial, "smoothing_lines", f"{source} [spatial]", int, default=5))
        for comp in range(3):
            targets = conditional_simulation(
                ref.stacked()[comp], dt, sites[0], sites[1:], alpha, rng, smoothing_lines=lines
            )
            for k in range(1, len(ids)):
                series[k][comp] = targets[k - 1]
        notes.append(f"conditional simulation (alpha {alpha}, soils {soils_named})")
    elif kind not in ("uniform", "wave_passage"):
        raise DataFileError(
            f"{source} [spatial]: kind {kind!r} is not uniform, wave_passage or conditional"
        )
    delays = np.zeros(len(ids))
    if kind in ("wave_passage", "conditional") and "apparent_velocity_mps" in spatial:
        v = float(require(spatial, "apparent_velocity_mps", f"{source} [spatial]", positive=True))
        angle = float(require(spatial, "angle_deg", f"{source} [spatial]", default=0.0))
        delays = wave_passage_delays(np.asarray(chainages), v, angle)
        delays -= delays.min()
        notes.append(f"wave passage at {v:g} m/s, delays {np.round(delays, 4).tolist()} s")
    elif kind == "wave_passage":
        raise DataFileError(f"{source} [spatial]: wave_passage needs apparent_velocity_mps")
    n_total = ref.n + int(np.ceil(delays.max() / dt)) + round(lead_in / dt) + round(tail / dt)
    lead = round(lead_in / dt)
    out = []
    for k, sid in enumerate(ids):
        quality = _shifted_quality(ref.quality, round(delays[k] / dt), lead, n_total)
        comps = []
        for comp in range(3):
            samples = np.nan_to_num(series[k][comp], nan=0.0)  # gaps are restored below
            shifted = (
                delay(samples, dt, delays[k], n_total - lead)
                if delays[k]
                else np.pad(samples, (0, n_total - lead - ref.n))
            )
            full = np.concatenate([np.zeros(lead), shifted])
            full[quality != Quality.OK] = np.nan
            comps.append(full)
        out.append(
            StationStream(
                sid,
                chainages[k],
                StationMotion(
                    sid,
                    dt,
                    comps[0],
                    comps[1],
                    comps[2],
                    ref.sources,
                    quality=quality,
                    notes=tuple(notes),
                ),
            )
        )
    for i, st in enumerate(stations):  # stations with a motion of their own
        if "source" not in st:
            continue
        where = f"{source} [[station]] #{i + 1} [source]"
        own_src = require(st, "source", where, dict)
        reject_unknown(own_src, _SOURCE_KEYS, where)
        try:
            own = _reference_motion(own_src, where, rate, azimuth, base_dir)
        except GroundMotionError as exc:
            raise DataFileError(f"{where}: {exc}") from None
        pad = np.zeros(lead)
        own_quality = np.concatenate([np.zeros(lead, np.uint8), own.quality])
        comps = [np.concatenate([pad, getattr(own, c)]) for c in "xyz"]
        out[i] = StationStream(
            ids[i],
            chainages[i],
            StationMotion(
                ids[i],
                dt,
                comps[0],
                comps[1],
                comps[2],
                own.sources,
                quality=own_quality,
                notes=own.notes,
            ),
        )
        notes.append(f"station {ids[i]}: own motion ({'; '.join(own.notes) or own.sources[0]})")
    shared = kind == "wave_passage" and not any("source" in st for st in stations)
    wave = tuple(float(d) for d in delays) if shared else None
    return Scenario(rate, block, tuple(out), tuple(notes), source, wave)


def _shifted_quality(quality: np.ndarray, shift: int, lead: int, n_total: int) -> np.ndarray:
    out = np.zeros(n_total, np.uint8)
    start = lead + shift
    end = min(n_total, start + quality.size)
    out[start:end] = quality[: end - start]
    return out


def load_scenario(path: Path | str | None = None) -> Scenario:
    """A scenario file, or (None) the embedded default ``data/scenarios/ground_motion.toml``."""
    if path is None:
        doc = load_packaged("scenarios/ground_motion.toml")
        return build_scenario(doc, "tstbi_ros/data/scenarios/ground_motion.toml")
    path = Path(path)
    return build_scenario(load_toml(path), str(path), path.parent)


@dataclass(frozen=True)
class StationSite:
    station_id: str
    chainage_m: float


@dataclass(frozen=True)
class StationLayout:
    """What a receiver of the stream needs of its scenario, replayed or live: the stations
    by chainage, the stream's sample rate, and the wave-passage delays where the stations
    share one motion (None otherwise, and always for a live feed)."""

    stations: tuple[StationSite, ...]
    sample_rate_hz: float
    wave_delays_s: tuple[float, ...] | None


def layout_toml(layout: StationLayout) -> str:
    """A layout file: the stations of a recorded run as its receivers need them (a bag made
    for replay carries this, so that no record file is needed to replay it)."""
    lines = ["[layout]", f"sample_rate_hz = {layout.sample_rate_hz!r}"]
    if layout.wave_delays_s is not None:
        lines.append(f"wave_delays_s = [{', '.join(repr(d) for d in layout.wave_delays_s)}]")
    for s in layout.stations:
        lines += ["[[station]]", f'id = "{s.station_id}"', f"chainage_m = {s.chainage_m!r}"]
    return "\n".join(lines) + "\n"


def _layout_from_doc(doc: dict, where: str) -> StationLayout:
    t = doc["layout"]
    try:
        fs = float(t["sample_rate_hz"])
        delays = t.get("wave_delays_s")
        sites = tuple(StationSite(str(s["id"]), float(s["chainage_m"])) for s in doc["station"])
    except (KeyError, TypeError, ValueError) as exc:
        raise GroundMotionError(f"{where}: layout file: {type(exc).__name__}: {exc}") from None
    if not (math.isfinite(fs) and fs > 0):
        raise GroundMotionError(f"{where}: [layout] sample_rate_hz = {fs} Hz is not > 0")
    if delays is not None and len(delays) != len(sites):
        raise GroundMotionError(
            f"{where}: [layout] wave_delays_s has {len(delays)} values for {len(sites)} stations"
        )
    return StationLayout(sites, fs, None if delays is None else tuple(float(d) for d in delays))


def load_layout(path: Path | str | None = None) -> StationLayout:
    """The station layout of a scenario file (replay or live), of a layout file
    (:func:`layout_toml`) or of the embedded default."""
    from tstbi_ros.groundmotion.live import build_live_source, is_live

    if path is not None:
        doc = load_toml(Path(path))
        if "layout" in doc:
            return _layout_from_doc(doc, str(path))
        if is_live(doc):
            live = build_live_source(doc, str(path), Path(path).parent)
            sites = tuple(StationSite(s.station_id, s.chainage_m) for s in live.stations)
            return StationLayout(sites, live.sample_rate_hz, None)
    sc = load_scenario(path)
    sites = tuple(StationSite(s.station_id, s.chainage_m) for s in sc.stations)
    return StationLayout(sites, sc.sample_rate_hz, sc.wave_delays_s)
