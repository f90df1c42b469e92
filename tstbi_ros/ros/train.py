"""``train`` node: emulates train control. Publishes ``TrainState`` (chainage, speed,
acceleration) and applies ``SpeedAdvisory`` with realistic braking (see
``tstbi_ros.control.braking``), clocked by the model time of the ``TrainResponse`` stream;
``open_loop:=true`` keeps the speed constant. ``lockstep:=true`` (replays, see
``tstbi_ros.ros.lockstep``): clocked by the safety node's ``SafetyIndices`` instead, each
advisory applied at the model time of the first indices that name it, TrainState stamped with
model time.

Fail-safe: an advisory it cannot understand (unknown level, a REDUCE_SPEED target that is not
a speed) is taken as STOP; so is the loss of the advisory's publisher - the safety node's
writer offers liveliness with a lease of ``ros.qos.ADVISORY_LEASE_S`` (1 s), and when no live
writer is left (the node exited, or was killed and missed its lease) the train brakes to a stop.
In lockstep the writer offers no lease (a replay knows no wall clock): only its going counts.
"""

from __future__ import annotations

import math

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from tstbi_msgs.msg import SafetyIndices, SpeedAdvisory, TrainResponse, TrainState

from tstbi_ros.control.braking import STOP, BrakingParams, TrainControl, default_braking
from tstbi_ros.ros.auth import MessageAuth
from tstbi_ros.ros.convert import time_msg, train_state_message
from tstbi_ros.ros.diagnostics import ERROR, OK, WARN, NodeDiagnostics, Status
from tstbi_ros.ros.faults import InputFaults, guarded
from tstbi_ros.ros.lockstep import Progress, between_nodes
from tstbi_ros.ros.params import Param, declare_parameters, non_negative, positive
from tstbi_ros.ros.qos import ADVISORY_QOS, LOCKSTEP_ADVISORY_QOS

_BRAKING = default_braking()  # data/control/braking.toml: the look-ahead assumes the same

PARAMS = [
    Param("train_id", "T1", "train id"),
    Param("start_m", -5.0, "leading-axle chainage at model time 0 (m)"),
    Param("speed_kmh", 300.0, "initial speed (km/h)", positive),
    Param(
        "service_brake_mps2",
        _BRAKING.service_mps2,
        "service braking deceleration (m/s^2; default: data/control/braking.toml)",
        positive,
    ),
    Param(
        "emergency_brake_mps2",
        _BRAKING.emergency_mps2,
        "emergency braking deceleration (m/s^2; default: data/control/braking.toml)",
        positive,
    ),
    Param(
        "brake_delay_s",
        _BRAKING.delay_s,
        "advisory to full braking effort (s; default: data/control/braking.toml)",
        non_negative,
    ),
    Param("open_loop", False, "keep the speed constant whatever is advised"),
    Param("state_period_s", 0.05, "TrainState every this much model time (s)", positive),
    Param("advisory_topic", "/speed_advisory", "SpeedAdvisory topic"),
    Param("response_topic", "/train_response", "TrainResponse topic"),
    Param("train_state_topic", "/train_state", "TrainState topic"),
    Param("indices_topic", "/safety_indices", "SafetyIndices topic (the clock in lockstep)"),
    Param("lockstep", False, "lockstep replay: clocked by SafetyIndices, progress reported"),
    Param(
        "keys_dir",
        "",
        "key folder: verify the safety node's SpeedAdvisories; empty: unauthenticated (said)",
    ),
]


class TrainNode(Node):
    PARAMETERS = PARAMS  # what it declares (the launcher checks launch files with it)

    def __init__(self, node_name: str = "train", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_parameters(self, PARAMS)
        self.control = TrainControl(
            BrakingParams(
                p["service_brake_mps2"],
                p["emergency_brake_mps2"],
                p["brake_delay_s"],
                p["open_loop"],
            ),
            p["start_m"],
            p["speed_kmh"] / 3.6,
        )
        lockstep = p["lockstep"]
        clock_topic = p["indices_topic"] if lockstep else p["response_topic"]
        self.progress = Progress(
            self,
            lockstep,
            (p["advisory_topic"], clock_topic),
            (p["train_state_topic"],),
            lambda: self.control.t,
        )
        self.pub = self.progress.publisher(
            self.create_publisher(TrainState, p["train_state_topic"], between_nodes(100, lockstep))
        )
        self.faults = InputFaults(self.get_logger())
        self.auth = MessageAuth(p["keys_dir"])
        log = self.get_logger()
        (log.info if self.auth.enabled else log.warning)(self.auth.describe())
        self.error: BaseException | None = None
        self.advisory_writers = 0
        self._pending_advisories: list[tuple[int, int, float, str]] = []  # lockstep
        self._clock_queue: list[tuple[float, int]] = []  # lockstep: (model time, advisory)
        self._newest_advisory = 0
        topic = p["advisory_topic"]
        self.progress.subscription(
            SpeedAdvisory,
            topic,
            guarded(self, topic, self._on_advisory),
            LOCKSTEP_ADVISORY_QOS if lockstep else ADVISORY_QOS,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness),
        )
        if lockstep:
            self.progress.subscription(
                SafetyIndices,
                clock_topic,
                guarded(self, clock_topic, self._on_indices),
                between_nodes(1000, lockstep),
            )
        else:
            self.create_subscription(
                TrainResponse,
                clock_topic,
                guarded(self, clock_topic, self._on_response),
                1000,
            )
        self._next_state_t = 0.0
        self.fail_safe_reason = ""
        self.diagnostics = NodeDiagnostics(self, "train", self._diagnostic_status)
        self.get_logger().info(
            f"train {p['train_id']}: {p['speed_kmh']:g} km/h from {p['start_m']:g} m, "
            + (
                "open loop (constant speed)"
                if p["open_loop"]
                else f"braking {p['service_brake_mps2']:g} / {p['emergency_brake_mps2']:g} m/s^2 "
                f"after {p['brake_delay_s']:g} s"
            )
            + ("; lockstep replay" if lockstep else "")
        )
        self.progress.report()

    def _on_liveliness(self, info) -> None:
        self.advisory_writers = info.alive_count
        if info.alive_count == 0 and info.alive_count_change < 0:
            self.fail_safe("the safety node's advisory publisher is lost (liveliness)")

    def _diagnostic_status(self) -> Status:
        """Health for /diagnostics: ERROR once braking on its own (fail-safe), WARN without
        a live advisory publisher or on bad messages."""
        c = self.control
        values: dict[str, object] = {
            "speed_kmh": c.v * 3.6,
            "chainage_m": c.x,
            "advised_level": c.level,
            "model_time_s": c.t,
            "bad_messages": self.faults.summary() or "none",
        }
        if self.fail_safe_reason:
            return ERROR, f"braking to a stop on its own: {self.fail_safe_reason}", values
        if self.advisory_writers == 0:
            return WARN, "no live advisory publisher (safety node)", values
        if self.faults.counts:
            return WARN, f"bad messages: {self.faults.summary()}", values
        return OK, f"running at {c.v * 3.6:.0f} km/h", values

    def fail_safe(self, text: str) -> None:
        """Brake to a stop: nothing tells this train what is safe any more."""
        self.fail_safe_reason = text
        if self.control.level != STOP:
            self.control.advise(self.control.t, STOP, 0.0)
        self.get_logger().error(
            f"model t {self.control.t:.2f} s, {self.control.v * 3.6:.1f} km/h: {text}: STOP"
        )

    def _on_advisory(self, msg: SpeedAdvisory) -> None:
        if msg.train_id and msg.train_id != self.params["train_id"]:
            return
        level, target = int(msg.level), float(msg.target_speed_mps)
        problem = self.auth.problem(
            msg,
            expected=f"safety:{self.params['train_id']}",
            channel=self.params["advisory_topic"],
        )
        if problem:  # not the safety node's: nothing tells this train what is safe
            self.faults.report(self.params["advisory_topic"], msg.train_id or "?", problem)
            self.fail_safe(f"advisory #{msg.sequence} not authenticated ({problem})")
            return
        elif level not in (
            SpeedAdvisory.PROCEED,
            SpeedAdvisory.CAUTION,
            SpeedAdvisory.REDUCE_SPEED,
            SpeedAdvisory.STOP,
        ):
            problem = f"unknown level {level}"
        elif level == SpeedAdvisory.REDUCE_SPEED and not (
            math.isnan(target) or (math.isfinite(target) and target >= 0)
        ):
            problem = f"REDUCE_SPEED target {target} m/s is not a speed"
        if problem:
            self.faults.report(self.params["advisory_topic"], msg.train_id or "?", problem)
            self.fail_safe(f"advisory #{msg.sequence} not understood ({problem})")
            return
        if self.params["lockstep"]:  # applied at the model time of the indices that name it
            self._newest_advisory = max(self._newest_advisory, int(msg.sequence))
            self._pending_advisories.append((int(msg.sequence), level, target, msg.reason))
            self._run_clock()
            return
        self._apply(int(msg.sequence), level, target, msg.reason)

    def _apply(self, sequence: int, level: int, target: float, reason: str) -> None:
        self.control.advise(self.control.t, level, target)
        text = "" if math.isnan(target) else f" to {target * 3.6:.0f} km/h"
        self.get_logger().info(
            f"model t {self.control.t:.2f} s, {self.control.v * 3.6:.1f} km/h: advisory "
            f"#{sequence} level {level}{text}: {reason}"
        )

    def _on_indices(self, msg: SafetyIndices) -> None:
        self._clock_queue.append((float(msg.model_time_s), int(msg.advisory_sequence)))
        self._run_clock()

    def _run_clock(self) -> None:
        """Lockstep: advance through the queued indices whose advisory has arrived; at each,
        the advisories up to the one it names are applied at its model time."""
        while self._clock_queue and self._clock_queue[0][1] <= self._newest_advisory:
            t, sequence = self._clock_queue.pop(0)
            self._advance(t)
            due = [a for a in self._pending_advisories if a[0] <= sequence]
            self._pending_advisories = [a for a in self._pending_advisories if a[0] > sequence]
            for a in sorted(due):
                self._apply(*a)

    def _on_response(self, msg: TrainResponse) -> None:
        self._advance(float(msg.model_time_s))

    def _advance(self, t: float) -> None:
        if not math.isfinite(t) or t <= self.control.t:
            return
        self.control.advance(t)
        if t + 1e-9 >= self._next_state_t:
            self._next_state_t = t + self.params["state_period_s"]
            self._publish(t)

    def _publish(self, t: float) -> None:
        c = self.control
        # in a lockstep replay the stamp is the model's clock, live the wall clock
        stamp = time_msg(t) if self.params["lockstep"] else self.get_clock().now().to_msg()
        self.pub.publish(
            train_state_message(
                train_id=self.params["train_id"],
                chainage_m=c.x,
                speed_mps=c.v,
                accel_mps2=c.a,
                model_time_s=t,
                braking=c.p,
                stamp=stamp,
            )
        )
