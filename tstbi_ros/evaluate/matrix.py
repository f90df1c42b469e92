"""The decision-quality matrix: motions x lateral PGAs x line speeds x warning times, and the
parameters every policy is judged by (the threshold's level, the lost-time model).

Loaded from ``data/evaluate/matrix.toml``; a matrix file of one's own overrides its tables
(a table it leaves out, or a key of one, keeps the packaged value; ``[[motion]]`` given
replaces the motions whole). Unknown keys are refused, naming file, table and key.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tstbi_ros.datafiles import DataFileError, load_packaged, load_toml, reject_unknown, require

PACKAGED = "tstbi_ros/data/evaluate/matrix.toml"


@dataclass(frozen=True)
class MotionSpec:
    """A reference motion: an embedded record, record files, or a synthetic site class."""

    name: str
    record: str = ""  # embedded record name
    files: tuple[str, ...] = ()  # absolute paths of a record's component files
    site_class: str = ""  # synthetic Clough-Penzien motion of this Zeng et al. 2015 site
    seed: int = 1
    duration_s: float = 20.0

    def source_table(self, pga_g: float) -> dict[str, Any]:
        """The scenario's [source] table, scaled to the lateral ``pga_g``."""
        if self.site_class:
            return {
                "kind": "synthetic",
                "site_class": self.site_class,
                "dbga_g": 0.15,
                "duration_s": self.duration_s,
                "seed": self.seed,
                "scale_pga_g": pga_g,
            }
        src: dict[str, Any] = {"kind": "record", "length": "shortest", "baseline": "mean"}
        if self.record:
            src["record"] = self.record
        else:
            src["files"] = list(self.files)
        src["scale_pga_g"] = pga_g
        return src


@dataclass(frozen=True)
class LostTime:
    """How time lost against line speed is counted (see ``evaluate.outcome``)."""

    distance_m: float
    accel_mps2: float
    restart_s: float


@dataclass(frozen=True)
class ScenarioKey:
    """One cell of the matrix."""

    motion: str
    pga_g: float
    speed_kmh: float
    warning_s: float

    @property
    def label(self) -> str:
        return (
            f"{self.motion} {self.pga_g:g} g {self.speed_kmh:g} km/h warning {self.warning_s:g} s"
        )


@dataclass(frozen=True)
class Matrix:
    source: str
    motions: tuple[MotionSpec, ...]
    pga_g: tuple[float, ...]
    speed_kmh: tuple[float, ...]
    warning_s: tuple[float, ...]
    cars: tuple[str, ...]
    apparent_velocity_mps: float
    threshold_gal: float
    lost_time: LostTime

    def motion(self, name: str) -> MotionSpec:
        return next(m for m in self.motions if m.name == name)

    def scenarios(self) -> list[ScenarioKey]:
        """Every cell, the longest approaches (the largest warning time and speed) first, so
        that a pool of workers starts on the slowest."""
        cells = [
            ScenarioKey(m.name, p, v, w)
            for m, p, v, w in itertools.product(
                self.motions, self.pga_g, self.speed_kmh, self.warning_s
            )
        ]
        return sorted(cells, key=lambda k: (-k.warning_s * k.speed_kmh, -k.speed_kmh))


_TABLES = {"motion", "grid", "train", "line", "threshold", "lost_time", "quick"}
_MOTION_KEYS = {"name", "record", "files", "site_class", "seed", "duration_s"}


def _numbers(table: dict, key: str, where: str, positive: bool) -> tuple[float, ...]:
    values = require(table, key, where, list)
    if not values:
        raise DataFileError(f"{where}: {key} is empty")
    for v in values:
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok or (v <= 0 if positive else v < 0):
            raise DataFileError(
                f"{where}: {key} has {v!r}; expected numbers {'> 0' if positive else '>= 0'}"
            )
    return tuple(float(v) for v in values)


def _motion(table: Any, where: str, base_dir: Path) -> MotionSpec:
    if not isinstance(table, dict):
        raise DataFileError(f"{where}: expected a table")
    reject_unknown(table, _MOTION_KEYS, where)
    name = require(table, "name", where, str)
    kinds = [k for k in ("record", "files", "site_class") if k in table]
    if len(kinds) != 1:
        raise DataFileError(f"{where}: give exactly one of record, files or site_class")
    files = tuple(
        str(p if p.is_absolute() else (base_dir / p).resolve())
        for p in map(Path, require(table, "files", where, list, default=[]))
    )
    for f in files:
        if not Path(f).is_file():
            raise DataFileError(f"{where}: files: {f} is not a file")
    return MotionSpec(
        name=name,
        record=require(table, "record", where, str, default=""),
        files=files,
        site_class=require(table, "site_class", where, str, default=""),
        seed=int(require(table, "seed", where, int, default=1)),
        duration_s=float(require(table, "duration_s", where, positive=True, default=20.0)),
    )


def load_matrix(path: Path | str | None = None, *, quick: bool = False) -> Matrix:
    """The packaged matrix, overridden by ``path``'s tables; ``quick``: its [quick] subset."""
    doc = copy.deepcopy(load_packaged("evaluate/matrix.toml"))  # (the loader's cached copy)
    source = PACKAGED
    base_dir = Path.cwd()
    if path is not None:
        source = str(path)
        mine = load_toml(path)
        reject_unknown(mine, _TABLES, source)
        base_dir = Path(path).resolve().parent
        for table, value in mine.items():
            if table == "motion":
                doc["motion"] = value
            elif not isinstance(value, dict):
                raise DataFileError(f"{source}: [{table}] must be a table")
            else:
                reject_unknown(value, set(doc[table]), f"{source} [{table}]")
                doc[table] = {**doc[table], **value}
    motions = doc.get("motion")
    if not isinstance(motions, list) or not motions:
        raise DataFileError(f"{source}: no [[motion]]")
    specs = tuple(
        _motion(t, f"{source} [[motion]] #{i + 1}", base_dir) for i, t in enumerate(motions)
    )
    names = [m.name for m in specs]
    if len(set(names)) != len(names):
        raise DataFileError(f"{source} [[motion]]: names repeat: {', '.join(names)}")
    grid = doc["grid"]
    where = f"{source} [grid]"
    pga = _numbers(grid, "pga_g", where, True)
    speed = _numbers(grid, "speed_kmh", where, True)
    warning = _numbers(grid, "warning_s", where, False)
    if quick:
        q = doc["quick"]
        where_q = f"{source} [quick]"
        reject_unknown(q, {"motions", "pga_g", "speed_kmh", "warning_s"}, where_q)
        wanted = require(q, "motions", where_q, list)
        unknown = [n for n in wanted if n not in names]
        if unknown:
            raise DataFileError(f"{where_q}: motions: {unknown[0]!r} is not a [[motion]]")
        specs = tuple(m for m in specs if m.name in wanted)
        pga = _numbers(q, "pga_g", where_q, True)
        speed = _numbers(q, "speed_kmh", where_q, True)
        warning = _numbers(q, "warning_s", where_q, False)
    train = doc["train"]
    cars = require(train, "cars", f"{source} [train]", list)
    if not all(isinstance(c, str) for c in cars):
        raise DataFileError(f"{source} [train]: cars = {cars!r} must be car kinds (strings)")
    lt = doc["lost_time"]
    where_lt = f"{source} [lost_time]"
    restart = float(require(lt, "restart_s", where_lt))
    if not (math.isfinite(restart) and restart >= 0):
        raise DataFileError(f"{where_lt}: restart_s = {restart} s must be >= 0")
    return Matrix(
        source=source,
        motions=specs,
        pga_g=pga,
        speed_kmh=speed,
        warning_s=warning,
        cars=tuple(cars),
        apparent_velocity_mps=float(
            require(doc["line"], "apparent_velocity_mps", f"{source} [line]", positive=True)
        ),
        threshold_gal=float(
            require(doc["threshold"], "accel_gal", f"{source} [threshold]", positive=True)
        ),
        lost_time=LostTime(
            float(require(lt, "distance_m", where_lt, positive=True)),
            float(require(lt, "accel_mps2", where_lt, positive=True)),
            restart,
        ),
    )
