"""``tstbi pipeline``: one crossing of the default bridge by the whole system, as separate
processes - ground motion, simulator, safety, train and recorder - with every topic recorded
(rosbag2 MCAP) and the advisory timeline printed.

The earthquake starts as the train enters the bridge (Zeng et al. 2015): the stream's first sample
is model time 0 with the leading axle 5 m before the first abutment. The run covers the
crossing at the initial speed (until the last axle would leave the bridge at that speed):
closed and open loop end at the same model time, so their peaks compare.
"""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

from tstbi_ros import jsonout
from tstbi_ros.codes import AdvisoryLevel
from tstbi_ros.exitcodes import EXIT_USAGE
from tstbi_ros.groundmotion.scenario_file import write_scenario
from tstbi_ros.model.crossing import START_M, crossing_setup
from tstbi_ros.ros.env import ensure_localhost_discovery
from tstbi_ros.ros.launch_config import LaunchConfig, NodeSpec
from tstbi_ros.ros.launcher import Launcher

EXIT_DATA = 3  # as the CLI's: bad input data
LEVELS = tuple(level.name for level in AdvisoryLevel)


def recorded_writers(bag: Path) -> dict[str, list[str]]:
    """Topic -> every writer the recorder saw on it (node and endpoint GID)."""
    from tstbi_ros.bag.metadata import read_metadata

    prefix = "tstbi.writers."
    return {
        k.removeprefix(prefix): v.split(", ")
        for k, v in sorted(read_metadata(bag).custom_data.items())
        if k.startswith(prefix)
    }


def pipeline_config(
    out: Path,
    scenario: Path,
    speed_kmh: float,
    open_loop: bool,
    seconds: float,
    safety_params: dict | None = None,
    start_m: float = START_M,
    approach_length_m: float | None = None,
    keys_dir: Path | None = None,
) -> LaunchConfig:
    """The nodes of one run; with ``keys_dir`` every node signs what it publishes and
    verifies what it takes (the recorder records the tags as they are)."""
    auth = {"keys_dir": str(keys_dir)} if keys_dir else {}
    common = {"scenario": str(scenario), **auth}
    model = {"start_m": start_m, "approach_length_m": approach_length_m or 0.0}
    return LaunchConfig(
        source=Path("<pipeline>"),
        nodes=(
            NodeSpec(
                "recorder", "recorder", parameters={"output": str(out / "bag"), "overwrite": True}
            ),
            NodeSpec(
                "safety",
                "safety",
                parameters={**common, **model, **(safety_params or {})},
            ),
            NodeSpec(
                "train",
                "train",
                parameters={
                    "start_m": start_m,
                    "speed_kmh": speed_kmh,
                    "open_loop": open_loop,
                    **auth,
                },
            ),
            NodeSpec(
                "simulator",
                "simulator",
                required=True,
                parameters={
                    **common,
                    **model,
                    "speed_kmh": speed_kmh,
                    "exit_at_end": True,
                    "publish_rate_hz": 200.0,
                },
            ),
            NodeSpec(
                "ground_motion",
                "ground_motion",
                parameters={
                    **common,
                    "duration_s": seconds,
                    "wait_for_subscribers_s": 60.0,
                    "min_subscribers": 3,
                    "report": str(out / "ground_motion_report.json"),
                },
            ),
        ),
        domain_id=None,
    )


def make_run_keys(folder: Path, stations: list[str]) -> Path:
    """A fresh key folder for one run: a key per station, the train's safety node (T1) and
    the operator ``dispatch`` (an earlier run's keys are removed first)."""
    from tstbi_ros.security.keys import create_keys

    if folder.exists():
        shutil.rmtree(folder)
    create_keys(folder, stations=stations, trains=["T1"], operators=["dispatch"])
    return folder


def attach_run(bag: Path, config: LaunchConfig, scenario: Path, made_by: str) -> None:
    """Write the run into the bag (``custom_data`` ``tstbi.run``: the station layout and the
    simulator, safety and train parameters), so that ``tstbi replay BAG --bless`` can turn
    the recorded earthquake into a regression bag."""
    from tstbi_ros.bag.metadata import read_metadata
    from tstbi_ros.groundmotion.scenario import layout_toml, load_layout
    from tstbi_ros.replay.run_spec import NODES, RUN_KEY, RunSpec

    params = {}
    for spec in config.nodes:
        if spec.kind in NODES:
            # (the run's keys are its own: a replay runs unauthenticated, on the sample clock)
            params[spec.kind] = {
                k: v
                for k, v in spec.parameters.items()
                if k not in ("scenario", "exit_at_end", "keys_dir")
            }
    run = RunSpec(layout_toml(load_layout(scenario)), params, made_by=made_by)
    meta = read_metadata(bag)
    meta.custom_data[RUN_KEY] = run.to_json()
    meta.write(bag)


def advisory_timeline(bag: Path) -> list[dict]:
    """The advisories recorded in ``bag``, with the model time each was decided at."""
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/speed_advisory"]
        for conn, _, raw in reader.messages(connections=conns) if conns else ():
            m = reader.deserialize(raw, conn.msgtype)
            out.append(
                {
                    "model_time_s": float(m.model_time_s),
                    "sequence": int(m.sequence),
                    "level": LEVELS[m.level],
                    "target_speed_kmh": float(m.target_speed_mps) * 3.6,
                    "latched": bool(m.latched),
                    "reason": m.reason,
                }
            )
    return out


def peak_indices(bag: Path) -> dict:
    """Peak of each index over the run (the last SafetyIndices' peak values and limits),
    and the train's speed at the end."""
    from rosbags.highlevel import AnyReader

    last = None
    speed = math.nan
    with AnyReader([bag]) as reader:
        # (rosbags reads every topic when given no connection: each topic only if recorded)
        indices = [c for c in reader.connections if c.topic == "/safety_indices"]
        for conn, _, raw in reader.messages(connections=indices) if indices else ():
            last = reader.deserialize(raw, conn.msgtype)
        responses = [c for c in reader.connections if c.topic == "/train_response"]
        for conn, _, raw in reader.messages(connections=responses) if responses else ():
            speed = float(reader.deserialize(raw, conn.msgtype).speed_mps)
        states = [c for c in reader.connections if c.topic == "/train_state"]
        state = None
        for conn, _, raw in reader.messages(connections=states) if states else ():
            state = reader.deserialize(raw, conn.msgtype)
    peaks = {}
    if last is not None:
        for ix in last.indices:
            peaks[ix.name] = {"peak": ix.peak_value, "limit": ix.peak_limit, "unit": ix.unit}
    return {
        "peaks": peaks,
        "final_speed_kmh": speed * 3.6,
        "model_time_s": getattr(last, "model_time_s", math.nan),
        # what the train did last (after a dead safety node: its own emergency braking)
        "train_state_last": None
        if state is None
        else {
            "speed_kmh": float(state.speed_mps) * 3.6,
            "accel_mps2": float(state.accel_mps2),
            "chainage_m": float(state.chainage_m),
        },
    }


def run_pipeline(
    out: Path,
    record: str | None = None,
    pga_g: float | None = None,
    speed_kmh: float = 300.0,
    open_loop: bool = False,
    safety_params: dict | None = None,
    scenario_name: str = "ground_motion",
    duration_s: float | None = None,
) -> int:
    """``tstbi pipeline``: the nodes on one crossing of ``scenario_name`` (a packaged
    scenario, its record replaced by ``record`` and scaled to ``pga_g`` where given), for
    ``duration_s`` of model time (default: until the train has crossed)."""
    ensure_localhost_discovery()
    if (out / "bag").exists():
        shutil.rmtree(out / "bag")
    out.mkdir(parents=True, exist_ok=True)
    from tstbi_ros.datafiles import DataFileError, load_packaged

    if record is None and pga_g is None:  # the packaged scenario's own scale
        try:
            pga_g = load_packaged(f"scenarios/{scenario_name}.toml")["source"].get("scale_pga_g")
        except (DataFileError, FileNotFoundError, KeyError) as exc:
            print(f"error: no packaged scenario {scenario_name!r}: {exc}", file=sys.stderr)
            return EXIT_USAGE
    from tstbi_ros.groundmotion.errors import GroundMotionError
    from tstbi_ros.groundmotion.scenario import format_input_peaks, load_scenario
    from tstbi_ros.model.basis import default_modal

    scenario = write_scenario(out, record, pga_g, base=scenario_name)
    try:  # the record is read here, before any node starts: a bad file is said at once
        loaded = load_scenario(scenario)
        crossing = crossing_setup(loaded, speed_kmh)
    except (DataFileError, GroundMotionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_DATA
    seconds = crossing.seconds
    if crossing.approach_length_m and not open_loop:
        # a train that brakes on a long approach crosses later: run until its last axle
        # would leave the bridge at 70 % of the speed
        seconds = (seconds - 0.2) / 0.7 + 0.2
    if duration_s is not None:
        seconds = duration_s
    what = record or "El Centro 1940 (embedded)"
    print(
        f"[pipeline] {scenario_name}: {what}{f' at {pga_g:g} g' if pga_g else ''}, "
        f"{speed_kmh:g} km/h from {crossing.start_m:.0f} m, "
        f"{'open' if open_loop else 'closed'} loop, {seconds:.1f} s -> {out}"
    )
    input_peaks = loaded.input_peaks()
    print(f"[pipeline] {format_input_peaks(input_peaks)}")
    keys = make_run_keys(out / "keys", [s.station_id for s in loaded.stations])
    print(
        f"[pipeline] authenticated: a fresh key folder {keys} (every node signs what it "
        f"publishes and verifies what it takes; dispatch acknowledges with "
        f"{keys / 'operator-dispatch.key'})"
    )
    if crossing.approach_length_m:  # every node needs this basis: built once, before them
        print(f"[pipeline] modal basis with {crossing.approach_length_m:.0f} m of approach")
        default_modal(None, None, crossing.approach_length_m)
    config = pipeline_config(
        out,
        scenario,
        speed_kmh,
        open_loop,
        seconds,
        safety_params,
        crossing.start_m,
        crossing.approach_length_m,
        keys,
    )
    launcher = Launcher(config)
    code = launcher.run()
    failure = launcher.failure
    bag = out / "bag"
    if not bag.exists():
        print("[pipeline] no bag was written")
        return code or 1
    try:
        if (bag / "metadata.yaml").is_file():
            attach_run(bag, config, scenario, f"tstbi pipeline ({scenario_name}: {what})")
        timeline = advisory_timeline(bag)
        summary = peak_indices(bag)
        summary["writers"] = recorded_writers(bag)
    except Exception as exc:  # a bag a dead recorder left (on a full disk: no metadata)
        print(
            f"[pipeline] the bag {bag} cannot be read here ({type(exc).__name__}: {exc}); "
            f"what it holds: tstbi bag reindex {bag} (where there is space)"
        )
        timeline = []
        summary = {"peaks": {}, "final_speed_kmh": math.nan, "model_time_s": math.nan}
        code = code or 1
    summary.update(
        {
            "record": what,
            "pga_g": pga_g,
            "input_peak_mps2": input_peaks,
            "speed_kmh": speed_kmh,
            "open_loop": open_loop,
            "scenario": scenario_name,
            "start_m": crossing.start_m,
            "advisories": timeline,
            "run_ok": code == 0,
            "failure": failure,
        }
    )
    text = jsonout.dumps(summary)
    try:
        (out / "summary.json").write_text(text)
    except OSError as exc:  # e.g. the disk the recorder filled
        print(f"[pipeline] summary.json not written ({exc.strerror}); the summary:\n{text}")
    print("[pipeline] advisory timeline (model time of the decision):")
    for a in timeline:
        tgt = "" if math.isnan(a["target_speed_kmh"]) else f" -> {a['target_speed_kmh']:.0f} km/h"
        print(
            f"[pipeline]   t {a['model_time_s']:6.2f} s  #{a['sequence']:<3} {a['level']}{tgt}"
            f"{' (latched)' if a['latched'] else ''}: {a['reason']}"
        )
    print(f"[pipeline] peaks over the run (model time {summary['model_time_s']:.2f} s):")
    for name, p in summary["peaks"].items():
        print(
            f"[pipeline]   {name:<24} {p['peak']:.4g} {p['unit']} (limit {p['limit']:.4g}, "
            f"{100 * p['peak'] / p['limit']:.0f} %)"
        )
    print(f"[pipeline] speed at the end: {summary['final_speed_kmh']:.1f} km/h")
    for topic, who in summary.get("writers", {}).items():
        if topic in ("/ground_motion", "/earthquake_alert") and len(who) > 1:
            print(f"[pipeline] WARNING: {topic} had {len(who)} writers: {', '.join(who)}")
    try:
        from tstbi_ros.report import write_report

        page = write_report(bag, out / "report")
        print(f"[pipeline] report: {page}")
    except Exception as exc:  # a report that cannot be drawn never hides the run's outcome
        print(f"[pipeline] no report: {type(exc).__name__}: {exc}")
    if failure:
        last = timeline[-1] if timeline else None
        why = f": {failure['why']}" if failure.get("why") else ""
        print(
            f"[pipeline] RUN FAILED: {failure['node']}{why} (node {failure['node']}, "
            f"{failure['kind']}, {failure['how']} {failure['at_s']:.2f} s after the start); "
            "the last advisory "
            + (f"recorded: {last['level']} - {last['reason']}" if last else "none recorded")
        )
    elif code:
        print(f"[pipeline] RUN FAILED (exit {code})")
    return code
