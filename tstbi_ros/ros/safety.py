"""``safety`` node: running-safety indices, dynamic reliability and graded speed advisories.

Subscribes ``TrainResponse`` (the model's wheel forces and car-body accelerations),
``GroundMotion`` (freshness, subsidence, the look-ahead's input), ``EarthquakeAlert`` and
``TrainState``; publishes ``SafetyIndices`` for every response and ``SpeedAdvisory`` on
every change (reliable, transient-local, depth 1: a dispatcher that joins late gets the
advisory in force at once). Services ``get_advisory`` and ``acknowledge_stop``.

Decisions are the core's (``tstbi_ros.safety``): the node converts messages, keeps the
wall-clock ages of its inputs for the fail-safe triggers (a 20 Hz watchdog), and runs the
look-ahead for REDUCE_SPEED targets in a process of its own at a lower priority
(``lookahead_mode:=blocking`` runs it in the callback instead, so a replay decides the same
whatever its speed). Nothing it cannot
trust reads as PROCEED: before the first trusted response, and whenever an input is missing,
stale, NaN or inconsistent, the advisory is at the configured safe level with the reason.
Every message is checked before use (GroundMotion blocks as the simulator checks them,
TrainState by ``tstbi_ros.control.train_state``); a bad one is counted per topic and station
and logged. During an alert no PROCEED goes out before the alert is assessed. An unexpected
failure publishes a latched STOP naming it before the node exits 1.
"""

from __future__ import annotations

import copy
import math
import threading
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tstbi_msgs.msg import (
    EarthquakeAlert,
    GroundMotion,
    SafetyIndex,
    SafetyIndices,
    SpeedAdvisory,
    TrainResponse,
    TrainState,
)
from tstbi_msgs.srv import AcknowledgeStop, GetAdvisory

from tstbi_ros.control.train_state import train_state_problem
from tstbi_ros.model.vehicle import max_train_speed_mps
from tstbi_ros.ros.faults import InputFaults, guarded
from tstbi_ros.ros.ground_motion import ALERT_QOS
from tstbi_ros.ros.params import CARS, STATION_INPUT, Param, declare_parameters
from tstbi_ros.ros.qos import ADVISORY_QOS
from tstbi_ros.safety import kernels as safety_kernels
from tstbi_ros.safety.advisory import Advisory, AdvisoryPolicy, Condition
from tstbi_ros.safety.errors import SafetyConfigError
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import ResponseSample, SafetyMonitor
from tstbi_ros.safety.limits import load_limit_set
from tstbi_ros.safety.policy import CAUTION, LEVEL_NAMES, load_policy
from tstbi_ros.safety.triggers import (
    TRIGGER_NAMES,
    AlertSeen,
    Health,
    alert_arrival_s,
    alert_conditions,
    assessment_conditions,
    health_conditions,
    index_conditions,
    lookahead_conditions,
    unsafe_reason,
)

PARAMS = [
    Param("train_id", "T1", "train id"),
    Param("limit_set", "default", "limit set name"),
    Param("limits_file", "", "limit-set TOML; empty: the packaged limits.toml"),
    Param("policy_file", "", "advisory policy TOML; empty: the packaged policy.toml"),
    Param("scenario", "", "ground-motion scenario TOML (stations); empty: the default"),
    CARS,
    Param("irregularity", "low", "track irregularity of the look-ahead model: low, high, none"),
    Param("irregularity_seed", 1, "seed of the irregularity sample (as the simulator's)"),
    Param("start_m", -5.0, "the simulator's start chainage (the irregularity sample's origin)"),
    Param(
        "approach_length_m",
        0.0,
        "slab track on the subgrade at each end (m); 0: the bridge file's (220 m)",
        lambda v: None if v == 0.0 or v >= 60.0 else "0 or >= 60",
    ),
    Param(
        "lookahead_mode",
        "process",
        "process (a process of its own), blocking (in the callback: replays decide the "
        "same at any speed) or none",
        lambda v: None if v in ("process", "blocking", "none") else "process|blocking|none",
    ),
    Param("response_topic", "/train_response", "TrainResponse topic"),
    Param("ground_motion_topic", "/ground_motion", "GroundMotion topic"),
    Param("alert_topic", "/earthquake_alert", "EarthquakeAlert topic"),
    Param("train_state_topic", "/train_state", "TrainState topic"),
    Param("advisory_topic", "/speed_advisory", "SpeedAdvisory topic"),
    Param("indices_topic", "/safety_indices", "SafetyIndices topic"),
    *STATION_INPUT,
]

DEEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE
)
LATCHED = ADVISORY_QOS
POSITION_TOLERANCE_M = 5.0  # a TrainState further than this from its own kinematics jumped


class SafetyNode(Node):
    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)

    REALTIME_PRIORITY = 10  # below the simulator it waits for; its look-ahead runs SCHED_IDLE

    def __init__(self, node_name: str = "safety", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_parameters(self, PARAMS)
        safety_kernels.warm_up()  # not on the first responses of the stream
        self.cfg = load_policy(p["policy_file"] or None)
        self.lock = threading.RLock()
        self.limit_error = ""
        try:
            self.limits = load_limit_set(p["limit_set"], p["limits_file"] or None)
        except SafetyConfigError as exc:  # said in every advisory; the node stays up, safe
            self.limits = None
            self.limit_error = str(exc)
            self.get_logger().error(self.limit_error)
        from tstbi_ros.groundmotion.scenario import load_scenario
        from tstbi_ros.model.run import default_modal
        from tstbi_ros.model.train import build_consist

        scenario = load_scenario(p["scenario"] or None)
        self.scenario = scenario
        self.records = StationRecords(
            [(s.station_id, s.chainage_m) for s in scenario.stations],
            scenario.sample_rate_hz,
            wave_delays_s=scenario.wave_delays_s,
            reorder_window_s=p["reorder_window_s"],
            recovery_hold_s=p["recovery_hold_s"],
        )
        self.station_index = {s.station_id: i for i, s in enumerate(scenario.stations)}
        self.epoch_s: dict[str, float] = {}  # record clock of each station's sample 0
        self.faults = InputFaults(self.get_logger())
        self.max_speed_mps = max_train_speed_mps()
        self.n_stations = len(scenario.stations)
        self.consist = build_consist(p["cars"] or None)
        self.modal = default_modal(None, None, p["approach_length_m"] or None)
        s = self.modal.structure
        self.bridge_end_m = s.span_starts_m[-1] + s.span_length_m
        self.monitor = (
            SafetyMonitor(self.limits, self.bridge_end_m, -self.consist.axle_offsets_m[-1])
            if self.limits
            else None
        )
        self.lookahead = None
        if self.limits and self.cfg.lookahead.enabled and p["lookahead_mode"] != "none":
            from tstbi_ros.safety.lookahead import (
                LookaheadProcess,
                LookaheadSetup,
                build_lookahead,
            )

            setup = LookaheadSetup(
                tuple(p["cars"]) or None,
                p["limit_set"],
                p["limits_file"] or None,
                p["policy_file"] or None,
                p["irregularity"],
                p["irregularity_seed"],
                p["start_m"],
                approach_length_m=p["approach_length_m"] or None,
            )
            self.lookahead = (
                build_lookahead(setup)
                if p["lookahead_mode"] == "blocking"
                else LookaheadProcess(setup)
            )
        # what the node knows (wall clock: time.monotonic)
        self.last_response_wall = math.nan
        self.last_response: TrainResponse | None = None
        self.response_status = 0
        self.response_detail = ""
        self.response_problem = ""
        self.model_time = 0.0
        self.gm_last_wall: dict[str, float] = {}
        self.gm_ended: set[str] = set()
        self.alerts: list[tuple[float, AlertSeen]] = []
        self.train_problem = ""
        self.train_problem_wall = -math.inf
        self.last_train: TrainState | None = None
        self.last_train_wall = math.nan
        self.lookahead_since = -math.inf  # wall start of the newest completed search
        self.index_conds: list[Condition] = []
        self.states = []
        self.target_mps = math.nan  # from the look-ahead; lowest so far in this event
        self.current_unsafe = ""  # the last look-ahead's verdict on the current speed
        self.lookahead_busy = False
        self.last_lookahead_t = -math.inf
        self.policy = AdvisoryPolicy(self.cfg.indices.hold_s, self._conditions()[0])
        self.adv_pub = self.create_publisher(SpeedAdvisory, p["advisory_topic"], LATCHED)
        self.idx_pub = self.create_publisher(SafetyIndices, p["indices_topic"], DEEP)
        for cls, topic, callback, qos in (
            (TrainResponse, p["response_topic"], self._on_response, DEEP),
            (GroundMotion, p["ground_motion_topic"], self._on_ground, DEEP),
            (EarthquakeAlert, p["alert_topic"], self._on_alert, ALERT_QOS),
            (TrainState, p["train_state_topic"], self._on_train, 100),
        ):
            self.create_subscription(cls, topic, guarded(self, topic, callback), qos)
        self.create_service(GetAdvisory, "~/get_advisory", self._srv_get)
        self.create_service(AcknowledgeStop, "~/acknowledge_stop", self._srv_ack)
        self.create_timer(0.05, guarded(self, "watchdog timer", self._watchdog))
        self.advisories = 0
        self.error: BaseException | None = None
        self._publish(self.policy.current)
        self.get_logger().info(
            f"limit set {p['limit_set']!r}, look-ahead {p['lookahead_mode']}; "
            f"{LEVEL_NAMES[self.policy.current.level]} until the pipeline is healthy"
        )

    # -- inputs -------------------------------------------------------------------------------
    def _on_response(self, msg: TrainResponse) -> None:
        with self.lock:
            self._response(msg)

    def _response(self, msg: TrainResponse) -> None:
        now = time.monotonic()
        self.last_response_wall = now
        self.response_status = int(msg.status)
        self.response_detail = msg.status_detail
        sample = ResponseSample(
            float(msg.model_time_s),
            float(msg.train_chainage_m),
            float(msg.speed_mps),
            int(msg.n_cars),
            np.asarray(msg.wheel_vertical_force_n, dtype=float),
            np.asarray(msg.wheel_lateral_force_n, dtype=float),
            np.asarray(msg.wheel_static_load_n, dtype=float),
            np.asarray(msg.wheelset_lateral_force_n, dtype=float),
            np.asarray(msg.carbody_accel_lateral_mps2, dtype=float),
            np.asarray(msg.carbody_accel_vertical_mps2, dtype=float),
        )
        problem = sample.problem()
        age = self._stamp_age_s(msg.header.stamp)
        if not problem and age > self.cfg.fail_safe.response_timeout_s:
            problem = f"header stamp {age:.2f} s old (stale)"
        last = self.last_response
        if not problem and last is not None and sample.t_s <= last.model_time_s:
            problem = f"model_time_s {sample.t_s} s does not advance (last {last.model_time_s} s)"
        if not problem and msg.train_id != self.params["train_id"]:
            problem = f"train_id {msg.train_id!r} is not {self.params['train_id']!r}"
        self.response_problem = problem
        if problem:
            self.faults.report(self.params["response_topic"], msg.train_id or "?", problem)
        if problem or self.monitor is None or msg.status == TrainResponse.STATUS_DIVERGED:
            self.index_conds = []
            self._decide()
            return
        self.last_response = msg
        self.model_time = sample.t_s
        try:
            self.states = self.monitor.update(sample)
        except ValueError as exc:  # sizes changed, irregular sampling: not trusted
            self.response_problem = str(exc)
            self.index_conds = []
            self._decide()
            return
        self.index_conds = index_conditions(self.states, self.cfg, self.target_mps)
        self._yield_to_simulator()
        self._maybe_lookahead(sample)
        self._publish_indices(msg)
        self._decide()

    def _stamp_age_s(self, stamp) -> float:
        """Age of a header stamp against this node's clock (one machine, or synchronised
        clocks: a replayed bag's old stamps read as stale, as they should)."""
        return self.get_clock().now().nanoseconds * 1e-9 - (stamp.sec + 1e-9 * stamp.nanosec)

    def _yield_to_simulator(self) -> None:
        """Hold the look-ahead's what-ifs while the simulator's responses lag the ground
        motion by more than 15 ms of model time; release them below 5 ms."""
        pause = getattr(self.lookahead, "pause", None)
        newest = self.records.newest_time_s()
        if pause is None or not math.isfinite(newest):
            return
        lag = newest - self.model_time
        if lag > 0.015:
            pause.set()
        elif lag < 0.005:
            pause.clear()

    def _on_ground(self, msg: GroundMotion) -> None:
        with self.lock:
            sid = msg.station_id
            offer = self.records.add(
                sid,
                int(msg.first_sample_index),
                msg.accel_x,
                msg.accel_y,
                msg.accel_z,
                sample_rate_hz=float(msg.sample_rate_hz),
                quality=int(msg.quality),
                quality_detail=msg.quality_detail,
            )
            if offer.bad:
                self.faults.report(self.params["ground_motion_topic"], sid or "?", offer.problem)
            if sid not in self.station_index:
                return  # an unknown station says nothing about the known ones
            if offer.accepted:  # a station whose blocks are all dropped is as good as silent
                self.gm_last_wall[sid] = time.monotonic()
            if offer.accepted and sid not in self.epoch_s:
                t0 = msg.first_sample_time.sec + 1e-9 * msg.first_sample_time.nanosec
                self.epoch_s[sid] = t0 - int(msg.first_sample_index) / self.records.fs
            if msg.end_of_stream:
                self.records.end_station(sid)
                self.gm_ended.add(sid)
            self._yield_to_simulator()

    def _on_alert(self, msg: EarthquakeAlert) -> None:
        with self.lock:
            topic = self.params["alert_topic"]
            trigger = TRIGGER_NAMES.get(int(msg.trigger))
            pga = float(msg.pga_mps2)
            if trigger is None:
                self.faults.report(topic, msg.station_id, f"unknown trigger {msg.trigger}")
            if not (math.isfinite(pga) and pga >= 0):
                self.faults.report(topic, msg.station_id, f"pga_mps2 = {pga}")
                pga = math.inf  # an alert is never weakened by a bad value: every rule fires
            i = self.station_index.get(msg.station_id)
            arrival = math.nan
            if i is not None and msg.station_id in self.epoch_s:
                fired = msg.trigger_time.sec + 1e-9 * msg.trigger_time.nanosec
                arrival = alert_arrival_s(
                    fired - self.epoch_s[msg.station_id],
                    i,
                    tuple(self.records.chainages),
                    self.scenario.wave_delays_s,
                    self.bridge_end_m,
                )
            a = AlertSeen(
                trigger or "unknown",
                msg.station_id,
                pga,
                float(msg.jma_intensity),
                arrival,
                time.monotonic(),
            )
            self.alerts.append((a.received_s, a))
            self.get_logger().info(
                f"earthquake alert {a.trigger} at {a.station_id}; its motion reaches the "
                f"bridge at model time {arrival:.2f} s"
            )
            self._decide()

    def _on_train(self, msg: TrainState) -> None:
        with self.lock:
            problem = train_state_problem(
                msg.train_id,
                self.params["train_id"],
                msg.chainage_m,
                msg.speed_mps,
                self._stamp_age_s(msg.header.stamp),
                max_speed_mps=self.max_speed_mps,
                max_age_s=self.cfg.fail_safe.response_timeout_s,
            )
            if not problem and self.last_train is not None:
                dt = (
                    msg.header.stamp.sec
                    - self.last_train.header.stamp.sec
                    + 1e-9 * (msg.header.stamp.nanosec - self.last_train.header.stamp.nanosec)
                )
                expected = 0.5 * (msg.speed_mps + self.last_train.speed_mps) * max(dt, 0.0)
                jump = msg.chainage_m - self.last_train.chainage_m - expected
                if abs(jump) > POSITION_TOLERANCE_M + 0.5 * max(msg.speed_mps, 1.0):
                    problem = (
                        f"chainage jumped {jump:+.1f} m against the speed "
                        f"({self.last_train.chainage_m:.1f} -> {msg.chainage_m:.1f} m)"
                    )
            if problem:
                self.train_problem, self.train_problem_wall = problem, time.monotonic()
                self.faults.report(self.params["train_state_topic"], msg.train_id or "?", problem)
                self.get_logger().warning(f"TrainState not trusted: {problem}")
                self._decide()
                return
            self.last_train = msg
            self.last_train_wall = time.monotonic()

    def fail_safe(self, text: str) -> None:
        """The node's own unexpected failure: a latched STOP naming it, published first."""
        with self.lock:
            fs = self.cfg.fail_safe
            adv = self.policy.update(
                self.model_time,
                [Condition(fs.safety_failed, fs.safety_failed, "safety_failed", text)],
            )
            if adv is not None:
                self._publish(adv)

    # -- decisions ----------------------------------------------------------------------------
    def _health(self) -> Health:
        now = time.monotonic()
        fs = self.cfg.fail_safe
        self.alerts = [(w, a) for w, a in self.alerts if now - w <= fs.alert_active_s]
        gm_seen = len(self.gm_last_wall) == self.n_stations  # every station has delivered
        live = [w for sid, w in self.gm_last_wall.items() if sid not in self.gm_ended]
        gm_age = math.inf  # nothing from some station yet
        if gm_seen:
            gm_age = now - min(live) if live else 0.0  # every stream ended: nothing is late
        if now - self.train_problem_wall > 2.0:
            self.train_problem = ""
        seen = math.isfinite(self.last_response_wall)
        train_seen = math.isfinite(self.last_train_wall)
        return Health(
            limit_set_error=self.limit_error,
            responses_seen=seen,
            response_age_s=now - self.last_response_wall if seen else math.inf,
            response_status=self.response_status,
            response_detail=self.response_detail,
            response_problem=self.response_problem,
            ground_motion_seen=gm_seen,
            ground_motion_age_s=gm_age,
            ground_motion_silent=tuple(
                sorted(
                    sid
                    for sid, w in self.gm_last_wall.items()
                    if sid not in self.gm_ended and now - w > fs.ground_motion_timeout_s
                )
            ),
            alert_active=bool(self.alerts),
            train_state_problem=self.train_problem,
            streams_ended=gm_seen and len(self.gm_ended) == self.n_stations,
            ground_motion_problems=tuple(
                f"{sid}: {why}"
                for sid, why in sorted(self.records.problems(fs.ground_motion_timeout_s).items())
                if sid not in self.gm_ended
            ),
            train_state_seen=train_seen,
            train_state_age_s=now - self.last_train_wall if train_seen else math.inf,
        )

    def _conditions(self) -> list[Condition]:
        h = self._health()
        conds = health_conditions(h, self.cfg) + list(self.index_conds)
        conds += alert_conditions([a for _, a in self.alerts], self.cfg)
        conds += lookahead_conditions(self.current_unsafe, self.target_mps, self.cfg)
        conds += assessment_conditions(
            [a for _, a in self.alerts], self.model_time, self.lookahead_since, self.cfg
        )
        return conds

    def _decide(self) -> None:
        adv = self.policy.update(self.model_time, self._conditions())
        if adv is not None:
            self._publish(adv)

    def _watchdog(self) -> None:
        with self.lock:
            self._decide()

    def _maybe_lookahead(self, sample: ResponseSample) -> None:
        """Search the target speed ahead of need: while an earthquake alert is active or an
        index stands at CAUTION or above, so that a REDUCE_SPEED finds its target ready (or
        soon); at most one search per ``period_s`` of model time; none under a latched STOP."""
        if self.lookahead is None or self.lookahead_busy or self.policy.current.latched:
            return  # (a latched STOP holds until dispatch acknowledges: nothing to search)
        concern = any(c.level >= CAUTION and c.cause != "waiting" for c in self.index_conds)
        if not (concern or self.alerts):
            return
        if sample.t_s - self.last_lookahead_t < self.cfg.lookahead.period_s:
            return
        self.last_lookahead_t = sample.t_s
        args = (sample.t_s, sample.chainage_m, sample.speed_mps)
        if self.params["lookahead_mode"] == "blocking":
            self._run_lookahead(*args)
        else:
            self.lookahead_busy = True
            threading.Thread(target=self._run_lookahead, args=args, daemon=True).start()

    def _run_lookahead(self, t_s: float, x_m: float, v_mps: float) -> None:
        try:
            with self.lock:  # a snapshot: the stream goes on while the search runs
                records = copy.deepcopy(self.records)
                started = time.monotonic()
            wall = time.perf_counter()
            target, tried = self.lookahead.target_speed(records, t_s, x_m, v_mps)
            text = ", ".join(
                f"{w.speed_mps * 3.6:.0f} km/h {'safe' if w.safe else 'unsafe'}" for w in tried
            )
            self.get_logger().info(
                f"look-ahead at model t {t_s:.2f} s ({v_mps * 3.6:.0f} km/h): target "
                f"{target * 3.6:.0f} km/h [{text}] in {time.perf_counter() - wall:.1f} s"
            )
            with self.lock:
                self.target_mps = (
                    target if math.isnan(self.target_mps) else min(self.target_mps, target)
                )
                self.current_unsafe = unsafe_reason(tried, target)
                self.lookahead_since = started
                self.index_conds = index_conditions(self.states, self.cfg, self.target_mps)
                self._decide()
        except Exception as exc:
            # a failed search must not pass as safe: it is reported
            if self.context.ok():  # (at shutdown the process is stopped under the search)
                self.get_logger().error(f"look-ahead failed: {type(exc).__name__}: {exc}")
        finally:
            self.lookahead_busy = False

    # -- outputs ------------------------------------------------------------------------------
    def destroy_node(self) -> None:
        if self.lookahead is not None and hasattr(self.lookahead, "close"):
            self.lookahead.close()
        super().destroy_node()

    def _advisory_msg(self, a: Advisory) -> SpeedAdvisory:
        m = SpeedAdvisory()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = "line"
        m.train_id = self.params["train_id"]
        m.model_time_s = float(a.t_s)
        m.level = int(a.level)
        m.target_speed_mps = float(a.target_speed_mps)
        m.reason = a.reason
        m.causes = list(a.causes)
        m.sequence = int(a.sequence)
        m.latched = bool(a.latched)
        return m

    def _publish(self, a: Advisory) -> None:
        self.adv_pub.publish(self._advisory_msg(a))
        self.advisories += 1
        target = "" if math.isnan(a.target_speed_mps) else f" {a.target_speed_mps * 3.6:.0f} km/h"
        self.get_logger().info(
            f"ADVISORY #{a.sequence} model t {self.model_time:.2f} s: {a.level_name}{target}"
            f"{' (latched)' if a.latched else ''}: {a.reason}"
        )

    def _publish_indices(self, resp: TrainResponse) -> None:
        m = SafetyIndices()
        m.header.stamp = self.get_clock().now().to_msg()
        m.train_id = self.params["train_id"]
        m.model_time_s = float(resp.model_time_s)
        m.limit_set = self.params["limit_set"]
        m.valid = True
        for s in self.states:
            ix = SafetyIndex()
            ix.name, ix.unit = s.name, s.unit
            ix.value, ix.limit, ix.peak_value = float(s.value), float(s.limit), float(s.peak_value)
            ix.peak_limit = float(s.peak_value / s.peak_ratio) if s.peak_ratio > 0 else ix.limit
            ix.car, ix.wheelset = max(s.car, 0), max(s.wheelset, 0)
            ix.side = int(s.side)
            ix.reliability = float(s.reliability)
            ix.comfort_only = bool(s.comfort_only)
            m.indices.append(ix)
        self.idx_pub.publish(m)

    # -- services -----------------------------------------------------------------------------
    def _srv_get(self, request, response):
        with self.lock:
            own = self.params["train_id"]
            if request.train_id and request.train_id != own:
                response.valid = False
                response.message = (
                    f"train {request.train_id!r} is not served by this node (it serves {own!r})"
                )
                return response
            response.advisory = self._advisory_msg(self.policy.current)
            response.valid = True  # the node decides from its start (CAUTION, waiting)
            response.message = ""
        return response

    def _srv_ack(self, request, response):
        with self.lock:
            rel = self.cfg.stop_release
            subsided, why = self.records.subsided(rel.quiet_window_s, rel.subsided_pga_mps2)
            ok, text, adv = self.policy.acknowledge(
                int(request.sequence), subsided, why, request.operator_id
            )
            self.get_logger().info(
                f"acknowledge_stop by {request.operator_id!r} for #{request.sequence}: "
                f"{'accepted' if ok else 'refused'}: {text}"
            )
            if adv is not None:
                self._publish(adv)
            response.accepted = ok
            response.message = text
            response.advisory = self._advisory_msg(self.policy.current)
        return response
