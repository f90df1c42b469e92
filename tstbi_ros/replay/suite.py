"""The regression suite (``bags/suite.toml``): each entry says how its bag is made, and
``tstbi bags make NAME`` makes it: the bag holds the run (the scenario naming a record
installed with its package, the faults) and the outputs of a lockstep run; the inputs are made
again from the installed record at every replay (:mod:`tstbi_ros.replay.inputs`), so no copy
of a record is kept.

```toml
[[bag]]
name = "elcentro_0.3g"            # the bag's folder under bags/
shows = "what the bag is there to show"
record = "@elcentro1940"          # optional: an embedded record (@name) or a file
pga_g = 0.3                       # optional: lateral PGA the record is scaled to; 0: at rest
source = { kind = "synthetic", site_class = "II", dbga_g = 0.15, seed = 4 }  # or a [source]
spatial = { kind = "wave_passage", apparent_velocity_mps = 500.0, angle_deg = 0.0 }
speed_kmh = 300.0
cars = ["motor", "trailer"]
duration_s = 4.0                  # seconds of the stream (and of the run)
silent = { GM08 = 2.3 }           # stations that fall silent from this time on (s)
```
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from tstbi_ros.datafiles import DataFileError, load_toml, reject_unknown, require

SUITE_FILE = Path("bags") / "suite.toml"
_KEYS = {
    "name",
    "shows",
    "base",
    "record",
    "pga_g",
    "source",
    "spatial",
    "speed_kmh",
    "cars",
    "duration_s",
    "silent",
    "publish_rate_hz",
}


@dataclass(frozen=True)
class SuiteBag:
    name: str
    shows: str
    base: str = "ground_motion"
    record: str | None = None
    pga_g: float | None = None
    source: dict | None = None
    spatial: dict | None = None
    speed_kmh: float = 300.0
    cars: tuple[str, ...] = ("motor", "trailer")
    duration_s: float = 4.0
    silent: dict[str, float] = field(default_factory=dict)
    publish_rate_hz: float = 100.0


def load_suite(path: Path = SUITE_FILE) -> list[SuiteBag]:
    doc = load_toml(path)
    reject_unknown(doc, {"bag"}, str(path))
    out = []
    for i, t in enumerate(require(doc, "bag", str(path), list)):
        where = f"{path} [[bag]] #{i + 1}"
        reject_unknown(t, _KEYS, where)
        pga = require(t, "pga_g", where, default=None)
        if pga is not None and not (0.0 <= pga <= 2.0):
            raise DataFileError(f"{where}: pga_g = {pga} g is not in 0..2 g")
        silent = require(t, "silent", where, dict, default={})
        out.append(
            SuiteBag(
                name=require(t, "name", where, str),
                shows=require(t, "shows", where, str),
                base=require(t, "base", where, str, default="ground_motion"),
                record=require(t, "record", where, str, default=None),
                pga_g=pga,
                source=require(t, "source", where, dict, default=None),
                spatial=require(t, "spatial", where, dict, default=None),
                speed_kmh=float(require(t, "speed_kmh", where, positive=True, default=300.0)),
                cars=tuple(require(t, "cars", where, list, default=["motor", "trailer"])),
                duration_s=float(require(t, "duration_s", where, positive=True, default=4.0)),
                silent={str(k): float(v) for k, v in silent.items()},
                publish_rate_hz=float(
                    require(t, "publish_rate_hz", where, positive=True, default=100.0)
                ),
            )
        )
    names = [b.name for b in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise DataFileError(f"{path}: bag names {dup} appear more than once")
    return out


def make_bag(entry: SuiteBag, bags_dir: Path, out=print) -> Path:
    """Make ``bags_dir/entry.name``: the inputs, then a lockstep run blessed into it."""
    from tstbi_ros.bag.writer import BagWriter
    from tstbi_ros.groundmotion.scenario import layout_toml, load_layout, load_scenario
    from tstbi_ros.groundmotion.scenario_file import write_scenario
    from tstbi_ros.model.crossing import crossing_setup
    from tstbi_ros.replay.check import replay
    from tstbi_ros.replay.run_spec import RUN_KEY, RunSpec

    bag = bags_dir / entry.name
    with tempfile.TemporaryDirectory(prefix="tstbi-bag-") as tmp:
        at_rest = entry.pga_g == 0.0
        path = write_scenario(
            Path(tmp),
            entry.record,
            None if at_rest else entry.pga_g,
            entry.base,
            source=entry.source,
            spatial=entry.spatial,
        )
        scenario = load_scenario(path)
        start_m = crossing_setup(scenario, entry.speed_kmh).start_m
        cars = list(entry.cars)
        run = RunSpec(
            layout_toml(load_layout(path)),
            {
                "simulator": {
                    "cars": cars,
                    "start_m": start_m,
                    "speed_kmh": entry.speed_kmh,
                    "publish_rate_hz": entry.publish_rate_hz,
                },
                "safety": {"cars": cars, "start_m": start_m},
                "train": {"start_m": start_m, "speed_kmh": entry.speed_kmh},
            },
            made_by=f"tstbi bags make {entry.name}",
            shows=entry.shows,
            inputs={
                "scenario_toml": path.read_text(),
                "duration_s": entry.duration_s,
                "silent": entry.silent,
                "at_rest": at_rest,
            },
        )
    with BagWriter(bag, overwrite=True) as writer:  # the run only: its inputs are made
        writer.custom_data[RUN_KEY] = run.to_json()
    out(f"[bags] {entry.name}: {entry.shows}; running the pipeline in lockstep")
    replay(bag, bless=True, out=out)
    return bag
