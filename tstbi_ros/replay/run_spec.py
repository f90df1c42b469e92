"""What a bag made for replay says of its run, in ``metadata.yaml`` ``custom_data``
(key :data:`RUN_KEY`, JSON): the station layout (a layout TOML, so that no record file is
needed), the parameters of the simulator, safety and train nodes, how it was made, and for a
suite bag how its inputs are made (``inputs``: the scenario TOML naming a record installed
with a package, the seconds, the faults), since such a bag keeps no copy of the record."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from tstbi_ros.bag.metadata import read_metadata

RUN_KEY = "tstbi.run"
RUN_VERSION = 1
NODES = ("simulator", "safety", "train")
INPUT_TOPICS = ("/ground_motion", "/earthquake_alert")
OUTPUT_TOPICS = ("/train_response", "/safety_indices", "/speed_advisory", "/train_state")


class ReplayError(RuntimeError):
    """A bag that cannot be replayed, or a replay that could not run (not a difference)."""


@dataclass(frozen=True)
class RunSpec:
    layout_toml: str
    parameters: dict[str, dict] = field(default_factory=dict)  # node -> its parameters
    made_by: str = ""
    shows: str = ""
    inputs: dict = field(default_factory=dict)  # empty: the inputs are in the bag

    def to_json(self) -> str:
        return json.dumps(
            {
                "version": RUN_VERSION,
                "layout": self.layout_toml,
                "parameters": self.parameters,
                "made_by": self.made_by,
                "shows": self.shows,
                "inputs": self.inputs,
            },
            sort_keys=True,
        )

    @classmethod
    def from_json(cls, text: str, where: str) -> RunSpec:
        try:
            doc = json.loads(text)
            if doc.get("version") != RUN_VERSION:
                raise ValueError(f"version {doc.get('version')!r} is not {RUN_VERSION}")
            params = doc["parameters"]
            unknown = sorted(set(params) - set(NODES))
            if unknown:
                raise ValueError(f"parameters for unknown nodes {unknown}")
            return cls(
                str(doc["layout"]),
                params,
                doc.get("made_by", ""),
                doc.get("shows", ""),
                dict(doc.get("inputs") or {}),
            )
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ReplayError(f"{where}: custom_data {RUN_KEY}: {exc}") from None

    def with_overrides(self, overrides: dict[str, dict]) -> RunSpec:
        params = {n: dict(self.parameters.get(n, {})) for n in NODES}
        for node, values in overrides.items():
            if node not in NODES:
                raise ReplayError(f"--param {node}.*: no node {node!r} (one of {NODES})")
            params[node].update(values)
        return RunSpec(self.layout_toml, params, self.made_by, self.shows, self.inputs)


def read_run_spec(bag: Path) -> RunSpec:
    """The run a bag was made with; a clear error for a bag not made for replay."""
    meta_path = bag / "metadata.yaml"
    if not meta_path.is_file():
        raise ReplayError(f"{bag}: no metadata.yaml (not a rosbag2 bag folder)")
    meta = read_metadata(bag)
    text = meta.custom_data.get(RUN_KEY)
    if text is None:
        raise ReplayError(
            f"{meta_path}: custom_data has no {RUN_KEY!r}: the bag was not made for replay "
            "(make one with `tstbi bags make`)"
        )
    return RunSpec.from_json(text, str(meta_path))
