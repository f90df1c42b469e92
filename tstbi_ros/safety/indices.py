"""The running-safety indices of one train from its model responses, evaluated by the rules
of a limit set, with their peaks, locations and first-passage reliability.

Per response (signed signals; the limit applies to |x| for two-sided indices):
- derailment factor Q/P per wheel (Zhang et al. 2010 eq. 12): under the
  ``filtered_sliding_mean`` rule the model's (Q_lp / max(P_lp, 5 % P_st))_2m
  (``model.measurement``), its largest |value| since the previous response compared with the
  limit; a wheel climbing (20 Hz low-passed load under 5 % of static with the flange in
  contact) counts at least at the limit; under the sample rules
  |Q| / max(P, 5 % P_st) of the published forces;
- wheel unloading (P_st - P) / P_st per wheel (Zhang et al. 2010 eq. 13; one-sided): under
  ``filtered`` of the model's 20 Hz low-passed P, its largest value since the previous
  response;
- wheelset lateral force H per wheelset (Zeng et al. 2015 Table 6), limit from its static load;
  ``filtered_sliding_mean``: the model's H_2m;
- car-body lateral and vertical accelerations per car (comfort), low-passed here.
The reliability estimates run on the signed values at the response times. Given the train's
axles and the bridge's slowest mode, they are driven by the ground motion at the bridge
(:mod:`tstbi_ros.safety.growth`): each channel by the squared ground acceleration while its
wheelset (car: its middle) is on the bridge, zero off it. During an alert the reliability is
the forecast's, from the ground motion recorded ahead over the rest of the crossing (at the
bridge's stations or up the line, shifted by the wave passage: :class:`BridgeDrive`), and
unknown where the recorded motion does not reach that far; without an alert, the stationary
estimate's (reported, not acted on).
Wheel i = 2 wheelset + side; wheelset w belongs to car w // (wheelsets per car).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tstbi_ros.codes import Side
from tstbi_ros.criteria.limits import MODEL_RULES, LimitSet
from tstbi_ros.model.measurement import Evaluated
from tstbi_ros.safety.evaluation import Evaluator
from tstbi_ros.safety.growth import SlowestMode
from tstbi_ros.safety.reliability import FirstPassage

# The safety node's reliability: the calibrated bound (``tstbi check reliability``: conservative
# where the policy acts), not the point estimate (predictions of R >= 0.99 survived in 92 %).
# It acts during an alert only (``triggers.index_conditions``).
BOUNDED_RELIABILITY = True

SIDE_LEFT, SIDE_RIGHT, SIDE_NONE = Side
_TWO_SIDED = {
    "derailment_factor": True,
    "wheel_unloading": False,
    "wheelset_lateral_force": True,
    "carbody_accel_vertical": True,
    "carbody_accel_lateral": True,
}


@dataclass(frozen=True)
class ResponseSample:
    """One model response, as the safety core needs it (SI; arrays as in TrainResponse)."""

    t_s: float
    chainage_m: float
    speed_mps: float
    n_cars: int
    p_n: np.ndarray
    q_n: np.ndarray
    p_static_n: np.ndarray
    h_n: np.ndarray
    carbody_y_mps2: np.ndarray
    carbody_z_mps2: np.ndarray
    evaluated: Evaluated

    @classmethod
    def from_step(
        cls, out, speed_mps: float, n_cars: int, p_static_n: np.ndarray
    ) -> ResponseSample:
        """The sample of one step output of the model (``model.simulation.StepOutput``), as
        the simulator node publishes it."""
        return cls(
            t_s=out.t_s,
            chainage_m=out.front_m,
            speed_mps=speed_mps,
            n_cars=n_cars,
            p_n=out.p_n,
            q_n=out.q_n,
            p_static_n=p_static_n,
            h_n=out.h_n,
            carbody_y_mps2=out.carbody_acc_y,
            carbody_z_mps2=out.carbody_acc_z,
            evaluated=out.evaluated,
        )

    def problem(self) -> str:
        """Why this sample cannot be trusted; empty if it can."""
        n_w = self.p_n.size
        if n_w == 0 or n_w % 2 or self.n_cars <= 0 or (n_w // 2) % self.n_cars:
            return f"inconsistent sizes: {n_w} wheels, {self.n_cars} cars"
        for name, arr, size in (
            ("wheel_lateral_force_n", self.q_n, n_w),
            ("wheel_static_load_n", self.p_static_n, n_w),
            ("wheelset_lateral_force_n", self.h_n, n_w // 2),
            ("carbody_accel_lateral_mps2", self.carbody_y_mps2, self.n_cars),
            ("carbody_accel_vertical_mps2", self.carbody_z_mps2, self.n_cars),
        ):
            if arr.size != size:
                return f"{name} has {arr.size} values, expected {size}"
        ev = self.evaluated
        for name, arr, size in (
            ("derailment_factor_2m", ev.derailment_factor, n_w),
            ("derailment_factor_2m_peak", ev.derailment_factor_peak, n_w),
            ("wheel_unloading_lp", ev.wheel_unloading, n_w),
            ("wheel_unloading_lp_peak", ev.wheel_unloading_peak, n_w),
            ("wheelset_lateral_force_2m_n", ev.wheelset_lateral_force_n, n_w // 2),
            ("wheelset_lateral_force_2m_peak_n", ev.wheelset_lateral_force_peak_n, n_w // 2),
            ("wheel_climbing", ev.climbing, n_w),
        ):
            if arr.size != size:
                return f"{name} has {arr.size} values, expected {size}"
        scalars = {
            "model_time_s": self.t_s,
            "train_chainage_m": self.chainage_m,
            "speed_mps": self.speed_mps,
            "force_lowpass_hz": ev.lowpass_hz,
            "sliding_window_m": ev.window_m,
            "wheel_load_floor": ev.wheel_load_floor,
        }
        for name, v in scalars.items():
            if not math.isfinite(v):
                return f"{name} = {v}"
        if self.speed_mps < 0:
            return f"speed_mps = {self.speed_mps} m/s is negative"
        for name, arr in (
            ("wheel_vertical_force_n", self.p_n),
            ("wheel_lateral_force_n", self.q_n),
            ("wheelset_lateral_force_n", self.h_n),
            ("carbody_accel_lateral_mps2", self.carbody_y_mps2),
            ("carbody_accel_vertical_mps2", self.carbody_z_mps2),
            ("derailment_factor_2m", ev.derailment_factor),
            ("derailment_factor_2m_peak", ev.derailment_factor_peak),
            ("wheel_unloading_lp", ev.wheel_unloading),
            ("wheel_unloading_lp_peak", ev.wheel_unloading_peak),
            ("wheelset_lateral_force_2m_n", ev.wheelset_lateral_force_n),
            ("wheelset_lateral_force_2m_peak_n", ev.wheelset_lateral_force_peak_n),
        ):
            bad = ~np.isfinite(arr)
            if bad.any():
                return f"{name}[{int(np.argmax(bad))}] = {arr[bad][0]} (not finite)"
        if np.any(self.p_static_n <= 0) or not np.all(np.isfinite(self.p_static_n)):
            return "wheel_static_load_n has values <= 0 or not finite"
        if np.any(self.p_n < 0):
            return f"wheel_vertical_force_n has a negative (tensile) value {self.p_n.min():.1f} N"
        if ev.lowpass_hz <= 0 or ev.window_m <= 0 or not 0 < ev.wheel_load_floor < 1:
            return (
                f"evaluated channels processed at force_lowpass_hz = {ev.lowpass_hz} Hz, "
                f"sliding_window_m = {ev.window_m} m, wheel_load_floor = {ev.wheel_load_floor}"
                " (not a processing)"
            )
        return ""


@dataclass(frozen=True)
class BridgeDrive:
    """The ground motion at the bridge as the reliability takes it at one response:
    ``now_sq`` the squared acceleration (lateral^2 + vertical^2, averaged over the supports)
    at the response's time; during an alert (``alert``), ``ahead_sq`` the same recorded over
    the rest of the crossing in steps of ``step_s`` (None: the recorded motion does not
    reach that far, ``why`` says how far)."""

    now_sq: float
    alert: bool = False
    ahead_sq: np.ndarray | None = None
    step_s: float = 0.05
    why: str = ""


def slowest_seismic_mode(modal, share: float = 0.01) -> SlowestMode:
    """The bridge's slowest mode the ground drives: the lowest whose participation in the
    support motion (|Phi^T M T| over the supports) is at least ``share`` of the largest
    mode's, with the structure's modal damping ratio."""
    weight = np.linalg.norm(np.asarray(modal.participation), axis=1)
    driven = np.flatnonzero(weight >= share * float(np.max(weight)))
    omega = np.asarray(modal.omega, dtype=float)
    lowest = float(np.min(omega[driven]))
    return SlowestMode(lowest / (2 * math.pi), float(modal.zeta))


def bridge_monitor(limits: LimitSet, modal, consist) -> SafetyMonitor:
    """The monitor of ``consist`` crossing ``modal``'s bridge, its estimates driven by the
    ground motion there (the safety node's and the closed loop's)."""
    s = modal.structure
    return SafetyMonitor(
        limits,
        s.bridge_end_m,
        -consist.axle_offsets_m[-1],
        axle_offsets_m=consist.axle_offsets_m,
        mode=slowest_seismic_mode(modal),
    )


def support_positions_m(structure) -> np.ndarray:
    """The chainages of the bridge's supports (abutments and piers)."""
    return np.arange(structure.n_supports) * structure.span_length_m


@dataclass(frozen=True)
class IndexState:
    """One index at one sample: its worst channel now, its peak over the crossing, the
    expected extreme and the reliability over the rest of the crossing."""

    name: str
    unit: str
    value: float  # evaluated, worst channel now (|x| for two-sided)
    limit: float  # limit of that channel
    ratio: float  # value / limit, worst channel
    peak_value: float
    peak_ratio: float  # peak_value / the limit of its channel
    car: int
    wheelset: int
    side: int
    reliability: float  # NaN while unknown
    predicted_ratio: float  # expected extreme over the rest of the crossing / limit; NaN unknown
    comfort_only: bool
    climbing: bool = False  # the worst channel now is a wheel climbing (counted at its limit)
    reliability_why: str = ""  # why the reliability is unknown, where it is


class SafetyMonitor:
    """Indices of one train from its response samples; see the module docstring.

    ``crossing_end_m``: chainage the tail must pass for the crossing to end; the remaining
    time is (crossing_end_m + train_length_m - chainage) / max(speed, 1 m/s). ``tau_s``: time
    constant of the running estimates: 1 s follows the strong-motion phase of a record (at
    2 s the bursts are averaged out with the quiet parts and the reliability is optimistic).
    ``axle_offsets_m`` (per wheelset, from the front, <= 0) and ``mode`` (the bridge's
    slowest mode the ground drives): the estimates are driven by the ground motion
    (:class:`BridgeDrive` at each :meth:`update`) on the bridge from ``bridge_start_m`` to
    ``crossing_end_m``; without them, stationary."""

    def __init__(
        self,
        limits: LimitSet,
        crossing_end_m: float,
        train_length_m: float,
        tau_s: float = 1.0,
        min_time_s: float = 0.5,
        *,
        axle_offsets_m: np.ndarray | None = None,
        mode: SlowestMode | None = None,
        bridge_start_m: float = 0.0,
    ) -> None:
        self.limits = limits
        self.crossing_end_m = crossing_end_m
        self.bridge_start_m = bridge_start_m
        self.train_length_m = train_length_m
        self.tau_s, self.min_time_s = tau_s, min_time_s
        self.axle_offsets_m = None if axle_offsets_m is None else np.asarray(axle_offsets_m)
        self.mode = mode
        self._offsets: dict[str, np.ndarray] = {}  # per index: each channel's offset
        self._in_alert = False
        self._forecast_held: dict[str, tuple[np.ndarray, float, str]] = {}
        self._shape: tuple[int, int] | None = None
        self._eval: dict[str, Evaluator] = {}
        self._fp: dict[str, FirstPassage] = {}
        self._limit: dict[str, np.ndarray] = {}
        self._peak: dict[str, tuple[float, float, int]] = {}  # value, ratio, channel

    def remaining_s(self, chainage_m: float, speed_mps: float) -> float:
        left = self.crossing_end_m + self.train_length_m - chainage_m
        return max(left, 0.0) / max(speed_mps, 1.0)

    @staticmethod
    def _signal(name: str, s: ResponseSample) -> np.ndarray:
        """The signed per-sample signal of an index a sample rule evaluates."""
        if name == "derailment_factor":
            return s.q_n / np.maximum(s.p_n, s.evaluated.wheel_load_floor * s.p_static_n)
        if name == "wheel_unloading":
            return (s.p_static_n - s.p_n) / s.p_static_n
        if name == "wheelset_lateral_force":
            return s.h_n
        return s.carbody_z_mps2 if name == "carbody_accel_vertical" else s.carbody_y_mps2

    @staticmethod
    def _model_evaluated(name: str, s: ResponseSample) -> tuple[np.ndarray, np.ndarray]:
        """(signed value at the sample, extreme since the previous sample) of an index the
        model evaluates (``filtered*`` rules)."""
        ev = s.evaluated
        if name == "derailment_factor":
            return ev.derailment_factor, ev.derailment_factor_peak
        if name == "wheel_unloading":
            return ev.wheel_unloading, ev.wheel_unloading_peak
        return ev.wheelset_lateral_force_n, ev.wheelset_lateral_force_peak_n

    def processing_problem(self, s: ResponseSample) -> str:
        """Where the response's processing contradicts a rule of the limit set; '' if none."""
        ev = s.evaluated
        for ix in self.limits.indices:
            if ix.rule not in MODEL_RULES:
                continue
            if not math.isclose(ev.lowpass_hz, ix.cutoff_hz, rel_tol=1e-9):
                return (
                    f"the model low-passes the wheel forces at {ev.lowpass_hz:g} Hz, the limit "
                    f"set {self.limits.name!r} evaluates {ix.name} at {ix.cutoff_hz:g} Hz"
                )
            if ix.rule == "filtered_sliding_mean" and not math.isclose(
                ev.window_m, ix.window_m, rel_tol=1e-9
            ):
                return (
                    f"the model's sliding means are over {ev.window_m:g} m, the limit set "
                    f"{self.limits.name!r} evaluates {ix.name} over {ix.window_m:g} m"
                )
        return ""

    def _start(self, s: ResponseSample) -> None:
        n_w, n_cars = s.p_n.size, s.n_cars
        self._shape = (n_w, n_cars)
        ws_static = s.p_static_n[0::2] + s.p_static_n[1::2]
        for ix in self.limits.indices:
            chans = {"wheelset_lateral_force": n_w // 2}.get(
                ix.name, n_cars if ix.name.startswith("carbody") else n_w
            )
            if ix.rule not in MODEL_RULES:
                self._eval[ix.name] = Evaluator(ix, chans)
            self._fp[ix.name] = FirstPassage(
                chans,
                self.tau_s,
                self.min_time_s,
                bounded=BOUNDED_RELIABILITY,
                driven=self.axle_offsets_m is not None,
                mode=self.mode,
            )
            if self.axle_offsets_m is not None:
                self._offsets[ix.name] = self._channel_offsets(ix.name, chans, n_cars)
            base = ws_static if ix.name == "wheelset_lateral_force" else np.ones(chans)
            self._limit[ix.name] = ix.limits_for(base)
            self._peak[ix.name] = (0.0, 0.0, 0)

    def _channel_offsets(self, name: str, chans: int, n_cars: int) -> np.ndarray:
        """Each channel's offset from the front (m): its wheelset's, a car's middle."""
        ws = np.asarray(self.axle_offsets_m, dtype=float)
        if name.startswith("carbody"):
            return ws.reshape(n_cars, -1).mean(axis=1)
        if name == "wheelset_lateral_force":
            return ws[:chans]
        return np.repeat(ws, 2)[:chans]

    def _on_bridge(self, name: str, front_m) -> np.ndarray:
        """(len(front_m), channels) 1 where the channel is on the bridge, else 0."""
        x = np.asarray(front_m, dtype=float)[:, None] + self._offsets[name][None, :]
        return ((x >= self.bridge_start_m) & (x <= self.crossing_end_m)).astype(float)

    @property
    def in_alert(self) -> bool:
        return self._in_alert

    def alert_began(self) -> None:
        """An alert: each driven estimate keeps its long estimate now as the response before
        the ground motion (the forecast's baseline) until :meth:`alert_ended`."""
        self._in_alert = True
        for fp in self._fp.values():
            fp.freeze_baseline()

    def alert_ended(self) -> None:
        self._in_alert = False
        for fp in self._fp.values():
            fp.clear_baseline()

    def _reliability(
        self,
        name: str,
        fp: FirstPassage,
        s: ResponseSample,
        lim,
        two: bool,
        remaining: float,
        drive: BridgeDrive | None,
    ) -> tuple[float, str]:
        """(reliability over the rest of the crossing, why unknown): the forecast's during
        an alert when the estimates are driven, else the stationary estimate's."""
        lower = -lim if two else None
        if fp.growth is None or drive is None or not drive.alert:
            return fp.reliability(lim, lower, remaining)[0], ""
        if remaining <= 0:
            return 1.0, ""
        if drive.ahead_sq is None:
            return math.nan, drive.why or "the ground motion ahead is not recorded"
        held = self._forecast_held.get(name)
        if held is not None and held[0] is drive.ahead_sq:
            return held[1], held[2]  # the same step of the drive: as computed at its start
        k = drive.ahead_sq.size
        front = s.chainage_m + s.speed_mps * drive.step_s * np.arange(1, k + 1)
        on = self._on_bridge(name, front).T  # (channels, K)
        rel, _ = fp.forecast_reliability(
            lim, lower, remaining, drive.ahead_sq[None, :] * on, drive.step_s
        )
        why = fp.forecast_problem if not math.isfinite(rel) else ""
        self._forecast_held[name] = (drive.ahead_sq, rel, why)
        return rel, why

    def _location(self, name: str, channel: int) -> tuple[int, int, int]:
        if self._shape is None:
            raise RuntimeError("no sample yet: the monitor has no channels")
        n_w, n_cars = self._shape
        per_car = n_w // 2 // n_cars
        if name.startswith("carbody"):
            return channel, -1, SIDE_NONE
        if name == "wheelset_lateral_force":
            return channel // per_car, channel, SIDE_NONE
        ws = channel // 2
        return ws // per_car, ws, channel % 2

    def _accept(self, s: ResponseSample) -> None:
        if self._shape is None:
            self._start(s)
        elif self._shape != (s.p_n.size, s.n_cars):
            raise ValueError(f"the consist changed size: {self._shape} -> {s.p_n.size, s.n_cars}")
        problem = self.processing_problem(s)
        if problem:
            raise ValueError(problem)

    def _magnitude(self, ix, s: ResponseSample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(signed value, magnitude compared with the limit, climbing wheels) of one index at
        one sample, per channel; advances the index's sample-rule evaluator."""
        name = ix.name
        lim = self._limit[name]
        climbing = np.zeros(lim.size, bool)
        if ix.rule in MODEL_RULES:
            ev, extreme = self._model_evaluated(name, s)
            mag = extreme.copy()
            if name == "derailment_factor":  # a climbing wheel is at its limit at least
                climbing = s.evaluated.climbing != 0
                mag[climbing] = np.maximum(mag[climbing], lim[climbing])
        else:
            ev = self._eval[name].update(s.t_s, s.chainage_m, self._signal(name, s))
            mag = np.abs(ev) if _TWO_SIDED[name] else ev
        return ev, mag, climbing

    def ratios(self, s: ResponseSample, names) -> dict[str, float]:
        """Each of the ``names`` indices' worst ratio to its limit at this sample, as
        :meth:`update` gives it, without the reliability and the expected extreme (what a
        what-if needs: a tenth of the cost). Do not mix with :meth:`update` on one monitor."""
        self._accept(s)
        return {
            ix.name: float(np.max(self._magnitude(ix, s)[1] / self._limit[ix.name]))
            for ix in self.limits.indices
            if ix.name in names
        }

    def update(self, s: ResponseSample, drive: BridgeDrive | None = None) -> list[IndexState]:
        """Evaluate one (trusted: see :meth:`ResponseSample.problem`) sample; ``drive``: the
        ground motion at the bridge (a driven monitor; None: no drive)."""
        self._accept(s)
        remaining = self.remaining_s(s.chainage_m, s.speed_mps)
        out = []
        for ix in self.limits.indices:
            name = ix.name
            two = _TWO_SIDED[name]
            lim = self._limit[name]
            ev, mag, climbing = self._magnitude(ix, s)
            fp = self._fp[name]
            if fp.growth is not None:
                now_sq = 0.0 if drive is None else drive.now_sq
                fp.update(s.t_s, ev, now_sq * self._on_bridge(name, [s.chainage_m])[0])
            else:
                fp.update(s.t_s, ev)
            ratios = mag / lim
            c = int(np.argmax(ratios))
            pv, pr, pc = self._peak[name]
            if ratios[c] > pr:
                pv, pr, pc = float(mag[c]), float(ratios[c]), c
                self._peak[name] = (pv, pr, pc)
            rel, why = self._reliability(name, fp, s, lim, two, remaining, drive)
            if remaining > 0:
                predicted = float(np.max(fp.expected_extreme(remaining, two) / lim))
            else:
                predicted = 0.0 if fp.known else math.nan
            car, ws, side = self._location(name, pc)
            out.append(
                IndexState(
                    name,
                    ix.unit,
                    float(mag[c]),
                    float(lim[c]),
                    float(ratios[c]),
                    pv,
                    pr,
                    car,
                    ws,
                    side,
                    rel,
                    predicted,
                    ix.comfort_only,
                    bool(climbing[c]) and mag[c] == lim[c],
                    why,
                )
            )
        return out
