"""``simulator`` node: the streaming TSTBI engine on the live (or replayed) seismograph stream.

Subscribes ``GroundMotion`` (all stations) and ``TrainState``; publishes ``TrainResponse`` at
``publish_rate_hz`` of model time. The model is clocked by the samples: it advances, in the
callback of each block, exactly to the newest sample every live station has delivered, so a
replay gives the same responses at any playback speed. Duplicate or out-of-order blocks are
put back in order, invalid ones held as gaps (the engine's gap rule), bad messages counted
per topic and station and said in ``status_detail``. The stations (ids, chainages, sample
rate) come from the same ground-motion scenario the ground_motion node streams
(``scenario``; empty: the default). A believed ``TrainState`` (see
``tstbi_ros.control.train_state``) sets the speed from the current model time on; one that is
not believed is ignored, the last trusted state kept, and the reason said. An unexpected
failure publishes a last response with STATUS_DIVERGED naming it before the node exits 1.
"""

from __future__ import annotations

import threading

from rclpy.node import Node
from tstbi_msgs.msg import GroundMotion, TrainResponse, TrainState

from tstbi_ros.control.train_state import TrainStateCheck
from tstbi_ros.groundmotion.blockcheck import FOUND_INVALID_ON_RECEIPT, is_end_marker
from tstbi_ros.groundmotion.blocktime import BlockClock
from tstbi_ros.groundmotion.scenario import load_layout
from tstbi_ros.groundmotion.station_input import CONFLICT
from tstbi_ros.model.basis import default_modal
from tstbi_ros.model.engine import STATUS_DIVERGED, STATUS_OK, StreamingEngine, load_kernels
from tstbi_ros.model.irregularity import line_irregularity
from tstbi_ros.model.simulation import DEFAULT_DT_S
from tstbi_ros.model.train import build_consist
from tstbi_ros.model.vehicle import max_train_speed_mps
from tstbi_ros.ros.auth import MessageAuth
from tstbi_ros.ros.convert import seconds, stamp_age_s
from tstbi_ros.ros.diagnostics import ERROR, OK, WARN, NodeDiagnostics, Status
from tstbi_ros.ros.faults import InputFaults, guarded
from tstbi_ros.ros.lockstep import Progress, between_nodes
from tstbi_ros.ros.params import (
    APPROACH_LENGTH,
    CARS,
    STATION_INPUT,
    Param,
    declare_parameters,
    positive,
)
from tstbi_ros.ros.qos import RELIABLE_DEEP
from tstbi_ros.ros.writers import describe_writers, writer_seq

PARAMS = [
    Param("scenario", "", "ground-motion scenario TOML giving the stations; empty: default"),
    Param("ground_motion_topic", "/ground_motion", "GroundMotion topic"),
    Param("train_state_topic", "/train_state", "TrainState topic"),
    Param("response_topic", "/train_response", "TrainResponse topic"),
    Param("train_id", "T1", "train id"),
    CARS,
    Param("start_m", -5.0, "leading-axle chainage at model time 0 (m)"),
    APPROACH_LENGTH,
    Param("speed_kmh", 300.0, "speed until a TrainState says otherwise (km/h)", positive),
    Param("irregularity", "low", "track irregularity: low, high or none"),
    Param("irregularity_seed", 1, "seed of the irregularity sample"),
    Param("uniform", False, "every support takes the first station's motion"),
    Param("dt_s", DEFAULT_DT_S, "model time step (s); must divide the sample interval", positive),
    Param("publish_rate_hz", 100.0, "TrainResponse rate in model time (Hz)", positive),
    Param("station_timeout_s", 0.5, "a station this far behind the others is stale (s)", positive),
    *STATION_INPUT,
    Param("train_state_max_age_s", 0.5, "a TrainState stamped longer ago is stale (s)", positive),
    Param(
        "ground_motion_max_age_s",
        2.0,
        "a GroundMotion block stamped longer ago (or further in the future) is not used (s)",
        positive,
    ),
    Param("keys_dir", "", "key folder: verify the GroundMotion blocks; empty: unauthenticated"),
    Param("exit_at_end", False, "finish when every station has ended its stream"),
    Param("lockstep", False, "lockstep replay: report progress, TrainState ages not checked"),
]


class SimulatorNode(Node):
    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)

    REALTIME_PRIORITY = 20  # see nodes.raise_priority: the model keeps pace with the samples

    def __init__(self, node_name: str = "simulator", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_parameters(self, PARAMS)
        scenario = load_layout(p["scenario"] or None)
        self.consist = build_consist(p["cars"] or None)
        modal = default_modal(None, None, p["approach_length_m"] or None)
        irr = None
        if p["irregularity"] != "none":
            irr = line_irregularity(
                modal.structure.line_x_m[-1],
                p["start_m"],
                level=p["irregularity"],
                seed=p["irregularity_seed"],
            )
        every = max(1, round(1.0 / (p["publish_rate_hz"] * p["dt_s"])))
        stations = [(s.station_id, s.chainage_m) for s in scenario.stations]
        engine_args = dict(
            start_m=p["start_m"],
            speed_mps=p["speed_kmh"] / 3.6,
            irregularity=irr,
            uniform=p["uniform"],
            dt_s=p["dt_s"],
            station_timeout_s=p["station_timeout_s"],
            output_every=every,
            reorder_window_s=p["reorder_window_s"],
            recovery_hold_s=p["recovery_hold_s"],
        )
        # the kernels loaded (compiled, on an empty cache) before the node subscribes: the
        # ground-motion node waits for its subscribers, so the stream does not begin early
        load_kernels(modal, self.consist, stations, scenario.sample_rate_hz, **engine_args)
        self.engine = StreamingEngine(
            modal, self.consist, stations, scenario.sample_rate_hz, **engine_args
        )
        self.max_speed_mps = max_train_speed_mps()
        self.train_check = TrainStateCheck(
            p["train_id"],
            max_speed_mps=self.max_speed_mps,
            max_age_s=p["train_state_max_age_s"],
        )
        self.block_clock = BlockClock(scenario.sample_rate_hz, p["ground_motion_max_age_s"])
        self.auth = MessageAuth(p["keys_dir"])
        log = self.get_logger()
        (log.info if self.auth.enabled else log.warning)(self.auth.describe())
        self.gm_writers = ""
        self.faults = InputFaults(self.get_logger())
        self.train_problem = ""
        self.ended: set[str] = set()
        self.n_stations = len(scenario.stations)
        self.static = self.consist.static_wheel_loads()
        self.progress = Progress(
            self,
            p["lockstep"],
            (p["ground_motion_topic"], p["train_state_topic"]),
            (p["response_topic"],),
            lambda: self.engine.model_time_s,
        )
        self.pub = self.progress.publisher(
            self.create_publisher(
                TrainResponse, p["response_topic"], between_nodes(RELIABLE_DEEP, p["lockstep"])
            )
        )
        from_train = between_nodes(100, p["lockstep"])
        for cls, topic, callback, depth in (
            (GroundMotion, p["ground_motion_topic"], self._on_block, RELIABLE_DEEP),
            (TrainState, p["train_state_topic"], self._on_train, from_train),
        ):
            self.progress.subscription(cls, topic, guarded(self, topic, callback), depth)
        self.published = 0
        self.error: BaseException | None = None
        self.finished = threading.Event()
        self.diagnostics = NodeDiagnostics(self, "TSTBI model", self._diagnostic_status)
        self.get_logger().info(
            f"{len(self.consist.kinds)} cars, {modal.n_modes} modes, stations "
            f"{', '.join(s.station_id for s in scenario.stations)}; responses every "
            f"{every * p['dt_s'] * 1e3:g} ms of model time"
            + ("; lockstep replay" if p["lockstep"] else "")
        )
        self.progress.report()

    def _diagnostic_status(self) -> Status:
        """Health for /diagnostics: the model's status (OK, DEGRADED input, DIVERGED)."""
        e = self.engine
        values: dict[str, object] = {
            "model_time_s": e.model_time_s,
            "responses": self.published,
            "stations_ended": len(self.ended),
            "bad_messages": self.faults.summary() or "none",
        }
        values["authentication"] = self.auth.describe()
        conflicts = e.station_conflicts()
        if e.status == STATUS_DIVERGED:
            return ERROR, f"model diverged: {e.detail}", values
        if conflicts:
            values["ground_motion_writers"] = self.gm_writers
            return (
                ERROR,
                f"ground motion from two writers: {'; '.join(conflicts)} (writers of "
                f"{self.params['ground_motion_topic']}: {self.gm_writers})",
                values,
            )
        if e.status != STATUS_OK:
            return WARN, f"degraded input: {e.detail}", values
        if self.train_problem:
            return WARN, self.train_problem, values
        if self.faults.counts:
            return WARN, f"bad messages: {self.faults.summary()}", values
        if not self.auth.enabled:
            return WARN, f"integrating on complete input; {self.auth.describe()}", values
        return OK, "integrating on complete input", values

    def _on_train(self, msg: TrainState) -> None:
        # lockstep: stamped with model time, applied at the step's end
        age = 0.0 if self.params["lockstep"] else stamp_age_s(self, msg.header.stamp)
        problem = self.train_check.check(
            msg.train_id, msg.chainage_m, msg.speed_mps, msg.model_time_s, age
        )
        if problem:
            self.train_problem = f"TrainState not believed ({problem}): last trusted state kept"
            self.faults.report(self.params["train_state_topic"], msg.train_id or "?", problem)
            return
        self.train_problem = ""
        self.engine.set_train_speed(self.engine.model_time_s, float(msg.speed_mps))

    def _on_block(self, msg: GroundMotion, info) -> None:
        e = self.engine
        topic = self.params["ground_motion_topic"]
        sid = msg.station_id
        bad_tag = self.auth.problem(msg, expected=f"station:{sid}", channel=topic)
        if bad_tag:  # a writer without the station's key: another writer
            self._conflict(sid, f"a block whose tag does not verify: {bad_tag}")
            return
        if not is_end_marker(msg):  # (an end marker has no samples to offer)
            quality, detail = int(msg.quality), msg.quality_detail
            when = self.block_clock.problem(
                sid,
                int(msg.first_sample_index),
                seconds(msg.first_sample_time),
                None if self.params["lockstep"] else stamp_age_s(self, msg.header.stamp),
            )
            if when:  # not used: the gap rule, the station not trusted for the hold
                quality, detail = FOUND_INVALID_ON_RECEIPT, when
            e.add_block(  # (the arrays as they came: their lengths are checked first)
                sid,
                int(msg.first_sample_index),
                msg.accel_y,
                msg.accel_z,
                x=msg.accel_x,
                sample_rate_hz=float(msg.sample_rate_hz),
                quality=quality,
                quality_detail=detail,
                writer_seq=writer_seq(info),
            )
            offer = e.last_offer
            if offer is not None and offer.kind == CONFLICT:
                self._conflict(sid, offer.problem, noted=True)
            elif offer is not None and offer.bad:
                self.faults.report(topic, sid or "?", offer.problem)
        if msg.end_of_stream and msg.station_id in e.station_index:
            e.end_station(msg.station_id)
            self.ended.add(msg.station_id)
        for out in e.advance():
            self._publish(out)
        if e.status == STATUS_DIVERGED:
            self._publish(e.sim.last)
        if self.params["exit_at_end"] and len(self.ended) == self.n_stations:
            self.finished.set()

    def _conflict(self, station_id: str, text: str, noted: bool = False) -> None:
        """A second writer for ``station_id``: counted with the writers the graph lists; the
        station not trusted for the hold (``noted``: the engine found it itself)."""
        topic = self.params["ground_motion_topic"]
        self.gm_writers = describe_writers(self, topic)
        self.faults.report(topic, station_id or "?", f"{text} (writers: {self.gm_writers})")
        if not noted:
            self.engine.note_conflict(station_id, text)

    def fail_safe(self, text: str) -> None:
        """A last response that no receiver can take as valid: STATUS_DIVERGED, the cause."""
        self.engine.fail(f"simulator failed: {text}")
        last = getattr(self.engine.sim, "last", None)
        if last is not None:
            self._publish(last)
            return
        msg = TrainResponse()  # nothing integrated yet: a response without values
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.train_id = self.params["train_id"]
        msg.status = TrainResponse.STATUS_DIVERGED
        msg.status_detail = self.engine.detail
        self.pub.publish(msg)

    def _publish(self, out) -> None:
        e = self.engine
        msg = TrainResponse()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "line"
        msg.train_id = self.params["train_id"]
        msg.model_time_s = float(out.t_s)
        msg.train_chainage_m = float(out.front_m)
        msg.speed_mps = float(e.path.speed(out.t_s))
        msg.n_cars = len(self.consist.kinds)
        msg.n_wheelsets = self.consist.n_wheelsets
        msg.wheel_vertical_force_n = out.p_n
        msg.wheel_lateral_force_n = out.q_n
        msg.wheel_static_load_n = self.static
        msg.wheel_contact = out.contact.tolist()
        msg.wheelset_lateral_force_n = out.h_n
        ev = out.evaluated
        msg.force_lowpass_hz = ev.lowpass_hz
        msg.sliding_window_m = ev.window_m
        msg.wheel_load_floor = ev.wheel_load_floor
        msg.derailment_factor_2m = ev.derailment_factor
        msg.derailment_factor_2m_peak = ev.derailment_factor_peak
        msg.wheel_unloading_lp = ev.wheel_unloading
        msg.wheel_unloading_lp_peak = ev.wheel_unloading_peak
        msg.wheelset_lateral_force_2m_n = ev.wheelset_lateral_force_n
        msg.wheelset_lateral_force_2m_peak_n = ev.wheelset_lateral_force_peak_n
        msg.wheel_climbing = ev.climbing.tolist()
        msg.carbody_accel_lateral_mps2 = out.carbody_acc_y
        msg.carbody_accel_vertical_mps2 = out.carbody_acc_z
        msg.girder_midspan_disp_vertical_m = out.girder_mid_z_m
        msg.girder_midspan_disp_lateral_m = out.girder_mid_y_m
        msg.girder_midspan_accel_vertical_mps2 = out.girder_mid_acc_z
        msg.girder_midspan_accel_lateral_mps2 = out.girder_mid_acc_y
        msg.status = int(e.status)
        details = [e.detail] if e.detail else []
        if self.train_problem:
            details.append(self.train_problem)
        if self.faults.counts:
            details.append(f"bad messages: {self.faults.summary()}")
        if e.dropped:
            details.append(f"{e.dropped} blocks dropped (duplicate or late)")
        msg.status_detail = "; ".join(details)
        self.pub.publish(msg)
        self.published += 1
