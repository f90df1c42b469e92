"""``tstbi bench``: the reference scenario on one core, and the accuracy of its time step.

Reference: 8-car consist (M + 6 T + M), 15 x 32 m bridge on 20 m piers with slab
track, the full 3-D model, German low-disturbance irregularities, El Centro 1940 (three
components) scaled to 0.2 g lateral at every support, 300 km/h, the whole passage. The
real-time factor is simulated seconds per wall second of the time stepping (the modal basis
is built once before, and reported apart). Accuracy: the same run at a quarter of the step;
max relative difference of the peak Q/P and of the peak wheel-load reduction, both as the
safety node evaluates them (the default limit set's rules: 20 Hz low-passed forces, (Q/P)_2m,
``model.measurement``) - the raw single-step peaks are reported beside them.
"""

from __future__ import annotations

import os
import time

from tstbi_ros import jsonout

REFERENCE = {
    "train": {"speed_kmh": 300.0},
    "track": {"irregularity": "low", "seed": 1},
    "ground_motion": {"kind": "uniform", "pga_g": 0.2},
    "simulation": {"output_every": 25},
}
RESPONSE_INTERVAL_S = 5e-3  # the simulator's 200 Hz TrainResponse


def evaluated_peaks(result) -> dict[str, float]:
    """Peak derailment factor and wheel unloading as the default limit set evaluates them
    (the run summary's ``evaluated``)."""
    ev = result.summary["evaluated"]
    return {k: ev[k] for k in ("derailment_factor", "wheel_unloading")}


def run_model_bench(as_json: bool = False, dt_s: float | None = None) -> int:
    # one core: set before numpy loads (the CLI imports it only here)
    for key in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(key, "1")
    from tstbi_ros.model.basis import default_modal
    from tstbi_ros.model.simulation import DEFAULT_DT_S
    from tstbi_ros.simulate import run_scenario

    dt_s = DEFAULT_DT_S if dt_s is None else dt_s

    t0 = time.perf_counter()
    default_modal()  # the modal basis: built once, cached for the runs below
    modal_s = time.perf_counter() - t0
    doc = {**REFERENCE, "simulation": {**REFERENCE["simulation"], "dt_s": dt_s}}
    run_scenario({**doc, "simulation": {**doc["simulation"], "duration_s": 0.05}})  # warm-up
    every = round(RESPONSE_INTERVAL_S / dt_s)
    main_run = run_scenario({**doc, "simulation": {**doc["simulation"], "output_every": every}})
    main = main_run.summary
    fine_run = run_scenario(
        {**doc, "simulation": {**doc["simulation"], "dt_s": dt_s / 4, "output_every": 4 * every}}
    )
    fine = fine_run.summary
    ev_main, ev_fine = evaluated_peaks(main_run), evaluated_peaks(fine_run)

    def rel(key: str) -> float:
        a, b = main["peaks"][key], fine["peaks"][key]
        return abs(a - b) / abs(b) if b else 0.0

    def rel_ev(key: str) -> float:
        a, b = ev_main[key], ev_fine[key]
        return abs(a - b) / abs(b) if b else 0.0

    result = {
        "rtf": main["real_time_factor"],
        "dt_s": dt_s,
        "dofs": main["structure_dofs"] + main["vehicle_dofs"],
        "structure_dofs": main["structure_dofs"],
        "modes": main["modes"],
        "vehicle_dofs": main["vehicle_dofs"],
        "simulated_s": main["duration_s"],
        "wall_s": main["wall_s"],
        "modal_basis_s": modal_s,
        "peak_qp": ev_main["derailment_factor"],
        "peak_qp_reference": ev_fine["derailment_factor"],
        "peak_qp_rel_err": rel_ev("derailment_factor"),
        "peak_unloading": ev_main["wheel_unloading"],
        "peak_unloading_reference": ev_fine["wheel_unloading"],
        "peak_unloading_rel_err": rel_ev("wheel_unloading"),
        "peak_qp_raw": main["peaks"]["derailment_factor"],
        "peak_qp_raw_reference": fine["peaks"]["derailment_factor"],
        "peak_qp_raw_rel_err": rel("derailment_factor"),
        "peak_unloading_raw": main["peaks"]["wheel_unloading"],
        "peak_unloading_raw_reference": fine["peaks"]["wheel_unloading"],
        "peak_unloading_raw_rel_err": rel("wheel_unloading"),
        "cost_us_per_step": cost_split(),
    }
    if as_json:
        print(jsonout.dumps(result))
        return 0
    print(
        f"reference scenario: {len(main['cars'])} cars, {result['structure_dofs']} structural "
        f"DOFs in {result['modes']} modes + {result['vehicle_dofs']} vehicle DOFs, "
        f"{result['simulated_s']:.2f} s simulated at dt {dt_s:g} s"
    )
    print(
        f"real-time factor {result['rtf']:.2f} (wall {result['wall_s']:.1f} s; modal basis "
        f"{modal_s:.1f} s, built or loaded from the cache once)"
    )
    print(
        f"peak Q/P (2 m sliding mean, as evaluated) {result['peak_qp']:.4f} vs "
        f"{result['peak_qp_reference']:.4f} at dt/4: {100 * result['peak_qp_rel_err']:.2f} %"
    )
    print(
        f"peak wheel unloading (2 m sliding mean) {result['peak_unloading']:.4f} vs "
        f"{result['peak_unloading_reference']:.4f}: {100 * result['peak_unloading_rel_err']:.2f} %"
    )
    split = result["cost_us_per_step"]
    print(
        "cost per step (us): "
        + ", ".join(f"{k.replace('_', ' ')} {v:.1f}" for k, v in split.items())
    )
    print(
        f"raw single-step peaks: Q/P {result['peak_qp_raw']:.4f} vs "
        f"{result['peak_qp_raw_reference']:.4f} ({100 * result['peak_qp_raw_rel_err']:.2f} %), "
        f"unloading {result['peak_unloading_raw']:.4f} vs "
        f"{result['peak_unloading_raw_reference']:.4f}"
    )
    return 0


def cost_split(n_calls: int = 3000) -> dict[str, float]:
    """Microseconds per step of each compiled piece on the reference train mid-bridge:
    structure (modal accelerations and predictor), rails under the wheels (mode and
    influence rows, displacements), contact (irregularities and wheel-rail forces), vehicles
    (car accelerations and predictor); and the fused step itself. Each piece is called
    ``n_calls`` times from Python (about 0.3 us of dispatch each, included)."""
    import numpy as np

    from tstbi_ros.model.basis import default_modal
    from tstbi_ros.model.contact import wheelset_forces
    from tstbi_ros.model.irregularity import sample_irregularity
    from tstbi_ros.model.kernels import (
        irregularity_at,
        vehicle_accelerations,
        zhai_predict,
    )
    from tstbi_ros.model.simulation import DEFAULT_DT_S, WS, Simulation, TrainPath
    from tstbi_ros.model.stepper import _packed_modal_accelerations, _wheel_kinematics
    from tstbi_ros.model.train import build_consist

    modal = default_modal()
    cons = build_consist(None)
    s = modal.structure
    irr = sample_irregularity(s.line_x_m[-1] + 300.0, seed=1, x0_m=-250.0, taper_m=30.0)
    sim = Simulation(
        modal, cons, TrainPath(300.0, np.array([0.0]), np.array([83.3])), irr, None, DEFAULT_DT_S
    )
    sim.advance(500, 500)
    x_front = sim.path._x
    n_ws = cons.n_wheelsets
    ug = np.zeros(2 * s.n_supports)
    disp, vel = np.zeros((4, n_ws)), np.zeros((4, n_ws))
    on_bridge, off = np.zeros(n_ws, bool), np.zeros(n_ws, bool)
    phi_w = np.zeros((4, n_ws, sim._packed_shapes.shape[3]))
    work = np.zeros((4, sim._packed_shapes.shape[3]))  # the kernels' packed work arrays
    work2 = np.zeros_like(work)
    irr_out = np.zeros((6, n_ws))
    ws_x = sim.X.ravel()[sim._ws_flat]
    ws_v = sim.V.ravel()[sim._ws_flat]
    res = np.full(n_ws, modal.residual_z)
    res_y = np.full(n_ws, modal.residual_y)
    fw, q, flags = np.zeros((n_ws, 4)), np.zeros(2 * n_ws), np.zeros(2 * n_ws, np.uint8)
    acc, qdd = np.empty_like(sim.X), np.empty_like(sim.q)
    d_loc, p = sim.d_loc.copy(), sim.p.copy()
    bridge_end = s.bridge_end_m
    xw = x_front + cons.axle_offsets_m

    def timed(fn) -> float:
        fn()
        t0 = time.perf_counter()
        for _ in range(n_calls):
            fn()
        return (time.perf_counter() - t0) / n_calls * 1e6

    pieces = {
        "structure": timed(
            lambda: (
                _packed_modal_accelerations(
                    phi_w,
                    sim._mode_index,
                    sim._n_sig,
                    p,
                    q,
                    sim._participation,
                    ug,
                    sim.q,
                    sim.qd,
                    sim._c,
                    sim._w2,
                    work,
                    qdd,
                ),
                zhai_predict(
                    sim.q.copy(), sim.qd.copy(), sim.qdd, sim.qdd_prev, DEFAULT_DT_S, 0.5, 0.5
                ),
            )
        ),
        "rails_under_wheels": timed(
            lambda: _wheel_kinematics(
                x_front,
                cons.axle_offsets_m,
                s.line_x_m[0],
                s.h_m,
                s.line_x_m.size,
                bridge_end,
                s.n_supports,
                sim._packed_shapes,
                sim._mode_index,
                sim._n_sig,
                sim._infl,
                sim.q,
                sim.qd,
                work,
                work2,
                ug,
                ug,
                phi_w,
                disp,
                vel,
                on_bridge,
                off,
            )
        ),
        "contact": timed(
            lambda: (
                irregularity_at(irr.x0_m, irr.dx_m, sim._irr_profiles, xw, 0.7465, 83.3, irr_out),
                wheelset_forces(
                    disp,
                    vel,
                    irr_out,
                    ws_x,
                    ws_v,
                    res,
                    res_y,
                    d_loc,
                    p,
                    sim._contact_params,
                    83.3,
                    DEFAULT_DT_S,
                    fw,
                    q,
                    flags,
                ),
            )
        ),
        "vehicles": timed(
            lambda: (
                vehicle_accelerations(
                    sim.X,
                    sim.V,
                    cons.stiffness,
                    cons.damping,
                    cons.mass,
                    cons.gravity,
                    fw,
                    WS,
                    acc,
                ),
                zhai_predict(
                    sim.X.ravel().copy(),
                    sim.V.ravel().copy(),
                    sim.A.ravel(),
                    sim.A_prev.ravel(),
                    DEFAULT_DT_S,
                    0.5,
                    0.5,
                ),
            )
        ),
    }
    t0 = time.perf_counter()
    sim.advance(n_calls, 25)
    pieces["fused_step"] = (time.perf_counter() - t0) / n_calls * 1e6
    return pieces
