"""The wheel-load scatter from the track irregularity against a linear reference: the wheel's
unsprung mass on the Hertz spring in series with the local track spring (P2 resonance ~48 Hz),
excited by the German low-disturbance vertical spectrum at the train's speed. The full model's
standard deviation of P / P_st matches it: the raw lift-off at 300 km/h (1-80 m band) is the
spectrum's short-wave content at this speed, not an artefact of the massless local track."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tstbi_ros.model.basis import default_modal
from tstbi_ros.model.contact import hertz_constant, hertz_stiffness, load_contact
from tstbi_ros.model.irregularity import german_spectra
from tstbi_ros.model.train import build_consist
from tstbi_ros.simulate import run_scenario


def linear_scatter(speed_mps: float, wavelength_min_m: float) -> float:
    """sigma(P - P_st) / P_st of the unsprung-mass model: |dP / z_r| = m w^2 |k + i c w| /
    |k - m w^2 + i c w| integrated over the vertical spectrum (one-sided in rad/m)."""
    consist = build_consist(["motor", "trailer"])
    car = consist.cars[1]  # the trailer's wheels
    p_st = float(consist.static_wheel_loads()[-1])
    m = car.wheelset_mass_kg / 2
    modal = default_modal()
    k_track = 1.0 / modal.residual_z
    k_hertz = hertz_stiffness(p_st, hertz_constant(car.wheel_radius_m))
    k = 1.0 / (1.0 / k_track + 1.0 / k_hertz)
    track = modal.track.fastener
    c = k_track * track.vertical_damping_ns_per_m / track.vertical_stiffness_n_per_m
    o = np.linspace(2 * math.pi / 80.0, 2 * math.pi / wavelength_min_m, 100_000)
    w = o * speed_mps
    h = m * w**2 * np.abs(k + 1j * c * w) / np.abs(k - m * w**2 + 1j * c * w)
    return math.sqrt(np.trapezoid(h**2 * german_spectra("low").vertical(o), o)) / p_st


@pytest.mark.parametrize(("speed_kmh", "rel"), [(250.0, 0.15), (300.0, 0.15)])
def test_wheel_load_scatter_matches_the_unsprung_mass_model(speed_kmh, rel):
    r = run_scenario(
        {
            "train": {"cars": ["motor", "trailer"], "speed_kmh": speed_kmh},
            "simulation": {"output_every": 5},
        }
    )
    h = r.histories
    p_st = build_consist(["motor", "trailer"]).static_wheel_loads()
    late = np.asarray(h["t_s"]) > 1.0
    scatter = ((np.asarray(h["p_n"])[late] - p_st) / p_st).std(axis=0)
    model = linear_scatter(speed_kmh / 3.6, 1.0)
    assert scatter[8:].mean() == pytest.approx(model, rel=rel)  # the trailer's eight wheels
    # 4 sigma of the scatter reach the unloading limit: raw peaks near or at lift-off, while
    # the 20 Hz evaluated unloading (the P2 range filtered out) stays near 0.3
    assert 4 * model > 0.6
    assert r.summary["evaluated"]["wheel_unloading"] < 0.4


@pytest.mark.slow
def test_rail_on_discrete_fasteners_scatters_as_much_or_more():
    """The reference the massless local track is checked against: one wheel (the trailer's
    leading left wheel: its unsprung mass under its static load) over a finely meshed rail
    (4 Hermite elements per bay; 8 give the same to 3 digits) on discrete Kelvin fasteners on
    a rigid slab, the rail's mass in every resonance, along the same left-rail profile as that
    wheel in the full model at 300 km/h. Over the same 60 m of track (past the irregularity's
    fade-in, on the bridge) the two wheel loads follow each other (correlation > 0.8) and the
    reference scatters as much or more (measured 0.33 against 0.24): the raw unloading that
    reaches lift-off at this speed is the spectrum's, and a rail mass under the wheel would
    not remove it."""
    from tstbi_ros.model.discrete_track import roll_wheel
    from tstbi_ros.model.irregularity import line_irregularity
    from tstbi_ros.model.params import load_track

    speed = 300 / 3.6
    consist = build_consist(["motor", "trailer"])
    car = consist.cars[1]
    wheel = 8  # the trailer's leading wheelset, left
    p_st = float(consist.static_wheel_loads()[wheel])
    r = run_scenario(
        {
            "train": {"cars": ["motor", "trailer"], "speed_kmh": 300.0, "start_m": -5.0},
            "simulation": {"output_every": 1},
        }
    )
    h = r.histories
    t = np.asarray(h["t_s"])
    x_wheel = -5.0 + speed * t + consist.axle_offsets_m[wheel // 2]
    irr = line_irregularity(default_modal().structure.line_x_m[-1], -5.0, seed=1)
    b0 = load_contact(car.wheel_radius_m).half_gauge_m
    x_start = float(x_wheel[0])
    ref = roll_wheel(
        load_track(),
        speed_mps=speed,
        wheel_mass_kg=car.wheelset_mass_kg / 2,
        static_load_n=p_st,
        g_hertz=hertz_constant(car.wheel_radius_m),
        profile=lambda s: irr.rail_profiles(x_start + s, b0)[0],
        run_m=100.0,
    )
    assert ref.p_n[0] == pytest.approx(p_st, rel=1e-3)  # a static start
    sel = (x_wheel > x_start + 40.0) & (x_wheel < x_start + 100.0)
    model = np.asarray(h["p_n"])[sel, wheel] / p_st - 1.0
    reference = np.interp(x_wheel[sel], ref.x_m + x_start, ref.p_n / p_st - 1.0)
    assert np.corrcoef(model, reference)[0, 1] > 0.8
    assert 0.95 * model.std() < reference.std() < 1.6 * model.std()


def test_discrete_rail_on_smooth_track_holds_the_static_load():
    """No irregularity: the wheel load stays at the static load within the fasteners'
    parametric excitation (a few per cent at 300 km/h), which repeats with the fastener bay;
    the rail under the static load deflects as a beam on an elastic foundation of the
    fasteners smeared (P beta / 2 k_f, Hetenyi) within 10 %."""
    from scipy.sparse.linalg import spsolve

    from tstbi_ros.model.discrete_track import _beam_matrices, roll_wheel
    from tstbi_ros.model.params import load_track

    track = load_track()
    p_st = 71613.0
    ref = roll_wheel(
        track,
        speed_mps=300 / 3.6,
        wheel_mass_kg=1200.0,
        static_load_n=p_st,
        g_hertz=hertz_constant(0.43),
        profile=lambda s: 0.0 * s,
        run_m=5.0,
        margin_m=10.0,
    )
    later = ref.x_m > 1.25
    assert np.abs(ref.p_n[later] / p_st - 1.0).max() < 0.05
    bay = track.fastener.spacing_m
    a, b = ref.p_n[(ref.x_m > 1.25) & (ref.x_m < 1.25 + bay)], ref.p_n[(ref.x_m > 2.5)]
    assert b[: a.size] == pytest.approx(a, rel=0.02)  # one bay later: the same load
    # static deflection under a fastener against the smeared foundation
    ei = track.rail.youngs_modulus_pa * track.rail.i_vertical_m4
    k_f = track.fastener.vertical_stiffness_n_per_m / bay
    beta = (k_f / (4 * ei)) ** 0.25
    k, _ = _beam_matrices(64 * 4, bay / 4, ei, track.rail.mass_per_m)
    k = k.tolil()
    for seat in range(0, 257, 4):
        k[2 * seat, 2 * seat] += track.fastener.vertical_stiffness_n_per_m
    f = np.zeros(k.shape[0])
    f[2 * 128] = p_st
    w = spsolve(k.tocsc(), f)[2 * 128]
    assert w == pytest.approx(p_st * beta / (2 * k_f), rel=0.10)
