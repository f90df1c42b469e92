"""Time integration of the coupled train - slab track - bridge system (TSTBI).

Vehicles: the cars' 31 DOFs each, in absolute coordinates. Structure: modal coordinates q with
the quasi-static response to support motion and the local track flexibility under each wheel
(see ``modal.py``). Coupling: the wheel-rail forces of ``contact.py`` at every step from the
current states (the contact is solved with the local flexibility in series, so the wheel-rail
force is consistent with the rail deflection it causes).

Integration: Zhai's explicit two-step method (Zhai 1996, IJNME 39:4199; psi = phi = 1/2,
0 on the first step) for vehicles and modes together; stable for omega dt < ~2 (the stiffest
retained motions are the wheelsets on Hertz + local track springs, ~200 rad/s, and the
80 Hz modes, ~500 rad/s: dt = 1e-4 s gives omega dt ~0.05).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np

from tstbi_ros.model.contact import (
    ContactParams,
    kernel_params,
    load_contact,
    wheelset_forces,
    wheelset_forces_numpy,
)
from tstbi_ros.model.irregularity import TrackIrregularity
from tstbi_ros.model.kernels import (
    hermite_points,
    irregularity_at,
    modal_accelerations,
    vehicle_accelerations,
    wheel_rows,
    zhai_predict,
)
from tstbi_ros.model.measurement import (
    Evaluated,
    MeasurementConfig,
    load_measurement,
    measure_step,
    new_state,
    reset_peaks,
)
from tstbi_ros.model.modal import ModalStructure
from tstbi_ros.model.seismic import GroundAt, SupportMotion
from tstbi_ros.model.stepper import (
    StepGround,
    StepIrregularity,
    StepLine,
    StepModes,
    StepOutputs,
    StepPeaks,
    StepState,
    StepVehicles,
    advance_steps,
    pack_rail_modes,
)
from tstbi_ros.model.train import Consist, wheelset_dof

WS = wheelset_dof()  # (4 wheelsets, 4 DOFs) within a car


# the rail shapes packed per component (``pack_rail_modes``), kept per modal basis: every
# what-if builds a Simulation on the same basis, and packing it takes ~80 ms
_PACKED: dict[int, tuple[weakref.ref, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}


def _packed_rail_modes(
    modal: ModalStructure, shapes_4d: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``pack_rail_modes(shapes_4d)`` (this basis's rail shapes as (4, n_line, 2, n_modes)),
    computed once per basis (shared: the steps only read them)."""
    shapes = modal.rail_shapes
    hit = _PACKED.get(id(shapes))
    if hit is not None and hit[0]() is shapes:
        return hit[1]
    packed = pack_rail_modes(shapes_4d)
    key = id(shapes)
    _PACKED[key] = (weakref.ref(shapes, lambda _ref: _PACKED.pop(key, None)), packed)
    return packed


class DivergedError(RuntimeError):
    """The state went non-finite or unbounded; ``outputs``: the steps before it."""

    outputs: list = []  # noqa: RUF012 (set on the raised instance)


@dataclass
class StepOutput:
    t_s: float
    front_m: float
    p_n: np.ndarray  # (n_wheels,) left/right interleaved per wheelset
    q_n: np.ndarray
    h_n: np.ndarray  # (n_wheelsets,)
    contact: np.ndarray  # (n_wheels,) codes.ContactState: 0 tread, 1 flange, 2 lost, 3 both
    carbody_acc_y: np.ndarray  # (n_cars,)
    carbody_acc_z: np.ndarray
    girder_mid_z_m: np.ndarray  # (spans,) relative to the ground under the span
    girder_mid_y_m: np.ndarray
    girder_mid_acc_z: np.ndarray  # (spans,) absolute
    girder_mid_acc_y: np.ndarray
    pier_top_y_m: np.ndarray  # (piers,) lateral, relative to the pier's foundation
    evaluated: Evaluated  # the evaluated channels (measurement.py) at this step and since the last


@dataclass
class PeakTracker:
    """Running peaks of the indices at every step from ``settle_s`` on (``track_peaks``
    order), the number of steps with a wheel lifted off, and the mean of the wheel loads."""

    p_static: np.ndarray
    settle_s: float
    peaks: np.ndarray = field(init=False)
    sums: np.ndarray = field(init=False)  # lift-off steps, sum of P, counted steps

    def __post_init__(self) -> None:
        self.peaks = np.full(10, -np.inf)
        self.sums = np.zeros(3)


@dataclass
class TrainPath:
    """Where the leading axle is: x(t) from a start chainage and a speed profile v(t)
    (piecewise linear through (t, v) points; constant beyond)."""

    start_m: float
    times_s: np.ndarray
    speeds_mps: np.ndarray
    _x: float = field(init=False)
    _t: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        self._x = self.start_m

    def speed(self, t: float) -> float:
        if self.speeds_mps.size == 1:
            return float(self.speeds_mps[0])
        return float(np.interp(t, self.times_s, self.speeds_mps))

    def speed_many(self, t: np.ndarray) -> np.ndarray:
        """:meth:`speed` at many times."""
        if self.speeds_mps.size == 1:
            return np.full(t.shape, float(self.speeds_mps[0]))
        return np.interp(t, self.times_s, self.speeds_mps)

    def set_speed_at(self, t_s: float, speed_mps: float) -> None:
        """A new speed point: the speed ramps linearly from the last point to it (a live
        train reports its speed; the profile grows as it does)."""
        if t_s <= self.times_s[-1]:
            self.speeds_mps = self.speeds_mps.copy()
            self.speeds_mps[-1] = speed_mps
            return
        self.times_s = np.append(self.times_s, t_s)
        self.speeds_mps = np.append(self.speeds_mps, speed_mps)
        keep = max(0, self.times_s.size - 64)  # bounded: only the recent profile is needed
        if keep and self.times_s[keep] < self._t:
            self.times_s, self.speeds_mps = self.times_s[keep:], self.speeds_mps[keep:]

    def advance(self, t_new: float) -> float:
        """Trapezoidal position update to ``t_new``; returns x."""
        self._x += 0.5 * (self.speed(self._t) + self.speed(t_new)) * (t_new - self._t)
        self._t = t_new
        return self._x


# The coupled system's time step (s). Zhai's explicit scheme with the implicit local track and
# Hertz contact: at 1 ms every evaluated peak of the reference crossing is within 0.13 % of its
# quarter step, within 0.12 % of 0.2 ms at 200-350 km/h and 0.3 g, and the flange-climbing flag
# (on the low-passed load, model/measurement.py) agrees; 11-16 x real time on one core
# (`tstbi bench`, `tstbi bench --dt 2e-4` for the finer step). It must divide the ground-motion
# sample interval (5 ms at the published 200 Hz).
DEFAULT_DT_S = 1.0e-3
RESPONSE_INTERVAL_S = 5.0e-3  # the simulator node's TrainResponse interval (200 Hz)


def steps_per(interval_s: float, dt_s: float) -> int:
    """Steps of ``dt_s`` in ``interval_s`` (at least one)."""
    return max(1, round(interval_s / dt_s))


class Simulation:
    """The coupled system, stepped with a fixed ``dt``; see the module docstring."""

    def __init__(
        self,
        modal: ModalStructure,
        consist: Consist,
        path: TrainPath,
        irregularity: TrackIrregularity | None,
        ground: SupportMotion | None,
        dt_s: float = 1.0e-4,
        moving_forces: bool = False,
        use_kernels: bool = True,
        measurement: MeasurementConfig | None = None,
    ) -> None:
        """``moving_forces``: replace the cars by their static axle loads, moving as constant
        vertical forces (half on each rail): the moving-load problem, for validation.
        ``measurement``: the processing of the evaluated channels (default: the packaged
        ``model/measurement.toml``)."""
        self.modal, self.consist, self.path, self.dt = modal, consist, path, dt_s
        self.moving_forces = moving_forces
        self.use_kernels = use_kernels  # False: the numpy twin (reference, tests)
        self.measurement = measurement or load_measurement()
        self.irr = irregularity
        s = modal.structure
        self.ground: GroundAt = ground or SupportMotion.none(s.n_supports)
        self.contact: ContactParams = load_contact(consist.cars[0].wheel_radius_m)
        n_cars, n_modes = consist.n_cars, modal.n_modes
        self.X = np.zeros((n_cars, 31))
        self.V = np.zeros_like(self.X)
        self.A = np.zeros_like(self.X)
        self.A_prev = np.zeros_like(self.X)
        self.q = np.zeros(n_modes)
        self.qd = np.zeros(n_modes)
        self.qdd = np.zeros(n_modes)
        self.qdd_prev = np.zeros(n_modes)
        self.t = 0.0
        self.steps = 0
        self.p = consist.static_wheel_loads().copy()
        p_st = consist.static_wheel_loads()
        self.meas = new_state(self.measurement, dt_s, p_st, p_st, np.zeros(p_st.size))
        self._measure_next: float | None = None  # the step's travel, for the numpy path
        track = modal.track
        self._fastener_k = track.fastener.vertical_stiffness_n_per_m
        self._fastener_c = track.fastener.vertical_damping_ns_per_m
        self.d_loc = self.p * modal.static_z_subgrade  # the train starts on the approach
        self._w2 = modal.omega**2
        self._c = 2 * modal.zeta * modal.omega
        n_line = s.line_x_m.size
        self._shapes = np.ascontiguousarray(modal.rail_shapes.reshape(4, n_line, 2, -1))
        self._packed_shapes, self._mode_index, self._n_sig = _packed_rail_modes(
            modal, self._shapes
        )
        self._infl = np.ascontiguousarray(modal.rail_influence.reshape(4, n_line, 2, -1))
        self._phi_w = np.zeros((4, consist.n_wheelsets, n_modes))
        self._irr = np.zeros((6, consist.n_wheelsets))  # zl, zr, yl, yr, dyl/dt, dyr/dt
        self._element = np.zeros(consist.n_wheelsets, np.int64)
        self._participation = np.ascontiguousarray(modal.participation)
        self._ws_flat = (31 * np.arange(consist.n_cars)[:, None, None] + WS[None]).reshape(-1, 4)
        self._off = np.zeros(consist.n_wheelsets, bool)
        # responses: girder mid-span z, y per span, pier-top y: modal rows and ground rows
        spans = modal.girder_mid_z.shape[0]
        self._spans = spans
        n_g = modal.participation.shape[1]
        ref = np.zeros((2 * spans + modal.pier_top_y.shape[0], n_g))
        for i in range(spans):  # the span's ground: mean of its two supports
            ref[i, [2 * i + 1, 2 * i + 3]] = 0.5
            ref[spans + i, [2 * i, 2 * i + 2]] = 0.5
        for j in range(modal.pier_top_y.shape[0]):  # pier j + 1 stands on support j + 1
            ref[2 * spans + j, 2 * (j + 1)] = 1.0
        self._resp_modal = np.ascontiguousarray(
            np.vstack([modal.girder_mid_z, modal.girder_mid_y, modal.pier_top_y])
        )
        qs = np.vstack([modal.girder_mid_z_qs, modal.girder_mid_y_qs, modal.pier_top_y_qs])
        self._resp_ground = np.ascontiguousarray(qs - ref)
        self._resp_qs_acc = np.ascontiguousarray(qs[: 2 * spans])
        self._weights = np.zeros((consist.n_wheelsets, 4))
        self._irr_profiles = (
            None
            if irregularity is None
            else np.ascontiguousarray(
                np.vstack(
                    [
                        irregularity.vertical_m,
                        irregularity.alignment_m,
                        irregularity.cross_level_rad,
                        irregularity.gauge_m,
                    ]
                )
            )
        )
        c = self.contact
        self._contact_params = kernel_params(
            c,
            modal.track.fastener.vertical_damping_ns_per_m
            / modal.track.fastener.vertical_stiffness_n_per_m,
        )
        self._qs_w = np.zeros((4, consist.n_wheelsets, self._infl.shape[-1]))
        self._static_start()
        front = self.path.advance(0.0)
        self._on_irregular_rails(front)
        self._accelerations(front)  # fills the mode rows under the wheels
        # the structure starts in static equilibrium under the static wheel loads
        p = consist.static_wheel_loads()
        pw = self._phi_w
        self.q = -(pw[0].T @ p[0::2] + pw[2].T @ p[1::2]) / self._w2
        self._moving_with_the_ground(front)
        self.A, self.qdd, out = self._accelerations(front)
        self.meas = new_state(self.measurement, self.dt, self.meas.p_static, out.p_n, out.q_n)
        out.evaluated = Evaluated.from_state(self.meas)
        self.last = out

    # -- initial state -------------------------------------------------------------------------
    def _static_start(self) -> None:
        """Cars in static equilibrium on springs of the Hertz + local track stiffness under
        their static loads (wheelsets held laterally), so the run starts without a drop."""
        c = self.contact
        b0 = c.half_gauge_m
        for i, car in enumerate(self.consist.cars):
            load = car.mass_kg * self.consist.g / 8
            k_h = 1.5 * load ** (1 / 3) / c.g_hertz
            k_series = 1.0 / (1.0 / k_h + self.modal.static_z_subgrade)
            k = self.consist.stiffness[i].copy()
            for j in range(4):
                z, phi = WS[j, 1], WS[j, 2]
                k[z, z] += 2 * k_series
                k[phi, phi] += 2 * k_series * b0 * b0
            held = [WS[j, d] for j in range(4) for d in (0, 3)]
            free = np.array([d for d in range(31) if d not in held])
            x = np.zeros(31)
            x[free] = np.linalg.solve(k[np.ix_(free, free)], self.consist.gravity[i][free])
            # the wheels already sit on their compressed contacts: shift by the unloaded gap
            self.X[i] = x

    def _on_irregular_rails(self, front: float) -> None:
        """Wheelsets placed on the irregular rails under them (vertical, cross-level,
        alignment), so that a run starting where the irregularity is not zero (a what-if on
        the bridge) does not start with millimetres of Hertz penetration or gap; the car
        bodies and bogies stay where the static solution put them (the suspension takes up
        the millimetres)."""
        profiles = self._irr_profiles
        if self.irr is None or profiles is None or self.moving_forces:
            return
        x_w = front + self.consist.axle_offsets_m
        irr = np.zeros((6, x_w.size))
        irregularity_at(
            self.irr.x0_m,
            self.irr.dx_m,
            profiles,
            x_w,
            self.contact.half_gauge_m,
            0.0,
            irr,
        )
        zl, zr, yl, yr = irr[:4]
        flat = self.X.reshape(-1)
        ws = self._ws_flat  # (n_ws, 4): y, z, phi, psi
        flat[ws[:, 0]] += 0.5 * (yl + yr)
        flat[ws[:, 1]] += 0.5 * (zl + zr)
        flat[ws[:, 2]] += (zl - zr) / (2 * self.contact.half_gauge_m)

    def _moving_with_the_ground(self, front: float) -> None:
        """A run that starts while the ground moves (a what-if during an earthquake) starts
        the cars displaced and moving with the rails' quasi-static motion under them: every
        wheelset with its rails, every bogie and car body with the mean of its wheelsets."""
        ug, vg, _ = self.ground.at(self.t)
        if not (ug.any() or vg.any()):
            return
        self._rail(front + self.consist.axle_offsets_m, ug, vg)  # fills the influence rows
        u = self._qs_w @ ug  # (4, n_ws): left z, left y, right z, right y
        v = self._qs_w @ vg
        n_cars = self.consist.n_cars
        dy, dz = (0.5 * (u[1] + u[3])).reshape(n_cars, 4), (0.5 * (u[0] + u[2])).reshape(n_cars, 4)
        vy, vz = (0.5 * (v[1] + v[3])).reshape(n_cars, 4), (0.5 * (v[0] + v[2])).reshape(n_cars, 4)
        for shift, rate, first in ((dy, vy, 0), (dz, vz, 1)):
            for body, ws in ((0, slice(0, 4)), (5, slice(0, 2)), (10, slice(2, 4))):
                self.X[:, body + first] += shift[:, ws].mean(axis=1)
                self.V[:, body + first] += rate[:, ws].mean(axis=1)
            for j in range(4):
                self.X[:, WS[j, first]] += shift[:, j]
                self.V[:, WS[j, first]] += rate[:, j]

    # -- kinematics at the wheels --------------------------------------------------------------
    def _rail(self, x_w: np.ndarray, ug: np.ndarray, vg: np.ndarray):
        """Rail displacement and velocity under each wheel: arrays (4, n_wheelsets) for
        (left z, left y, right z, right y); the mode rows stay in ``self._phi_w`` for the
        force projection."""
        m = self.modal
        s = m.structure
        inside = (x_w >= s.line_x_m[0]) & (x_w <= s.line_x_m[-1])
        self._off = ~inside
        e, w = self._element, self._weights
        hermite_points(x_w, s.line_x_m[0], s.h_m, s.line_x_m.size, e, w)
        wheel_rows(self._shapes, e, w, self._phi_w)
        wheel_rows(self._infl, e, w, self._qs_w)
        if not inside.all():  # off the model the rail moves with the ground at its abutment
            out = np.flatnonzero(~inside)
            support = np.where(x_w[out] < s.line_x_m[0], 0, s.n_supports - 1)
            self._qs_w[:, out, :] = 0.0
            for c, col in ((0, 1), (1, 0), (2, 1), (3, 0)):  # z -> column 2 s + 1, y -> 2 s
                self._qs_w[c, out, 2 * support + col] = 1.0
        disp = self._phi_w @ self.q + self._qs_w @ ug
        vel = self._phi_w @ self.qd + self._qs_w @ vg
        on_bridge = (x_w >= 0.0) & (x_w <= s.bridge_end_m)
        return disp, vel, on_bridge

    # -- forces and accelerations --------------------------------------------------------------
    def _accelerations(self, front: float):
        m, cons, c = self.modal, self.consist, self.contact
        t = self.t
        ug, vg, ag = self.ground.at(t)
        x_w = front + cons.axle_offsets_m  # (n_ws,)
        disp, vel, on_bridge = self._rail(x_w, ug, vg)
        speed = self.path.speed(t)
        profiles = self._irr_profiles
        if self.irr is not None and profiles is not None:
            irregularity_at(
                self.irr.x0_m,
                self.irr.dx_m,
                profiles,
                x_w,
                c.half_gauge_m,
                speed,
                self._irr,
            )
        if self.moving_forces:
            return self._moving_force_accelerations(front, ug, ag, on_bridge)
        X = self.X
        V = self.V
        ws_x = X.ravel().take(self._ws_flat)  # (n_ws, 4): y, z, phi, psi
        ws_v = V.ravel().take(self._ws_flat)
        # local compliance: residual on the bridge / subgrade, all of it static off the model
        res_z = np.where(on_bridge, m.residual_z, m.residual_z_subgrade)
        res_y = np.where(on_bridge, m.residual_y, m.residual_y_subgrade)
        if self._off.any():
            res_z[self._off] = m.static_z_subgrade
            res_y[self._off] = m.static_y_subgrade
        fw, q, flags = self._wheel_forces(disp, vel, ws_x, ws_v, res_z, res_y, speed)
        p = self.p
        acc = np.empty_like(X)
        vehicle_accelerations(
            X, V, cons.stiffness, cons.damping, cons.mass, cons.gravity, fw, WS, acc
        )
        # modal forces: the wheels push the rails down and sideways
        qdd = np.empty_like(self.q)
        modal_accelerations(
            self._phi_w, p, q, self._participation, ag, self.q, self.qd, self._c, self._w2, qdd
        )
        return acc, qdd, self._output(front, p, q, flags, acc, qdd, ug, ag)

    def _output(self, front, p, q, flags, acc, qdd, ug, ag) -> StepOutput:
        """Indices and responses at this step. Girder and pier displacements are relative to
        the ground under them (the mean of a span's two supports; a pier's foundation)."""
        if self._measure_next is not None:
            measure_step(p, q, flags, self._measure_next, self.meas)
            self._measure_next = None
        disp = self._resp_modal @ self.q + self._resp_ground @ ug
        accel = self._resp_modal[: 2 * self._spans] @ qdd + self._resp_qs_acc @ ag
        s = self._spans
        return StepOutput(
            self.t,
            front,
            p.copy(),
            q.copy(),
            q[0::2] + q[1::2],
            flags.copy(),
            acc[:, 0].copy(),
            acc[:, 1].copy(),
            disp[:s],
            disp[s : 2 * s],
            accel[:s],
            accel[s:],
            disp[2 * s :],
            Evaluated.from_state(self.meas),
        )

    def _wheel_forces(self, disp, vel, ws_x, ws_v, res_z, res_y, speed):
        """(fw, q, flags) of all wheelsets, by the compiled kernel or its numpy twin."""
        n = ws_x.shape[0]
        fw = np.zeros((n, 4))
        q = np.zeros(2 * n)
        flags = np.zeros(2 * n, np.uint8)
        if self.use_kernels:
            wheelset_forces(
                disp,
                vel,
                self._irr,
                ws_x,
                ws_v,
                res_z,
                res_y,
                self.d_loc,
                self.p,
                self._contact_params,
                speed,
                self.dt,
                fw,
                q,
                flags,
            )
            return fw, q, flags
        self.d_loc, p = wheelset_forces_numpy(
            self.contact,
            self._fastener_c / self._fastener_k,
            disp,
            vel,
            self._irr,
            ws_x,
            ws_v,
            res_z,
            res_y,
            self.d_loc,
            self.p,
            speed,
            self.dt,
            fw,
            q,
            flags,
        )
        self.p[:] = p
        return fw, q, flags

    def _moving_force_accelerations(self, front, ug, ag, on_bridge):
        p = self.consist.static_wheel_loads()
        q = np.zeros_like(p)
        qdd = np.empty_like(self.q)
        modal_accelerations(
            self._phi_w, p, q, self._participation, ag, self.q, self.qd, self._c, self._w2, qdd
        )
        acc = np.zeros_like(self.X)
        return acc, qdd, self._output(front, p, q, np.zeros(p.size, np.uint8), acc, qdd, ug, ag)

    def advance(
        self, n_steps: int, every: int, tracker: PeakTracker | None = None
    ) -> list[StepOutput]:
        """Advance ``n_steps`` steps in one compiled call (:mod:`stepper`); returns the output
        of every step whose number is a multiple of ``every``. Raises DivergedError (with
        ``self.last`` the diverged state) like :meth:`step`. Same physics as :meth:`step`;
        the numpy twin and the moving-force problem go step by step."""
        if n_steps <= 0:
            return []
        if self.moving_forces or not self.use_kernels:
            outs = []
            for _ in range(n_steps):
                o = self.step(reset=(self.steps + 1) % every == 0)
                if self.steps % every == 0:
                    outs.append(o)
            return outs
        m, cons, s = self.modal, self.consist, self.modal.structure
        times = (self.steps + 1 + np.arange(n_steps)) * self.dt
        speeds = self.path.speed_many(times)
        ug, vg, ag = self.ground.at_many(times)
        first = self.steps + 1
        n_out = (self.steps + n_steps) // every - (first - 1) // every + 1
        n_w, n_c = 2 * cons.n_wheelsets, cons.n_cars
        o_t, o_x = np.zeros(n_out), np.zeros(n_out)
        o_p, o_q = np.zeros((n_out, n_w)), np.zeros((n_out, n_w))
        o_f = np.zeros((n_out, n_w), np.uint8)
        o_cb = np.zeros((n_out, n_c, 2))
        o_r = np.zeros((n_out, self._resp_modal.shape[0]))
        o_a = np.zeros((n_out, 2 * self._spans))
        n_ev = self.meas.value.size
        o_ev, o_pk = np.zeros((n_out, n_ev)), np.zeros((n_out, n_ev))
        o_cl = np.zeros((n_out, n_w), np.uint8)
        tr = tracker or PeakTracker(self.p, np.inf)
        bridge_end = s.bridge_end_m
        done, written, x, diverged = advance_steps(
            n_steps,
            self.steps,
            self.dt,
            every,
            times,
            speeds,
            self.path._t,
            self.path.speed(self.path._t),
            self.path._x,
            StepState(
                self.X,
                self.V,
                self.A,
                self.A_prev,
                self.q,
                self.qd,
                self.qdd,
                self.qdd_prev,
                self.p,
                self.d_loc,
            ),
            StepGround(ug, vg, ag),
            StepLine(
                cons.axle_offsets_m,
                s.line_x_m[0],
                s.h_m,
                s.line_x_m.size,
                bridge_end,
                s.n_supports,
                self._packed_shapes,
                self._mode_index,
                self._n_sig,
                self._infl,
                np.array([m.residual_z, m.residual_y]),
                np.array([m.residual_z_subgrade, m.residual_y_subgrade]),
                np.array([m.static_z_subgrade, m.static_y_subgrade]),
            ),
            StepIrregularity(
                self._irr_profiles is not None,
                self.irr.x0_m if self.irr is not None else 0.0,
                self.irr.dx_m if self.irr is not None else 1.0,
                self._irr_profiles if self._irr_profiles is not None else np.zeros((4, 2)),
            ),
            self._contact_params,
            StepVehicles(cons.stiffness, cons.damping, cons.mass, cons.gravity, self._ws_flat, WS),
            StepModes(
                self._participation,
                self._c,
                self._w2,
                self._resp_modal,
                self._resp_ground,
                self._resp_qs_acc,
                self._spans,
            ),
            StepOutputs(o_t, o_x, o_p, o_q, o_f, o_cb, o_r, o_a, o_ev, o_pk, o_cl),
            StepPeaks(tracker is not None, tr.settle_s, tr.p_static, tr.peaks, tr.sums),
            self.meas,
        )
        self.steps += done
        self.t = float(times[done - 1])
        self.path._x, self.path._t = float(x), self.t
        sp = self._spans
        outs = [
            StepOutput(
                float(o_t[k]),
                float(o_x[k]),
                o_p[k],
                o_q[k],
                o_q[k, 0::2] + o_q[k, 1::2],
                o_f[k],
                o_cb[k, :, 0],
                o_cb[k, :, 1],
                o_r[k, :sp],
                o_r[k, sp : 2 * sp],
                o_a[k, :sp],
                o_a[k, sp:],
                o_r[k, 2 * sp :],
                Evaluated.from_arrays(self.meas, o_ev[k], o_pk[k], o_cl[k]),
            )
            for k in range(written)
        ]
        if diverged:
            self.last = outs.pop()
            err = DivergedError(f"state diverged at t = {self.t:.4f} s (step {self.steps})")
            err.outputs = outs  # the outputs before the divergence
            raise err
        if outs:
            self.last = outs[-1]
        return outs

    def step(self, reset: bool = True) -> StepOutput:
        """One step; its output's evaluated extremes cover the steps since the last reset
        (``reset``: start a new interval after this step)."""
        dt = self.dt
        psi = phi = 0.0 if self.steps == 0 else 0.5
        zhai_predict(
            self.X.ravel(), self.V.ravel(), self.A.ravel(), self.A_prev.ravel(), dt, psi, phi
        )
        zhai_predict(self.q, self.qd, self.qdd, self.qdd_prev, dt, psi, phi)
        self.t = (self.steps + 1) * dt
        before = self.path._x
        front = self.path.advance(self.t)
        self.A_prev, self.qdd_prev = self.A, self.qdd
        self._measure_next = front - before
        self.A, self.qdd, out = self._accelerations(front)
        if reset:
            reset_peaks(self.meas)
        self.steps += 1
        # NaN/inf propagate into the sums; unbounded growth shows in the displacements
        if not np.isfinite(self.X.sum() + self.q.sum()) or (
            self.steps % 50 == 0 and np.abs(self.X).max() > 10.0
        ):
            raise DivergedError(f"state diverged at t = {self.t:.4f} s (step {self.steps})")
        self.last = out
        return out
