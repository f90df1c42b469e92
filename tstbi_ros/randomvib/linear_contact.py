"""The wheel-rail contact of the core (``model/contact.py``) linearised about the static state,
as Zeng et al. 2015 linearise theirs: the Jacobian of one wheelset's contact forces with respect
to its kinematics, the rails' motion under it and the irregularities, by central differences of
the core's own law (so the linear model cannot drift from the nonlinear one).

The law differentiated is the core's with the local track flexibility static (its fastener
damping dropped: a massless spring of the residual compliance in series with Hertz), the creep
forces unsaturated in the limit of small creepages about the static spin creep, and the flange
open (10 mm clearance: not in contact about the static state).

Inputs (``INPUTS``, 22 per wheelset): wheelset y, z, phi, psi and their rates; rail left z, left
y, right z, right y and their rates; irregularities zl, zr, yl, yr, dyl/dt, dyr/dt.
Outputs (``OUTPUTS``, 8): generalised forces on the wheelset's y, z, phi, psi; left and right
normal forces P; left and right lateral forces Q.
"""

from __future__ import annotations

import numpy as np

from tstbi_ros.model.contact import ContactParams, hertz_compression, wheelset_forces_numpy

INPUTS = (
    "y", "z", "phi", "psi", "dy", "dz", "dphi", "dpsi",
    "rail_zl", "rail_yl", "rail_zr", "rail_yr",
    "rail_dzl", "rail_dyl", "rail_dzr", "rail_dyr",
    "irr_zl", "irr_zr", "irr_yl", "irr_yr", "irr_dyl", "irr_dyr",
)  # fmt: skip
OUTPUTS = ("f_y", "f_z", "f_phi", "f_psi", "p_l", "p_r", "q_l", "q_r")
N_IN, N_OUT = len(INPUTS), len(OUTPUTS)


def static_contact_forces(
    c: ContactParams,
    u: np.ndarray,
    residual_z: float,
    residual_y: float,
    speed_mps: float,
    static_load_n: float,
) -> np.ndarray:
    """The core's contact forces (``OUTPUTS``) for kinematic states ``u`` (n, 22), each an
    increment on the static state under ``static_load_n`` per wheel, with the local track
    flexibility static: G P^(2/3) + r P = compression (the core's Kelvin element without its
    damper, in equilibrium)."""
    n = u.shape[0]
    d_static = hertz_compression(static_load_n, c.g_hertz) + residual_z * static_load_n
    ws_x = u[:, 0:4].copy()
    ws_x[:, 1] -= d_static  # the wheelset sits its static compression below the rail
    ws_v = u[:, 4:8].copy()
    disp = u[:, 8:12].T.copy()
    vel = u[:, 12:16].T.copy()
    irr = u[:, 16:22].T.copy()
    res_z = np.full(n, residual_z)
    res_y = np.full(n, residual_y)
    p_prev = np.full(2 * n, static_load_n)
    d_loc = residual_z * p_prev  # the static deflection: the element carries no memory
    fw = np.zeros((n, 4))
    q = np.zeros(2 * n)
    flags = np.zeros(2 * n, np.uint8)
    _, p = wheelset_forces_numpy(
        c,
        0.0,
        disp,
        vel,
        irr,
        ws_x,
        ws_v,
        res_z,
        res_y,
        d_loc,
        p_prev,
        speed_mps,
        1.0,
        fw,
        q,
        flags,
    )
    return np.column_stack([fw, p[0::2], p[1::2], q[0::2], q[1::2]])


def contact_jacobian(
    c: ContactParams,
    static_load_n: float,
    residual_z: float,
    residual_y: float,
    speed_mps: float,
) -> np.ndarray:
    """d OUTPUTS / d INPUTS (8, 22) about the static state, by central differences (steps of
    1e-7 m, m/s or rad: the law is smooth there, the truncation error ~1e-9 relative)."""
    h = 1e-7
    u = np.zeros((2 * N_IN, N_IN))
    for i in range(N_IN):
        u[2 * i, i] = h
        u[2 * i + 1, i] = -h
    f = static_contact_forces(c, u, residual_z, residual_y, speed_mps, static_load_n)
    return ((f[0::2] - f[1::2]) / (2 * h)).T
