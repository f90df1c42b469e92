"""The coupled train-track-bridge model (issue 4 validations): static equilibrium, straight
running, time-step convergence, the seeds' trends, and the seismic input."""

from __future__ import annotations

import numpy as np
import pytest

from tstbi_ros.model.basis import default_modal
from tstbi_ros.simulate import run_scenario


def run(**sections):
    doc = {
        "train": {"cars": ["motor", "trailer"], "speed_kmh": 300.0},
        "track": {"irregularity": "none"},
        "simulation": {"duration_s": 1.0},
    }
    for key, value in sections.items():
        doc[key] = {**doc.get(key, {}), **value}
    return run_scenario(doc).summary


def test_quasi_static_input_is_rigid_for_uniform_motion():
    modal = default_modal()
    infl = modal.rail_influence  # (side, dir, node, (w, theta), ground columns)
    assert np.allclose(infl[0, 1, :, 0, 0::2].sum(axis=-1), 1.0)  # uniform y -> rails move 1
    assert np.allclose(infl[1, 0, :, 0, 1::2].sum(axis=-1), 1.0)  # uniform z
    assert np.allclose(infl[0, 0, :, 0, 0::2].sum(axis=-1), 0.0, atol=1e-9)


def test_static_equilibrium_full_train():
    s = run(train={"cars": None}, simulation={"duration_s": 0.8})
    assert s["cars"][0] == "motor" and len(s["cars"]) == 8
    assert s["mean_sum_p_over_weight"] == pytest.approx(1.0, abs=1e-3)


def test_straight_running_without_irregularity_or_earthquake():
    s = run()
    assert s["peaks"]["derailment_factor"] < 0.01
    assert s["peaks"]["wheelset_lateral_force_n"] < 100.0
    assert s["peaks"]["carbody_acc_lateral_mps2"] < 0.01


def test_halving_dt_changes_peak_wheel_forces_below_one_percent():
    base = {"track": {"irregularity": "low", "seed": 3}, "simulation": {"duration_s": 1.2}}
    a = run_scenario(
        {
            "train": {"cars": ["trailer"], "speed_kmh": 300.0},
            **base,
            "simulation": {"duration_s": 1.2, "dt_s": 2e-4, "output_every": 1},
        }
    )
    b = run_scenario(
        {
            "train": {"cars": ["trailer"], "speed_kmh": 300.0},
            **base,
            "simulation": {"duration_s": 1.2, "dt_s": 1e-4, "output_every": 2},
        }
    )
    pa, pb = a.histories["p_n"], b.histories["p_n"]
    n = min(len(pa), len(pb))
    assert np.abs(pa[:n]).max() == pytest.approx(np.abs(pb[:n]).max(), rel=0.01)
    qa, qb = np.abs(a.histories["q_n"][:n]).max(), np.abs(b.histories["q_n"][:n]).max()
    assert qa == pytest.approx(qb, rel=0.01)


@pytest.fixture(scope="module")
def pga_runs():
    out = {}
    for pga in (0.1, 0.2, 0.3):
        out[pga] = run(
            track={"irregularity": "low", "seed": 2},
            ground_motion={"kind": "uniform", "pga_g": pga},
            simulation={"duration_s": 4.0},
        )
    return out


def test_derailment_factor_grows_with_pga(pga_runs):
    qp = [pga_runs[p]["peaks"]["derailment_factor"] for p in (0.1, 0.2, 0.3)]
    assert qp[0] < qp[1] < qp[2]


def test_lateral_girder_response_roughly_proportional_to_pga(pga_runs):
    y = [pga_runs[p]["peaks"]["girder_disp_lateral_m"] for p in (0.1, 0.2, 0.3)]
    assert y[1] / y[0] == pytest.approx(2.0, rel=0.2)
    assert y[2] / y[0] == pytest.approx(3.0, rel=0.2)


def test_derailment_factor_grows_with_speed():
    qp = [
        run(
            train={"speed_kmh": v},
            track={"irregularity": "low", "seed": 2},
            ground_motion={"kind": "uniform", "pga_g": 0.1},
            simulation={"duration_s": 3.0},
        )["peaks"]["derailment_factor"]
        for v in (200.0, 300.0, 380.0)
    ]
    assert qp[0] < qp[2] and qp[1] < qp[2]


def test_moving_forces_quasi_static_girder_deflection():
    """A slow car replaced by its axle loads (moving constant forces) on span 7: the modal
    model's mid-span deflection equals the FE static solution under the same loads (1 %),
    and the simply supported girder's closed form (the track adds 5 % flexibility)."""
    from scipy.sparse.linalg import spsolve

    from tstbi_ros.model.beam import shape_functions
    from tstbi_ros.model.params import load_bridge

    doc = {
        "train": {
            "cars": ["trailer"],
            "speed_kmh": 36.0,
            "start_m": 7 * 32.0 + 25.9375,
            "moving_forces": True,
        },
        "track": {"irregularity": "none"},
        "simulation": {"duration_s": 0.6, "output_every": 1},
    }
    r = run_scenario(doc)
    modal = default_modal()
    s = modal.structure
    wheel = (44000 + 2 * 2400 + 4 * 2400) * 9.81 / 8
    lead = r.histories["front_m"][-1]
    axles = lead - np.array([0.0, 2.5, 17.375, 19.875])
    f = np.zeros(s.n_dofs)
    for x in axles:
        for side in ("left", "right"):
            w, t = s.rail_dofs[(side, "z")]
            u = (x - s.line_x_m[0]) / s.h_m
            e = int(u)
            f[[w[e], t[e], w[e + 1], t[e + 1]]] -= wheel * shape_functions(np.array(u - e), s.h_m)
    u = spsolve(s.stiffness.tocsc(), f)
    g = s.girder_dofs[7]
    e = (g["z_w"].size - 1) // 2
    mid = (
        shape_functions(np.array(0.5), s.h_m)
        @ u[[g["z_w"][e], g["z_t"][e], g["z_w"][e + 1], g["z_t"][e + 1]]]
    )
    measured = r.histories["girder_mid_z_m"][-1][7]
    assert measured == pytest.approx(mid, rel=0.01)
    b = load_bridge()
    ei = b.girder.youngs_modulus_pa * b.girder.i_vertical_m4
    L = 32.0
    a = np.minimum(axles - 7 * L, L - (axles - 7 * L))  # distance to the nearer support
    closed = sum(2 * wheel * ai * (3 * L**2 - 4 * ai**2) / (48 * ei) for ai in a)
    assert -measured == pytest.approx(closed, rel=0.06)
