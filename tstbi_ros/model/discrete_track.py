"""A reference for the local track under a wheel: one wheel rolling over a finely meshed rail
on discrete fasteners (validation only; the live model uses the modal structure with the
residual compliance under each wheel, see :mod:`tstbi_ros.model.modal`).

Vertical plane: the rail as Euler-Bernoulli beam elements (Hermite cubics, ``per_bay``
elements per fastener bay, consistent mass), a Kelvin fastener (the track file's vertical
stiffness and damping) at every seat on a rigid slab (the CA mortar under one seat,
1.5e9 N/m^2 x 0.625 m, is ~19 x stiffer than the pad), a wheel of the unsprung mass under the
constant static wheel load (above ~10 Hz the primary suspension isolates the bogie: the P2
range), Hertz contact P = (delta / G)^1.5 with loss of contact, and the vertical irregularity
profile r(x) between them. The rail and the wheel are integrated together by Newmark's
average acceleration (implicit, unconditionally stable): per step the rail's free motion and
its dynamic flexibility under the contact point, then the contact force from one scalar
equation (Newton, bracketed). Beam on discrete supports with a moving wheel: the classical
reference of wheel-track dynamics (e.g. Knothe and Grassie's review of the P1 / P2 forces);
the rail mass takes part in every resonance here, unlike the massless local spring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, diags
from scipy.sparse.linalg import splu

from tstbi_ros.model.beam import consistent_mass, shape_functions, stiffness
from tstbi_ros.model.params import Track


@dataclass(frozen=True)
class WheelOnRail:
    """The run's time histories: time (s), wheel position (m), contact force (N)."""

    t_s: np.ndarray
    x_m: np.ndarray
    p_n: np.ndarray


def _beam_matrices(n_el: int, h: float, ei: float, rho_a: float) -> tuple:
    """Global (2 (n_el + 1)) stiffness and consistent mass of a uniform Hermite beam."""
    k_e, m_e = stiffness(ei, h), consistent_mass(rho_a, h)
    dofs = 2 * np.arange(n_el)[:, None] + np.arange(4)  # (n_el, 4)
    rows = np.repeat(dofs, 4, axis=1).ravel()
    cols = np.tile(dofs, (1, 4)).ravel()
    n = 2 * (n_el + 1)
    k = coo_matrix((np.tile(k_e.ravel(), n_el), (rows, cols)), shape=(n, n)).tocsc()
    m = coo_matrix((np.tile(m_e.ravel(), n_el), (rows, cols)), shape=(n, n)).tocsc()
    return k, m


def _contact_force(
    d_free: float, wheel_flex: float, rail_flex: float, load: float, g: float, guess: float
) -> float:
    """The contact force P >= 0 with d_free + wheel_flex (load - P) - rail_flex P =
    g P^(2/3) (0 when even P = 0 leaves a gap), by bisection (robust at the cusp of loss of
    contact)."""

    def gap(force: float) -> float:
        delta = d_free + wheel_flex * (load - force) - rail_flex * force
        return delta - g * max(force, 0.0) ** (2.0 / 3.0)

    if gap(0.0) <= 0.0:
        return 0.0  # the wheel has left the rail
    lo, hi = 0.0, max(2.0 * guess, load)
    while gap(hi) > 0.0:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if gap(mid) > 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-6 * hi:
            break
    return 0.5 * (lo + hi)


def roll_wheel(
    track: Track,
    *,
    speed_mps: float,
    wheel_mass_kg: float,
    static_load_n: float,
    g_hertz: float,
    profile,
    run_m: float,
    per_bay: int = 4,
    margin_m: float = 20.0,
    dt_s: float = 1.0e-4,
) -> WheelOnRail:
    """One wheel at ``speed_mps`` over ``run_m`` of rail on discrete fasteners; ``profile``:
    the rail's vertical irregularity r(x) (m, up positive; callable on arrays, x from the
    run's start). The rail extends ``margin_m`` beyond the run at both ends; the wheel starts
    in static equilibrium at a fastener."""
    rail, fast = track.rail, track.fastener
    bay = fast.spacing_m
    h = bay / per_bay
    n_bays = math.ceil((run_m + 2 * margin_m) / bay)
    n_el = n_bays * per_bay
    k, m = _beam_matrices(n_el, h, rail.youngs_modulus_pa * rail.i_vertical_m4, rail.mass_per_m)
    seats = 2 * np.arange(0, n_el + 1, per_bay)  # deflection DOFs at the fasteners
    n = k.shape[0]
    diag = np.zeros(n)
    diag[seats] = 1.0
    k = (k + diags(diag * fast.vertical_stiffness_n_per_m)).tocsc()
    c = diags(diag * fast.vertical_damping_ns_per_m).tocsc()
    beta, gamma = 0.25, 0.5
    a0, a1 = 1.0 / (beta * dt_s**2), gamma / (beta * dt_s)
    lu_eff = splu((k + a1 * c + a0 * m).tocsc())
    lu_static = splu(k)
    x0 = margin_m

    def load_vector(x: float) -> np.ndarray:
        e = min(int(x // h), n_el - 1)
        vec = np.zeros(n)
        vec[2 * e : 2 * e + 4] = shape_functions(np.array((x - e * h) / h), h)
        return vec

    # static equilibrium: rail under the static load, the wheel above it by the Hertz approach
    nv = load_vector(x0)
    u = lu_static.solve(nv * static_load_n)
    v = np.zeros(n)
    acc = np.zeros(n)
    z = float(nv @ u) + g_hertz * static_load_n ** (2.0 / 3.0)  # down positive
    zd = zdd = 0.0
    p = static_load_n
    steps = round(run_m / speed_mps / dt_s)
    t_out, x_out, p_out = np.empty(steps), np.empty(steps), np.empty(steps)
    for i in range(steps):
        t = (i + 1) * dt_s
        x = x0 + speed_mps * t
        nv = load_vector(x)
        # Newmark: K_eff u1 = F1 + M (a0 u + v / (beta dt) + (1 / 2 beta - 1) a)
        #                       + C (a1 u + (gamma / beta - 1) v + dt (gamma / 2 beta - 1) a)
        rhs = m @ (a0 * u + v / (beta * dt_s) + (0.5 / beta - 1.0) * acc) + c @ (
            a1 * u + (gamma / beta - 1.0) * v + dt_s * (0.5 * gamma / beta - 1.0) * acc
        )
        u_free = lu_eff.solve(rhs)
        flex = lu_eff.solve(nv)
        w_free, f = float(nv @ u_free), float(nv @ flex)
        z_pred = z + dt_s * zd + dt_s**2 * (0.5 - beta) * zdd
        r = float(profile(np.array(x - x0)))

        # the wheel's approach under a trial force P: z_pred + beta dt^2 (W - P) / m, the
        # rail's w_free + f P; the Hertz approach delta = z - w + r must be G P^(2/3)
        p = _contact_force(
            z_pred - w_free + r,
            beta * dt_s**2 / wheel_mass_kg,
            f,
            static_load_n,
            g_hertz,
            p,
        )
        u_new = u_free + flex * p
        acc_new = a0 * (u_new - u) - v / (beta * dt_s) - (0.5 / beta - 1.0) * acc
        v = v + dt_s * ((1.0 - gamma) * acc + gamma * acc_new)
        u, acc = u_new, acc_new
        zdd_new = (static_load_n - p) / wheel_mass_kg
        z = z_pred + beta * dt_s**2 * zdd_new
        zd = zd + dt_s * ((1.0 - gamma) * zdd + gamma * zdd_new)
        zdd = zdd_new
        t_out[i], x_out[i], p_out[i] = t, x - x0, p
    return WheelOnRail(t_out, x_out, p_out)
