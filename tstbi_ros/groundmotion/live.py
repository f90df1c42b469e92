"""Live seismograph input: each station's three channels, as they arrive in packets (ObsPy
traces from SeedLink), cut into line-frame GroundMotion blocks by the rules of a replay.

A live scenario (TOML) names the server, the unit of the samples and the stations:

```toml
[stream]
sample_rate_hz = 200.0     # the channels' rate (a live stream is not resampled)
block_samples = 10
line_azimuth_deg = 0.0

[source]
kind = "seedlink"
server = "127.0.0.1:18000"
units = "m/s^2"            # or "counts" with inventory = "stations.xml" (StationXML)
max_latency_s = 10.0       # a block waits this long (stream time) for a missing channel:
                           # longer than the longest record (a 512-byte Steim-2 record of
                           # a quiet 100 Hz channel spans several seconds)
baseline = "none"          # or "running_mean": a causal mean over baseline_tau_s removed
baseline_tau_s = 60.0
keepalive_s = 1.0          # nothing received this long: the server is asked INFO ID
dead_after_s = 2.0         # nothing this long: the server is dead; reconnect with backoff

[[station]]
id = "GM00"
chainage_m = 0.0
stream = "XX.ELC.00.HN?"   # NET.STA.LOC.CHA, CHA may end in ? (the three components)
```

Rules, as for a replay: sample k of every station is at ``epoch + k / fs``, the epoch being
the start of the first packet received; a block holds samples [k B, (k + 1) B) and goes out
once every channel of its station has delivered past it (at once: a channel that is in does
not wait for a block's other stations), or, when a channel is missing, once the feed's newest
sample or the sample clock is ``max_latency_s`` beyond it; while the feed is down (its
server dead or silent) as soon as the sample clock has passed it. The missing samples are
NaN, flagged QUALITY_GAP (never filled). The sample clock is the wall clock less the
smallest delay (arrival - last sample time) of the records so far. Samples arriving after
their block went out are late: dropped and counted. Counts are converted by the inventory's
overall sensitivity (the accelerometer's flat band): a full deconvolution is not causal, so it
is left to replays.
Orientation comes from the inventory's azimuth and dip, else the channel code (Z/N/E, 3/1/2).
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

from tstbi_ros.codes import Quality
from tstbi_ros.datafiles import DataFileError, reject_unknown, require
from tstbi_ros.groundmotion.blocks import Block, block_quality
from tstbi_ros.groundmotion.errors import GroundMotionError
from tstbi_ros.groundmotion.processing import horizontals_to_line
from tstbi_ros.groundmotion.readers.seismic import channel_orientation
from tstbi_ros.groundmotion.units import to_mps2

_SOURCE_KEYS = {
    "kind",
    "server",
    "units",
    "inventory",
    "max_latency_s",
    "baseline",
    "baseline_tau_s",
    "keepalive_s",
    "dead_after_s",
}
_STREAM_KEYS = {"sample_rate_hz", "block_samples", "line_azimuth_deg"}
_STATION_KEYS = {"id", "chainage_m", "stream"}


@dataclass(frozen=True)
class LiveStation:
    station_id: str
    chainage_m: float
    network: str
    station: str
    location: str
    channels: str  # a channel code, '?' matching one character

    @property
    def seedlink_selector(self) -> str:
        """The SeedLink SELECT argument: location and channel (LLCCC)."""
        return f"{self.location}{self.channels}"

    def matches(self, network: str, station: str, location: str, channel: str) -> bool:
        return (network, station, location) == (
            self.network,
            self.station,
            self.location,
        ) and fnmatch.fnmatchcase(channel, self.channels)


@dataclass(frozen=True)
class LiveSource:
    server: str
    sample_rate_hz: float
    block_samples: int
    line_azimuth_deg: float
    units: str
    inventory: Path | None
    max_latency_s: float
    baseline: str
    baseline_tau_s: float
    stations: tuple[LiveStation, ...]
    source: str
    keepalive_s: float = 1.0
    dead_after_s: float = 2.0


def is_live(doc: dict[str, Any]) -> bool:
    """Whether a scenario document describes a live feed."""
    src = doc.get("source")
    return isinstance(src, dict) and src.get("kind") == "seedlink"


def build_live_source(doc: dict[str, Any], source: str, base_dir: Path) -> LiveSource:
    """Validate a live scenario document (see the module doc)."""
    reject_unknown(doc, {"stream", "source", "station"}, source)
    stream = doc.get("stream", {})
    where = f"{source} [stream]"
    reject_unknown(stream, _STREAM_KEYS, where)
    fs = float(require(stream, "sample_rate_hz", where, positive=True, default=200.0))
    block = int(require(stream, "block_samples", where, int, positive=True, default=10))
    azimuth = float(require(stream, "line_azimuth_deg", where, default=0.0))
    src = doc["source"]
    where = f"{source} [source]"
    reject_unknown(src, _SOURCE_KEYS, where)
    server = require(src, "server", where, str)
    host, _, port = server.rpartition(":")
    if not host or not port.isdigit():
        raise DataFileError(f"{where}: server = {server!r} is not HOST:PORT")
    units = require(src, "units", where, str)
    inventory = None
    if units.strip().lower() == "counts":
        if "inventory" not in src:
            raise DataFileError(f"{where}: units = 'counts' needs inventory (StationXML)")
    else:
        try:
            to_mps2(units)
        except GroundMotionError as exc:
            raise DataFileError(f"{where}: {exc}") from None
    if "inventory" in src:
        inventory = Path(require(src, "inventory", where, str))
        inventory = inventory if inventory.is_absolute() else base_dir / inventory
    latency = float(require(src, "max_latency_s", where, positive=True, default=10.0))
    baseline = require(src, "baseline", where, str, default="none")
    if baseline not in ("none", "running_mean"):
        raise DataFileError(f"{where}: baseline = {baseline!r} is not 'none' or 'running_mean'")
    tau = float(require(src, "baseline_tau_s", where, positive=True, default=60.0))
    keepalive = float(require(src, "keepalive_s", where, positive=True, default=1.0))
    dead_after = float(require(src, "dead_after_s", where, positive=True, default=2.0))
    if dead_after <= keepalive:
        raise DataFileError(
            f"{where}: dead_after_s = {dead_after:g} s must be longer than keepalive_s = "
            f"{keepalive:g} s (the server is asked INFO ID first)"
        )
    stations = []
    for i, st in enumerate(doc.get("station") or []):
        w = f"{source} [[station]] #{i + 1}"
        reject_unknown(st, _STATION_KEYS, w)
        code = require(st, "stream", w, str)
        parts = code.split(".")
        if len(parts) != 4 or not all(parts[k] for k in (0, 1, 3)) or len(parts[3]) != 3:
            raise DataFileError(
                f"{w}: stream = {code!r} is not NET.STA.LOC.CHA (e.g. 'XX.ELC.00.HN?')"
            )
        stations.append(
            LiveStation(require(st, "id", w, str), float(require(st, "chainage_m", w)), *parts)
        )
    if not stations:
        raise DataFileError(f"{source}: no [[station]]")
    ids = [s.station_id for s in stations]
    if len(set(ids)) != len(ids):
        raise DataFileError(f"{source}: station ids are not unique: {ids}")
    return LiveSource(
        server,
        fs,
        block,
        azimuth,
        units,
        inventory,
        latency,
        baseline,
        tau,
        tuple(stations),
        source,
        keepalive,
        dead_after,
    )


@dataclass
class _Channel:
    row: int  # 0, 1: horizontals; 2: vertical
    azimuth_deg: float | None
    factor: float
    mean: np.ndarray | None = None  # running-mean filter state


@dataclass
class _StationBuffer:
    spec: LiveStation
    index: int
    channels: dict[str, _Channel] = field(default_factory=dict)
    frontier: int = 0  # first sample of the next block
    data: np.ndarray = field(default_factory=lambda: np.full((3, 0), np.nan))
    have: list[int] = field(default_factory=lambda: [0, 0, 0])  # newest index + 1 per row


class LiveAssembler:
    """Packets in, blocks out (see the module doc). ``problems`` collects what was wrong
    (rejected or late packets): ``take_problems()``; ``counts`` counts it."""

    def __init__(self, src: LiveSource, inventory=None, clip_level_mps2: float = 0.0) -> None:
        self.src = src
        self.inventory = inventory
        self.clip = clip_level_mps2
        self.fs = src.sample_rate_hz
        self.epoch = None  # obspy UTCDateTime of sample 0
        self.newest = 0  # newest sample index + 1 over the feed
        self.latency_samples = round(src.max_latency_s * self.fs)
        # the sample clock: wall time minus the smallest (arrival - last sample time) of the
        # records so far (a feed's clock and the wall clock agree up to the fastest delivery)
        self.clock_offset_s = math.inf
        self.clock_frontier = 0  # blocks ending at or before this sample index may go out
        self._buffers = [_StationBuffer(s, i) for i, s in enumerate(src.stations)]
        self.counts = {"packets": 0, "late_samples": 0, "unmatched_packets": 0, "rejected": 0}
        self._problems: list[str] = []

    def _problem(self, kind: str, text: str, count: int = 1) -> None:
        self.counts[kind] += count
        self._problems.append(text)

    def take_problems(self) -> list[str]:
        """What was wrong since the last call (rejected, unmatched or late packets)."""
        out, self._problems = self._problems, []
        return out

    def _station(self, trace) -> _StationBuffer | None:
        s = trace.stats
        for b in self._buffers:
            if b.spec.matches(s.network, s.station, s.location, s.channel):
                return b
        return None

    def _channel(self, b: _StationBuffer, trace) -> _Channel:
        cha = trace.stats.channel
        if cha in b.channels:
            return b.channels[cha]
        azimuth, vertical = channel_orientation(trace, self.inventory)
        taken = {c.row for c in b.channels.values()}
        if vertical:
            row = 2
        elif azimuth is None:
            raise GroundMotionError(f"channel {trace.id}: no known azimuth")
        else:
            row = 0 if 0 not in taken else 1
            if row == 1:
                other = next(c for c in b.channels.values() if c.row == 0).azimuth_deg
                assert other is not None
                if abs((azimuth - other) % 180.0 - 90.0) > 1.0:
                    raise GroundMotionError(
                        f"channel {trace.id}: azimuth {azimuth:g} deg is not orthogonal to "
                        f"{other:g} deg"
                    )
        if row in taken:
            raise GroundMotionError(
                f"channel {trace.id}: station {b.spec.station_id} already has "
                f"{'a vertical' if row == 2 else 'two horizontals'}"
            )
        if self.src.units.strip().lower() == "counts":
            factor = self._sensitivity(trace)
        else:
            factor = to_mps2(self.src.units)
        ch = _Channel(row, azimuth, factor)
        b.channels[cha] = ch
        return ch

    def _sensitivity(self, trace) -> float:
        if self.inventory is None:
            raise GroundMotionError("counts need an inventory")
        try:
            sens = self.inventory.get_response(
                trace.id, trace.stats.starttime
            ).instrument_sensitivity
        except Exception as exc:
            raise GroundMotionError(
                f"channel {trace.id}: no response in the inventory: {exc}"
            ) from None
        unit = (sens.input_units or "").upper()
        if unit not in ("M/S**2", "M/S/S", "M/S2"):
            raise GroundMotionError(
                f"channel {trace.id}: sensor input units {sens.input_units!r}; live input "
                "needs an accelerometer (M/S**2)"
            )
        return 1.0 / float(sens.value)

    def push(self, trace, arrival_s: float | None = None) -> list[Block]:
        """One packet (arrived at wall time ``arrival_s``, s since the Unix epoch, where
        known: it sets the sample clock of :meth:`tick`); the blocks it completes, in time
        order."""
        self.counts["packets"] += 1
        if arrival_s is not None and trace.stats.npts:
            end = float(trace.stats.starttime.timestamp) + trace.stats.npts * trace.stats.delta
            self.clock_offset_s = min(self.clock_offset_s, arrival_s - end)
        b = self._station(trace)
        if b is None:
            self._problem("unmatched_packets", f"packet of {trace.id}: no station selects it")
            return []
        rate = float(trace.stats.sampling_rate)
        if abs(rate - self.fs) > 1e-6 * self.fs:
            self._problem(
                "rejected",
                f"packet of {trace.id} at {rate:g} Hz: the stream is {self.fs:g} Hz "
                "(a live stream is not resampled)",
            )
            return []
        try:
            ch = self._channel(b, trace)
        except GroundMotionError as exc:
            self._problem("rejected", str(exc))
            return []
        if self.epoch is None:
            self.epoch = trace.stats.starttime
        offset = (trace.stats.starttime - self.epoch) * self.fs
        i0 = round(offset)
        values = np.asarray(trace.data, dtype=np.float64) * ch.factor
        if not np.all(np.isfinite(values)):
            values = np.where(np.isfinite(values), values, np.nan)  # never a value for NaN
        if self.src.baseline == "running_mean" and values.size:
            alpha = min(1.0, 1.0 / (self.src.baseline_tau_s * self.fs))
            bad = ~np.isfinite(values)
            if ch.mean is None:
                first = values[~bad][0] if (~bad).any() else 0.0
                ch.mean = np.array([(1 - alpha) * first])
            # a missing value leaves the mean where it is (its NaN stays NaN in the output)
            held = np.where(bad, ch.mean[0] / (1 - alpha) if alpha < 1 else 0.0, values)
            mean, ch.mean = signal.lfilter([alpha], [1.0, alpha - 1.0], held, zi=ch.mean)
            values = values - mean
        lo = max(i0, b.frontier)
        if lo > i0:
            n_late = min(lo - i0, values.size)
            self._problem(
                "late_samples",
                f"{trace.id}: {n_late} samples from sample {i0} arrived after their block "
                "went out: dropped",
                n_late,
            )
        hi = i0 + values.size
        if hi > lo:
            need = hi - b.frontier
            if need > b.data.shape[1]:
                grow = max(need, 2 * b.data.shape[1], 4 * self.src.block_samples)
                data = np.full((3, grow), np.nan)
                data[:, : b.data.shape[1]] = b.data
                b.data = data
            b.data[ch.row, lo - b.frontier : hi - b.frontier] = values[lo - i0 :]
            b.have[ch.row] = max(b.have[ch.row], hi)
            self.newest = max(self.newest, hi)
        out: list[Block] = []
        for buf in self._buffers:  # the newest sample may release other stations' blocks
            out.extend(self._release(buf, final=False))
        return out

    def tick(self, now_s: float, feed_down: bool) -> list[Block]:
        """The sample clock at wall time ``now_s``: the blocks it has passed go out, their
        missing samples NaN and flagged GAP - at once while the feed is down (nothing can come
        for them), ``max_latency_s`` behind the clock while it is up (a channel that lags)."""
        if self.epoch is None or not math.isfinite(self.clock_offset_s):
            return []
        due = math.floor((now_s - self.clock_offset_s - float(self.epoch.timestamp)) * self.fs)
        frontier = due if feed_down else due - self.latency_samples
        if frontier <= self.clock_frontier:
            return []
        self.clock_frontier = frontier
        out: list[Block] = []
        for buf in self._buffers:
            out.extend(self._release(buf, final=False))
        return out

    def flush(self) -> list[Block]:
        """The feed has ended: every pending sample goes out; each station's last block
        carries end_of_stream (a block without samples when none were pending)."""
        out: list[Block] = []
        for b in self._buffers:
            out.extend(self._release(b, final=True))
        return out

    def _release(self, b: _StationBuffer, final: bool) -> list[Block]:
        out = []
        n_block = self.src.block_samples
        end = max(b.have) if final else 0
        while True:
            stop = b.frontier + n_block
            complete = min(b.have) >= stop
            overdue = self.newest - stop >= self.latency_samples or stop <= self.clock_frontier
            if final:
                if b.frontier >= end:
                    break
                stop = min(stop, end)
            elif not (complete or overdue):
                break
            out.append(self._cut(b, stop - b.frontier, final and stop >= end))
        if final and not (out and out[-1].end_of_stream):
            empty = np.zeros(0)
            out.append(
                Block(
                    b.index,
                    b.spec.station_id,
                    b.spec.chainage_m,
                    b.frontier,
                    empty,
                    empty,
                    empty,
                    int(Quality.OK),
                    "",
                    True,
                )
            )
        return out

    def _cut(self, b: _StationBuffer, n: int, last: bool) -> Block:
        if b.data.shape[1] < n:  # the clock passed samples no packet has brought
            data = np.full((3, n), np.nan)
            data[:, : b.data.shape[1]] = b.data
            b.data = data
        raw = b.data[:, :n]
        missing = ~np.all(np.isfinite(raw), axis=0)
        flags = np.where(missing, Quality.GAP, Quality.OK).astype(np.uint8)
        az = [0.0, 90.0]
        for c in b.channels.values():
            if c.row < 2 and c.azimuth_deg is not None:
                az[c.row] = c.azimuth_deg
        x, y = horizontals_to_line((raw[0], raw[1]), (az[0], az[1]), self.src.line_azimuth_deg)
        z = raw[2].copy()
        for a in (x, y, z):
            a[missing] = math.nan
        q, detail = block_quality(x, y, z, flags, self.clip)
        block = Block(
            b.index, b.spec.station_id, b.spec.chainage_m, b.frontier, x, y, z, q, detail, last
        )
        b.data = np.concatenate([b.data[:, n:], np.full((3, n), np.nan)], axis=1)
        b.frontier += n
        return block
