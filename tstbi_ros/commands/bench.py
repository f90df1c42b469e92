"""``tstbi bench``: the benchmarks that print their figures (:mod:`tstbi_ros.bench`)."""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser(
        "bench", help="benchmarks that print their figures (default: the reference scenario)"
    )
    p.add_argument(
        "--transport",
        action="store_true",
        help="cross-process GroundMotion latency and recorder throughput",
    )
    p.add_argument(
        "--pipeline",
        action="store_true",
        help="ground_motion -> simulator -> subscriber (and -> safety) latency at 200 Hz",
    )
    p.add_argument(
        "--memory", action="store_true", help="the simulator node's RSS over a long run"
    )
    p.add_argument(
        "--peaks",
        action="store_true",
        help="evaluated peak indices over records x lateral PGA x speed (the README's table)",
    )
    p.add_argument(
        "--decision",
        action="store_true",
        help="the demo and the early-warning pipeline, N runs each: time from the alert to "
        "the look-ahead's target, peaks over the limits, within limits",
    )
    p.add_argument(
        "--faults",
        action="store_true",
        help="fail-safe reaction times: each node's exit after SIGTERM, the train's STOP after "
        "the safety node's SIGKILL, the launcher's stop after the simulator's",
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="a SeedLink feed of 512-byte Steim-2 records on loopback: last sample -> block "
        "latency, and a server killed or silent mid-stream (noticed after, gaps in time)",
    )
    p.add_argument(
        "--runs", type=int, default=5, help="--decision, --faults: runs of each scenario"
    )
    p.add_argument(
        "--background-load",
        type=int,
        default=0,
        metavar="N",
        help="--decision: the runs again with N CPU-bound processes at nice 0 beside each",
    )
    p.add_argument(
        "--lookahead",
        choices=("process", "blocking", "none"),
        default="process",
        help="--pipeline: the safety node's look-ahead mode",
    )
    p.add_argument(
        "--lookahead-workers",
        type=int,
        default=0,
        help="--pipeline: the safety node's lookahead_workers (0: its default, the cores "
        "left; 2 or more: the parallel pool)",
    )
    p.add_argument(
        "--block-samples",
        type=int,
        default=1,
        help="--pipeline: samples per GroundMotion block (default 1)",
    )
    p.add_argument(
        "--stream",
        action="store_true",
        help="real-time pacing of the 3-station ground-motion stream (drift)",
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="length of the run (default 10 s transport, 60 s stream, 20 s live)",
    )
    p.add_argument(
        "--dt",
        type=float,
        default=None,
        help="the reference scenario's time step (s; default: the model's, 1 ms)",
    )
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace, extra: list[str]) -> int:
    if ns.live:
        from tstbi_ros.bench.live import run_live_bench

        return run_live_bench(as_json=ns.json, seconds=ns.seconds or 20.0)
    if ns.faults:
        from tstbi_ros.bench.faults import run_faults_bench

        return run_faults_bench(as_json=ns.json, runs=ns.runs)
    if ns.memory:
        from tstbi_ros.bench.memory import run_memory_bench

        return run_memory_bench(as_json=ns.json, seconds=ns.seconds)
    if ns.decision:
        from tstbi_ros.bench.decision import run_decision_bench

        return run_decision_bench(
            as_json=ns.json, runs=ns.runs, background_load=ns.background_load
        )
    if ns.peaks:
        from tstbi_ros.bench.peaks import run_peaks_bench

        return run_peaks_bench(as_json=ns.json)
    if ns.stream:
        from tstbi_ros.bench.stream import run_stream_bench

        return run_stream_bench(as_json=ns.json, seconds=ns.seconds)
    if ns.pipeline:
        from tstbi_ros.bench.pipeline import run_pipeline_bench

        return run_pipeline_bench(
            as_json=ns.json,
            seconds=ns.seconds,
            block_samples=ns.block_samples,
            lookahead=ns.lookahead,
            lookahead_workers=ns.lookahead_workers,
        )
    if not ns.transport:
        from tstbi_ros.bench.model import run_model_bench

        return run_model_bench(as_json=ns.json, dt_s=ns.dt)
    from tstbi_ros.bench.transport import run_transport_bench

    return run_transport_bench(as_json=ns.json, seconds=ns.seconds)
