"""``tstbi bench --pipeline``: ground_motion -> simulator -> safety -> a subscriber, as
separate processes, in real time at 200 Hz: the time from publishing a block to publishing
the responses it makes possible, and to the safety node's decision on them (p50 / p99 / max).

Decision latency: every response is evaluated and decided on in one callback that publishes
its SafetyIndices and then, if the level changes, the SpeedAdvisory; the SafetyIndices stamp
minus the block stamp is the latency of every decision (thousands of samples), and the
advisories' own latencies (a few per run) are listed beside it.

The ground-motion node streams the default scenario (El Centro 0.3 g at three stations) with
``block_samples`` samples per block; the simulator runs the default 8-car train. A response at
model time t needs every station's sample at t: its latency is the response's publication
stamp minus the latest publication stamp among the blocks holding that sample.
"""

from __future__ import annotations

import json
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from tstbi_ros import jsonout
from tstbi_ros.bench.common import TSTBI, ros_environment, scenario_variant


def run_pipeline_bench(
    as_json: bool = False,
    seconds: float | None = None,
    block_samples: int = 1,
    lookahead: str = "process",
    lookahead_workers: int = 0,
) -> int:
    """Two runs: ground_motion -> simulator -> subscriber (the simulator's latency), then
    the same with the safety node (its decisions, and its look-ahead competing for the CPU;
    ``lookahead_workers`` > 1: the parallel pool of that many processes)."""
    seconds = seconds or 20.0
    bare = _measure(seconds, block_samples, with_safety=False)
    full = _measure(
        seconds, block_samples, with_safety=True, lookahead=lookahead, workers=lookahead_workers
    )
    if as_json:
        print(jsonout.dumps({"simulator": bare, "with_safety": full}))
        return 0
    print(
        f"pipeline ground_motion -> simulator (8 cars) -> subscriber, 200 Hz, blocks of "
        f"{block_samples} sample(s), {seconds:g} s real time: {bare['measured']} responses"
    )
    ok = bare["measured"] > 0 and full["decisions"] > 0
    if bare["measured"]:
        print(
            f"block published -> response published: p50 {bare['latency_p50_ms']:.2f} ms, "
            f"p99 {bare['latency_p99_ms']:.2f} ms, max {bare['latency_max_ms']:.2f} ms"
        )
    pool = f", {lookahead_workers} workers" if lookahead_workers else ""
    print(f"with the safety node (look-ahead {lookahead}{pool}):")
    if full["measured"]:
        print(
            f"  block published -> response published: p50 {full['latency_p50_ms']:.2f} ms, "
            f"p99 {full['latency_p99_ms']:.2f} ms, max {full['latency_max_ms']:.2f} ms"
        )
    if full["decisions"]:
        print(
            f"  block published -> safety decision published ({full['decisions']} decisions): "
            f"p50 {full['decision_latency_p50_ms']:.2f} ms, p99 "
            f"{full['decision_latency_p99_ms']:.2f} ms, "
            f"max {full['decision_latency_max_ms']:.2f} ms"
        )
    if full.get("response_to_decision_p50_ms") is not None:
        print(
            f"  of which the safety node's own (response published -> decision published): "
            f"p50 {full['response_to_decision_p50_ms']:.2f} ms, p99 "
            f"{full['response_to_decision_p99_ms']:.2f} ms, max "
            f"{full['response_to_decision_max_ms']:.2f} ms"
        )
    for a in full["advisories"]:
        print(
            f"  advisory level {a['level']} at model t {a['model_time_s']:.2f} s: "
            f"{a['latency_ms']:.2f} ms after its block"
        )
    return 0 if ok else 1


def _measure(
    seconds: float,
    block_samples: int,
    with_safety: bool,
    lookahead: str = "process",
    workers: int = 0,
) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from tstbi_msgs.msg import GroundMotion, SafetyIndices, SpeedAdvisory, TrainResponse

    with tempfile.TemporaryDirectory(prefix="tstbi-pipeline-") as tmp_name:
        tmp = Path(tmp_name)
        ros_environment(87, tmp)
        scenario = scenario_variant(tmp, "pipeline.toml", block_samples=str(block_samples))
        rclpy.init()
        node = rclpy.create_node("pipeline_bench")
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE
        )
        published: dict[tuple[str, int], int] = {}
        responses: list[tuple[float, int]] = []

        def on_block(m: GroundMotion) -> None:
            published[(m.station_id, m.first_sample_index)] = (
                m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            )

        def on_response(m: TrainResponse) -> None:
            responses.append(
                (m.model_time_s, m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            )

        decisions: list[tuple[float, int]] = []
        advisories: list[tuple[float, int, int]] = []

        def on_indices(m: SafetyIndices) -> None:
            decisions.append(
                (m.model_time_s, m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            )

        def on_advisory(m: SpeedAdvisory) -> None:
            advisories.append(
                (
                    m.model_time_s,
                    m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                    int(m.level),
                )
            )

        node.create_subscription(GroundMotion, "/ground_motion", on_block, qos)
        node.create_subscription(TrainResponse, "/train_response", on_response, qos)
        node.create_subscription(SafetyIndices, "/safety_indices", on_indices, qos)
        from tstbi_ros.ros.safety import LATCHED

        node.create_subscription(SpeedAdvisory, "/speed_advisory", on_advisory, LATCHED)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        sim = subprocess.Popen(
            [
                *TSTBI,
                "node",
                "simulator",
                "--ros-args",
                "-p",
                f"scenario:={json.dumps(str(scenario))}",
            ],
            stdout=open(tmp / "sim.log", "w"),  # noqa: SIM115 (the child writes it)
            stderr=subprocess.STDOUT,
        )
        procs = [sim]
        log = tmp / "safety.log"
        log.write_text("" if with_safety else "until the pipeline is healthy")
        if with_safety:
            args = [
                "--ros-args",
                "-p",
                f"scenario:={json.dumps(str(scenario))}",
                "-p",
                f"lookahead_mode:={lookahead}",
                "-p",
                f"lookahead_workers:={workers}",
            ]
            procs.append(
                subprocess.Popen(
                    [*TSTBI, "node", "safety", *args],
                    stdout=open(log, "w"),  # noqa: SIM115 (the child writes it)
                    stderr=subprocess.STDOUT,
                )
            )
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (
            "responses every" in (tmp / "sim.log").read_text()
            and "until the pipeline is healthy" in (tmp / "safety.log").read_text()
        ):
            executor.spin_once(timeout_sec=0.1)
        gm = subprocess.Popen(
            [
                *TSTBI,
                "node",
                "ground_motion",
                "--ros-args",
                "-p",
                f"scenario:={json.dumps(str(scenario))}",
                "-p",
                f"duration_s:={seconds}",
                "-p",
                "alerts:=false",
                "-p",
                "wait_for_subscribers_s:=10.0",
                "-p",
                f"min_subscribers:={3 if with_safety else 2}",
            ],
            stdout=open(tmp / "gm.log", "w"),  # noqa: SIM115 (the child writes it)
            stderr=subprocess.STDOUT,
        )
        while gm.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            proc.wait(30)
        node.destroy_node()
        rclpy.try_shutdown()
    stations = sorted({sid for sid, _ in published})
    fs = 200.0

    def latencies(events, times=None) -> np.ndarray:
        out = []
        for t, stamp, *_ in events:
            if not np.isfinite(t):
                continue
            s = round(t * fs)
            first = s - s % block_samples
            sent = [published.get((sid, first)) for sid in stations]
            if all(x is not None for x in sent):
                out.append((stamp - max(sent)) * 1e-6)
                if times is not None:
                    times.append(t)
        return np.asarray(out)

    def stats(lat: np.ndarray, key: str) -> dict:
        return {
            f"{key}_p50_ms": float(np.percentile(lat, 50)) if lat.size else None,
            f"{key}_p99_ms": float(np.percentile(lat, 99)) if lat.size else None,
            f"{key}_max_ms": float(lat.max()) if lat.size else None,
        }

    def own_share(events) -> np.ndarray:
        """From the simulator's response to the decision on it (the safety node's own
        time, whatever the simulator's lateness)."""
        sent = {round(t * fs): stamp for t, stamp, *_ in responses if np.isfinite(t)}
        out = [
            (stamp - sent[round(t * fs)]) * 1e-6
            for t, stamp, *_ in events
            if np.isfinite(t) and round(t * fs) in sent
        ]
        return np.asarray(out)

    lat = latencies(responses)
    dec_t: list[float] = []
    dec = latencies(decisions, dec_t)
    late = [round(t, 3) for t, x in zip(dec_t, dec, strict=True) if x > 20.0]
    own = own_share(decisions)
    adv = latencies(advisories)
    result = {
        "block_samples": block_samples,
        "responses": len(responses),
        "measured": int(lat.size),
        "seconds": seconds,
        **stats(lat, "latency"),
        "decisions": int(dec.size),
        **stats(dec, "decision_latency"),
        "decisions_over_20ms": len(late),
        "decisions_over_20ms_model_times_s": late[:40],  # where they were: start-up, alerts
        **stats(own, "response_to_decision"),
        "advisories": [
            {"model_time_s": t, "level": lv, "latency_ms": float(x)}
            for (t, _, lv), x in zip(
                [a for a in advisories if np.isfinite(a[0])], adv, strict=False
            )
        ],
    }
    return result
