"""``tstbi replay BAG --check | --bless``: run a bag's inputs through the nodes again, in
lockstep, and compare the outputs with the recorded ones (or take them as the new record).

The inputs are the bag's own (a recorded run), or made again from the records installed with
their packages where the run describes them (a suite bag keeps no copy of a record). The
blessed bag holds the inputs it held and the new outputs, each output logged at the record
time of its model time (the stream's sample 0 + model time), so that the bag reads as one
real-time run in any player or viewer."""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

from tstbi_ros.bag.msgdef import message_definition
from tstbi_ros.bag.reader import BagReader
from tstbi_ros.bag.writer import BagWriter
from tstbi_ros.replay.compare import compare_outputs, load_tolerance, read_outputs
from tstbi_ros.replay.inputs import make_input_bag
from tstbi_ros.replay.lockstep_run import run_lockstep
from tstbi_ros.replay.run_spec import (
    INPUT_TOPICS,
    OUTPUT_TOPICS,
    RUN_KEY,
    ReplayError,
    RunSpec,
    read_run_spec,
)
from tstbi_ros.ros.convert import seconds as stamp_seconds

EXIT_AGREE, EXIT_DIFFER, EXIT_ERROR = 0, 1, 2


def parse_overrides(items: list[str]) -> dict[str, dict]:
    """``node.key=value`` (value as TOML: 2, 0.5, true, "text", ["a", "b"])."""
    import tomllib

    out: dict[str, dict] = {}
    for item in items:
        key, sep, value = item.partition("=")
        node, dot, name = key.partition(".")
        if not (sep and dot and node and name):
            raise ReplayError(f"--param {item!r}: expected NODE.KEY=VALUE")
        try:
            parsed = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value  # a bare word: a string
        out.setdefault(node, {})[name] = parsed
    return out


def _record_epoch_ns(bag: Path) -> int:
    """Record-clock time (ns) of the stream's sample 0, from the first GroundMotion block."""
    from rclpy.serialization import deserialize_message
    from tstbi_msgs.msg import GroundMotion

    for m in BagReader(bag).messages(["/ground_motion"]):
        g = deserialize_message(m.data, GroundMotion)
        t = g.first_sample_time.sec * 10**9 + g.first_sample_time.nanosec
        return t - round(g.first_sample_index / g.sample_rate_hz * 1e9)
    raise ReplayError(f"{bag}: no /ground_motion message")


def _model_time_s(topic: str, raw: bytes, classes) -> float:
    from rclpy.serialization import deserialize_message

    m = deserialize_message(raw, classes[topic])
    if topic == "/train_state":
        return stamp_seconds(m.header.stamp)
    return float(m.model_time_s)


def write_blessed(bag: Path, played: Path, outputs: Path, run: RunSpec, target: Path) -> None:
    """``target``: the inputs ``bag`` holds, the topics of ``outputs`` (logged on the clock of
    the ``played`` inputs), ``run``."""
    from tstbi_ros.ros.msgtypes import message_class

    src, new = BagReader(bag), BagReader(outputs)
    epoch = _record_epoch_ns(played)
    start = BagReader(played).start_ns
    entries = []
    for m in src.messages([t for t in INPUT_TOPICS if t in src.topics]):
        entries.append((m.log_time_ns, 0, len(entries), m.topic, bytes(m.data)))
    classes = {t: message_class(new.topics[t].type) for t in new.topics}
    for m in new.messages([t for t in OUTPUT_TOPICS if t in new.topics]):
        t = _model_time_s(m.topic, m.data, classes)
        log = epoch + round(t * 1e9) if math.isfinite(t) else start
        entries.append((log, 1, len(entries), m.topic, bytes(m.data)))
    entries.sort()
    with BagWriter(target, overwrite=True) as writer:
        if src.metadata is not None:  # (the recorder's notes, e.g. lost counts, stay)
            writer.custom_data.update(src.metadata.custom_data)
        writer.custom_data[RUN_KEY] = run.to_json()
        for reader, topics in ((src, INPUT_TOPICS), (new, OUTPUT_TOPICS)):
            for t in topics:
                if t in reader.topics:
                    info = reader.topics[t]
                    writer.add_topic(t, message_definition(info.type), info.offered_qos_profiles)
        for log, _, _, topic, data in entries:
            writer.write(topic, data, log)


def replace_bag(bag: Path, new: Path) -> None:
    """``new`` takes the place of ``bag`` (the old one kept until the new one is in place)."""
    old = bag.with_name(bag.name + ".old")
    if old.exists():
        shutil.rmtree(old)
    bag.rename(old)
    new.rename(bag)
    shutil.rmtree(old)


def replay(
    bag: Path,
    *,
    bless: bool = False,
    tolerance: Path | None = None,
    overrides: dict[str, dict] | None = None,
    keep: Path | None = None,
    out=print,
) -> tuple[int, dict]:
    """Check (or bless) one bag: (exit code, summary)."""
    run = read_run_spec(bag)
    if overrides:
        run = run.with_overrides(overrides)
    tol = load_tolerance(tolerance)
    with tempfile.TemporaryDirectory(prefix="tstbi-replay-") as tmp:
        work = keep or Path(tmp)
        played = make_input_bag(run, work / "inputs" / "inputs") if run.inputs else bag
        outputs = run_lockstep(played, run, work)
        if bless:
            with tempfile.TemporaryDirectory(dir=bag.parent, prefix=".bless-") as stage:
                staged = Path(stage) / bag.name  # (the MCAP file is named after its folder)
                write_blessed(bag, played, outputs, run, staged)
                replace_bag(bag, staged)
            counts = {t: i.message_count for t, i in BagReader(bag).topics.items()}
            out(f"[replay] {bag}: blessed with the new outputs ({counts})")
            return EXIT_AGREE, {"bag": str(bag), "blessed": True, "counts": counts}
        recorded = read_outputs(bag)
        if not any(recorded.values()):
            raise ReplayError(f"{bag}: no recorded outputs to compare with (bless it first)")
        diffs = compare_outputs(recorded, read_outputs(outputs), tol)
    agree = all(d.agrees for d in diffs)
    for d in diffs:
        out(f"[replay] {d.line()}")
        for note in d.notes[:5]:
            out(f"[replay]     {note}")
    out(f"[replay] {bag}: {'the replay agrees with the record' if agree else 'DIFFERS'}")
    summary = {"bag": str(bag), "agrees": agree, "topics": [d.as_dict() for d in diffs]}
    return (EXIT_AGREE if agree else EXIT_DIFFER), summary
