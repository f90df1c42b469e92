"""The safety decision loop, once, without ROS: what the safety node knows of its inputs, the
conditions they raise and the advisory policy over them. The safety node drives it from its
callbacks on the wall clock; ``tstbi closed-loop`` drives it from the model, on model time,
so "the closed loop decides as the pipeline" holds by construction.

Every input comes with ``now``, the driver's clock (s): ages, silences and alert lifetimes are
measured on it. The indices, the hold times and the look-ahead period run on model time.
Nothing it cannot trust reads as PROCEED: before the first trusted response, and whenever an
input is missing, stale, NaN or inconsistent, the fail-safe conditions of the policy hold
(``triggers.health_conditions``); an alert not yet assessed holds PROCEED back
(``triggers.assessment_conditions``). With an instant table (``safety/instant.py``) an alert
gets the table's REDUCE_SPEED target at once, until the first what-if answer begun after it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from tstbi_ros.codes import ResponseStatus
from tstbi_ros.control.braking import BrakingParams
from tstbi_ros.groundmotion.pwave import (
    PWaveConfig,
    PWaveEstimate,
    default_pwave_config,
    farther_bound_m,
    pga_at_mps2,
    s_wave_at_site_s,
    s_wave_delay_s,
    stands,
)
from tstbi_ros.groundmotion.station_input import CONFLICT, Offer
from tstbi_ros.groundmotion.units import STANDARD_GRAVITY_MPS2
from tstbi_ros.safety.advisory import Advisory, AdvisoryPolicy, Condition
from tstbi_ros.safety.arrivals import ArrivalWatch
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import BridgeDrive, IndexState, ResponseSample, SafetyMonitor
from tstbi_ros.safety.instant import InstantAdvice
from tstbi_ros.safety.policy import CAUTION, PolicyConfig
from tstbi_ros.safety.triggers import (
    AlertSeen,
    Health,
    alert_arrival_s,
    alert_conditions,
    assessment_conditions,
    health_conditions,
    index_conditions,
    instant_conditions,
    lookahead_conditions,
    unsafe_reason,
)

if TYPE_CHECKING:
    from tstbi_ros.randomvib.table import InstantAnswer

TRAIN_PROBLEM_HOLD_S = 2.0  # a TrainState problem is held this long (driver's clock)
DRIVE_STEP_S = 0.05  # the recorded ground motion ahead, for the reliability: in steps of this


@dataclass(frozen=True)
class LookaheadRequest:
    """A target-speed search the decider asks for: at model time ``t_s``, the leading axle at
    ``chainage_m``, at ``speed_mps``; ``standing_mps`` the look-ahead's target in force (NaN:
    none yet); ``braking`` the rates the what-ifs follow."""

    t_s: float
    chainage_m: float
    speed_mps: float
    standing_mps: float = math.nan
    braking: BrakingParams | None = None  # the train's, as its TrainStates say; None: packaged
    forecast_floor_mps2: float = 0.0  # a P-wave prediction's bound at the bridge, while it stands


@dataclass(frozen=True)
class ResponseOutcome:
    """What became of a model response: ``problem`` why it was not trusted ('' when it
    was); ``evaluated`` its indices computed (trusted, and a limit set to apply);
    ``lookahead`` the target-speed search to start now, if one is due (the decider counts
    the look-ahead busy until :meth:`Decider.lookahead_result` or
    :meth:`Decider.lookahead_failed`)."""

    problem: str = ""
    evaluated: bool = False
    lookahead: LookaheadRequest | None = None


class Decider:
    """The decision loop. ``clock`` maps the sample time an input carries (s) to the
    driver's clock (the node: the wall clock live, the sample clock in lockstep; the closed
    loop: model time itself); ``bridge_end_m`` places the stations for an alert's arrival."""

    def __init__(
        self,
        cfg: PolicyConfig,
        records: StationRecords,
        monitor: SafetyMonitor | None,
        *,
        limit_error: str = "",
        lookahead_available: bool = False,
        instant: InstantAdvice | None = None,
        bridge_end_m: float = math.inf,
        support_x_m: np.ndarray | None = None,
        clock: Callable[[float], float] = float,
        pwave: PWaveConfig | None = None,
    ) -> None:
        self.cfg = cfg
        self.pwave = pwave or default_pwave_config()  # the prediction's model and its bound
        self.bridge_end_m = bridge_end_m
        self.support_x_m = support_x_m  # where the ground drives the reliability's forecast
        self._drive_ahead: tuple[int, np.ndarray | None, str] | None = None  # step, drive, why
        self.clock = clock
        self.records = records
        if support_x_m is not None:
            sites = records.nearest_stations(support_x_m)
        else:
            sites = tuple(i for i, c in enumerate(records.chainages) if 0.0 <= c <= bridge_end_m)
        self.arrivals = ArrivalWatch(records, self.pwave, sites)  # S picked, bridge quiet
        self.monitor = monitor  # None: no limit set (the limit error is said)
        self.limit_error = limit_error
        self.lookahead_available = lookahead_available
        self.instant = instant  # the PEM table's target at an alert, until the what-ifs answer
        self.instant_held: InstantAnswer | None = None  # its strictest answer in this event
        self.speed_mps = math.nan  # of the last trusted response
        self.model_time = 0.0
        self.last_response_at = math.nan
        self.last_model_time = -math.inf  # of the last trusted response
        self.response_status = int(ResponseStatus.OK)
        self.response_detail = ""
        self.response_problem = ""
        self.gm_last_at: dict[str, float] = {}
        self.gm_ended: set[str] = set()
        self.alerts: list[tuple[float, AlertSeen]] = []
        self.train_problem = ""
        self.train_problem_at = -math.inf
        self.last_train_at = math.nan
        self.states: list[IndexState] = []
        self.index_conds: list[Condition] = []
        self.target_mps = math.nan  # from the look-ahead; lowest so far in this event
        self.current_unsafe = ""  # the last look-ahead's verdict on the current speed
        self.lookahead_since = -math.inf  # driver's clock: start of the newest answered search
        self.last_lookahead_t = -math.inf  # model time of the last search asked for
        self.lookahead_pga = 0.0  # the recorded peak when the last search was asked for
        self.lookahead_busy = False
        self.last_conflict_at = -math.inf  # driver's clock: a station with two writers seen
        self.train_braking: BrakingParams | None = None  # as the train says; None: packaged
        self.policy = AdvisoryPolicy(cfg.indices.hold_s, self._conditions(-math.inf)[0])

    # -- inputs -------------------------------------------------------------------------------
    def response(
        self,
        sample: ResponseSample,
        now: float,
        *,
        status: int = ResponseStatus.OK,
        detail: str = "",
        problem: str = "",
    ) -> ResponseOutcome:
        """A model response (``problem``: what the driver found wrong with its envelope, e.g. a
        stale stamp): trusted or not, evaluated, and the look-ahead search due, if any."""
        self.last_response_at = now
        self.response_status, self.response_detail = int(status), detail
        problem = problem or sample.problem()
        if not problem and sample.t_s <= self.last_model_time:
            problem = (
                f"model_time_s {sample.t_s} s does not advance (last {self.last_model_time} s)"
            )
        self.response_problem = problem
        if problem or status == ResponseStatus.DIVERGED:
            self.index_conds = []
            return ResponseOutcome(problem)
        self.speed_mps = sample.speed_mps  # (checked finite by problem())
        self.last_model_time = self.model_time = sample.t_s
        if self.monitor is None:
            self.index_conds = []
            return ResponseOutcome()
        self._expire_alerts(now)
        try:
            self.states = self.monitor.update(sample, self._bridge_drive(sample))
        except ValueError as exc:  # sizes changed, irregular sampling: not trusted
            self.response_problem = str(exc)
            self.index_conds = []
            return ResponseOutcome(self.response_problem)
        self.index_conds = index_conditions(
            self.states, self.cfg, self.target_mps, self.alert_reached()
        )
        request = self._lookahead_due(sample, now)
        if request is not None:
            self.lookahead_busy = True
        return ResponseOutcome("", True, request)

    def ground_block(
        self,
        station_id: str,
        first_index: int,
        x,
        y,
        z,
        *,
        end_of_stream: bool = False,
        **offer,
    ) -> Offer:
        """A GroundMotion block offered to the records (``offer``: the records' keywords -
        rate, quality, writer sequence); a block that contradicts one kept is a conflict.
        The station is live while its blocks are taken, on the clock of its newest sample."""
        got = self.records.add(station_id, first_index, x, y, z, **offer)
        n = len(y) if got.accepted else 0
        now = self.clock((first_index + n) / self.records.fs)
        if got.kind == CONFLICT:
            self.conflict(station_id, got.problem, now, noted=True)
        self.ground(station_id, got.accepted, end_of_stream, now)
        return got

    def ground(self, station_id: str, accepted: bool, ended: bool, now: float) -> None:
        """A GroundMotion block was offered to ``records`` (by the driver): a station is live
        only while its blocks are taken."""
        if station_id not in self.records.ids:
            return  # an unknown station says nothing about the known ones
        if accepted:
            self.gm_last_at[station_id] = now
        if ended:
            self.records.end_station(station_id)
            self.gm_ended.add(station_id)

    def alert(
        self,
        trigger: str,
        station_id: str,
        pga_mps2: float,
        jma_intensity: float,
        fired_model_s: float,
        now: float,
        prediction: PWaveEstimate | None = None,
        p_onset_before_s: float = math.nan,
    ) -> AlertSeen:
        """An earthquake alert from ``station_id``, fired at model time ``fired_model_s``
        (NaN: unknown), received at ``now``: its motion reaches the bridge at the time
        :func:`~tstbi_ros.safety.triggers.alert_arrival_s` gives from the stations' places.
        ``prediction``: the station's P-wave prediction, its P onset ``p_onset_before_s``
        before the trigger."""
        i = self.records.ids.index(station_id) if station_id in self.records.ids else None
        arrival = math.nan
        if i is None:  # a station not in the layout: its time means nothing here (at once)
            fired_model_s = math.nan
        elif math.isfinite(fired_model_s):
            delays = None if self.records.delays is None else tuple(self.records.delays)
            arrival = alert_arrival_s(
                fired_model_s, i, tuple(self.records.chainages), delays, self.bridge_end_m
            )
        onset = fired_model_s - p_onset_before_s if prediction is not None else math.nan
        seen = AlertSeen(
            trigger,
            station_id,
            pga_mps2,
            jma_intensity,
            arrival,
            now,
            fired_model_s,
            prediction,
            onset,
        )
        self.alert_seen(seen)
        return seen

    def alert_seen(self, alert: AlertSeen) -> None:
        """An alert whose arrival is known (``alert.received_s`` on the driver's clock)."""
        self.alerts.append((alert.received_s, alert))

    def train_state(self, problem: str, now: float, braking: BrakingParams | None = None) -> None:
        """A TrainState, believed ('' ) or not (the problem); ``braking``: the rates it says
        its train applies (the look-ahead's what-ifs take them)."""
        if problem:
            self.train_problem, self.train_problem_at = problem, now
        else:
            self.last_train_at = now
            self.train_braking = braking

    def lookahead_failed(self) -> None:
        """The search asked for failed (the driver reports it): another may be asked for."""
        self.lookahead_busy = False

    def lookahead_result(self, target_mps: float, tried: list, started_at: float) -> None:
        """A search has answered (``started_at``: when it began, on the driver's clock)."""
        self.lookahead_busy = False
        self.target_mps = (
            target_mps if math.isnan(self.target_mps) else min(self.target_mps, target_mps)
        )
        self.current_unsafe = unsafe_reason(tried, target_mps)
        self.lookahead_since = started_at
        self.index_conds = index_conditions(
            self.states, self.cfg, self.target_mps, self.alert_reached()
        )

    def fail(self, text: str) -> Advisory | None:
        """The safety loop's own unexpected failure: the configured level (STOP, latched)."""
        level = self.cfg.fail_safe.safety_failed
        return self.policy.update(
            self.model_time, [Condition(level, level, "safety_failed", text)]
        )

    def conflict(self, station_id: str, text: str, now: float, noted: bool = False) -> None:
        """The driver found a second writer for ``station_id`` (a message whose tag does not
        verify, another writer's block): the station is not trusted for the recovery hold.
        ``noted``: the records found it themselves (a block that contradicts one kept)."""
        if not noted:
            self.records.note_conflict(station_id, text)
        self.last_conflict_at = now

    def acknowledge(self, sequence: int, operator: str, now: float):
        """Dispatch acknowledges a latched STOP: (accepted, message, new advisory or None).
        Refused while a station has two writers, or had within ``conflict_refuses_ack_s``:
        whose ground motion has subsided is not known."""
        rel = self.cfg.stop_release
        if self.records.conflicts():
            self.last_conflict_at = now
        since = now - self.last_conflict_at
        cfg_s = self.cfg.fail_safe.conflict_refuses_ack_s
        if since < cfg_s:
            which = "; ".join(f"{s}: {w}" for s, w in sorted(self.records.conflicts().items()))
            return self.policy.acknowledge(
                sequence,
                False,
                "",
                operator,
                refused=f"a second writer of ground motion was seen {since:.1f} s ago"
                + (f" ({which})" if which else "")
                + f"; whether the ground has subsided is not known until {cfg_s:.0f} s "
                "without one",
            )
        subsided, why = self.records.subsided(rel.quiet_window_s, rel.subsided_pga_mps2)
        return self.policy.acknowledge(sequence, subsided, why, operator)

    # -- decisions ----------------------------------------------------------------------------
    def decide(self, now: float) -> Advisory | None:
        """The new advisory if the conditions at ``now`` change it, else None."""
        return self.policy.update(self.model_time, self._conditions(now))

    def _lookahead_due(self, sample: ResponseSample, now: float) -> LookaheadRequest | None:
        """Search the target speed ahead of need: while an alert is active or an index stands
        at CAUTION or above, so that a REDUCE_SPEED finds its target ready (or soon); at most
        one search per ``period_s`` of model time, except that a search is asked for again as
        soon as one is free when the largest horizontal acceleration recorded at any station
        has grown by ``research_growth`` (a fraction) since the last search was asked for (on
        top of the periodic ones, whose schedule it leaves as it is): the target follows the
        motion as it is recorded, not its first second; none under a
        latched STOP (nothing to change until dispatch acknowledges) or while one runs."""
        if not self.lookahead_available or self.lookahead_busy or self.policy.current.latched:
            return None
        self._expire_alerts(now)
        concern = any(c.level >= CAUTION and c.cause != "waiting" for c in self.index_conds)
        if not (concern or self.alerts):
            return None
        pga = self.records.peak_horizontal_mps2()
        grown = pga >= (1.0 + self.cfg.lookahead.research_growth) * self.lookahead_pga > 0.0
        periodic = sample.t_s - self.last_lookahead_t >= self.cfg.lookahead.period_s
        if not (periodic or grown):
            return None
        if periodic:  # a search for grown motion comes on top: it does not shift the period
            self.last_lookahead_t = sample.t_s
        self.lookahead_pga = pga
        return LookaheadRequest(
            sample.t_s,
            sample.chainage_m,
            sample.speed_mps,
            self.target_mps,
            self.train_braking,
            self.predicted_bound()[0],
        )

    def _bridge_drive(self, sample: ResponseSample) -> BridgeDrive | None:
        """The ground motion at the bridge for the indices' reliability (None: no supports
        given, the estimates stay stationary); during an alert (reached on the sample clock)
        the recorded motion over the rest of the crossing, and the monitor's baseline frozen
        at its start, released when every alert has ended."""
        if self.support_x_m is None or self.monitor is None:
            return None
        reached = self.alert_reached()
        if reached and not self.monitor.in_alert:
            self.monitor.alert_began()
        elif not self.alerts and self.monitor.in_alert:
            self.monitor.alert_ended()
        now_sq = self.records.drive_at(sample.t_s, self.support_x_m)
        if not reached:
            return BridgeDrive(now_sq)
        step = math.floor(sample.t_s / DRIVE_STEP_S)  # read once per step of model time
        cached = self._drive_ahead
        if cached is None or cached[0] != step:
            left = self.monitor.remaining_s(sample.chainage_m, sample.speed_mps)
            ahead, reach = self.records.drive_ahead(
                sample.t_s, left, self.support_x_m, DRIVE_STEP_S
            )
            why = ""
            if ahead is None:
                why = (
                    f"the ground motion recorded ahead reaches {reach:.2f} s of the {left:.2f} "
                    "s left of the crossing (a station up the line gives that lead; beyond it "
                    "no forecast is calibrated)"
                )
            cached = self._drive_ahead = (step, ahead, why)
        return BridgeDrive(now_sq, True, cached[1], DRIVE_STEP_S, cached[2])

    def answer_wait_s(self, now: float) -> float:
        """How long (driver's clock) the earliest active alert has waited for an answer of a
        what-if begun after it; 0 when none waits (no alert, answered, or no look-ahead)."""
        if not self.lookahead_available or not self.alerts:
            return 0.0
        first = min(at for at, _ in self.alerts)
        return 0.0 if self.lookahead_since >= first else max(0.0, now - first)

    def _expire_alerts(self, now: float) -> None:
        life = self.cfg.fail_safe.alert_active_s
        self.alerts = [(at, a) for at, a in self.alerts if now - at <= life]

    def alert_reached(self) -> bool:
        """An alert is active and the model has reached the time it fired (NaN: fired at an
        unknown time - at once): what the indices' reliability acts on, on the sample clock,
        so that a replay decides the same however early the alert's message arrives."""
        return any(
            math.isnan(a.trigger_model_s) or a.trigger_model_s <= self.model_time
            for _, a in self.alerts
        )

    def instant_answer(self) -> InstantAnswer | None:
        """The instant table's answer while it stands for the what-ifs, from the model time
        an alert fired (on the sample clock) until a look-ahead begun after the earliest
        active alert has answered. The train's speed and the lateral peak are the model's at
        its time: what the table sends follows the seismograph samples, not when messages
        arrive. Once given, the strictest answer of the event stands (:meth:`_held`): a
        restriction is never relaxed because the table cannot say at a lower speed, another
        alert joined, the model lags the alert's trigger time or the alerts expired."""
        if self.instant is None:
            return None
        if self.alerts and self.lookahead_since >= min(at for at, _ in self.alerts):
            self.instant_held = None  # superseded by the what-ifs for the rest of this event
            return None
        if not self.alerts or not self.alert_reached():
            return self._held()
        pga, said = self.instant_pga_mps2()
        fresh = self.instant.answer(self.speed_mps, pga)
        if fresh is not None and said:
            fresh = replace(fresh, reason=f"{fresh.reason} ({said})")
        held = self.instant_held
        if fresh is None or not math.isfinite(fresh.target_mps):
            return held if held is not None else fresh
        if held is None or fresh.target_mps < held.target_mps:
            self.instant_held = held = fresh
        return held

    def instant_pga_mps2(self) -> tuple[float, str]:
        """(m/s^2, whose when not the record's) the lateral PGA the instant table is read
        with: the largest recorded at any station up to the model's time, or a standing
        P-wave prediction's bound at the bridge where that is higher."""
        pga = self.records.peak_lateral_until_mps2(self.model_time)
        bound, said = self.predicted_bound()
        return (bound, said) if bound > pga else (pga, "")

    def predicted_bound(self) -> tuple[float, str]:
        """(m/s^2, a line saying whose) the largest upper bound at the bridge of the active
        alerts' P-wave predictions that stand at the model's time (their window held the P
        wave alone: :func:`~tstbi_ros.groundmotion.pwave.stands`): from the time the
        prediction fired (the sample clock) until the S wave has reached the bridge, after
        which the recorded motion says more - wherever the source lies
        (:func:`~tstbi_ros.groundmotion.pwave.s_wave_delay_s`), or sooner once the S wave was
        picked at the station (:mod:`tstbi_ros.safety.arrivals`); a station outside the
        layout or a prediction of unknown time stands while its alert is active. (0, '') when
        none stands. The bound is the prediction's ``upper_z`` standard deviations above its
        median, at the bridge's nearest point to the station, there at the near bound of
        distance, or farther while the bridge has stayed quiet after the station's onset."""
        best, said = 0.0, ""
        cfg = self.pwave
        for _, a in self.alerts:
            p = a.prediction
            if p is None or not stands(cfg, p):
                continue
            offset = farther = 0.0
            if a.station_id in self.records.ids:
                c = float(self.records.chainages[self.records.ids.index(a.station_id)])
                end = self.bridge_end_m if math.isfinite(self.bridge_end_m) else c
                offset = max(0.0, -c, c - end)
            if math.isfinite(a.trigger_model_s):
                if self.model_time < a.trigger_model_s:
                    continue  # not reached on the sample clock
                onset = a.p_onset_model_s
                if self.model_time > onset + s_wave_delay_s(cfg, p, offset):
                    continue  # the S wave is at the bridge: the recording replaces it
                picked = self.arrivals.s_picked_s(a.station_id, onset, self.model_time)
                if self.model_time > s_wave_at_site_s(cfg, picked, offset):  # NaN: False
                    continue  # picked at the station, since arrived at the bridge
                quiet = self.arrivals.quiet_s(onset, self.model_time)
                farther = farther_bound_m(cfg, quiet, offset)
            _, _, upper = pga_at_mps2(cfg, p, offset, cfg.upper_z, farther)
            if upper > best:
                best = upper
                still = f"; the bridge, still quiet, {farther / 1000:.1f} km farther"
                said = (
                    f"P-wave prediction at {a.station_id}: M {p.magnitude:.1f}, "
                    f"{upper / STANDARD_GRAVITY_MPS2:.2f} g at the bridge ({cfg.upper_z:g} "
                    f"sigma above the median{still if farther else ''}) until its S wave "
                    "reaches the bridge"
                )
        return best, said

    def _held(self) -> InstantAnswer | None:
        """The table's restriction in force, while there is no alert or the model has not
        reached one: it stands until every alert has ended and the ground is quiet (the
        policy's stop-release window and level), then the event is over."""
        if self.instant_held is not None and not self.alerts:
            rel = self.cfg.stop_release
            if self.records.subsided(rel.quiet_window_s, rel.subsided_pga_mps2)[0]:
                self.instant_held = None
        return self.instant_held

    def health(self, now: float) -> Health:
        fs = self.cfg.fail_safe
        self._expire_alerts(now)
        n = len(self.records.ids)
        gm_seen = len(self.gm_last_at) == n  # every station has delivered
        live = {s: at for s, at in self.gm_last_at.items() if s not in self.gm_ended}
        gm_age = math.inf  # nothing from some station yet
        if gm_seen:
            gm_age = now - min(live.values()) if live else 0.0  # all ended: nothing is late
        if now - self.train_problem_at > TRAIN_PROBLEM_HOLD_S:
            self.train_problem = ""
        seen = math.isfinite(self.last_response_at)
        train_seen = math.isfinite(self.last_train_at)
        problems = self.records.problems(fs.ground_motion_timeout_s)
        conflicts = self.records.conflicts()
        if conflicts:
            self.last_conflict_at = now
        return Health(
            limit_set_error=self.limit_error,
            responses_seen=seen,
            response_age_s=now - self.last_response_at if seen else math.inf,
            response_status=self.response_status,
            response_detail=self.response_detail,
            response_problem=self.response_problem,
            ground_motion_seen=gm_seen,
            ground_motion_age_s=gm_age,
            ground_motion_silent=tuple(
                sorted(s for s, at in live.items() if now - at > fs.ground_motion_timeout_s)
            ),
            alert_active=bool(self.alerts),
            train_state_problem=self.train_problem,
            streams_ended=gm_seen and len(self.gm_ended) == n,
            ground_motion_problems=tuple(
                f"{s}: {why}" for s, why in sorted(problems.items()) if s not in self.gm_ended
            ),
            ground_motion_conflicts=tuple(f"{s}: {why}" for s, why in sorted(conflicts.items())),
            train_state_seen=train_seen,
            train_state_age_s=now - self.last_train_at if train_seen else math.inf,
        )

    def _conditions(self, now: float) -> list[Condition]:
        conds = health_conditions(self.health(now), self.cfg) + list(self.index_conds)
        alerts = [a for _, a in self.alerts]
        conds += alert_conditions(alerts, self.cfg)
        conds += lookahead_conditions(self.current_unsafe, self.target_mps, self.cfg)
        conds += instant_conditions(self.instant_answer())
        conds += assessment_conditions(alerts, self.model_time, self.lookahead_since, self.cfg)
        return conds
