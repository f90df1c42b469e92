"""The fused time step: many steps of the coupled system in one compiled call.

:meth:`Simulation.step` spells one step out in Python over the compiled pieces of
``kernels.py``; its overhead (array allocation, dispatch, small matrix products) was about
half the cost of a step. :func:`advance_steps` runs the same step - Zhai's predictor, the
wheel positions on the rail's Hermite elements, the irregularities, the wheel-rail forces,
the car and modal accelerations - for a whole block of steps without returning to Python,
keeping every ``every``-th step's outputs (and, if asked, the running peaks of the indices at
every step). The ground motion and the train's speed per step come in as arrays computed
before the block, so the result does not depend on how the steps are split into blocks.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from tstbi_ros.model.contact import wheelset_forces
from tstbi_ros.model.kernels import (
    grid_element,
    hermite_weights,
    irregularity_at,
    track_peaks,
    vehicle_accelerations,
    zhai_predict,
)
from tstbi_ros.model.measurement import measure_step

DIVERGED_LIMIT_M = 10.0  # a car DOF beyond this (m or rad) is unbounded growth
# A mode takes part in a rail component (left/right, vertical/lateral) where its shape there
# reaches this fraction of that component's largest: the vertical bending modes move the rails
# laterally, and the lateral/torsional ones vertically, only by round-off (~1e-9 of the largest
# shape) - 60 of the default bridge's 208 modes move the rails vertically, 148 laterally.
MODE_SHAPE_FLOOR = 1.0e-6


def pack_rail_modes(shapes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rail shapes (4, n_line, 2, n_modes) reduced, per component, to the modes that take
    part in it (:data:`MODE_SHAPE_FLOOR`): packed shapes (4, n_line, 2, n_max), their mode
    numbers (4, n_max) and how many per component (4,)."""
    peak = np.abs(shapes).max(axis=(1, 2))  # (4, n_modes)
    keep = [np.flatnonzero(peak[c] > MODE_SHAPE_FLOOR * peak[c].max()) for c in range(4)]
    n_max = max(max(k.size for k in keep), 1)
    packed = np.zeros((*shapes.shape[:3], n_max))
    index = np.zeros((4, n_max), np.int64)
    for c, k in enumerate(keep):
        packed[c, :, :, : k.size] = shapes[c][:, :, k]
        index[c, : k.size] = k
    return packed, index, np.array([k.size for k in keep], np.int64)


@nb.njit(cache=True, nogil=True, fastmath=True)
def _wheel_kinematics(
    x_front,
    axle_offsets,
    line_x0,
    h,
    n_nodes,
    bridge_end,
    n_supports,
    shapes,
    mode_index,
    n_sig,
    infl,
    q,
    qd,
    qp,
    qdp,
    ug,
    vg,
    phi_w,
    disp,
    vel,
    on_bridge,
    off,
):
    """Rail displacement/velocity under every wheel (left z, left y, right z, right y) from
    the modes and the quasi-static support influence, and the wheels' modal rows phi_w
    (packed: per component the modes ``mode_index[c, :n_sig[c]]`` that take part in it; qp,
    qdp (4, n_max) the caller's work arrays for q and qd so packed). Beyond the model the rail
    moves with the ground at its abutment."""
    n_g = ug.size
    for c in range(4):  # q and qd packed per component: the loops below vectorise
        for k in range(n_sig[c]):
            qp[c, k] = q[mode_index[c, k]]
            qdp[c, k] = qd[mode_index[c, k]]
    for j in range(axle_offsets.size):
        x = x_front + axle_offsets[j]
        on_bridge[j] = 0.0 <= x <= bridge_end
        e, xi = grid_element(x, line_x0, h, n_nodes)
        if e < 0:
            off[j] = True
            support = 0 if x < line_x0 else n_supports - 1
            for c in range(4):
                for k in range(n_sig[c]):
                    phi_w[c, j, k] = 0.0
                col = 2 * support + (1 if c % 2 == 0 else 0)  # z -> 2 s + 1, y -> 2 s
                disp[c, j] = ug[col]
                vel[c, j] = vg[col]
            continue
        off[j] = False
        w0, w1, w2, w3 = hermite_weights(xi, h)
        for c in range(4):
            d = 0.0
            v = 0.0
            for k in range(n_sig[c]):
                r = (
                    w0 * shapes[c, e, 0, k]
                    + w1 * shapes[c, e, 1, k]
                    + w2 * shapes[c, e + 1, 0, k]
                    + w3 * shapes[c, e + 1, 1, k]
                )
                phi_w[c, j, k] = r
                d += r * qp[c, k]
                v += r * qdp[c, k]
            for g in range(n_g):
                r = (
                    w0 * infl[c, e, 0, g]
                    + w1 * infl[c, e, 1, g]
                    + w2 * infl[c, e + 1, 0, g]
                    + w3 * infl[c, e + 1, 1, g]
                )
                d += r * ug[g]
                v += r * vg[g]
            disp[c, j] = d
            vel[c, j] = v


@nb.njit(cache=True, nogil=True, fastmath=True)
def _packed_modal_accelerations(
    rows, mode_index, n_sig, p, q_lat, participation, ag, q, qd, two_zeta_omega, omega2, gen, out
) -> None:
    """``kernels.modal_accelerations`` on packed wheel rows (see :func:`pack_rail_modes`):
    each wheel force acts on the modes that take part in its component (``gen`` (4, n_max):
    the caller's work array for the packed generalised forces)."""
    n_modes = q.size
    n_ws = rows.shape[1]
    for k in range(n_modes):
        acc = -two_zeta_omega[k] * qd[k] - omega2[k] * q[k]
        for g in range(ag.size):
            acc -= participation[k, g] * ag[g]
        out[k] = acc
    gen[:] = 0.0
    for w in range(n_ws):
        force = (p[2 * w], q_lat[2 * w], p[2 * w + 1], q_lat[2 * w + 1])  # lz, ly, rz, ry
        for c in range(4):
            f = force[c]
            for k in range(n_sig[c]):
                gen[c, k] += rows[c, w, k] * f
    for c in range(4):
        for k in range(n_sig[c]):
            out[mode_index[c, k]] -= gen[c, k]


class StepState(NamedTuple):
    """The coupled state, updated in place: cars (n_cars, 31) X, V, A, A_prev; modes q, qd,
    qdd, qdd_prev; wheel loads p and local track deflections d_loc (2 n_wheelsets)."""

    X: np.ndarray
    V: np.ndarray
    A: np.ndarray
    A_prev: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qdd_prev: np.ndarray
    p: np.ndarray
    d_loc: np.ndarray


class StepGround(NamedTuple):
    """Support motion at the step times: (n_steps, n_ground) displacement, velocity, accel."""

    u: np.ndarray
    v: np.ndarray
    a: np.ndarray


class StepLine(NamedTuple):
    """The rails under the wheels: wheelset offsets, the line grid, the bridge, the modal and
    quasi-static shapes on the rail elements, and the local compliances (2,) (z, y) on the
    bridge, on the subgrade and beyond the model. The modal shapes are packed per component
    (:func:`pack_rail_modes`)."""

    axle_offsets: np.ndarray
    line_x0: float
    h: float
    n_nodes: int
    bridge_end: float
    n_supports: int
    shapes: np.ndarray
    mode_index: np.ndarray
    n_sig: np.ndarray
    infl: np.ndarray
    res_bridge: np.ndarray
    res_subgrade: np.ndarray
    res_off: np.ndarray


class StepIrregularity(NamedTuple):
    present: bool
    x0: float
    dx: float
    profiles: np.ndarray  # (4, n) vertical, alignment, cross level, gauge


class StepVehicles(NamedTuple):
    """Per car K, C, M, gravity loads, and where the wheelsets' DOFs are."""

    K: np.ndarray
    C: np.ndarray
    M: np.ndarray
    G: np.ndarray
    ws_flat: np.ndarray
    ws_index: np.ndarray


class StepModes(NamedTuple):
    """Modal participation, damping and frequencies, and the response rows (modal, ground,
    quasi-static acceleration) of the girder outputs of ``n_spans`` spans."""

    participation: np.ndarray
    two_zeta_omega: np.ndarray
    omega2: np.ndarray
    resp_modal: np.ndarray
    resp_ground: np.ndarray
    resp_qs_acc: np.ndarray
    n_spans: int


class StepOutputs(NamedTuple):
    """Every ``every``-th step's outputs, filled in order; ``ev_value``, ``ev_peak``,
    ``climbing``: the evaluated channels (``measurement.MeasurementState``) at the output and
    their extremes since the previous output."""

    t: np.ndarray
    front: np.ndarray
    p: np.ndarray
    q: np.ndarray
    flags: np.ndarray
    cb: np.ndarray
    resp: np.ndarray
    acc: np.ndarray
    ev_value: np.ndarray
    ev_peak: np.ndarray
    climbing: np.ndarray


class StepPeaks(NamedTuple):
    """Running peaks of the indices (``track``: kept from ``settle_t`` on)."""

    track: bool
    settle_t: float
    p_static: np.ndarray
    peaks: np.ndarray
    sums: np.ndarray


@nb.njit(cache=True, nogil=True)
def advance_steps(
    n_steps,
    step0,
    dt,
    every,
    times,
    speeds,
    t_prev,
    v_prev,
    x_front,
    state,
    ground,
    line,
    irregularity,
    contact,
    vehicles,
    modes,
    outputs,
    peaks_in,
    meas,
):
    """Advance ``n_steps`` steps from step ``step0`` (state arrays updated in place).

    times/speeds: (n_steps,) the step times and the train's speed at them; t_prev, v_prev,
    x_front: time, speed and leading-axle chainage before the block; the arrays in named
    groups (:class:`StepState`, :class:`StepGround`, :class:`StepLine`,
    :class:`StepIrregularity`, ``contact.ContactKernelParams``, :class:`StepVehicles`,
    :class:`StepModes`, :class:`StepOutputs`, :class:`StepPeaks`, and the evaluated channels'
    ``measurement.MeasurementState``, advanced every step). Outputs of every step whose
    number (from 1) is a multiple of ``every`` go to the outputs in order; with ``track`` also
    the running peaks (``track_peaks``) from ``settle_t`` on, and sums = [lift-off steps, sum
    of P, counted steps]. Returns (steps done, outputs written, x_front, diverged)."""
    X, V, A, A_prev, q, qd, qdd, qdd_prev, p, d_loc = state
    ug_all, vg_all, ag_all = ground
    (
        axle_offsets,
        line_x0,
        h,
        n_nodes,
        bridge_end,
        n_supports,
        shapes,
        mode_index,
        n_sig,
        infl,
        res_bridge,
        res_subgrade,
        res_off,
    ) = line
    has_irr, irr_x0, irr_dx, irr_profiles = irregularity
    K, C, M, G, ws_flat, ws_index = vehicles
    participation, two_zeta_omega, omega2, resp_modal, resp_ground, resp_qs_acc, n_spans = modes
    (
        out_t,
        out_front,
        out_p,
        out_q,
        out_flags,
        out_cb,
        out_resp,
        out_acc,
        out_ev_value,
        out_ev_peak,
        out_climbing,
    ) = outputs
    ev_value, ev_peak, climbing, floor = meas.value, meas.peak, meas.climbing, meas.floor
    track, settle_t, p_static, peaks, sums = peaks_in
    n_cars = X.shape[0]
    n_ws = axle_offsets.size
    n_modes = q.size
    phi_w = np.zeros((4, n_ws, shapes.shape[3]))
    qp = np.empty((4, shapes.shape[3]))  # packed modal work arrays, once per call
    qdp = np.empty((4, shapes.shape[3]))
    gen = np.empty((4, shapes.shape[3]))
    disp = np.zeros((4, n_ws))
    vel = np.zeros((4, n_ws))
    on_bridge = np.zeros(n_ws, np.bool_)
    off = np.zeros(n_ws, np.bool_)
    irr = np.zeros((6, n_ws))
    xs = np.zeros(n_ws)
    ws_x = np.zeros((n_ws, 4))
    ws_v = np.zeros((n_ws, 4))
    res_z = np.zeros(n_ws)
    res_y = np.zeros(n_ws)
    fw = np.zeros((n_ws, 4))
    qlat = np.zeros(2 * n_ws)
    flags = np.zeros(2 * n_ws, np.uint8)
    n_resp = resp_modal.shape[0]
    resp = np.zeros(n_resp)
    acc_g = np.zeros(2 * n_spans)
    h_ws = np.zeros(n_ws)
    cb_y = np.zeros(n_cars)
    cb_z = np.zeros(n_cars)
    Xf = X.reshape(X.size)  # views: the predictor updates X and V through them
    Vf = V.reshape(V.size)
    Af = A.reshape(A.size)
    Apf = A_prev.reshape(A_prev.size)
    n_out = 0
    for i in range(n_steps):
        step = step0 + i
        psi = 0.0 if step == 0 else 0.5
        zhai_predict(Xf, Vf, Af, Apf, dt, psi, psi)
        zhai_predict(q, qd, qdd, qdd_prev, dt, psi, psi)
        t = times[i]
        dx = 0.5 * (v_prev + speeds[i]) * (t - t_prev)
        x_front += dx
        t_prev = t
        v_prev = speeds[i]
        A_prev[:, :] = A
        qdd_prev[:] = qdd
        ug = ug_all[i]
        vg = vg_all[i]
        ag = ag_all[i]
        _wheel_kinematics(
            x_front,
            axle_offsets,
            line_x0,
            h,
            n_nodes,
            bridge_end,
            n_supports,
            shapes,
            mode_index,
            n_sig,
            infl,
            q,
            qd,
            qp,
            qdp,
            ug,
            vg,
            phi_w,
            disp,
            vel,
            on_bridge,
            off,
        )
        if has_irr:
            for j in range(n_ws):
                xs[j] = axle_offsets[j] + x_front
            irregularity_at(irr_x0, irr_dx, irr_profiles, xs, contact[0], speeds[i], irr)
        for j in range(n_ws):
            for d in range(4):
                ws_x[j, d] = Xf[ws_flat[j, d]]
                ws_v[j, d] = Vf[ws_flat[j, d]]
            if off[j]:
                res_z[j], res_y[j] = res_off[0], res_off[1]
            elif on_bridge[j]:
                res_z[j], res_y[j] = res_bridge[0], res_bridge[1]
            else:
                res_z[j], res_y[j] = res_subgrade[0], res_subgrade[1]
        wheelset_forces(
            disp,
            vel,
            irr,
            ws_x,
            ws_v,
            res_z,
            res_y,
            d_loc,
            p,
            contact,
            speeds[i],
            dt,
            fw,
            qlat,
            flags,
        )
        measure_step(p, qlat, flags, dx, meas)
        vehicle_accelerations(X, V, K, C, M, G, fw, ws_index, A)
        _packed_modal_accelerations(
            phi_w, mode_index, n_sig, p, qlat, participation, ag, q, qd, two_zeta_omega, omega2,
            gen, qdd,
        )  # fmt: skip
        done = step + 1
        finite = True
        total = 0.0
        for k in range(Xf.size):
            total += Xf[k]
        for k in range(n_modes):
            total += q[k]
        if not np.isfinite(total):
            finite = False
        elif done % 50 == 0:
            for k in range(Xf.size):
                if abs(Xf[k]) > DIVERGED_LIMIT_M:
                    finite = False
                    break
        write = done % every == 0
        if write or (track and t >= settle_t) or not finite:
            for r in range(n_resp):
                s = 0.0
                for k in range(n_modes):
                    s += resp_modal[r, k] * q[k]
                for g in range(ug.size):
                    s += resp_ground[r, g] * ug[g]
                resp[r] = s
            for r in range(2 * n_spans):
                s = 0.0
                for k in range(n_modes):
                    s += resp_modal[r, k] * qdd[k]
                for g in range(ag.size):
                    s += resp_qs_acc[r, g] * ag[g]
                acc_g[r] = s
            for c in range(n_cars):
                cb_y[c] = A[c, 0]
                cb_z[c] = A[c, 1]
            for j in range(n_ws):
                h_ws[j] = qlat[2 * j] + qlat[2 * j + 1]
        if track and t >= settle_t:
            sums[0] += track_peaks(
                p,
                qlat,
                h_ws,
                cb_y,
                cb_z,
                resp[:n_spans],
                resp[n_spans : 2 * n_spans],
                acc_g[:n_spans],
                acc_g[n_spans:],
                resp[2 * n_spans :],
                p_static,
                floor,
                peaks,
            )
            total_p = 0.0
            for k in range(p.size):
                total_p += p[k]
            sums[1] += total_p
            sums[2] += 1.0
        if write or not finite:
            o = n_out if n_out < out_t.size else out_t.size - 1  # a last slot for divergence
            out_t[o] = t
            out_front[o] = x_front
            out_p[o] = p
            out_q[o] = qlat
            out_flags[o] = flags
            out_cb[o, :, 0] = cb_y
            out_cb[o, :, 1] = cb_z
            out_resp[o] = resp
            out_acc[o] = acc_g
            out_ev_value[o] = ev_value
            out_ev_peak[o] = ev_peak
            out_climbing[o] = climbing
            ev_peak[:] = -np.inf
            climbing[:] = 0
            n_out = o + 1
        if not finite:
            return i + 1, n_out, x_front, True
    return n_steps, n_out, x_front, False
