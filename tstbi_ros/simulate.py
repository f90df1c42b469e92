"""Simulation scenarios (TOML) and ``tstbi simulate``: one crossing of the bridge, with
time histories and a summary of the peak of each index.

```toml
[train]
cars = ["motor", "trailer", "motor"]  # default: the Zeng et al. 2015 consist (M + 6 T + M)
speed_kmh = 300.0                     # or speed_profile = [[0.0, 300.0], [5.0, 250.0]]
start_m = -5.0                        # leading axle; default: just before the bridge
moving_forces = false                 # true: the cars' static axle loads as moving forces

[track]
irregularity = "low"                  # "low", "high" (German spectra) or "none"
seed = 1
wavelength_min_m = 1.0
wavelength_max_m = 80.0

[ground_motion]
kind = "none"                         # "none", "uniform", "multi_support"
scenario = ""                         # a ground-motion scenario TOML (stations by chainage;
                                      # empty: the embedded default)
pga_g = 0.2                           # optional: scale the motion to this PGA of ...
scale_component = "lateral"           # ... the cross-line y (default), "max_horizontal" or "each"
start = "train_enters_bridge"         # or a time in seconds from the start of the run

[simulation]
dt_s = 1.0e-3                         # the model's step (s); must divide the sample interval
duration_s = 0.0                      # 0: until the last axle has left the bridge
output_every = 10                     # keep every n-th step in the time histories
```
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tstbi_ros import jsonout
from tstbi_ros.datafiles import DataFileError, load_toml, reject_unknown, require
from tstbi_ros.groundmotion.errors import GroundMotionError
from tstbi_ros.groundmotion.processing import pga_scale_factors
from tstbi_ros.groundmotion.scenario import load_scenario
from tstbi_ros.groundmotion.units import STANDARD_GRAVITY_MPS2
from tstbi_ros.model.basis import default_modal
from tstbi_ros.model.irregularity import line_irregularity
from tstbi_ros.model.modal import ModalStructure
from tstbi_ros.model.seismic import SupportMotion
from tstbi_ros.model.simulation import DEFAULT_DT_S, PeakTracker, Simulation, TrainPath
from tstbi_ros.model.train import Consist, build_consist

_SECTIONS = {"train", "track", "ground_motion", "simulation", "bridge"}
SETTLE_S = 0.3  # peaks from 0.3 s: the start from static equilibrium settles
# summary names of the indices and the limit-set names they are evaluated under
EVALUATED_NAMES = {
    "derailment_factor": "derailment_factor",
    "wheel_unloading": "wheel_unloading",
    "wheelset_lateral_force_n": "wheelset_lateral_force",
    "carbody_acc_lateral_mps2": "carbody_accel_lateral",
    "carbody_acc_vertical_mps2": "carbody_accel_vertical",
}


def evaluated_peaks(
    outs: list,
    consist: Consist,
    speed_of,
    bridge_end_m: float,
    settle_s: float,
    limit_set: str = "default",
) -> dict[str, float]:
    """The peak of each index as the safety node evaluates it (the limit set's rules), over
    the outputs (``StepOutput``, train speed ``speed_of(t)``) from ``settle_s`` on: what a
    run's summary reports beside the raw peaks."""
    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.safety.indices import ResponseSample, SafetyMonitor

    monitor = SafetyMonitor(load_limit_set(limit_set), bridge_end_m, -consist.axle_offsets_m[-1])
    p_st = consist.static_wheel_loads()
    best = dict.fromkeys(EVALUATED_NAMES.values(), 0.0)
    for o in outs:
        sample = ResponseSample.from_step(o, speed_of(o.t_s), consist.n_cars, p_st)
        states = monitor.update(sample)
        if o.t_s < settle_s:
            continue
        for st in states:
            best[st.name] = max(best[st.name], st.value)
    return {k: float(best[v]) for k, v in EVALUATED_NAMES.items()}


@dataclass
class RunResult:
    summary: dict[str, Any]
    histories: dict[str, np.ndarray]


def _support_motion(
    gm: dict, where: str, modal: ModalStructure, start_s: float, base_dir: Path
) -> tuple[SupportMotion | None, dict[str, dict[str, float]]]:
    """The support motion of the run and the input peaks (m/s^2) per station and component."""
    kind = require(gm, "kind", where, str, default="none")
    if kind == "none":
        return None, {}
    if kind not in ("uniform", "multi_support"):
        raise DataFileError(f"{where}: kind = {kind!r} is not none, uniform or multi_support")
    path = require(gm, "scenario", where, str, default="")
    if path:
        p = Path(path) if Path(path).is_absolute() else base_dir / path
        scenario = load_scenario(p)
    else:
        scenario = load_scenario()
    factors = (1.0, 1.0, 1.0)
    if "pga_g" in gm:
        doc_pga = require(gm, "pga_g", where, positive=True)
        component = require(gm, "scale_component", where, str, default="lateral")
        try:
            factors = pga_scale_factors(
                scenario.stations[0].motion, doc_pga * STANDARD_GRAVITY_MPS2, component
            )
        except GroundMotionError as exc:
            raise DataFileError(f"{where}: {exc}") from None
    elif "scale_component" in gm:
        raise DataFileError(f"{where}: scale_component needs pga_g")
    peaks = {
        sid: {c: v * f for (c, v), f in zip(p.items(), factors, strict=True)}
        for sid, p in scenario.input_peaks().items()
    }
    s = modal.structure
    n_sup = s.n_supports
    dt = scenario.stations[0].motion.dt_s
    n = scenario.n_samples
    accel = np.zeros((n, 2 * n_sup))
    chainages = np.array([st.chainage_m for st in scenario.stations])
    support_x = np.arange(n_sup) * s.span_length_m
    for sup in range(n_sup):
        k = 0 if kind == "uniform" else int(np.argmin(np.abs(chainages - support_x[sup])))
        m = scenario.stations[k].motion
        accel[: m.n, 2 * sup] = np.nan_to_num(m.y) * factors[1]
        accel[: m.n, 2 * sup + 1] = np.nan_to_num(m.z) * factors[2]
    return SupportMotion.from_accelerations(accel, dt, t0_s=start_s), peaks


def run_scenario(
    doc: dict[str, Any], source: str = "<scenario>", base_dir: Path | None = None, progress=None
) -> RunResult:
    base_dir = base_dir or Path.cwd()
    reject_unknown(doc, _SECTIONS, source)
    tr = doc.get("train", {})
    reject_unknown(
        tr, {"cars", "speed_kmh", "speed_profile", "start_m", "moving_forces"}, f"{source} [train]"
    )
    cars = tr.get("cars")
    if cars is not None and not (
        isinstance(cars, list) and cars and all(isinstance(c, str) for c in cars)
    ):
        raise DataFileError(
            f"{source} [train]: cars = {cars!r} must name at least one car kind "
            "(leave it out for the default consist)"
        )
    consist = build_consist(cars)
    bridge_doc = doc.get("bridge", {})
    reject_unknown(bridge_doc, {"file", "track_file", "approach_length_m"}, f"{source} [bridge]")
    approach = bridge_doc.get("approach_length_m")
    if approach is not None:
        approach = float(
            require(bridge_doc, "approach_length_m", f"{source} [bridge]", positive=True)
        )
    modal = default_modal(bridge_doc.get("file"), bridge_doc.get("track_file"), approach)
    s = modal.structure
    bridge_end = s.bridge_end_m
    if "speed_profile" in tr:
        prof = np.asarray(tr["speed_profile"], dtype=float)
        if prof.ndim != 2 or prof.shape[1] != 2 or np.any(prof[:, 1] < 0):
            raise DataFileError(
                f"{source} [train]: speed_profile must be [[t_s, km/h], ...] with speeds >= 0"
            )
        times, speeds = prof[:, 0], prof[:, 1] / 3.6
    else:
        times = np.array([0.0])
        speeds = np.array(
            [require(tr, "speed_kmh", f"{source} [train]", positive=True, default=300.0) / 3.6]
        )
    start = float(tr.get("start_m", -5.0))
    tail = start + consist.axle_offsets_m[-1]
    if tail < s.line_x_m[0] or start > s.line_x_m[-1]:
        raise DataFileError(
            f"{source} [train]: start_m = {start} m puts the train beyond the "
            f"modelled track [{s.line_x_m[0]:.1f}, {s.line_x_m[-1]:.1f}] m"
        )
    trk = doc.get("track", {})
    reject_unknown(
        trk, {"irregularity", "seed", "wavelength_min_m", "wavelength_max_m"}, f"{source} [track]"
    )
    level = require(trk, "irregularity", f"{source} [track]", str, default="low")
    irr = None
    if level != "none":
        irr = line_irregularity(
            s.line_x_m[-1],
            start,
            level=level,
            seed=int(trk.get("seed", 1)),
            wavelength_min_m=trk.get("wavelength_min_m"),
            wavelength_max_m=trk.get("wavelength_max_m"),
        )
    sim_doc = doc.get("simulation", {})
    reject_unknown(sim_doc, {"dt_s", "duration_s", "output_every"}, f"{source} [simulation]")
    dt = float(
        require(sim_doc, "dt_s", f"{source} [simulation]", positive=True, default=DEFAULT_DT_S)
    )
    every = int(
        require(sim_doc, "output_every", f"{source} [simulation]", int, positive=True, default=10)
    )
    path = TrainPath(start, times, speeds)
    duration = float(require(sim_doc, "duration_s", f"{source} [simulation]", default=0.0))
    if not (math.isfinite(duration) and duration >= 0):
        raise DataFileError(
            f"{source} [simulation]: duration_s = {duration} s must be >= 0 "
            "(0: until the last axle has left the bridge)"
        )
    if duration == 0:  # until the last axle has left the bridge (constant-speed estimate),
        # at most until the leading axle nears the end of the modelled approach (beyond it the
        # track is rigid ground: the change of track model jolts the wheels)
        v_min = max(float(np.min(speeds)), 1.0)
        v_max = max(float(np.max(speeds)), 1.0)
        duration = min((bridge_end - tail) / v_min + 0.2, (s.line_x_m[-1] - 15.0 - start) / v_max)
    gm = doc.get("ground_motion", {"kind": "none"})
    reject_unknown(
        gm, {"kind", "scenario", "pga_g", "scale_component", "start"}, f"{source} [ground_motion]"
    )
    gm_start = gm.get("start", "train_enters_bridge")
    if gm_start == "train_enters_bridge":
        t_enter = max(0.0, -start / max(float(speeds[0]), 0.1))
    elif isinstance(gm_start, (int, float)) and not isinstance(gm_start, bool):
        t_enter = float(gm_start)
    else:
        raise DataFileError(
            f"{source} [ground_motion]: start = {gm_start!r} is neither "
            "'train_enters_bridge' nor a time in seconds"
        )
    ground, input_peaks = _support_motion(
        gm, f"{source} [ground_motion]", modal, t_enter, base_dir
    )
    moving = bool(tr.get("moving_forces", False))
    sim = Simulation(modal, consist, path, irr, ground, dt, moving_forces=moving)
    result = _integrate(sim, consist, modal, duration, every, progress)
    result.summary["input_peak_mps2"] = input_peaks
    return result


def _integrate(
    sim: Simulation, consist: Consist, modal: ModalStructure, duration: float, every: int, progress
) -> RunResult:
    n_steps = math.ceil(duration / sim.dt)
    keep: dict[str, list] = {
        k: []
        for k in (
            "t_s",
            "front_m",
            "p_n",
            "q_n",
            "h_n",
            "contact",
            "carbody_acc_y",
            "carbody_acc_z",
            "girder_mid_z_m",
            "girder_mid_y_m",
            "girder_mid_acc_z",
            "girder_mid_acc_y",
            "pier_top_y_m",
        )
    }
    p_st = consist.static_wheel_loads()
    names = (
        "derailment_factor",
        "wheel_unloading",
        "wheelset_lateral_force_n",
        "carbody_acc_lateral_mps2",
        "carbody_acc_vertical_mps2",
        "girder_disp_vertical_m",
        "girder_disp_lateral_m",
        "girder_acc_vertical_mps2",
        "girder_acc_lateral_mps2",
        "pier_top_disp_lateral_m",
    )
    tracker = PeakTracker(p_st, SETTLE_S)
    t0 = time.perf_counter()
    chunk = 5000
    done = 0
    outs = []
    while done < n_steps:
        n = min(chunk, n_steps - done)
        block = sim.advance(n, every, tracker)
        outs += block
        for o in block:
            for k, values in keep.items():
                values.append(getattr(o, k))
        done += n
        if progress:
            progress(done, n_steps)
    wall = time.perf_counter() - t0
    peaks = {name: float(max(v, 0.0)) for name, v in zip(names, tracker.peaks, strict=True)}
    for attr in (
        "derailment_factor_peak",
        "wheel_unloading_peak",
        "wheelset_lateral_force_peak_n",
        "climbing",
    ):
        keep[f"evaluated_{attr}"] = [getattr(o.evaluated, attr) for o in outs]
    evaluated = evaluated_peaks(
        outs, consist, sim.path.speed, modal.structure.bridge_end_m, SETTLE_S
    )
    for name in names[5:]:  # girder and pier responses: the peaks of every step
        evaluated[name] = peaks[name]
    summary = {
        "peaks": peaks,
        "evaluated": evaluated,
        "lift_off_time_s": tracker.sums[0] * sim.dt,
        "mean_sum_p_over_weight": (
            tracker.sums[1] / tracker.sums[2] / consist.weight_n if tracker.sums[2] else None
        ),
        "train_weight_n": consist.weight_n,
        "cars": list(consist.kinds),
        "duration_s": n_steps * sim.dt,
        "dt_s": sim.dt,
        "steps": n_steps,
        "modes": modal.n_modes,
        "structure_dofs": modal.structure.n_dofs,
        "vehicle_dofs": 31 * consist.n_cars,
        "wall_s": wall,
        "real_time_factor": n_steps * sim.dt / wall,
    }
    return RunResult(summary, {k: np.asarray(v) for k, v in keep.items()})


def simulate_file(path: Path | str, out_dir: Path | str) -> RunResult:
    from tstbi_ros.progress import bar

    path = Path(path)
    with bar(1.0, f"simulate {path.name}", "step") as b:

        def progress(done: int, total: int) -> None:
            b.total = total
            b.n = done
            b.refresh()

        result = run_scenario(load_toml(path), str(path), path.parent, progress=progress)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / "time_histories.npz", **result.histories)  # type: ignore[arg-type]
    (out / "summary.json").write_text(jsonout.dumps(result.summary))
    return result


__all__ = ["RunResult", "run_scenario", "simulate_file"]
