"""Wheel-rail contact, in one place: the laws, their numpy reference and the compiled kernel
that runs, side by side (tested equal).

- Normal (Zhang, Wu et al.): P = (dz / G)^(3/2) for a compression dz > 0, P = 0 while separated;
  G = 3.86e-8 R^-0.115 m/N^(2/3) (worn tread) or 4.57e-8 R^-0.149 (conical tread); in series
  with the local track flexibility under the wheel (a Kelvin element, trapezoidal rule).
- Creep (Kalker linear theory; Zhang, Wu et al.; Structures20): f11, f22 (N), f23 (N m), f33
  (N m^2) scaled with the contact ellipse of the load ((a b) ~ N^(2/3)), saturated after
  Shen-Hedrick-Elkins; spin from the conical tread's contact angle.
- Flange (Structures20 2020): knife-edge, lateral clearance 10 mm, lateral stiffness 1.617e7 N/m,
  in series with the rail's local lateral flexibility.
Per wheelset (left wheel at y = +b0): creepages (Zhang, Wu et al.; Structures20; linear theory,
conical tread of conicity lambda, rolling radius r0, speed v):
  xi_x(L/R) = -/+ (lambda y / r0 + b0 psi' / v),   xi_y = y' / v - psi
with y, y' relative to the track centre line. Creep forces oppose the creepages:
F_x = -f11 xi_x, F_y = -f22 xi_y - f23 xi_sp, M_z = f23 xi_y - f33 xi_sp (per wheel).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from tstbi_ros.datafiles import load_packaged

G_WORN = (3.86e-8, -0.115)
G_CONICAL = (4.57e-8, -0.149)


def hertz_constant(wheel_radius_m: float, profile: str = "worn") -> float:
    """G (m / N^(2/3)) of the Hertz law for the wheel radius."""
    a, b = G_WORN if profile == "worn" else G_CONICAL
    return a * wheel_radius_m**b


def hertz_force(compression_m: np.ndarray, g: float) -> np.ndarray:
    """P (N) for the compressions (m); zero where the wheel is separated (dz <= 0)."""
    dz = np.maximum(np.asarray(compression_m, dtype=float), 0.0)
    return (dz / g) ** 1.5


def hertz_compression(load_n: float, g: float) -> float:
    """Static compression (m) under a wheel load (N)."""
    return g * load_n ** (2.0 / 3.0)


def hertz_stiffness(load_n: float, g: float) -> float:
    """Linearised contact stiffness dP/dz (N/m) at a wheel load: 1.5 P^(1/3) / G."""
    return 1.5 * load_n ** (1.0 / 3.0) / g


def flange_force(
    lateral_displacement_m: np.ndarray,
    clearance_m: float = 0.010,
    stiffness_n_per_m: float = 1.617e7,
) -> np.ndarray:
    """Lateral flange force (N) on a wheelset displaced by y relative to the track centre:
    -k (y - clearance) beyond +clearance, -k (y + clearance) beyond -clearance, 0 between."""
    y = np.asarray(lateral_displacement_m, dtype=float)
    return np.where(
        y > clearance_m,
        -stiffness_n_per_m * (y - clearance_m),
        np.where(y < -clearance_m, -stiffness_n_per_m * (y + clearance_m), 0.0),
    )


@dataclass(frozen=True)
class ContactParams:
    g_hertz: float
    half_gauge_m: float
    conicity: float
    reference_load_n: float
    f11: float
    f22: float
    f23: float
    f33: float
    friction: float
    flange_clearance_m: float
    flange_stiffness: float
    wheel_radius_m: float


def load_contact(wheel_radius_m: float) -> ContactParams:
    """Contact parameters from ``data/model/contact.toml`` for a wheel radius."""
    doc = load_packaged("model/contact.toml")
    creep, geo, flange = doc["creep"], doc["geometry"], doc["flange"]
    return ContactParams(
        g_hertz=hertz_constant(wheel_radius_m, doc["normal"]["profile"]),
        half_gauge_m=geo["half_gauge_m"],
        conicity=geo["conicity"],
        reference_load_n=creep["reference_load_n"],
        f11=creep["f11_n"],
        f22=creep["f22_n"],
        f23=creep["f23_nm"],
        f33=creep["f33_nm2"],
        friction=creep["friction"],
        flange_clearance_m=flange["clearance_m"],
        flange_stiffness=flange["stiffness_n_per_m"],
        wheel_radius_m=wheel_radius_m,
    )


def normal_forces(d0: np.ndarray, residual: np.ndarray, g: float, guess: np.ndarray) -> np.ndarray:
    """P >= 0 with G P^(2/3) + r P = d0 (Hertz in series with the local track compliance r);
    P = 0 where d0 <= 0 (the wheel is off the rail). Newton from ``guess``."""
    p = np.where(d0 > 0, np.maximum(guess, (np.maximum(d0, 0) / g) ** 1.5 * 0.5), 0.0)
    for _ in range(8):
        cbrt = np.cbrt(np.maximum(p, 1e-12))
        f = g * cbrt * cbrt + residual * p - d0
        df = (2.0 / 3.0) * g / cbrt + residual
        p = np.maximum(p - f / df, 0.0)
    return np.where(d0 > 0, p, 0.0)


def saturate(
    fx: np.ndarray, fy: np.ndarray, normal: np.ndarray, friction: float
) -> tuple[np.ndarray, np.ndarray]:
    """Shen-Hedrick-Elkins: scale the linear creep forces so their resultant stays below
    mu N: F' = mu N (e - e^2 / 3 + e^3 / 27) for e = F / (mu N) <= 3, else mu N."""
    f = np.hypot(fx, fy)
    limit = friction * normal
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(limit > 0, f / limit, np.inf)
        sat = np.where(e <= 3.0, limit * (e - e * e / 3.0 + e**3 / 27.0), limit)
        k = np.where(f > 0, sat / f, 0.0)
    return fx * k, fy * k


def creep_forces(
    p: ContactParams,
    y_rel: np.ndarray,
    vy_rel: np.ndarray,
    psi: np.ndarray,
    dpsi: np.ndarray,
    speed: float,
    load_l: np.ndarray,
    load_r: np.ndarray,
):
    """Per wheelset: (Fx_L, Fx_R, Fy_L, Fy_R, Mz_L + Mz_R) on the wheels (N, N m).

    Spin creepage xi_sp = psi' / v -/+ lambda / r0 (left/right: the contact angle of the
    conical tread); F_y = -f22 xi_y - f23 xi_sp, M_z = f23 xi_y - f33 xi_sp (Kalker linear).
    """
    v = max(speed, 0.1)
    n_l = np.maximum(load_l, 0.0) / p.reference_load_n
    n_r = np.maximum(load_r, 0.0) / p.reference_load_n
    s_l, s_r = np.cbrt(n_l) ** 2, np.cbrt(n_r) ** 2  # a b ~ N^(2/3)
    xi_x = p.conicity * y_rel / p.wheel_radius_m + p.half_gauge_m * dpsi / v
    xi_y = vy_rel / v - psi
    spin = p.conicity / p.wheel_radius_m
    sp_l, sp_r = dpsi / v - spin, dpsi / v + spin
    fy_l_lin = -p.f22 * s_l * xi_y - p.f23 * n_l * sp_l
    fy_r_lin = -p.f22 * s_r * xi_y - p.f23 * n_r * sp_r
    fx_l, fy_l = saturate(p.f11 * s_l * xi_x, fy_l_lin, load_l, p.friction)
    fx_r, fy_r = saturate(-p.f11 * s_r * xi_x, fy_r_lin, load_r, p.friction)
    mz = (p.f23 * n_l * xi_y - p.f33 * n_l * s_l * sp_l) + (
        p.f23 * n_r * xi_y - p.f33 * n_r * s_r * sp_r
    )  # f33 ~ N^(4/3)
    return fx_l, fx_r, fy_l, fy_r, mz


def flange_forces(
    p: ContactParams, y_rel: np.ndarray, gauge_change: np.ndarray, residual_y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Flange forces on the left and right wheels (N, along y) for wheelsets displaced by
    y_rel from the track centre; the gauge opening widens the clearance on both sides; the
    rail's local lateral flexibility acts in series with the flange stiffness."""
    k = 1.0 / (1.0 / p.flange_stiffness + residual_y)
    clearance = p.flange_clearance_m + 0.5 * gauge_change
    left = np.where(y_rel > clearance, -k * (y_rel - clearance), 0.0)
    right = np.where(y_rel < -clearance, -k * (y_rel + clearance), 0.0)
    return left, right


def wheelset_forces_numpy(
    c: ContactParams,
    c_over_k: float,
    disp: np.ndarray,
    vel: np.ndarray,
    irr: np.ndarray,
    ws_x: np.ndarray,
    ws_v: np.ndarray,
    res_z: np.ndarray,
    res_y: np.ndarray,
    d_loc: np.ndarray,
    p_prev: np.ndarray,
    speed: float,
    dt: float,
    fw: np.ndarray,
    q: np.ndarray,
    flags: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """All wheel-rail forces of all wheelsets, vectorised: the reference the compiled
    :func:`wheelset_forces` is tested against (same arguments; fw, q, flags are filled).
    Returns the new local track deflections and normal forces (2 n)."""
    b0, r0 = c.half_gauge_m, c.wheel_radius_m
    zl, zr, yl, yr, dyl, dyr = irr
    y, z, phi, psi = ws_x.T
    dy, _, _, dpsi = ws_v.T
    d_l = disp[0] + zl - (z + b0 * phi)
    d_r = disp[2] + zr - (z - b0 * phi)
    d0 = np.stack([d_l, d_r], axis=1).ravel()
    # local track flexibility under each wheel: a massless Kelvin element (spring of the
    # residual compliance, damper of the fasteners it involves), trapezoidal rule
    k_loc = 1.0 / np.repeat(res_z, 2)
    c_loc = k_loc * c_over_k
    denom = c_loc / dt + 0.5 * k_loc
    alpha, beta = (c_loc / dt - 0.5 * k_loc) / denom, 0.5 / denom
    carried = alpha * d_loc + beta * p_prev
    p = normal_forces(d0 - carried, beta, c.g_hertz, p_prev)
    p_l, p_r = p[0::2], p[1::2]
    # lateral: relative to the track centre line
    y_rel = y - 0.5 * (disp[1] + disp[3] + yl + yr)
    vy_rel = dy - 0.5 * (vel[1] + vel[3] + dyl + dyr)
    fx_l, fx_r, fy_l, fy_r, mz = creep_forces(c, y_rel, vy_rel, psi, dpsi, speed, p_l, p_r)
    fl_l, fl_r = flange_forces(c, y_rel, yl - yr, res_y)
    # the tread's contact angle (tan = conicity) tilts the normal force inwards: on the
    # left wheel towards -y, on the right towards +y; it balances the spin creep
    lam = c.conicity
    q_l, q_r = fy_l + fl_l - lam * p_l, fy_r + fl_r + lam * p_r
    q[0::2], q[1::2] = q_l, q_r
    flange = np.stack([fl_l != 0, fl_r != 0], axis=1).ravel()
    flags[:] = np.where(p == 0, np.where(flange, 3, 2), np.where(flange, 1, 0))
    fw[:, 0] = q_l + q_r
    fw[:, 1] = p_l + p_r
    fw[:, 2] = b0 * (p_l - p_r) + r0 * (q_l + q_r)
    fw[:, 3] = b0 * (fx_r - fx_l) + mz
    return carried + beta * p, p


class ContactKernelParams(NamedTuple):
    """What the compiled kernel reads of :class:`ContactParams` (and the fasteners' damping
    over stiffness), by name."""

    half_gauge_m: float
    wheel_radius_m: float
    g_hertz: float
    conicity: float
    f11: float
    f22: float
    f23: float
    f33: float
    reference_load_n: float
    friction: float
    flange_clearance_m: float
    flange_stiffness: float
    fastener_c_over_k: float


def kernel_params(c: ContactParams, fastener_c_over_k: float) -> ContactKernelParams:
    return ContactKernelParams(
        c.half_gauge_m,
        c.wheel_radius_m,
        c.g_hertz,
        c.conicity,
        c.f11,
        c.f22,
        c.f23,
        c.f33,
        c.reference_load_n,
        c.friction,
        c.flange_clearance_m,
        c.flange_stiffness,
        fastener_c_over_k,
    )


@nb.njit(cache=True, nogil=True)
def _saturate(fx: float, fy: float, normal: float, mu: float):
    f = np.sqrt(fx * fx + fy * fy)
    limit = mu * normal
    if f == 0.0 or limit <= 0.0:
        return 0.0, 0.0
    e = f / limit
    sat = limit * (e - e * e / 3.0 + e * e * e / 27.0) if e <= 3.0 else limit
    k = sat / f
    return fx * k, fy * k


@nb.njit(cache=True, nogil=True)
def wheelset_forces(
    disp, vel, irr, ws, ws_v, res_z, res_y, d_loc, p, params, speed, dt, fw, q, flags
):
    """All wheel-rail forces of all wheelsets in one pass: the models of the numpy reference
    above (:func:`wheelset_forces_numpy`), compiled.

    disp, vel: (4, n) rail (left z, left y, right z, right y); irr: (6, n) from
    :func:`irregularity_at`; ws, ws_v: (n, 4) wheelset y, z, phi, psi and rates; res_z/y: (n,)
    local compliances; d_loc, p: (2 n) local track deflection and normal force (updated);
    params: :class:`ContactKernelParams`. Outputs: fw (n, 4) generalised forces on y, z, phi, psi;
    q (2 n) lateral forces; flags (2 n) ``codes.ContactState``: 0 tread, 1 flange, 2 lost,
    3 lost with the flange in contact.
    """
    b0, r0, g, lam = params.half_gauge_m, params.wheel_radius_m, params.g_hertz, params.conicity
    f11, f22, f23, f33 = params.f11, params.f22, params.f23, params.f33
    n_ref, mu = params.reference_load_n, params.friction
    clear0, k_fl = params.flange_clearance_m, params.flange_stiffness
    c_over_k = params.fastener_c_over_k
    v = max(speed, 0.1)
    for j in range(ws.shape[0]):
        y, z, phi, psi = ws[j, 0], ws[j, 1], ws[j, 2], ws[j, 3]
        dy, dpsi = ws_v[j, 0], ws_v[j, 3]
        # local track: Kelvin element c d' + k d = P, trapezoidal rule (second order)
        k_loc = 1.0 / res_z[j]
        c_loc = k_loc * c_over_k
        denom = c_loc / dt + 0.5 * k_loc
        alpha = (c_loc / dt - 0.5 * k_loc) / denom
        beta = 0.5 / denom
        p_l = p_r = 0.0  # (scalars: an array here was an allocation per wheelset and step)
        for side in range(2):
            sign = 1.0 if side == 0 else -1.0
            d0 = disp[2 * side, j] + irr[side, j] - (z + sign * b0 * phi)
            i = 2 * j + side
            p_old = p[i]
            carried = alpha * d_loc[i] + beta * p_old  # d_new = carried + beta P_new
            target = d0 - carried
            if target <= 0.0:
                pn = 0.0
            else:
                pn = max(p[i], 0.5 * (target / g) ** 1.5)
                for _ in range(20):  # Newton; converges in 2-4 from the last step's force
                    cb = np.cbrt(max(pn, 1e-12))
                    f = g * cb * cb + beta * pn - target
                    df = (2.0 / 3.0) * g / cb + beta
                    step = f / df
                    pn = max(pn - step, 0.0)
                    if abs(step) <= 1e-10 * pn + 1e-9:
                        break
            d_loc[i] = carried + beta * pn
            p[i] = pn
            if side == 0:
                p_l = pn
            else:
                p_r = pn
        y_track = 0.5 * (disp[1, j] + disp[3, j] + irr[2, j] + irr[3, j])
        vy_track = 0.5 * (vel[1, j] + vel[3, j] + irr[4, j] + irr[5, j])
        gauge = irr[2, j] - irr[3, j]
        y_rel = y - y_track
        vy_rel = dy - vy_track
        n_l, n_r = p_l / n_ref, p_r / n_ref
        s_l, s_r = np.cbrt(n_l) ** 2, np.cbrt(n_r) ** 2
        xi_x = lam * y_rel / r0 + b0 * dpsi / v
        xi_y = vy_rel / v - psi
        spin = lam / r0
        sp_l, sp_r = dpsi / v - spin, dpsi / v + spin
        fx_l, fy_l = _saturate(f11 * s_l * xi_x, -f22 * s_l * xi_y - f23 * n_l * sp_l, p_l, mu)
        fx_r, fy_r = _saturate(-f11 * s_r * xi_x, -f22 * s_r * xi_y - f23 * n_r * sp_r, p_r, mu)
        mz = (f23 * n_l * xi_y - f33 * n_l * s_l * sp_l) + (
            f23 * n_r * xi_y - f33 * n_r * s_r * sp_r
        )
        k_eff = 1.0 / (1.0 / k_fl + res_y[j])
        clearance = clear0 + 0.5 * gauge
        fl_l = -k_eff * (y_rel - clearance) if y_rel > clearance else 0.0
        fl_r = -k_eff * (y_rel + clearance) if y_rel < -clearance else 0.0
        q_l = fy_l + fl_l - lam * p_l
        q_r = fy_r + fl_r + lam * p_r
        q[2 * j] = q_l
        q[2 * j + 1] = q_r
        flags[2 * j] = (3 if fl_l != 0.0 else 2) if p_l == 0.0 else (1 if fl_l != 0.0 else 0)
        flags[2 * j + 1] = (3 if fl_r != 0.0 else 2) if p_r == 0.0 else (1 if fl_r != 0.0 else 0)
        fw[j, 0] = q_l + q_r
        fw[j, 1] = p_l + p_r
        fw[j, 2] = b0 * (p_l - p_r) + r0 * (q_l + q_r)
        fw[j, 3] = b0 * (fx_r - fx_l) + mz
