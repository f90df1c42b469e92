"""``tstbi bench --live``: a SeedLink feed as a datalogger sends it, into blocks, and a server
that dies mid-stream.

The default crossing's three stations (El Centro 0.3 g, wave passage), in counts (a
sensitivity of ``GAIN`` counts per m/s^2, given by a sensitivity-only inventory), written as
512-byte Steim-2 records as full as the compression allows (~100-130 samples at 100 Hz:
the channels out of step), served in real time by the loopback server of
:mod:`tstbi_ros.bench.seedlink_server`, read by the node's client and cut into blocks by its
assembler (the same code, without ROS). Figures:

- ``latency_ms`` p50 / p99 / max: from a block's last sample time to its release (the
  feed's own delay - a record is sent when its last sample exists - and the wait for the
  slowest channel of the block; the record stamps are the wall clock's);
- ``record_samples``: the samples per record (min, median, max);
- with ``kill_at_s``: the server is killed then (every connection reset, no listener) and
  started again on the same port ``restart_after_s`` later, going on with its timeline:
  ``noticed_after_s`` (kill -> the feed's error), ``gap_blocks_in_time`` (GAP blocks released
  while the server was down), ``first_ok_after_restart_s``, ``late_samples`` dropped; the same
  for a server that falls silent (stopped, its connection open: found by the keepalive).
Run for the README with ``tstbi bench --live --json``; a test runs the same core for its
properties (every block out, the outage in time, the feed back), never its timing.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tstbi_ros import jsonout

GAIN = 4.0e5  # counts per m/s^2


@dataclass
class LiveRun:
    blocks: list = field(default_factory=list)  # (release wall time, Block)
    record_samples: list[int] = field(default_factory=list)
    errors: list[tuple[float, str]] = field(default_factory=list)  # (wall time, last_error)
    start_s: float = 0.0  # wall time of sample 0
    fs: float = 100.0
    killed_at: float = float("nan")
    restarted_at: float = float("nan")
    counts: dict = field(default_factory=dict)
    feed_counts: dict = field(default_factory=dict)


def _streams(seconds: float, fs: float, start):
    """The default scenario's stations, the first ``seconds`` at ``fs``, in counts."""
    import obspy
    from scipy import signal as sps

    from tstbi_ros.groundmotion.scenario import load_scenario

    sc = load_scenario()
    step = round(sc.sample_rate_hz / fs)
    n = round(seconds * sc.sample_rate_hz)
    out = []
    for st in sc.stations:
        m = st.motion
        traces = []
        for cha, data in (("HNN", m.x), ("HNE", -m.y), ("HNZ", m.z)):
            down = sps.decimate(np.asarray(data[:n]), step) if step > 1 else data[:n]
            traces.append(
                obspy.Trace(
                    np.round(np.asarray(down) * GAIN).astype(np.int32),
                    header={
                        "network": "XX",
                        "station": st.station_id,
                        "location": "00",
                        "channel": cha,
                        "sampling_rate": fs,
                        "starttime": obspy.UTCDateTime(start),
                    },
                )
            )
        out.append((st, obspy.Stream(traces)))
    return out


def _inventory(stations, fs: float, start):
    import obspy
    from obspy.core.inventory import Channel, Inventory, Network, Response, Station
    from obspy.core.inventory.response import InstrumentSensitivity

    stas = []
    for st in stations:
        chans = [
            Channel(
                cha,
                "00",
                0.0,
                0.0,
                0.0,
                0.0,
                azimuth=az,
                dip=dip,
                sample_rate=fs,
                start_date=obspy.UTCDateTime(start) - 86400,
                response=Response(
                    instrument_sensitivity=InstrumentSensitivity(GAIN, 1.0, "M/S**2", "COUNTS")
                ),
            )
            for cha, az, dip in (("HNN", 0.0, 0.0), ("HNE", 90.0, 0.0), ("HNZ", 0.0, -90.0))
        ]
        stas.append(Station(st.station_id, 0.0, 0.0, 0.0, channels=chans))
    return Inventory([Network("XX", stas)], source="tstbi bench --live")


def run_live_feed(
    seconds: float = 20.0,
    fs: float = 100.0,
    kill_at_s: float | None = None,
    restart_after_s: float = 3.0,
    max_latency_s: float = 10.0,
    guard_s: float = 600.0,
    silence: bool = False,
) -> LiveRun:
    """The feed of the module doc for ``seconds`` of samples (see there); ``silence``: at
    ``kill_at_s`` the server stops sending and answering instead (its connections open, as a
    stopped process) and goes on ``restart_after_s`` later."""
    from tstbi_ros.bench.seedlink_server import SeedLinkServer, datalogger_records
    from tstbi_ros.groundmotion.live import LiveAssembler, build_live_source
    from tstbi_ros.groundmotion.seedlink import SeedLinkFeed

    lead = 1.0  # the records are made before the clock starts
    start = time.time() + lead + 1.0
    epoch = time.monotonic() + (start - time.time())
    streams = _streams(seconds, fs, start)
    records = sorted(
        (r for _, s in streams for r in datalogger_records(s)),
        key=lambda r: (r.due_s, r.station, r.channel),
    )
    run = LiveRun(start_s=start, fs=fs)
    run.record_samples = [r.samples for r in records]
    inv = _inventory([st for st, _ in streams], fs, start)
    server = SeedLinkServer(records, epoch=epoch)
    server.__enter__()
    port = server.port
    doc = {
        "stream": {"sample_rate_hz": fs, "block_samples": 10, "line_azimuth_deg": 0.0},
        "source": {
            "kind": "seedlink",
            "server": server.address,
            "units": "counts",
            "inventory": "in-memory.xml",
            "max_latency_s": max_latency_s,
        },
        "station": [
            {
                "id": st.station_id,
                "chainage_m": st.chainage_m,
                "stream": f"XX.{st.station_id}.00.HN?",
            }
            for st, _ in streams
        ],
    }
    src = build_live_source(doc, "bench-live.toml", Path("."))
    asm = LiveAssembler(src, inv)
    feed = SeedLinkFeed(src.server, src.stations)
    state = {"server": server}

    def chaos() -> None:
        if kill_at_s is None:
            return
        time.sleep(max(0.0, start + kill_at_s - time.time()))
        run.killed_at = time.time()
        if silence:
            state["server"].pause()
            time.sleep(restart_after_s)
            state["server"].resume()
        else:
            state["server"].kill()
            time.sleep(restart_after_s)
            again = SeedLinkServer(records, epoch=epoch, port=port)
            again.__enter__()
            state["server"] = again
        run.restarted_at = time.time()

    killer = threading.Thread(target=chaos, daemon=True)
    killer.start()
    said = ""
    end_guard = time.monotonic() + guard_s
    n_blocks = len(src.stations) * round(seconds * fs / 10)
    try:
        for item in feed.packets():
            now = time.time()
            if feed.last_error != said:
                said = feed.last_error
                run.errors.append((now, said))
            if item is None:
                out = asm.tick(now, feed_down=not feed.connected)
            else:
                out = asm.push(item, arrival_s=now)
            run.blocks.extend((now, b) for b in out)
            if len(run.blocks) >= n_blocks or time.monotonic() > end_guard:
                break
            if now > start + seconds + max_latency_s + 5.0:
                break
        run.blocks.extend((time.time(), b) for b in asm.flush())
    finally:
        feed.stop(1.0)
        feed.close()
        killer.join(restart_after_s + kill_at_s + 5.0 if kill_at_s else 1.0)
        state["server"].__exit__(None, None, None)
    run.counts = dict(asm.counts)
    run.feed_counts = dict(feed.counts)
    return run


def live_figures(run: LiveRun) -> dict:
    """The figures of the module doc from one run."""
    from tstbi_ros.codes import Quality

    lat = np.array(
        [
            t - (run.start_s + (b.first_sample_index + b.x.size) / run.fs)
            for t, b in run.blocks
            if b.x.size and b.quality == Quality.OK
        ]
    )
    samples = np.asarray(run.record_samples)
    out: dict = {
        "blocks": len(run.blocks),
        "latency_ms": {
            "p50": float(np.percentile(lat, 50) * 1e3) if lat.size else None,
            "p99": float(np.percentile(lat, 99) * 1e3) if lat.size else None,
            "max": float(lat.max() * 1e3) if lat.size else None,
        },
        "record_samples": {
            "min": int(samples.min()),
            "median": float(np.median(samples)),
            "max": int(samples.max()),
        },
        "late_samples": run.counts.get("late_samples", 0),
        "connections": run.feed_counts.get("connections", 0),
    }
    if np.isfinite(run.killed_at):
        noticed = [t for t, e in run.errors if e and t >= run.killed_at]
        gaps_in_time = [
            b
            for t, b in run.blocks
            if b.quality == Quality.GAP and run.killed_at <= t < run.restarted_at
        ]
        ok_after = [t for t, b in run.blocks if b.quality == Quality.OK and t >= run.restarted_at]
        out.update(
            noticed_after_s=(noticed[0] - run.killed_at) if noticed else None,
            error=next((e for t, e in run.errors if e and t >= run.killed_at), ""),
            gap_blocks_in_time=len(gaps_in_time),
            first_ok_after_restart_s=(ok_after[0] - run.restarted_at) if ok_after else None,
        )
    return out


def run_live_bench(as_json: bool = False, seconds: float = 20.0) -> int:
    steady = live_figures(run_live_feed(seconds))
    outage = live_figures(run_live_feed(seconds, kill_at_s=seconds / 2, restart_after_s=3.0))
    silent = live_figures(
        run_live_feed(seconds, kill_at_s=seconds / 2, restart_after_s=3.0, silence=True)
    )
    result = {"steady": steady, "server_killed": outage, "server_silent": silent}
    if as_json:
        print(jsonout.dumps(result))
        return 0
    s = steady
    print(
        f"live feed, {seconds:g} s of 3 stations x 3 channels at 100 Hz, 512-byte Steim-2 "
        f"records of {s['record_samples']['min']}-{s['record_samples']['max']} samples "
        f"(median {s['record_samples']['median']:g})"
    )
    lat = s["latency_ms"]
    print(
        f"  last sample -> block: p50 {lat['p50']:.0f} ms, p99 {lat['p99']:.0f} ms, "
        f"max {lat['max']:.0f} ms ({s['blocks']} blocks, late samples {s['late_samples']})"
    )
    o = outage
    print(
        f"  server killed at {seconds / 2:g} s, restarted 3 s later: noticed after "
        f"{o['noticed_after_s']:.2f} s ({o['error']}); {o['gap_blocks_in_time']} GAP blocks "
        f"out while it was down; first OK block {o['first_ok_after_restart_s']:.2f} s after "
        f"the restart; {o['connections']} connections"
    )
    o = silent
    print(
        f"  server silent at {seconds / 2:g} s for 3 s: noticed after "
        f"{o['noticed_after_s']:.2f} s ({o['error']}); {o['gap_blocks_in_time']} GAP blocks "
        f"out meanwhile; first OK block {o['first_ok_after_restart_s']:.2f} s after it spoke "
        f"again; {o['connections']} connections"
    )
    return 0
