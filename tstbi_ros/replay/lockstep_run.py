"""One lockstep run of a bag's inputs through the simulator, safety and train nodes, each a
process of its own (:mod:`tstbi_ros.ros.lockstep`): the player plays the inputs one message at
a time and writes what the nodes publish into a bag of outputs."""

from __future__ import annotations

from pathlib import Path

from tstbi_ros.bag.reader import BagReader
from tstbi_ros.replay.run_spec import INPUT_TOPICS, OUTPUT_TOPICS, ReplayError, RunSpec
from tstbi_ros.ros.lockstep import SAFETY_GROUND_TOPIC

# what lockstep needs of each node, over whatever the bag's run says
LOCKSTEP = {
    "simulator": {"lockstep": True, "exit_at_end": False},
    "safety": {
        "lockstep": True,
        "lookahead_mode": "blocking",
        "ground_motion_topic": SAFETY_GROUND_TOPIC,
    },
    "train": {"lockstep": True},
}


def lockstep_config(bag: Path, run: RunSpec, work: Path):
    from tstbi_ros.ros.launch_config import LaunchConfig, NodeSpec

    layout = work / "layout.toml"
    layout.write_text(run.layout_toml)
    reader = BagReader(bag)
    inputs = [t for t in INPUT_TOPICS if t in reader.topics]
    if "/ground_motion" not in inputs:
        raise ReplayError(f"{bag}: no /ground_motion topic to replay")
    nodes = []
    for name in ("simulator", "safety", "train"):
        params = dict(run.parameters.get(name, {}))
        if name in ("simulator", "safety"):
            params["scenario"] = str(layout)
        params.update(LOCKSTEP[name])
        nodes.append(NodeSpec(name, name, parameters=params))
    nodes.append(
        NodeSpec(
            "player",
            "player",
            required=True,
            parameters={
                "bag": str(bag),
                "topics": inputs,
                "lockstep": True,
                "collect_topics": list(OUTPUT_TOPICS),
                "collect_bag": str(work / "outputs"),
            },
        )
    )
    return LaunchConfig(source=Path("<replay>"), nodes=tuple(nodes), domain_id=None)


def run_lockstep(bag: Path, run: RunSpec, work: Path) -> Path:
    """The outputs bag of one lockstep run (node output in ``work/replay.log``)."""
    from tstbi_ros.ros.env import ensure_localhost_discovery
    from tstbi_ros.ros.launcher import Launcher

    ensure_localhost_discovery()
    work.mkdir(parents=True, exist_ok=True)
    log = work / "replay.log"
    with log.open("w") as out:
        launcher = Launcher(lockstep_config(bag, run, work), out=out)
        code = launcher.run()
    from tstbi_ros.bag.metadata import read_metadata
    from tstbi_ros.ros.player import COMPLETE_KEY

    outputs = work / "outputs"
    complete = (outputs / "metadata.yaml").is_file() and COMPLETE_KEY in (
        read_metadata(outputs).custom_data
    )
    if code != 0 or not complete:
        tail = "\n".join(log.read_text().splitlines()[-25:])
        raise ReplayError(
            f"the lockstep replay of {bag} did not complete (launch exit {code}"
            + (f", {launcher.failure}" if launcher.failure else "")
            + f"); the end of {log}:\n{tail}"
        )
    return outputs
