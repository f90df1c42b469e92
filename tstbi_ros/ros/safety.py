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

``lockstep:=true`` (replays, see ``tstbi_ros.ros.lockstep``; the look-ahead blocking or none):
ages and silences are measured on the sample clock (a station's newest sample, a response's
model time, a TrainState's model-time stamp) instead of the wall clock, there is no watchdog
timer, and every callback reports its progress.
"""

from __future__ import annotations

import copy
import math
import threading
import time

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tstbi_msgs.msg import (
    EarthquakeAlert,
    GroundMotion,
    SafetyIndices,
    SpeedAdvisory,
    TrainResponse,
    TrainState,
)
from tstbi_msgs.srv import AcknowledgeStop, GetAdvisory

from tstbi_ros.control.braking import BrakingParams, default_braking
from tstbi_ros.control.train_state import TrainStateCheck
from tstbi_ros.criteria.limits import load_limit_set
from tstbi_ros.datafiles import DataFileError
from tstbi_ros.groundmotion.blockcheck import FOUND_INVALID_ON_RECEIPT, is_end_marker
from tstbi_ros.groundmotion.blocktime import BlockClock
from tstbi_ros.groundmotion.station_input import CONFLICT
from tstbi_ros.model.vehicle import max_train_speed_mps
from tstbi_ros.ros.auth import MessageAuth
from tstbi_ros.ros.convert import (
    advisory_message,
    braking_of,
    indices_message,
    not_served_advisory,
    response_sample,
    seconds,
    stamp_age_s,
)
from tstbi_ros.ros.diagnostics import ERROR, OK, WARN, NodeDiagnostics, Status
from tstbi_ros.ros.faults import InputFaults, RateLimitedLog, guarded
from tstbi_ros.ros.ground_motion import ALERT_QOS
from tstbi_ros.ros.lockstep import Progress, between_nodes
from tstbi_ros.ros.params import CARS, STATION_INPUT, Param, declare_parameters
from tstbi_ros.ros.qos import ADVISORY_QOS, LOCKSTEP_ADVISORY_QOS
from tstbi_ros.ros.writers import describe_writers
from tstbi_ros.ros.writers import writer_seq as _writer_seq
from tstbi_ros.safety import kernels as safety_kernels
from tstbi_ros.safety.advisory import Advisory
from tstbi_ros.safety.decider import Decider, LookaheadRequest
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import SafetyMonitor
from tstbi_ros.safety.instant import load_instant_advice
from tstbi_ros.safety.policy import LEVEL_NAMES, load_policy
from tstbi_ros.safety.triggers import (
    TRIGGER_NAMES,
    AlertSeen,
    alert_arrival_s,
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
    Param(
        "lookahead_workers",
        0,
        "process mode: worker processes that run the what-ifs of a search at once; 0: the "
        "cores left after the simulator and this node (at least 1: one process, bisection)",
        lambda v: None if v >= 0 else "must be >= 0",
    ),
    Param(
        "lookahead_scheduler",
        "",
        "a dask.distributed scheduler address (tcp://host:port): the what-ifs run on its "
        "workers; empty: local processes",
    ),
    Param(
        "instant_table",
        "default",
        "PEM table for an instant REDUCE_SPEED target at an alert until the what-ifs answer: "
        "default (the packaged one, when made for this train and bridge), none, or a file",
    ),
    Param(
        "site_class",
        "",
        "the bridge's site class in the instant table (I, II, III); empty: unknown (the "
        "lowest reliability of every class)",
    ),
    Param("response_topic", "/train_response", "TrainResponse topic"),
    Param("ground_motion_topic", "/ground_motion", "GroundMotion topic"),
    Param("alert_topic", "/earthquake_alert", "EarthquakeAlert topic"),
    Param("train_state_topic", "/train_state", "TrainState topic"),
    Param("advisory_topic", "/speed_advisory", "SpeedAdvisory topic"),
    Param("indices_topic", "/safety_indices", "SafetyIndices topic"),
    *STATION_INPUT,
    Param("lockstep", False, "lockstep replay: sample clock, no watchdog, progress reported"),
    Param(
        "keys_dir",
        "",
        "key folder (tstbi keys create): verify GroundMotion, EarthquakeAlert and "
        "AcknowledgeStop, sign SpeedAdvisory; empty: unauthenticated (said)",
    ),
]

DEEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE
)
LATCHED = ADVISORY_QOS


class SafetyNode(Node):
    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)

    REALTIME_PRIORITY = 10  # below the simulator it waits for; its look-ahead runs SCHED_IDLE

    def __init__(self, node_name: str = "safety", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_parameters(self, PARAMS)
        self.lockstep = bool(p["lockstep"])
        if self.lockstep and p["lookahead_mode"] == "process":
            raise ValueError(
                "lockstep needs lookahead_mode blocking or none (a search in a process of "
                "its own answers at a time no replay can repeat)"
            )
        safety_kernels.warm_up()  # not on the first responses of the stream
        self.cfg = load_policy(p["policy_file"] or None)
        self.lock = threading.RLock()
        self.limit_error = ""
        try:
            self.limits = load_limit_set(p["limit_set"], p["limits_file"] or None)
        except DataFileError as exc:  # said in every advisory; the node stays up, safe
            self.limits = None
            self.limit_error = str(exc)
            self.get_logger().error(self.limit_error)
        from tstbi_ros.groundmotion.scenario import load_layout
        from tstbi_ros.model.basis import default_modal
        from tstbi_ros.model.train import build_consist

        scenario = load_layout(p["scenario"] or None)
        self.scenario = scenario
        self.records = StationRecords(
            [(s.station_id, s.chainage_m) for s in scenario.stations],
            scenario.sample_rate_hz,
            wave_delays_s=scenario.wave_delays_s,
            reorder_window_s=p["reorder_window_s"],
            recovery_hold_s=p["recovery_hold_s"],
        )
        self.station_index = {s.station_id: i for i, s in enumerate(scenario.stations)}
        # the station epochs (record clock of sample 0) and the blocks' time checks
        self.block_clock = BlockClock(
            scenario.sample_rate_hz, self.cfg.fail_safe.ground_motion_max_age_s
        )
        self.auth = MessageAuth(p["keys_dir"])
        self.advisory_key = f"safety:{p['train_id']}"
        if self.auth.enabled and not self.auth.can_sign(self.advisory_key):
            raise ValueError(f"{p['keys_dir']}: no key {self.advisory_key!r} to sign advisories")
        log = self.get_logger()
        (log.info if self.auth.enabled else log.warning)(self.auth.describe())
        self.gm_writers = ""  # the writers of /ground_motion when a conflict was last seen
        self.faults = InputFaults(self.get_logger())
        self.alert_log = RateLimitedLog(self.get_logger())  # an alert storm: a line a second
        self.max_speed_mps = max_train_speed_mps()
        self.n_stations = len(scenario.stations)
        self.consist = build_consist(p["cars"] or None)
        self.modal = default_modal(None, None, p["approach_length_m"] or None)
        s = self.modal.structure
        self.bridge_end_m = s.bridge_end_m
        self.monitor = (
            SafetyMonitor(self.limits, self.bridge_end_m, -self.consist.axle_offsets_m[-1])
            if self.limits
            else None
        )
        self.lookahead = None
        self._block_s = 0.0  # the newest accepted GroundMotion block's length (s)
        self.lookahead_answers = 0
        self.lookahead_last = (math.nan, math.nan)  # (wall time, target m/s) of the newest
        if self.limits and self.cfg.lookahead.enabled and p["lookahead_mode"] != "none":
            from tstbi_ros.safety.lookahead import LookaheadSetup, build_lookahead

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
            if p["lookahead_mode"] == "blocking":
                self.lookahead = build_lookahead(setup)
            else:
                self.lookahead = self._lookahead_workers(setup)
        instant = None
        self.instant_line = "instant table: off (no limit set)"
        if self.limits:
            instant, self.instant_line = load_instant_advice(
                p["instant_table"],
                cars=list(self.consist.kinds),
                limits=self.limits,
                site=p["site_class"],
                reliability_target=self.cfg.indices.reliability_target,
                floor_mps=self.cfg.lookahead.min_speed_kmh / 3.6,
            )
        # the decisions are the core's; the node keeps what it needs to convert messages
        self.decider = Decider(
            self.cfg,
            self.records,
            self.monitor,
            limit_error=self.limit_error,
            lookahead_available=self.lookahead is not None,
            instant=instant,
        )
        self.train_check = TrainStateCheck(
            p["train_id"],
            max_speed_mps=self.max_speed_mps,
            max_age_s=self.cfg.fail_safe.response_timeout_s,
        )
        self._train_braking: BrakingParams | None = default_braking()  # what was last said
        ls = self.lockstep
        inputs = (
            (TrainResponse, p["response_topic"], self._on_response, between_nodes(DEEP, ls)),
            (GroundMotion, p["ground_motion_topic"], self._on_ground, DEEP),
            (EarthquakeAlert, p["alert_topic"], self._on_alert, ALERT_QOS),
            (TrainState, p["train_state_topic"], self._on_train, between_nodes(100, ls)),
        )
        self.progress = Progress(
            self,
            self.lockstep,
            [i[1] for i in inputs],
            (p["indices_topic"], p["advisory_topic"]),
            lambda: self.decider.model_time,
        )
        self.adv_pub = self.progress.publisher(
            self.create_publisher(
                SpeedAdvisory,
                p["advisory_topic"],
                LOCKSTEP_ADVISORY_QOS if self.lockstep else LATCHED,
            )
        )
        self.idx_pub = self.progress.publisher(
            self.create_publisher(SafetyIndices, p["indices_topic"], between_nodes(DEEP, ls))
        )
        for cls, topic, callback, qos in inputs:
            self.progress.subscription(cls, topic, guarded(self, topic, callback), qos)
        self.create_service(GetAdvisory, "~/get_advisory", self._srv_get)
        self.create_service(AcknowledgeStop, "~/acknowledge_stop", self._srv_ack)
        if not self.lockstep:  # (in lockstep every decision follows a counted input)
            self.create_timer(0.05, guarded(self, "watchdog timer", self._watchdog))
        self.diagnostics = NodeDiagnostics(self, "safety advice", self._diagnostic_status)
        self.advisories = 0
        self.error: BaseException | None = None
        self._publish(self.decider.policy.current)
        self.get_logger().info(
            f"limit set {p['limit_set']!r}, look-ahead {p['lookahead_mode']}, "
            f"{self.instant_line}; "
            f"{LEVEL_NAMES[self.decider.policy.current.level]} until the pipeline is healthy"
            + ("; lockstep replay" if self.lockstep else "")
        )
        self.progress.report()

    def _now(self, sample_clock_s: float | None = None) -> float:
        """The decision loop's clock: the wall clock (monotonic), or in lockstep the sample
        clock - ``sample_clock_s`` where the input carries its own model time, else the model
        time reached."""
        if not self.lockstep:
            return time.monotonic()
        if sample_clock_s is not None and math.isfinite(sample_clock_s):
            return sample_clock_s
        t = self.decider.model_time
        return t if math.isfinite(t) else 0.0

    def _diagnostic_status(self) -> Status:
        """Health for /diagnostics: ERROR without a limit set, WARN on untrusted input."""
        with self.lock:
            d = self.decider
            adv = d.policy.current
            values: dict[str, object] = {
                "advisory": adv.level_name,
                "advisory_sequence": adv.sequence,
                "reason": adv.reason,
                "model_time_s": d.model_time,
                "lookahead": "off"
                if self.lookahead is None
                else ("searching" if d.lookahead_busy else "idle"),
                "bad_messages": self.faults.summary() or "none",
                "lookahead_answers": self.lookahead_answers,
                # wall time (s since the epoch) and target of the newest search's answer
                "lookahead_last_answer_s": f"{self.lookahead_last[0]:.3f}",
                "lookahead_last_target_kmh": self.lookahead_last[1] * 3.6,
                "instant_table": self.instant_line,
                "authentication": self.auth.describe(),
            }
            conflicts = self.records.conflicts()
            if self.limit_error:
                return ERROR, f"no limit set: {self.limit_error}", values
            if conflicts:
                values["ground_motion_writers"] = self.gm_writers
                return (
                    ERROR,
                    "ground motion from two writers: "
                    + "; ".join(f"{k}: {v}" for k, v in sorted(conflicts.items()))
                    + f" (writers of {self.params['ground_motion_topic']}: {self.gm_writers})",
                    values,
                )
            if d.response_problem:
                return WARN, f"TrainResponse not trusted: {d.response_problem}", values
            if self.faults.counts:
                return WARN, f"bad messages: {self.faults.summary()}", values
            if not self.auth.enabled:
                return WARN, f"advising {adv.level_name}; {self.auth.describe()}", values
            return OK, f"advising {adv.level_name}", values

    # -- inputs -------------------------------------------------------------------------------
    def _on_response(self, msg: TrainResponse) -> None:
        with self.lock:
            self._response(msg)

    def _response(self, msg: TrainResponse) -> None:
        sample = response_sample(msg)
        envelope = ""  # what the message says of itself, beyond the sample's values
        age = 0.0 if self.lockstep else stamp_age_s(self, msg.header.stamp)
        if age > self.cfg.fail_safe.response_timeout_s:
            envelope = f"header stamp {age:.2f} s old (stale)"
        elif msg.train_id != self.params["train_id"]:
            envelope = f"train_id {msg.train_id!r} is not {self.params['train_id']!r}"
        d = self.decider
        request = d.response(
            sample,
            self._now(sample.t_s),
            status=int(msg.status),
            detail=msg.status_detail,
            problem=sample.problem() or envelope,
        )
        evaluated = False
        if d.response_problem:
            self.faults.report(
                self.params["response_topic"], msg.train_id or "?", d.response_problem
            )
        elif d.last_model_time == sample.t_s:  # trusted and evaluated
            self._yield_to_simulator()
            evaluated = True
        if request is not None:
            self._start_lookahead(request)
        self._decide()
        if evaluated:  # after the decision: they name the advisory in force
            self._publish_indices(msg)

    def _yield_to_simulator(self) -> None:
        """Hold the look-ahead's what-ifs while the simulator's responses lag the ground
        motion by more than 15 ms of model time beyond the newest block's own length (a block
        of 50 ms is answered as a whole: its responses can only follow it); release them below
        5 ms. (Counted from the newest sample alone, every block paused the what-ifs until its
        responses were decided on: half the time at 10-sample blocks.)"""
        pause = getattr(self.lookahead, "pause", None)
        newest = self.records.newest_time_s()
        if pause is None or not math.isfinite(newest):
            return
        lag = newest - self.decider.model_time - self._block_s
        if lag > 0.015:
            pause.set()
        elif lag < 0.005:
            pause.clear()

    def _on_ground(self, msg: GroundMotion, info) -> None:
        with self.lock:
            sid = msg.station_id
            topic = self.params["ground_motion_topic"]
            now = self._now()
            bad_tag = self.auth.problem(msg, expected=f"station:{sid}", channel=topic)
            if bad_tag:  # a writer without the station's key: another writer (fail safe)
                self._conflict(topic, sid, f"a block whose tag does not verify: {bad_tag}", now)
                return
            if is_end_marker(msg):
                self.decider.ground(sid, False, True, now)
                return
            quality, detail = int(msg.quality), msg.quality_detail
            when = self.block_clock.problem(
                sid,
                int(msg.first_sample_index),
                seconds(msg.first_sample_time),
                None if self.lockstep else stamp_age_s(self, msg.header.stamp),
            )
            if when:  # not used: the gap rule, the station not trusted for the hold
                quality, detail = FOUND_INVALID_ON_RECEIPT, when
            offer = self.records.add(
                sid,
                int(msg.first_sample_index),
                msg.accel_x,
                msg.accel_y,
                msg.accel_z,
                sample_rate_hz=float(msg.sample_rate_hz),
                quality=quality,
                quality_detail=detail,
                writer_seq=_writer_seq(info),
            )
            if offer.kind == CONFLICT:
                self._conflict(topic, sid, offer.problem, now, noted=True)
            elif offer.bad:
                self.faults.report(topic, sid or "?", offer.problem)
            n = len(msg.accel_y) if offer.accepted else 0
            newest = (int(msg.first_sample_index) + n) / self.records.fs
            if offer.accepted:
                self._block_s = n / self.records.fs
            self.decider.ground(sid, offer.accepted, bool(msg.end_of_stream), self._now(newest))
            self._yield_to_simulator()

    def _conflict(
        self, topic: str, station_id: str, text: str, now: float, noted: bool = False
    ) -> None:
        """A second writer for ``station_id``: counted, the writers of ``topic`` named (the
        graph's endpoints), the station not trusted for the hold; decided on at once.
        ``noted``: the records found it (the offer's conflict), not to be noted again."""
        self.gm_writers = describe_writers(self, topic)
        self.faults.report(topic, station_id or "?", f"{text} (writers: {self.gm_writers})")
        self.decider.conflict(station_id, text, now, noted=noted)
        self._decide()

    def _on_alert(self, msg: EarthquakeAlert) -> None:
        with self.lock:
            topic = self.params["alert_topic"]
            sid = msg.station_id
            bad_tag = self.auth.problem(msg, expected=f"station:{sid}", channel=topic)
            if bad_tag:  # dropped: not an alert of the station's, but a second writer
                self._conflict(
                    topic, sid, f"an alert whose tag does not verify: {bad_tag}", self._now()
                )
                return
            trigger = TRIGGER_NAMES.get(int(msg.trigger))
            pga = float(msg.pga_mps2)
            if trigger is None:
                self.faults.report(topic, msg.station_id, f"unknown trigger {msg.trigger}")
            if not (math.isfinite(pga) and pga >= 0):
                self.faults.report(topic, msg.station_id, f"pga_mps2 = {pga}")
                pga = math.inf  # an alert is never weakened by a bad value: every rule fires
            i = self.station_index.get(msg.station_id)
            arrival = fired_model = math.nan
            epoch = self.block_clock.epoch_s.get(msg.station_id)
            if i is not None and epoch is not None:
                fired_model = seconds(msg.trigger_time) - epoch
                arrival = alert_arrival_s(
                    fired_model,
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
                self._now(),
                fired_model,
            )
            self.decider.alert(a)
            self.alert_log.info(
                f"{a.station_id} {a.trigger}",
                f"earthquake alert {a.trigger} at {a.station_id}; its motion reaches the "
                f"bridge at model time {arrival:.2f} s",
            )
            self._decide()

    def _on_train(self, msg: TrainState) -> None:
        with self.lock:
            problem = self.train_check.check(
                msg.train_id,
                msg.chainage_m,
                msg.speed_mps,
                msg.model_time_s,
                0.0 if self.lockstep else stamp_age_s(self, msg.header.stamp),
            )
            braking = None if problem else braking_of(msg)
            if not problem and braking != self._train_braking:
                self._train_braking = braking
                if braking is None:
                    self.get_logger().warning(
                        "the train does not say its braking: the what-ifs assume the packaged "
                        "rates (data/control/braking.toml)"
                    )
                elif braking != default_braking() and self.lookahead is not None:
                    self.get_logger().warning(
                        f"the train brakes at {braking.service_mps2:g} / "
                        f"{braking.emergency_mps2:g} m/s^2 after {braking.delay_s:g} s, not "
                        "the packaged rates: the what-ifs take the train's"
                    )
            self.decider.train_state(problem, self._now(seconds(msg.header.stamp)), braking)
            if problem:
                self.faults.report(self.params["train_state_topic"], msg.train_id or "?", problem)
                self.get_logger().warning(f"TrainState not trusted: {problem}")
                self._decide()

    def fail_safe(self, text: str) -> None:
        """The node's own unexpected failure: a latched STOP naming it, published first."""
        with self.lock:
            adv = self.decider.fail(text)
            if adv is not None:
                self._publish(adv)

    # -- decisions ----------------------------------------------------------------------------
    def _decide(self) -> None:
        adv = self.decider.decide(self._now())
        if adv is not None:
            self._publish(adv)

    def _watchdog(self) -> None:
        with self.lock:
            self._decide()

    def _lookahead_workers(self, setup):
        """The process-mode look-ahead: one process searching by bisection, or, with more
        than one worker or a dask scheduler, every what-if of a search at once (its workers
        started, and their models built, now - before the first alert). A cluster that
        cannot be reached is logged and the local process used instead: never no search."""
        import os

        from tstbi_ros.safety.lookahead import LookaheadProcess, ParallelLookahead

        p = self.params
        workers = p["lookahead_workers"] or max(1, (os.cpu_count() or 1) - 2)
        if p["lookahead_scheduler"]:
            try:
                la = ParallelLookahead(setup, scheduler=p["lookahead_scheduler"])
                self.get_logger().info(
                    f"look-ahead on dask scheduler {p['lookahead_scheduler']}: "
                    f"{la.workers} workers"
                )
                return la
            except Exception as exc:
                self.get_logger().error(
                    f"dask scheduler {p['lookahead_scheduler']} not usable "
                    f"({type(exc).__name__}: {exc}): the look-ahead runs locally"
                )
        if workers > 1:
            self.get_logger().info(f"look-ahead: {workers} worker processes")
            return ParallelLookahead(setup, workers=workers)
        return LookaheadProcess(setup)

    def _start_lookahead(self, request: LookaheadRequest) -> None:
        """The decider asked for a target-speed search: in the callback (blocking mode: a
        replay decides the same at any speed) or in a thread that waits for the look-ahead
        process."""
        if self.params["lookahead_mode"] == "blocking":
            self._run_lookahead(request)
        else:
            self.decider.lookahead_busy = True
            threading.Thread(target=self._run_lookahead, args=(request,), daemon=True).start()

    def _run_lookahead(self, request: LookaheadRequest) -> None:
        try:
            with self.lock:  # a snapshot: the stream goes on while the search runs
                records = copy.deepcopy(self.records)
                started = self._now(request.t_s)
            wall = time.perf_counter()
            target, tried = self.lookahead.target_speed(
                records,
                request.t_s,
                request.chainage_m,
                request.speed_mps,
                request.standing_mps,
                braking=request.braking,
            )
            text = ", ".join(
                f"{w.speed_mps * 3.6:.0f} km/h {'safe' if w.safe else 'unsafe'}" for w in tried
            )
            self.get_logger().info(
                f"look-ahead at model t {request.t_s:.2f} s ({request.speed_mps * 3.6:.0f} "
                f"km/h): target {target * 3.6:.0f} km/h [{text}] in "
                f"{time.perf_counter() - wall:.1f} s"
            )
            with self.lock:
                self.decider.lookahead_result(target, tried, started)
                self.lookahead_answers += 1
                self.lookahead_last = (time.time(), target)
                self._decide()
        except Exception as exc:
            # a failed search must not pass as safe: it is reported
            if self.context.ok():  # (at shutdown the process is stopped under the search)
                self.get_logger().error(f"look-ahead failed: {type(exc).__name__}: {exc}")
        finally:
            self.decider.lookahead_busy = False

    # -- outputs ------------------------------------------------------------------------------
    def destroy_node(self) -> None:
        if self.lookahead is not None and hasattr(self.lookahead, "close"):
            self.lookahead.close()
        super().destroy_node()

    def _advisory_msg(self, a: Advisory) -> SpeedAdvisory:
        """The advisory as published and answered, signed with the train's safety key."""
        m = advisory_message(a, self.params["train_id"], self.get_clock().now().to_msg())
        self.auth.sign(m, self.advisory_key)
        return m

    def _publish(self, a: Advisory) -> None:
        self.adv_pub.publish(self._advisory_msg(a))  # (signed)
        self.advisories += 1
        target = "" if math.isnan(a.target_speed_mps) else f" {a.target_speed_mps * 3.6:.0f} km/h"
        self.get_logger().info(
            f"ADVISORY #{a.sequence} model t {self.decider.model_time:.2f} s: "
            f"{a.level_name}{target}"
            f"{' (latched)' if a.latched else ''}: {a.reason}"
        )

    def _publish_indices(self, resp: TrainResponse) -> None:
        self.idx_pub.publish(
            indices_message(
                self.decider.states,
                train_id=self.params["train_id"],
                limit_set=self.params["limit_set"],
                model_time_s=resp.model_time_s,
                advisory_sequence=self.decider.policy.current.sequence,
                stamp=self.get_clock().now().to_msg(),
            )
        )

    # -- services -----------------------------------------------------------------------------
    def _ack_problem(self, request) -> str:
        """Why an acknowledgement is not taken as the operator's ('' if it is, or the node
        runs unauthenticated): an operator key's tag over the request, a counter above the
        last one of that key (a replay is refused), the operator_id the key's name."""
        if not self.auth.enabled:
            return ""
        assert self.auth.ring is not None
        operators = tuple(self.auth.ring.ids("operator"))
        bad = self.auth.problem(request, expected=operators, channel="acknowledge_stop")
        if bad:
            self.faults.report("~/acknowledge_stop", request.operator_id or "?", bad)
            return f"not authenticated: {bad}"
        name = request.auth_key_id.split(":", 1)[1]
        if request.operator_id != name:
            return f"operator_id {request.operator_id!r} is not the key's operator {name!r}"
        return ""

    def _srv_get(self, request, response):
        with self.lock:
            own = self.params["train_id"]
            if request.train_id and request.train_id != own:
                # never a default-initialised advisory (level 0 reads PROCEED): a STOP that
                # says why, for a client that reads the level and not `valid`
                text = (
                    f"no advisory for train {request.train_id!r} here (this node serves {own!r})"
                )
                response.valid = False
                response.message = text
                response.advisory = not_served_advisory(
                    request.train_id, text, self.get_clock().now().to_msg()
                )
                self.auth.sign(response.advisory, self.advisory_key)
                return response
            response.advisory = self._advisory_msg(self.decider.policy.current)
            response.valid = True  # the node decides from its start (CAUTION, waiting)
            response.message = ""
        return response

    def _srv_ack(self, request, response):
        with self.lock:
            refused = self._ack_problem(request)
            if refused:
                ok, text, adv = False, refused, None
            else:
                ok, text, adv = self.decider.acknowledge(
                    int(request.sequence), request.operator_id, self._now()
                )
            self.get_logger().info(
                f"acknowledge_stop by {request.operator_id!r} for #{request.sequence}: "
                f"{'accepted' if ok else 'refused'}: {text}"
            )
            if adv is not None:
                self._publish(adv)
            response.accepted = ok
            response.message = text
            response.advisory = self._advisory_msg(self.decider.policy.current)
        return response
