"""A railway line as data (``data/lines/*.toml``): the bridges along its chainage, the track
between them, the seismograph stations and the trains on it, validated once at load.

```toml
[line]
name = "default"
length_m = 30000.0            # chainage 0 .. length; stations may lie beyond (up the line)
track_file = ""               # the model's slab track ("" the packaged one)

[[bridge]]
id = "B1"
start_m = 6000.0              # chainage of its first abutment
file = ""                     # a bridge file ("" the packaged one), then the parametric keys
spans = 15                    # replace its values (each optional)
span_length_m = 32.0
pier_height_m = 10.0          # every pier of the bridge (the model's piers are equal)
bearing_lateral_stiffness_n_per_m = 3.0e8

[[station]]
id = "S1"
chainage_m = 6240.0

[[train]]
id = "T1"
start_m = 1000.0              # chainage of its leading axle
speed_kmh = 300.0             # line speed
direction = "up"              # "up": chainage grows; "down": it falls
cars = []                     # car kinds; empty: the default consist
```

Checks (each error names the file, the table and the key): ids unique and usable as ROS
namespace parts; bridges within the line, in order, apart by at least the approach track of
the first one's model after it and of the second one's before it (each bridge's model, from
its own bridge file, carries slab track on the subgrade before and after it); each
bridge with a station within ``STATION_REACH_M`` of it (its supports take the nearest
station's motion); trains on plain track, on the line, with a valid consist, and no two in
the same direction closer than the longer train plus ``HEADWAY_M``.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tstbi_ros.datafiles import DataFileError, load_packaged, load_toml, reject_unknown, require

STATION_REACH_M = 500.0  # a bridge's nearest station at most this far from it
HEADWAY_M = 1000.0  # trains in one direction at least this far apart (beyond their length)
_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
DIRECTIONS = {"up": 1, "down": -1}


class LineFileError(DataFileError):
    """The line file is invalid; the message names file, table and key."""


@dataclass(frozen=True)
class LineBridge:
    """One bridge: its first abutment at ``start_m`` and the model's parameters for it."""

    bridge_id: str
    start_m: float
    bridge_file: str  # "" the packaged bridge
    spans: int
    span_length_m: float
    pier_height_m: float
    bearing_lateral_stiffness_n_per_m: float
    approach_length_m: float  # its model's slab track on the subgrade at each end (its file's)

    @property
    def length_m(self) -> float:
        return self.spans * self.span_length_m

    @property
    def end_m(self) -> float:
        return self.start_m + self.length_m

    @property
    def overrides(self) -> tuple[tuple[str, str, float], ...]:
        """What replaces the bridge file's values in its model
        (:func:`tstbi_ros.model.basis.default_modal`)."""
        return (
            ("layout", "spans", self.spans),
            ("layout", "span_length_m", self.span_length_m),
            ("pier", "height_m", self.pier_height_m),
            ("bearing", "lateral_stiffness_n_per_m", self.bearing_lateral_stiffness_n_per_m),
        )


@dataclass(frozen=True)
class LineStation:
    station_id: str
    chainage_m: float


@dataclass(frozen=True)
class LineTrain:
    train_id: str
    start_m: float  # the leading axle's chainage
    speed_kmh: float
    direction: int  # +1 chainage grows, -1 it falls
    cars: tuple[str, ...]  # () the default consist
    length_m: float  # leading to trailing axle


@dataclass(frozen=True)
class Line:
    name: str
    source: str
    length_m: float
    track_file: str
    bridges: tuple[LineBridge, ...]  # by chainage
    stations: tuple[LineStation, ...]
    trains: tuple[LineTrain, ...]

    def station(self, station_id: str) -> LineStation:
        return next(s for s in self.stations if s.station_id == station_id)


def load_line(path: Path | str | None = None) -> Line:
    """The packaged default line (``data/lines/default.toml``) or a line file."""
    if path is None:
        return parse_line(load_packaged("lines/default.toml"), "tstbi_ros/data/lines/default.toml")
    return parse_line(load_toml(path), str(path), Path(path).parent)


def _number(table: dict, key: str, where: str, lo: float, hi: float, **kw) -> float:
    v = require(table, key, where, error=LineFileError, **kw)
    if not (math.isfinite(float(v)) and lo <= v <= hi):
        raise LineFileError(f"{where}: {key} = {v!r} must be in [{lo:g}, {hi:g}]")
    return float(v)


def _ident(table: dict, key: str, where: str, seen: set[str]) -> str:
    v = require(table, key, where, str, error=LineFileError)
    if not _ID.match(v):
        raise LineFileError(
            f"{where}: {key} = {v!r} must start with a letter and hold letters, digits and _ "
            "(it names ROS namespaces and topics)"
        )
    if v in seen:
        raise LineFileError(f"{where}: {key} = {v!r} is already used")
    seen.add(v)
    return v


def _list(doc: dict, key: str, where: str) -> list[dict]:
    items = doc.get(key, [])
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise LineFileError(f"{where}: [[{key}]] must be an array of tables")
    return items


def _file(value: str, base: Path | None, where: str) -> str:
    if not value:
        return ""
    p = Path(value)
    if not p.is_absolute() and base is not None:
        p = base / p
    if not p.is_file():
        raise LineFileError(f"{where}: file = {value!r}: no such file ({p})")
    return str(p)


def parse_line(doc: dict[str, Any], source: str, base: Path | None = None) -> Line:
    from tstbi_ros.model.params import load_bridge, load_track
    from tstbi_ros.model.train import build_consist

    reject_unknown(doc, {"line", "bridge", "station", "train"}, source, LineFileError)
    head = doc.get("line")
    if not isinstance(head, dict):
        raise LineFileError(f"{source}: missing table [line]")
    where = f"{source} [line]"
    reject_unknown(head, {"name", "length_m", "track_file"}, where, LineFileError)
    name = require(head, "name", where, str, error=LineFileError)
    length = _number(head, "length_m", where, 1000.0, 2_000_000.0)
    track_file = _file(
        require(head, "track_file", where, str, default="", error=LineFileError), base, where
    )
    try:
        load_track(track_file or None)
    except DataFileError as exc:
        raise LineFileError(f"{where}: track_file: {exc}") from None
    ids: set[str] = set()

    bridges: list[LineBridge] = []
    keys = {
        "id",
        "start_m",
        "file",
        "spans",
        "span_length_m",
        "pier_height_m",
        "bearing_lateral_stiffness_n_per_m",
    }
    for k, t in enumerate(_list(doc, "bridge", source)):
        w = f"{source} [[bridge]] #{k + 1}"
        reject_unknown(t, keys, w, LineFileError)
        bid = _ident(t, "id", w, ids)
        w = f"{source} [[bridge]] {bid}"
        bfile = _file(require(t, "file", w, str, default="", error=LineFileError), base, w)
        try:
            base_bridge = load_bridge(bfile or None)
        except DataFileError as exc:
            raise LineFileError(f"{w}: file: {exc}") from None
        spans = require(t, "spans", w, int, default=base_bridge.layout.spans, error=LineFileError)
        if isinstance(spans, bool) or not 1 <= spans <= 200:
            raise LineFileError(f"{w}: spans = {spans!r} must be an integer in [1, 200]")
        bridges.append(
            LineBridge(
                bid,
                _number(t, "start_m", w, 0.0, length),
                bfile,
                int(spans),
                _number(
                    t, "span_length_m", w, 10.0, 150.0, default=base_bridge.layout.span_length_m
                ),
                _number(t, "pier_height_m", w, 2.0, 200.0, default=base_bridge.pier.height_m),
                _number(
                    t,
                    "bearing_lateral_stiffness_n_per_m",
                    w,
                    1e6,
                    1e12,
                    default=base_bridge.bearing.lateral_stiffness_n_per_m,
                ),
                base_bridge.layout.approach_length_m,
            )
        )
    if not bridges:
        raise LineFileError(f"{source}: no [[bridge]]: a line of the model has one at least")
    bridges.sort(key=lambda b: b.start_m)
    for b in bridges:
        if b.end_m > length:
            raise LineFileError(
                f"{source} [[bridge]] {b.bridge_id}: ends at {b.end_m:g} m, beyond the line's "
                f"length_m {length:g} m"
            )
    for a, b in itertools.pairwise(bridges):
        need = a.approach_length_m + b.approach_length_m
        if b.start_m - a.end_m < need:
            raise LineFileError(
                f"{source} [[bridge]] {b.bridge_id}: starts {b.start_m - a.end_m:g} m after "
                f"{a.bridge_id} ends; at least {need:g} m needed (the approach track of "
                f"{a.bridge_id}'s model after it, {a.approach_length_m:g} m, and of "
                f"{b.bridge_id}'s before it, {b.approach_length_m:g} m)"
            )

    stations: list[LineStation] = []
    for k, t in enumerate(_list(doc, "station", source)):
        w = f"{source} [[station]] #{k + 1}"
        reject_unknown(t, {"id", "chainage_m"}, w, LineFileError)
        sid = _ident(t, "id", w, ids)
        stations.append(
            LineStation(sid, _number(t, "chainage_m", f"{source} [[station]] {sid}", -1e6, 3e6))
        )
    for b in bridges:
        near = min((_gap(s.chainage_m, b) for s in stations), default=math.inf)
        if near > STATION_REACH_M:
            raise LineFileError(
                f"{source} [[bridge]] {b.bridge_id} ({b.start_m:g}-{b.end_m:g} m): no station "
                f"within {STATION_REACH_M:g} m (nearest {near:g} m): its supports take the "
                "nearest station's motion"
            )

    trains: list[LineTrain] = []
    for k, t in enumerate(_list(doc, "train", source)):
        w = f"{source} [[train]] #{k + 1}"
        reject_unknown(t, {"id", "start_m", "speed_kmh", "direction", "cars"}, w, LineFileError)
        tid = _ident(t, "id", w, ids)
        w = f"{source} [[train]] {tid}"
        direction = require(t, "direction", w, str, error=LineFileError)
        if direction not in DIRECTIONS:
            raise LineFileError(f"{w}: direction = {direction!r} must be 'up' or 'down'")
        cars = require(t, "cars", w, list, default=[], error=LineFileError)
        if not all(isinstance(c, str) for c in cars):
            raise LineFileError(f"{w}: cars = {cars!r} must be a list of car kinds")
        try:
            consist = build_consist(list(cars) or None)
        except DataFileError as exc:
            raise LineFileError(f"{w}: cars: {exc}") from None
        train = LineTrain(
            tid,
            _number(t, "start_m", w, 0.0, length),
            _number(t, "speed_kmh", w, 1.0, 400.0),
            DIRECTIONS[direction],
            tuple(cars),
            float(-consist.axle_offsets_m[-1]),
        )
        tail = train.start_m - train.direction * train.length_m
        on = [b for b in bridges if _gap(train.start_m, b) == 0.0 or _gap(tail, b) == 0.0]
        if on:
            raise LineFileError(
                f"{w}: start_m {train.start_m:g} m puts the train on bridge {on[0].bridge_id} "
                f"({on[0].start_m:g}-{on[0].end_m:g} m); trains start on plain track"
            )
        if not 0.0 <= tail <= length:
            raise LineFileError(f"{w}: its tail at {tail:g} m is off the line (0-{length:g} m)")
        trains.append(train)
    if not trains:
        raise LineFileError(f"{source}: no [[train]]")
    for a in trains:
        for b in trains:
            if a.train_id < b.train_id and a.direction == b.direction:
                apart = abs(a.start_m - b.start_m)
                need = max(a.length_m, b.length_m) + HEADWAY_M
                if apart < need:
                    raise LineFileError(
                        f"{source} [[train]] {b.train_id}: {apart:g} m from {a.train_id} in "
                        f"the same direction; at least {need:g} m needed"
                    )
    return Line(name, source, length, track_file, tuple(bridges), tuple(stations), tuple(trains))


def _gap(chainage_m: float, bridge: LineBridge) -> float:
    """Distance (m) from a chainage to a bridge; 0 on it."""
    return max(0.0, bridge.start_m - chainage_m, chainage_m - bridge.end_m)
