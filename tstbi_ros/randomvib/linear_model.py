"""The linearised TSTBI model: the core's cars, modal structure and local track, with the
wheel-rail contact linearised about the static state (:mod:`.linear_contact`), driven by many
excitations at once.

Equations (increments on the static equilibrium; the train's weight gives the deterministic
part, which Zeng et al. 2015 compute separately and this module leaves out):
    cars    M x'' + C x' + K x = S^T f,            f = J u   per wheelset (8 x 22)
    modes   q'' + 2 zeta w q' + w^2 q = -sum_w R_w^T (P, Q)_w - Gamma a_g
    local   c d' + k d = P under each wheel          (the core's Kelvin element, trapezoidal)
with u the wheelset's kinematics, the rails' motion under it (modes + the ground's rigid
motion, uniform support excitation), the irregularities, and the local deflection d taken off
the rail's height. Integration: Zhai's explicit two-step method at the core's step, as the
core (psi = phi = 1/2).

Excitations are columns: each column is a sum of harmonics per excitation kind (``KINDS``),
profile r(x) = sum_k a_k cos(O_k x) - b_k sin(O_k x) read at every wheel's chainage (the phase
lag between wheels follows), ground acceleration g(t) sum_k a_k cos(w_k t) - b_k sin(w_k t)
(uniformly modulated; integrated to velocity and displacement step by step, the trapezoidal
rule from rest). A pseudo-excitation (one harmonic, b = 0 or a = 0 for its real and imaginary
parts) and a Monte Carlo sample path (every harmonic, random phase) run through the same
compiled step, so the two differ only in their inputs.

The kernel reduces every column's responses on the fly: per channel and output time the
weighted sums of y^2, w y^2 and w^2 y^2 (the PSD's moments, see :mod:`.pem`) and, for a few
channels, the column values themselves (the time-dependent PSD).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from tstbi_ros.model.contact import load_contact
from tstbi_ros.model.kernels import hermite_weights
from tstbi_ros.model.modal import ModalStructure
from tstbi_ros.model.stepper import pack_rail_modes
from tstbi_ros.model.train import Consist, wheelset_dof
from tstbi_ros.randomvib.linear_contact import contact_jacobian

# excitation kinds: the four irregularity profiles (vertical m, alignment m, cross-level rad,
# gauge m) and the ground acceleration (lateral y, vertical z; m/s^2)
KINDS = ("vertical", "alignment", "cross_level", "gauge", "ground_y", "ground_z")
IRREGULARITY_KINDS = KINDS[:4]
GROUND_KINDS = KINDS[4:]
IRREGULARITY_TAPER_M = 30.0  # as model.irregularity.line_irregularity


@dataclass(frozen=True)
class Channels:
    """Where each response channel sits in the kernel's channel vector."""

    n_cars: int
    n_wheelsets: int
    n_spans: int

    @property
    def carbody_y(self) -> slice:  # car-body lateral acceleration (m/s^2), per car
        return slice(0, self.n_cars)

    @property
    def carbody_z(self) -> slice:  # car-body vertical acceleration (m/s^2), per car
        return slice(self.n_cars, 2 * self.n_cars)

    @property
    def lateral_force(self) -> slice:  # wheelset lateral force H = Q_l + Q_r (N)
        a = 2 * self.n_cars
        return slice(a, a + self.n_wheelsets)

    @property
    def wheel_load(self) -> slice:  # dynamic wheel load P - P_st (N), left/right per wheelset
        a = 2 * self.n_cars + self.n_wheelsets
        return slice(a, a + 2 * self.n_wheelsets)

    @property
    def wheel_lateral(self) -> slice:  # lateral wheel force Q (N), left/right per wheelset
        a = 2 * self.n_cars + 3 * self.n_wheelsets
        return slice(a, a + 2 * self.n_wheelsets)

    @property
    def girder_z(self) -> slice:  # girder mid-span vertical acceleration (m/s^2), per span
        a = 2 * self.n_cars + 5 * self.n_wheelsets
        return slice(a, a + self.n_spans)

    @property
    def girder_y(self) -> slice:  # girder mid-span lateral acceleration (m/s^2), per span
        a = 2 * self.n_cars + 5 * self.n_wheelsets + self.n_spans
        return slice(a, a + self.n_spans)

    @property
    def size(self) -> int:
        return 2 * self.n_cars + 5 * self.n_wheelsets + 2 * self.n_spans


def evaluation_filters(ch: Channels, sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """The low-passes of the evaluated channels, as the safety node applies them to the core's
    responses: wheel forces (H, P, Q) the model's measurement filter (``model/measurement.toml``,
    Butterworth 20 Hz, 4th order), car-body accelerations the default limit set's second-order
    Butterworth (10 Hz, EN 14363's band), girder accelerations none. Returns second-order sections
    (3 filters, sections, 6; padded with pass-through sections) and each channel's filter."""
    from scipy import signal

    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.model.measurement import load_measurement

    cfg = load_measurement()
    body_hz = load_limit_set().index("carbody_accel_vertical").cutoff_hz
    wheel = signal.butter(cfg.order, cfg.lowpass_hz, "lowpass", fs=sample_rate_hz, output="sos")
    body = signal.butter(2, body_hz, "lowpass", fs=sample_rate_hz, output="sos")
    n_sec = max(wheel.shape[0], body.shape[0])
    sos = np.zeros((3, n_sec, 6))
    sos[:, :, 0] = 1.0
    sos[:, :, 3] = 1.0
    sos[1, : wheel.shape[0]] = wheel
    sos[2, : body.shape[0]] = body
    which = np.zeros(ch.size, np.int64)
    which[ch.carbody_y] = 2
    which[ch.carbody_z] = 2
    which[ch.lateral_force] = 1
    which[ch.wheel_load] = 1
    which[ch.wheel_lateral] = 1
    return sos, which


@dataclass(frozen=True)
class LinearModel:
    """The linearised system at one constant speed (the creep forces depend on it)."""

    modal: ModalStructure
    consist: Consist
    speed_mps: float
    jacobians: np.ndarray  # (n_wheelsets, 8, 22) contact Jacobian per wheelset
    channels: Channels

    @property
    def p_static(self) -> np.ndarray:
        return self.consist.static_wheel_loads()


def build_linear(modal: ModalStructure, consist: Consist, speed_mps: float) -> LinearModel:
    """The contact linearised at each wheelset's static load (Hertz alone: the local track
    flexibility is a state of the model, as in the core)."""
    contact = load_contact(consist.cars[0].wheel_radius_m)
    loads = consist.static_wheel_loads()[0::2]
    cache: dict[float, np.ndarray] = {}
    jac = np.zeros((consist.n_wheelsets, 8, 22))
    for w, load in enumerate(loads):
        if load not in cache:
            cache[load] = contact_jacobian(contact, float(load), 1e-15, 0.0, speed_mps)
        jac[w] = cache[load]
    spans = modal.girder_mid_z.shape[0]
    return LinearModel(
        modal, consist, speed_mps, jac, Channels(consist.n_cars, consist.n_wheelsets, spans)
    )


@dataclass(frozen=True)
class Excitation:
    """Columns as sums of harmonics: per kind (``KINDS``) the harmonics' frequencies (rad/m
    for profiles, rad/s for the ground; (6, T), padded with zero amplitude) and coefficient
    matrices a, b (6, T, n_columns)."""

    omega: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @property
    def n_columns(self) -> int:
        return self.a.shape[2]

    def compact(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per kind the block of the columns that have it (a pseudo-excitation has one kind):
        a, b (6, T, widest block) and the blocks' first and end columns (6,)."""
        n_k, n_t, _ = self.a.shape
        used = (self.a != 0).any(axis=1) | (self.b != 0).any(axis=1)  # (6, K)
        lo = np.zeros(n_k, np.int64)
        hi = np.zeros(n_k, np.int64)
        for r in range(n_k):
            cols = np.flatnonzero(used[r])
            if cols.size:
                lo[r], hi[r] = cols[0], cols[-1] + 1
        width = max(int((hi - lo).max()), 1)
        a = np.zeros((n_k, n_t, width))
        b = np.zeros_like(a)
        for r in range(n_k):
            a[r, :, : hi[r] - lo[r]] = self.a[r, :, lo[r] : hi[r]]
            b[r, :, : hi[r] - lo[r]] = self.b[r, :, lo[r] : hi[r]]
        return a, b, lo, hi


@dataclass
class Reduction:
    """What the kernel keeps: moments (2, n_channels, n_out, 3) of the weighted y^2, raw [0]
    and evaluated [1] (:func:`evaluation_filters`), with
    ``weights`` (n_columns,) and ``omega`` (n_columns,) per column; the values of the channels
    ``selected`` per output time (n_out, n_selected, n_columns)."""

    weights: np.ndarray
    omega: np.ndarray
    selected: np.ndarray
    every: int
    moments: np.ndarray = field(default_factory=lambda: np.zeros((2, 0, 0, 3)))
    values: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))
    times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    front_m: np.ndarray = field(default_factory=lambda: np.zeros(0))


def integrate(
    model: LinearModel,
    excitation: Excitation,
    reduction: Reduction,
    start_m: float,
    seconds: float,
    dt_s: float,
    modulation: Callable[[np.ndarray], np.ndarray] | None = None,
    ground_start_s: float = 0.0,
    taper_m: float = IRREGULARITY_TAPER_M,
) -> Reduction:
    """Run the columns from rest for ``seconds`` with the leading axle at ``start_m`` at time 0;
    ``modulation(t)`` of the ground motion is evaluated at t - ``ground_start_s`` (zero before).
    The irregularities fade in over ``taper_m`` from 1 m ahead of the leading axle (a uniform
    modulation in space: the wheels start on smooth track, as in the core's runs).
    Fills and returns ``reduction``."""
    m, cons = model.modal, model.consist
    s = m.structure
    n_steps = max(1, round(seconds / dt_s))
    times = (np.arange(n_steps + 1)) * dt_s
    g_t = np.zeros(n_steps + 1)
    if modulation is not None:
        after = times >= ground_start_s
        g_t[after] = modulation(times[after] - ground_start_s)
    n_line = s.line_x_m.size
    shapes = np.ascontiguousarray(m.rail_shapes.reshape(4, n_line, 2, -1))
    packed, index, n_sig = pack_rail_modes(shapes)
    n_ground = m.participation.shape[1]
    gamma = np.ascontiguousarray(
        np.vstack(
            [m.participation[:, 0:n_ground:2].sum(1), m.participation[:, 1:n_ground:2].sum(1)]
        )
    )
    track = m.track
    c_over_k = track.fastener.vertical_damping_ns_per_m / track.fastener.vertical_stiffness_n_per_m
    contact = load_contact(cons.cars[0].wheel_radius_m)
    n_out = n_steps // reduction.every + 1
    ch = model.channels
    moments = np.zeros((2, ch.size, n_out, 3))
    sos, chan_filter = evaluation_filters(ch, 1.0 / dt_s)
    values = np.zeros((n_out, reduction.selected.size, excitation.n_columns))
    out_t = np.zeros(n_out)
    out_x = np.zeros(n_out)
    kh = np.ascontiguousarray(model.jacobians[:, 4, 8])  # Hertz stiffness per wheelset
    _integrate(  # type: ignore[call-arg]
        n_steps,
        dt_s,
        start_m,
        model.speed_mps,
        cons.axle_offsets_m,
        s.line_x_m[0],
        s.h_m,
        n_line,
        s.bridge_end_m,
        packed,
        index,
        n_sig,
        np.array([m.residual_z, m.residual_z_subgrade, m.static_z_subgrade]),
        c_over_k,
        contact.half_gauge_m,
        np.ascontiguousarray(model.jacobians),
        kh,
        *_sparse_suspension(cons.stiffness, cons.damping),
        cons.mass,
        wheelset_dof(),
        m.omega**2,
        2 * m.zeta * m.omega,
        gamma,
        np.ascontiguousarray(m.girder_mid_z),
        np.ascontiguousarray(m.girder_mid_y),
        np.ascontiguousarray(excitation.omega),
        *excitation.compact(),
        g_t,
        start_m + 1.0,
        taper_m,
        sos,
        chan_filter,
        reduction.every,
        np.ascontiguousarray(reduction.weights, dtype=np.float64),
        np.ascontiguousarray(reduction.omega, dtype=np.float64),
        np.ascontiguousarray(reduction.selected, dtype=np.int64),
        moments,
        values,
        out_t,
        out_x,
    )
    reduction.moments, reduction.values = moments, values
    reduction.times_s, reduction.front_m = out_t, out_x
    return reduction


def _sparse_suspension(k: np.ndarray, c: np.ndarray):
    """Per car the nonzero entries of K and C (their union): counts, rows, columns, values."""
    nz = [np.argwhere((k[i] != 0) | (c[i] != 0)) for i in range(k.shape[0])]
    n_max = max(len(z) for z in nz)
    rows = np.zeros((k.shape[0], n_max), np.int64)
    cols = np.zeros_like(rows)
    kv = np.zeros((k.shape[0], n_max))
    cv = np.zeros_like(kv)
    for i, z in enumerate(nz):
        rows[i, : len(z)], cols[i, : len(z)] = z[:, 0], z[:, 1]
        kv[i, : len(z)], cv[i, : len(z)] = k[i][z[:, 0], z[:, 1]], c[i][z[:, 0], z[:, 1]]
    return np.array([len(z) for z in nz], np.int64), rows, cols, kv, cv


@nb.njit(cache=True, nogil=True)
def _harmonics(omega, a, b, lo, hi, x, out_val, out_rate, rate_scale, cbuf, sbuf):
    """Profile values (and rates x rate_scale) at the points x (n,) for the columns lo..hi
    (the others do not have this kind): out (n, lo:hi) = C a - S b, rate = -rate_scale
    (S_w a + C_w b), C = cos(O x), S = sin(O x); a, b (T, >= hi - lo) the kind's compact block."""
    if hi <= lo:
        return
    n, t = x.size, omega.size
    a = np.ascontiguousarray(a[:, : hi - lo])
    b = np.ascontiguousarray(b[:, : hi - lo])
    for i in range(n):
        for k in range(t):
            cbuf[i, k] = np.cos(omega[k] * x[i])
            sbuf[i, k] = np.sin(omega[k] * x[i])
    out_val[:, lo:hi] = np.dot(cbuf, a) - np.dot(sbuf, b)
    if rate_scale != 0.0:
        for i in range(n):
            for k in range(t):
                cbuf[i, k] *= omega[k]
                sbuf[i, k] *= omega[k]
        out_rate[:, lo:hi] = -rate_scale * (np.dot(sbuf, a) + np.dot(cbuf, b))


@nb.njit(cache=True, nogil=True)
def _integrate(
    n_steps, dt, start_m, speed, offsets, line_x0, h, n_nodes, bridge_end, packed, index,
    n_sig, residuals, c_over_k, b0, jac, kh, veh_nz, veh_rows, veh_cols, veh_kv, veh_cv, veh_m,
    ws_dof, omega2, two_zw, gamma, mid_z, mid_y, ex_omega, ex_a, ex_b, ex_lo, ex_hi, g_t,
    taper_start, taper_m, sos, chan_filter, every, weights, col_omega, selected, moments, values,
    out_t, out_x,
):  # fmt: skip
    n_ws = offsets.size
    n_cars = n_ws // 4
    n_modes = omega2.size
    k_cols = weights.size
    n_t = ex_omega.shape[1]
    spans = mid_z.shape[0]
    # state (increments on the static equilibrium), columns last
    x = np.zeros((n_cars, 31, k_cols))
    v = np.zeros_like(x)
    acc = np.zeros_like(x)
    acc_prev = np.zeros_like(x)
    q = np.zeros((n_modes, k_cols))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    qdd_prev = np.zeros_like(q)
    d_loc = np.zeros((2 * n_ws, k_cols))
    p_old = np.zeros((2 * n_ws, k_cols))
    # work
    rows = [np.zeros((n_ws, n_sig[c])) for c in range(4)]
    qsub = [np.zeros((n_sig[c], k_cols)) for c in range(4)]
    rail = np.zeros((4, n_ws, k_cols))
    rail_v = np.zeros((4, n_ws, k_cols))
    force = np.zeros((4, n_ws, k_cols))  # on the rail rows: P_l, Q_l, P_r, Q_r
    irr = np.zeros((4, n_ws, k_cols))
    irr_rate = np.zeros((4, n_ws, k_cols))
    cbuf = np.zeros((n_ws, n_t))
    sbuf = np.zeros((n_ws, n_t))
    cg = np.zeros((1, n_t))
    sg = np.zeros((1, n_t))
    ground = np.zeros((2, 3, k_cols))  # (y, z) x (a, v, d)
    tmp = np.zeros((1, k_cols))
    u = np.zeros((22, k_cols))
    fout = np.zeros((8, k_cols))
    p_rigid = np.zeros((2, k_cols))
    fw = np.zeros((n_cars, 31, k_cols))
    n_ch = 2 * n_cars + 5 * n_ws + 2 * spans
    chan = np.zeros((n_ch, k_cols))
    chanf = np.zeros((n_ch, k_cols))
    zi = np.zeros((n_ch, sos.shape[1], 2, k_cols))
    xw = np.zeros(n_ws)
    elem = np.zeros(n_ws, np.int64)
    wts = np.zeros((n_ws, 4))
    regime = np.zeros(n_ws, np.int64)
    w_k = np.zeros((3, k_cols))
    for c in range(k_cols):
        w_k[0, c] = weights[c]
        w_k[1, c] = weights[c] * col_omega[c]
        w_k[2, c] = weights[c] * col_omega[c] * col_omega[c]
    o = 0
    for step in range(n_steps + 1):
        t = step * dt
        if step > 0:
            psi = 0.0 if step == 1 else 0.5
            for i in range(n_cars):
                for j in range(31):
                    for c in range(k_cols):
                        x[i, j, c] += (
                            v[i, j, c] * dt
                            + ((0.5 + psi) * acc[i, j, c] - psi * acc_prev[i, j, c]) * dt * dt
                        )
                        v[i, j, c] += ((1 + psi) * acc[i, j, c] - psi * acc_prev[i, j, c]) * dt
                        acc_prev[i, j, c] = acc[i, j, c]
            for i in range(n_modes):
                for c in range(k_cols):
                    q[i, c] += (
                        qd[i, c] * dt + ((0.5 + psi) * qdd[i, c] - psi * qdd_prev[i, c]) * dt * dt
                    )
                    qd[i, c] += ((1 + psi) * qdd[i, c] - psi * qdd_prev[i, c]) * dt
                    qdd_prev[i, c] = qdd[i, c]
        front = start_m + speed * t
        # wheels on the rail elements, and under which local track
        for w in range(n_ws):
            xw[w] = front + offsets[w]
            u_ = (xw[w] - line_x0) / h
            if u_ < 0.0 or u_ > n_nodes - 1:
                elem[w] = 0
                for k in range(4):
                    wts[w, k] = 0.0
                regime[w] = 2
            else:
                e = min(int(u_), n_nodes - 2)
                xi = u_ - e
                elem[w] = e
                hw = hermite_weights(xi, h)
                for k in range(4):
                    wts[w, k] = hw[k]
                regime[w] = 0 if (xw[w] >= 0.0 and xw[w] <= bridge_end) else 1
        for c in range(4):
            r = rows[c]
            for w in range(n_ws):
                e = elem[w]
                for k in range(n_sig[c]):
                    r[w, k] = (
                        wts[w, 0] * packed[c, e, 0, k]
                        + wts[w, 1] * packed[c, e, 1, k]
                        + wts[w, 2] * packed[c, e + 1, 0, k]
                        + wts[w, 3] * packed[c, e + 1, 1, k]
                    )
        # ground motion of every column (uniform at all supports): the modulated acceleration,
        # its velocity and displacement by the trapezoidal rule from rest (as the core's
        # SupportMotion; the uniform drift it leaves is a rigid motion of the whole system)
        gt = g_t[step]
        for d in range(2):
            kind = 4 + d
            for k in range(n_t):
                cg[0, k] = np.cos(ex_omega[kind, k] * t)
                sg[0, k] = np.sin(ex_omega[kind, k] * t)
            lo, hi = ex_lo[kind], ex_hi[kind]
            if hi <= lo:
                continue
            n_r = hi - lo
            tmp[:, :n_r] = np.dot(cg, np.ascontiguousarray(ex_a[kind][:, :n_r])) - np.dot(
                sg, np.ascontiguousarray(ex_b[kind][:, :n_r])
            )
            for c in range(lo, hi):
                a_new = gt * tmp[0, c - lo]
                if step > 0:
                    v_new = ground[d, 1, c] + 0.5 * (ground[d, 0, c] + a_new) * dt
                    ground[d, 2, c] += 0.5 * (ground[d, 1, c] + v_new) * dt
                    ground[d, 1, c] = v_new
                ground[d, 0, c] = a_new
        # rails under the wheels: modes + the ground's rigid motion (z rows 0, 2; y rows 1, 3)
        for c in range(4):
            n_c = n_sig[c]
            qs = qsub[c]
            for k in range(n_c):
                qs[k, :] = q[index[c, k], :]
            if n_c > 0:
                rail[c] = np.dot(rows[c], qs)
                if c % 2 == 1:  # only the lateral rail velocity enters the contact (creep)
                    for k in range(n_c):
                        qs[k, :] = qd[index[c, k], :]
                    rail_v[c] = np.dot(rows[c], qs)
            else:
                rail[c] = 0.0
                rail_v[c] = 0.0
            d = 1 if c % 2 == 0 else 0  # z rows take the vertical ground, y rows the lateral
            for w in range(n_ws):
                for cc in range(k_cols):
                    rail[c, w, cc] += ground[d, 2, cc]
                    rail_v[c, w, cc] += ground[d, 1, cc]
        # irregularities under the wheels
        for kind in range(4):
            _harmonics(
                ex_omega[kind], ex_a[kind], ex_b[kind], ex_lo[kind], ex_hi[kind], xw, irr[kind],
                irr_rate[kind],
                speed if kind % 2 == 1 else 0.0, cbuf, sbuf,
            )  # fmt: skip
        # the irregularities fade in over ``taper_m`` from ``taper_start`` (a cosine taper, as
        # the core's line_irregularity): every wheel starts on smooth track
        for w in range(n_ws):
            sx = (xw[w] - taper_start) / taper_m if taper_m > 0.0 else 1.0
            if sx >= 1.0:
                continue
            if sx <= 0.0:
                wt, dwt = 0.0, 0.0
            else:
                wt = 0.5 - 0.5 * np.cos(np.pi * sx)
                dwt = 0.5 * np.pi / taper_m * np.sin(np.pi * sx)
            for kind in range(4):
                for cc in range(k_cols):
                    irr_rate[kind, w, cc] = (
                        wt * irr_rate[kind, w, cc] + speed * dwt * irr[kind, w, cc]
                    )
                    irr[kind, w, cc] *= wt
        # contact per wheelset: the local track element, then the linear law
        for w in range(n_ws):
            car, j = w // 4, w % 4
            for d in range(4):
                u[d, :] = x[car, ws_dof[j, d], :]
                u[4 + d, :] = v[car, ws_dof[j, d], :]
            for c in range(4):
                u[8 + c, :] = rail[c, w, :]
                u[12 + c, :] = rail_v[c, w, :]
            for cc in range(k_cols):
                zv, th = irr[0, w, cc], irr[2, w, cc]
                ya, ga = irr[1, w, cc], irr[3, w, cc]
                u[16, cc] = zv + b0 * th
                u[17, cc] = zv - b0 * th
                u[18, cc] = ya + 0.5 * ga
                u[19, cc] = ya - 0.5 * ga
                u[20, cc] = irr_rate[1, w, cc] + 0.5 * irr_rate[3, w, cc]
                u[21, cc] = irr_rate[1, w, cc] - 0.5 * irr_rate[3, w, cc]
            k_loc = 1.0 / residuals[regime[w]]
            c_loc = k_loc * c_over_k
            denom = c_loc / dt + 0.5 * k_loc
            alpha = (c_loc / dt - 0.5 * k_loc) / denom
            beta = 0.5 / denom
            jw = jac[w]
            p_rigid[:, :] = np.dot(jw[4:6], u)  # P with the local track still rigid
            k_h = kh[w]
            for side in range(2):
                i = 2 * w + side
                row = 8 if side == 0 else 10
                for cc in range(k_cols):
                    carried = alpha * d_loc[i, cc] + beta * p_old[i, cc]
                    p_new = (p_rigid[side, cc] - k_h * carried) / (1.0 + k_h * beta)
                    d_loc[i, cc] = carried + beta * p_new
                    p_old[i, cc] = p_new
                    u[row, cc] -= d_loc[i, cc]
            fout[:, :] = np.dot(jw, u)
            for d in range(4):
                fw[car, ws_dof[j, d], :] = fout[d, :]
            force[0, w, :] = fout[4, :]
            force[2, w, :] = fout[5, :]
            force[1, w, :] = fout[6, :]
            force[3, w, :] = fout[7, :]
        # cars: the suspension's nonzero couplings (14 % of the 31 x 31 blocks)
        for i in range(n_cars):
            acc[i] = fw[i]
            for e in range(veh_nz[i]):
                r_, c_ = veh_rows[i, e], veh_cols[i, e]
                kv, cv = veh_kv[i, e], veh_cv[i, e]
                for cc in range(k_cols):
                    acc[i, r_, cc] -= kv * x[i, c_, cc] + cv * v[i, c_, cc]
            for j in range(31):
                inv_m = 1.0 / veh_m[i, j]
                for cc in range(k_cols):
                    acc[i, j, cc] *= inv_m
        # modes
        for k in range(n_modes):
            for cc in range(k_cols):
                qdd[k, cc] = (
                    -two_zw[k] * qd[k, cc]
                    - omega2[k] * q[k, cc]
                    - gamma[0, k] * ground[0, 0, cc]
                    - gamma[1, k] * ground[1, 0, cc]
                )
        for c in range(4):
            n_c = n_sig[c]
            if n_c == 0:
                continue
            proj = np.dot(np.ascontiguousarray(rows[c].T), force[c])
            for k in range(n_c):
                qdd[index[c, k], :] -= proj[k, :]
        # channels, raw and evaluated (each through its low-pass, at every step)
        for i in range(n_cars):
            chan[i, :] = acc[i, 0, :]
            chan[n_cars + i, :] = acc[i, 1, :]
        base = 2 * n_cars
        for w in range(n_ws):
            chan[base + w, :] = force[1, w, :] + force[3, w, :]
            chan[base + n_ws + 2 * w, :] = force[0, w, :]
            chan[base + n_ws + 2 * w + 1, :] = force[2, w, :]
            chan[base + 3 * n_ws + 2 * w, :] = force[1, w, :]
            chan[base + 3 * n_ws + 2 * w + 1, :] = force[3, w, :]
        base += 5 * n_ws
        for i in range(base):  # the girders' channels are not filtered
            f = chan_filter[i]
            for cc in range(k_cols):
                x_n = chan[i, cc]
                for sec in range(sos.shape[1]):  # direct form II transposed (scipy's sosfilt)
                    b0_, b1_, b2_ = sos[f, sec, 0], sos[f, sec, 1], sos[f, sec, 2]
                    a1_, a2_ = sos[f, sec, 4], sos[f, sec, 5]
                    y_n = b0_ * x_n + zi[i, sec, 0, cc]
                    zi[i, sec, 0, cc] = b1_ * x_n - a1_ * y_n + zi[i, sec, 1, cc]
                    zi[i, sec, 1, cc] = b2_ * x_n - a2_ * y_n
                    x_n = y_n
                chanf[i, cc] = x_n
        if step % every != 0:
            continue
        chan[base : base + spans, :] = np.dot(mid_z, qdd)
        chan[base + spans : base + 2 * spans, :] = np.dot(mid_y, qdd)
        for sp in range(spans):
            chan[base + sp, :] += ground[1, 0, :]
            chan[base + spans + sp, :] += ground[0, 0, :]
        chanf[base:, :] = chan[base:, :]
        for i in range(n_ch):
            for cc in range(k_cols):
                y2 = chan[i, cc] * chan[i, cc]
                moments[0, i, o, 0] += w_k[0, cc] * y2
                moments[0, i, o, 1] += w_k[1, cc] * y2
                moments[0, i, o, 2] += w_k[2, cc] * y2
                y2 = chanf[i, cc] * chanf[i, cc]
                moments[1, i, o, 0] += w_k[0, cc] * y2
                moments[1, i, o, 1] += w_k[1, cc] * y2
                moments[1, i, o, 2] += w_k[2, cc] * y2
        for s_ in range(selected.size):
            values[o, s_, :] = chan[selected[s_], :]
        out_t[o] = t
        out_x[o] = front
        o += 1
