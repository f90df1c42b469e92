"""``ground_motion`` node: streams a scenario's stations as GroundMotion blocks and raises
EarthquakeAlert when a station's detector fires.

Replay: each block is published when its last sample is due (drift-free schedule from the
start; the lateness of every block is measured and reported). ``realtime:=false``: as fast as
the subscribers acknowledge (reliable, deep queues), for replays and batch studies.

Live (a scenario with ``[source] kind = "seedlink"``): the stations' channels are read from
a SeedLink server and cut into the same blocks as they arrive
(:mod:`tstbi_ros.groundmotion.live`); the same detectors raise the alerts. The feed latency
(wall time from a block's last sample to its publication) is measured and reported.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tstbi_msgs.msg import EarthquakeAlert, GroundMotion

from tstbi_ros import jsonout
from tstbi_ros.codes import AlertTrigger
from tstbi_ros.datafiles import load_toml
from tstbi_ros.groundmotion.alerts import StationDetector, default_alert_config
from tstbi_ros.groundmotion.live import LiveAssembler, build_live_source, is_live
from tstbi_ros.groundmotion.scenario import load_scenario
from tstbi_ros.groundmotion.stream import blocks, due_time_s
from tstbi_ros.ros.auth import MessageAuth
from tstbi_ros.ros.convert import alert_message, fill_block_message
from tstbi_ros.ros.diagnostics import ERROR, OK, WARN, NodeDiagnostics, Status
from tstbi_ros.ros.params import Param, at_least, declare_parameters, non_negative, positive
from tstbi_ros.ros.worker import StreamWorker, wait_for_subscribers

PARAMS = [
    Param("scenario", "", "ground-motion scenario TOML; empty: the embedded default"),
    Param("topic", "/ground_motion", "GroundMotion topic"),
    Param("alert_topic", "/earthquake_alert", "EarthquakeAlert topic"),
    Param("realtime", True, "pace blocks in real time; false: as fast as acknowledged"),
    Param("rate", 1.0, "real-time speed factor", positive),
    Param("duration_s", 0.0, "stream at most this much of the scenario (s); 0: all", non_negative),
    Param(
        "clip_level_mps2",
        0.0,
        "flag blocks reaching this |acceleration| as clipped; 0: off",
        non_negative,
    ),
    Param("alerts", True, "run the on-site detectors and publish EarthquakeAlert"),
    Param(
        "wait_for_subscribers_s", 5.0, "wait up to this long for a subscriber (s)", non_negative
    ),
    Param(
        "min_subscribers",
        1,
        "subscribers to wait for before streaming (the pipeline: recorder, simulator, safety)",
        non_negative,
    ),
    Param("report", "", "write a JSON pacing report here at the end"),
    Param(
        "keys_dir",
        "",
        "key folder: sign each station's blocks and alerts with its station key; empty: "
        "unauthenticated (said)",
    ),
    Param(
        "ack_batch",
        20,
        "fast mode: blocks between acknowledgement waits",
        at_least(1),
    ),
]

STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
)
ALERT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class GroundMotionNode(StreamWorker, Node):
    """Publishes the scenario once; ``finished`` is set at the end of the stream."""

    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)

    def __init__(self, node_name: str = "ground_motion", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.params = declare_parameters(self, PARAMS)
        path = self.params["scenario"] or None
        doc = load_toml(path) if path else None
        self.live = None
        self.scenario = None
        if doc is not None and is_live(doc):
            self.live = build_live_source(doc, str(path), Path(path).parent)
            self.inventory = None
            if self.live.inventory is not None:
                import obspy

                self.inventory = obspy.read_inventory(str(self.live.inventory))
            sites = [(s.station_id, s.chainage_m) for s in self.live.stations]
            self.fs, self.block_samples = self.live.sample_rate_hz, self.live.block_samples
            self.get_logger().info(
                f"live input from SeedLink {self.live.server}: "
                + ", ".join(
                    f"{s.station_id} = {s.network}.{s.station}.{s.location}.{s.channels}"
                    for s in self.live.stations
                )
            )
        else:
            self.scenario = load_scenario(path)
            for note in self.scenario.notes:
                self.get_logger().info(note)
            sites = [(s.station_id, s.chainage_m) for s in self.scenario.stations]
            self.fs, self.block_samples = (
                self.scenario.sample_rate_hz,
                self.scenario.block_samples,
            )
        self.station_ids = [sid for sid, _ in sites]
        self.auth = MessageAuth(self.params["keys_dir"])
        missing = [s for s in self.station_ids if not self.auth.can_sign(f"station:{s}")]
        if self.auth.enabled and missing:
            raise ValueError(
                f"{self.params['keys_dir']}: no key for station {', '.join(missing)} "
                "(tstbi keys create --stations ...)"
            )
        log = self.get_logger()
        (log.info if self.auth.enabled else log.warning)(self.auth.describe())
        self.feed = None
        self.feed_latency_s: list[float] = []
        self.feed_problems = 0
        self.pub = self.create_publisher(GroundMotion, self.params["topic"], STREAM_QOS)
        self.alert_pub = self.create_publisher(
            EarthquakeAlert, self.params["alert_topic"], ALERT_QOS
        )
        dt = 1.0 / self.fs
        config = default_alert_config()
        self.detectors = [StationDetector(dt, config) for _ in sites]
        self.lateness_s: list[float] = []
        self.published = 0
        self.alerts_sent = 0
        self.diagnostics = NodeDiagnostics(self, "seismograph stream", self._diagnostic_status)
        self.start_stream("ground_motion")

    LATE_WARN_S = 0.010  # a block later than this on its real-time schedule is a warning

    def _diagnostic_status(self) -> Status:
        """Health for /diagnostics: blocks late on the real-time schedule, dead channels."""
        recent = list(self.lateness_s[-200:])
        dead = [sid for sid, det in zip(self.station_ids, self.detectors, strict=True) if det.dead]
        values: dict[str, object] = {
            "blocks": self.published,
            "alerts": self.alerts_sent,
            "lateness_ms_last": recent[-1] * 1e3 if recent else float("nan"),
            "dead_vertical_channels": ", ".join(dead) or "none",
        }
        if self.live is not None:
            if self.feed is not None and self.feed.last_error:
                return ERROR, self.feed.last_error, values
            latency = list(self.feed_latency_s[-200:])
            values["feed_latency_ms_last"] = latency[-1] * 1e3 if latency else float("nan")
            values["feed_problems"] = self.feed_problems
            worst_feed = max(latency, default=0.0)
            if worst_feed > self.live.max_latency_s:
                return (
                    WARN,
                    f"SeedLink feed up to {worst_feed:.2f} s behind the samples' time",
                    values,
                )
            if not latency:
                return WARN, f"waiting for SeedLink data from {self.live.server}", values
        worst = max(recent, default=0.0)
        if worst > self.LATE_WARN_S:
            return (
                WARN,
                f"blocks up to {worst * 1e3:.1f} ms late on the real-time schedule",
                values,
            )
        if dead:
            return WARN, f"vertical channel dead at {', '.join(dead)}: no P-wave trigger", values
        return OK, f"streaming {len(self.station_ids)} stations", values

    def _publish_alerts(self, block, epoch: float) -> None:
        det = self.detectors[block.station_index]
        was_dead = det.dead
        alerts = det.update(block.x, block.y, block.z)
        if det.dead != was_dead:
            floor = det.config.noise_floor_mps2
            if det.dead:
                self.get_logger().warning(
                    f"station {block.station_id}: vertical channel dead (range below "
                    f"{floor:g} m/s^2 for {det.config.dead_channel_s:g} s): no P-wave trigger"
                )
            else:
                self.get_logger().info(f"station {block.station_id}: vertical channel alive")
        for alert in alerts:
            msg = alert_message(block, alert, epoch, self.fs)
            msg.header.stamp = self.get_clock().now().to_msg()
            self.auth.sign(msg, f"station:{block.station_id}")
            self.alert_pub.publish(msg)
            self.alerts_sent += 1
            self.get_logger().warning(
                f"EARTHQUAKE ALERT {block.station_id}: trigger {alert.trigger} "
                f"({AlertTrigger(alert.trigger).key}), PGA {alert.pga_mps2:.3f} m/s^2, "
                f"JMA {alert.jma_intensity:.2f}"
            )

    def _publish_block(self, msg: GroundMotion, block, epoch: float) -> None:
        fill_block_message(msg, block, epoch, self.fs)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.auth.sign(msg, f"station:{block.station_id}")
        self.pub.publish(msg)
        self.published += 1
        if self.params["alerts"] and block.x.size:
            self._publish_alerts(block, epoch)

    def _stream(self) -> None:
        wait_for_subscribers(
            [self.pub],
            self.params["wait_for_subscribers_s"],
            self._stop,
            self.params["min_subscribers"],
        )
        msg = GroundMotion()
        msg.header.frame_id = "line"
        msg.sample_rate_hz = self.fs
        if self.live is not None:
            self._stream_live(msg)
        else:
            self._stream_replay(msg)
        self.wait_acked([self.pub], 30.0)
        self.get_logger().info(self._summary())

    def _stream_replay(self, msg: GroundMotion) -> None:
        assert self.scenario is not None
        p = self.params
        fs = self.fs
        limit = int(p["duration_s"] * fs) if p["duration_s"] > 0 else None
        epoch = time.time()
        t0 = time.monotonic()
        since_ack = 0
        for block in blocks(self.scenario, p["clip_level_mps2"], limit):
            if self._stop.is_set():
                break
            if p["realtime"]:
                due = t0 + due_time_s(block.first_sample_index, block.x.size, fs, p["rate"])
                wait = due - time.monotonic()
                if wait > 0:
                    self._stop.wait(wait)
                if block.station_index == 0:
                    self.lateness_s.append(time.monotonic() - due)
            self._publish_block(msg, block, epoch)
            if not p["realtime"]:
                since_ack += 1
                if since_ack >= p["ack_batch"]:
                    self.wait_acked([self.pub], 30.0)
                    since_ack = 0

    def _stream_live(self, msg: GroundMotion) -> None:
        """Packets from the SeedLink server into blocks until the server ends the stream,
        ``duration_s`` of samples have gone out, or the node stops."""
        from tstbi_ros.groundmotion.seedlink import SeedLinkFeed

        assert self.live is not None
        p = self.params
        limit = int(p["duration_s"] * self.fs) if p["duration_s"] > 0 else None
        asm = LiveAssembler(self.live, self.inventory, p["clip_level_mps2"])
        self.feed = feed = SeedLinkFeed(
            self.live.server,
            self.live.stations,
            keepalive_s=self.live.keepalive_s,
            dead_after_s=self.live.dead_after_s,
        )
        done = False
        said = ""
        try:
            for trace in feed.packets():
                if self._stop.is_set():
                    break
                now = time.time()
                if feed.last_error != said:  # the feed's state, said once per change
                    said = feed.last_error
                    log = self.get_logger()
                    (log.error if said else log.info)(said or f"SeedLink {feed.server}: streaming")
                if trace is None:
                    blocks = asm.tick(now, feed_down=not feed.connected)
                else:
                    blocks = asm.push(trace, arrival_s=now)
                for block in blocks:
                    if limit is not None and block.first_sample_index >= limit:
                        done = True  # (the other stations' blocks of this packet still go)
                        continue
                    epoch = float(asm.epoch.timestamp)
                    self._publish_block(msg, block, epoch)
                    if block.station_index == 0:
                        end_s = epoch + (block.first_sample_index + block.x.size) / self.fs
                        self.feed_latency_s.append(now - asm.clock_offset_s - end_s)
                for text in asm.take_problems():
                    self.get_logger().warning(f"SeedLink input: {text}")
                self.feed_problems = sum(v for k, v in asm.counts.items() if k != "packets")
                if done or self._stop.is_set():
                    break
        finally:
            feed.close()
        if asm.epoch is not None and not self._stop.is_set():
            epoch = float(asm.epoch.timestamp)
            for block in asm.flush():
                if limit is not None and block.first_sample_index >= limit and block.x.size:
                    continue
                self._publish_block(msg, block, epoch)
        self.get_logger().info(
            f"SeedLink feed {'ended by the server' if feed.ended_by_server else 'stopped'}: "
            + ", ".join(f"{k} {v}" for k, v in asm.counts.items())
        )

    def report(self) -> dict:
        late = np.asarray(self.lateness_s) * 1e3
        out: dict[str, object] = {
            "blocks": self.published,
            "alerts": self.alerts_sent,
            "stations": list(self.station_ids),
            "sample_rate_hz": self.fs,
            "block_samples": self.block_samples,
        }
        if self.feed_latency_s:
            lat = np.asarray(self.feed_latency_s) * 1e3
            out.update(
                feed_latency_ms_p50=float(np.percentile(lat, 50)),
                feed_latency_ms_max=float(lat.max()),
                feed_problems=self.feed_problems,
            )
        if late.size:
            out.update(
                lateness_ms_p50=float(np.percentile(late, 50)),
                lateness_ms_p99=float(np.percentile(late, 99)),
                lateness_ms_max=float(late.max()),
                drift_ms_end=float(late[-1]),
                streamed_s=len(late) * self.block_samples / self.fs,
            )
        return out

    def _summary(self) -> str:
        r = self.report()
        text = f"streamed {r['blocks']} blocks, {r['alerts']} alerts"
        if "lateness_ms_max" in r:
            text += (
                f"; lateness p50 {r['lateness_ms_p50']:.3f} ms, p99 "
                f"{r['lateness_ms_p99']:.3f} ms, max {r['lateness_ms_max']:.3f} ms"
            )
        return text

    def destroy_node(self) -> None:
        if self.feed is not None:  # a blocking SeedLink read ends now
            self.feed.stop()
        self.stop_stream()
        if self.params["report"]:
            try:
                Path(self.params["report"]).write_text(jsonout.dumps(self.report()))
            except OSError as exc:  # e.g. the disk the recorder filled
                print(
                    f"[ERROR] [{self.get_name()}]: report {self.params['report']} not written: "
                    f"{exc.strerror}",
                    file=sys.stderr,
                    flush=True,
                )
        super().destroy_node()
