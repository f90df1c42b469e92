"""The linearised model against the core: the contact's Jacobian against the core's law, and
whole crossings at small amplitude against the core's nonlinear simulation."""

from __future__ import annotations

import numpy as np
import pytest

from tstbi_ros.model.basis import default_modal
from tstbi_ros.model.contact import hertz_stiffness, load_contact
from tstbi_ros.model.irregularity import TrackIrregularity
from tstbi_ros.model.simulation import Simulation, TrainPath
from tstbi_ros.model.train import build_consist
from tstbi_ros.randomvib.linear_contact import (
    INPUTS,
    OUTPUTS,
    contact_jacobian,
    static_contact_forces,
)
from tstbi_ros.randomvib.linear_model import KINDS, Excitation, Reduction, build_linear, integrate

SPEED = 300 / 3.6


def test_the_jacobian_is_the_core_laws_tangent():
    """Hertz's tangent stiffness in closed form; a small state change gives the forces the
    core's law gives, to first order (the creep forces' saturation is in the tangent)."""
    c = load_contact(0.43)
    load = 80e3
    jac = contact_jacobian(c, load, 1e-15, 0.0, SPEED)
    k_h = hertz_stiffness(load, c.g_hertz)
    assert jac[OUTPUTS.index("p_l"), INPUTS.index("rail_zl")] == pytest.approx(k_h, rel=1e-5)
    assert jac[OUTPUTS.index("p_l"), INPUTS.index("z")] == pytest.approx(-k_h, rel=1e-5)
    rng = np.random.default_rng(3)
    # ~1.5 kN of load change, then half of it: the remainder falls as the square (a tangent)
    scale = np.array([2e-7] * 4 + [2e-6] * 4 + [2e-7] * 4 + [2e-6] * 4 + [2e-7] * 4 + [2e-6] * 2)
    du = rng.standard_normal((20, 22)) * scale
    f0 = static_contact_forces(c, np.zeros((1, 22)), 1e-15, 0.0, SPEED, load)[0]

    def remainder(step):
        f = static_contact_forces(c, du * step, 1e-15, 0.0, SPEED, load) - f0
        lin = (du * step) @ jac.T
        return np.abs(f - lin).max(axis=0), np.abs(lin).max(axis=0)

    err, size = remainder(1.0)
    half, _ = remainder(0.5)
    assert np.all(err <= 5e-3 * size)
    assert np.all(half <= 0.3 * err + 1e-9)


def _packet_case():
    """A wave packet per irregularity kind (a Hann-windowed cosine, 0-100 m) as a Fourier
    series, and the same profile sampled for the core."""
    period, dx = 2048.0, 0.01
    x = np.arange(-300.0, 600.0, dx)
    cases = {"vertical": (5e-4, 12.5), "alignment": (5e-4, 25.0), "cross_level": (6.7e-4, 12.5)}
    n_t = 80
    omega = np.zeros((6, n_t))
    a = np.zeros((6, n_t, len(cases)))
    b = np.zeros_like(a)
    profiles = {}
    for col, (kind, (amp, lam)) in enumerate(cases.items()):
        window = np.where((x > 0) & (x < 100), np.sin(np.pi * x / 100) ** 2, 0.0)
        target = amp * window * np.cos(2 * np.pi * x / lam)
        ks = np.arange(int(period / lam) - 40, int(period / lam) + 40)
        om = 2 * np.pi * ks / period
        ca = np.array([2 / period * np.sum(target * np.cos(o * x)) * dx for o in om])
        cb = np.array([-2 / period * np.sum(target * np.sin(o * x)) * dx for o in om])
        r = KINDS.index(kind)
        omega[r] = om
        a[r, :, col], b[r, :, col] = ca, cb
        profiles[kind] = np.cos(np.outer(x, om)) @ ca - np.sin(np.outer(x, om)) @ cb
    return x, dx, cases, Excitation(omega, a, b), profiles


def test_a_crossing_at_small_amplitude_follows_the_core():
    """Two cars at 300 km/h over a 0.5 mm wave packet of each irregularity kind: the linear
    model's response is the core's (with the packet) minus the core's (without), within 5 %
    (rms over the run) for every response the packet excites."""
    modal = default_modal()
    consist = build_consist(["motor", "trailer"])
    model = build_linear(modal, consist, SPEED)
    ch = model.channels
    x, dx, cases, ex, profiles = _packet_case()
    dt, seconds, start = 1e-3, 1.5, -5.0
    red = Reduction(np.ones(3), np.zeros(3), np.arange(ch.size), 5)
    integrate(model, ex, red, start, seconds, dt, None, taper_m=0.0)

    def core(kind):
        zero = np.zeros_like(x)
        p = {k: profiles.get(k, zero) if k == kind else zero for k in (*cases, "gauge")}
        irr = TrackIrregularity(
            x[0], dx, p["vertical"], p["alignment"], p["cross_level"], p["gauge"]
        )
        sim = Simulation(
            modal, consist, TrainPath(start, np.array([0.0]), np.array([SPEED])), irr, None, dt
        )
        return np.array(
            [
                np.concatenate(
                    [
                        o.carbody_acc_y,
                        o.carbody_acc_z,
                        o.h_n,
                        o.p_n,
                        o.q_n,
                        o.girder_mid_acc_z,
                        o.girder_mid_acc_y,
                    ]
                )
                for o in sim.advance(round(seconds / dt), 5)
            ]
        )

    reference = core(None)
    excited = {
        "vertical": ("carbody_z", "wheel_load", "girder_z"),
        "alignment": ("carbody_y", "lateral_force", "wheel_load", "wheel_lateral", "girder_y"),
        "cross_level": ("carbody_y", "lateral_force", "wheel_load", "wheel_lateral", "girder_y"),
    }
    for col, kind in enumerate(cases):
        diff = core(kind) - reference
        lin = red.values[1 : diff.shape[0] + 1, :, col]
        for name in excited[kind]:
            sl = getattr(ch, name)
            rms = np.sqrt(np.mean(diff[:, sl] ** 2))
            err = np.sqrt(np.mean((diff[:, sl] - lin[:, sl]) ** 2)) / rms
            assert err < 0.05, (kind, name, err)


def test_the_gauge_irregularity_has_no_linear_response():
    """About the static state the flange is open: a gauge wave moves nothing in the linear
    model (why its pseudo-excitations are left out)."""
    modal = default_modal()
    model = build_linear(modal, build_consist(["motor", "trailer"]), SPEED)
    omega = np.zeros((6, 1))
    omega[KINDS.index("gauge"), 0] = 2 * np.pi / 12.5
    a = np.zeros((6, 1, 2))
    a[KINDS.index("gauge"), 0, 0] = 1e-3
    a[KINDS.index("vertical"), 0, 1] = 1e-3
    omega[KINDS.index("vertical"), 0] = 2 * np.pi / 12.5
    red = Reduction(np.ones(2), np.zeros(2), np.arange(model.channels.size), 10)
    integrate(model, Excitation(omega, a, np.zeros_like(a)), red, -5.0, 0.6, 1e-3, None)
    gauge, vertical = np.abs(red.values[:, :, 0]).max(), np.abs(red.values[:, :, 1]).max()
    assert gauge <= 1e-9 * vertical
