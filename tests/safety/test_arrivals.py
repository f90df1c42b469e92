"""What the safety node's records say of an alert's waves: the S wave picked at the alerting
station (the shipped Northridge aftershock, a synthetic far event), the bridge still quiet
after the station's P onset; a standing P-wave prediction gives way at the S wave's pick plus
its travel to the bridge and reads lower while the bridge is quiet; and the what-ifs'
forecast beyond the recorded motion is the motion's newest window, never raised where the
record says the ground is quiet."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from tstbi_ros.groundmotion.embedded import embedded_files
from tstbi_ros.groundmotion.pwave import (
    PWaveEstimate,
    default_pwave_config,
    farther_bound_m,
    first_window,
    pga_at_mps2,
    s_wave_at_site_s,
    s_wave_delay_s,
)
from tstbi_ros.groundmotion.readers import read_component
from tstbi_ros.safety.arrivals import ArrivalWatch
from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.policy import load_policy
from tstbi_ros.safety.triggers import AlertSeen

CFG = default_pwave_config()
FS = 200.0


def _far_event(s_after_s: float = 6.0, n_s: float = 30.0):
    """Quiet, a P wave at 12 s (vertical 1.5 Hz, weak horizontal) and an S wave
    ``s_after_s`` later (strong horizontal), sampled at FS."""
    rng = np.random.default_rng(3)
    t = np.arange(int(n_s * FS)) / FS
    x, y, z = 1e-4 * rng.standard_normal((3, t.size))
    env = np.where(t >= 12.0, 1 - np.exp(-(t - 12.0) / 0.3), 0.0)
    z += 0.08 * env * np.sin(2 * math.pi * 1.5 * (t - 12.0))
    x += 0.02 * env * np.sin(2 * math.pi * 1.3 * (t - 12.0))
    s = t >= 12.0 + s_after_s
    y += np.where(s, 1.2 * np.sin(2 * math.pi * 1.0 * (t - 12.0 - s_after_s)), 0.0)
    return x, y, z


def _watch(stations, streams, sites=(1,), fs=FS):
    records = StationRecords(stations, fs)
    _add(records, [sid for sid, _ in stations], streams, streams[0][0].size)
    return ArrivalWatch(records, CFG, sites)


def _add(records, ids, streams, n, block=20):
    """The streams' first ``n`` samples, block by block, station after station (as they come)."""
    for k in range(0, n, block):
        for sid, (x, y, z) in zip(ids, streams, strict=True):
            e = min(k + block, n)
            records.add(sid, k, x[k:e], y[k:e], z[k:e])


def test_the_s_wave_of_the_northridge_aftershock_is_picked_a_second_after_its_p_window():
    comps = [read_component(p) for p in embedded_files("northridge1994")]
    n = min(c.n for c in comps)
    dt = comps[0].dt_s
    x, y, z = (np.asarray(c.accel_mps2[:n]) for c in comps)
    est, onset = first_window(dt, z, np.hypot(x, y), CFG)
    assert est is not None and est.hv_ratio <= CFG.p_window_hv_max  # the prediction stands
    watch = _watch([("NR", 0.0)], [(x, y, z)], sites=(), fs=1.0 / dt)
    window_end = onset + CFG.window_s + CFG.s_window_s
    assert math.isnan(watch.s_picked_s("NR", onset, window_end - 0.1))  # read up to then only
    picked = watch.s_picked_s("NR", onset, 10.0)
    assert picked == pytest.approx(window_end, abs=2 * dt)  # H/V 3.0 over that second
    assert watch.s_picked_s("NR", onset, 20.0) == picked  # once picked, it stays


@pytest.mark.parametrize("s_after_s", [6.0, 9.0])
def test_a_far_event_s_wave_is_picked_within_a_window_of_its_arrival(s_after_s):
    x, y, z = _far_event(s_after_s)
    watch = _watch([("EW", -15_000.0)], [(x, y, z)], sites=())
    picked = watch.s_picked_s("EW", 12.0, 30.0)
    assert 12.0 + s_after_s < picked <= 12.0 + s_after_s + CFG.s_window_s + 1.0 / FS
    assert s_wave_at_site_s(CFG, picked, 15_000.0) == pytest.approx(picked + 15.0 / 3.5)


def test_no_pick_while_the_p_wave_stays_vertical_or_samples_are_missing():
    x, y, z = _far_event(s_after_s=40.0)  # beyond the record
    assert math.isnan(_watch([("EW", 0.0)], [(x, y, z)], sites=()).s_picked_s("EW", 12.0, 30.0))
    x, y, z = _far_event(6.0)
    y[int(17.5 * FS) :] = np.nan  # the S wave's horizontal not received
    assert math.isnan(_watch([("EW", 0.0)], [(x, y, z)], sites=()).s_picked_s("EW", 12.0, 30.0))


def test_the_bridge_stays_quiet_until_its_own_p_wave_and_a_gap_ends_the_quiet():
    x, y, z = _far_event()
    delay = int(5.0 * FS)  # the waves reach the bridge 5 s after the station
    later = [np.concatenate((np.zeros(delay), v[:-delay])) for v in (x, y, z)]
    stations = [("EW", -15_000.0), ("A", 0.0)]
    watch = _watch(stations, [(x, y, z), tuple(later)])
    assert watch.quiet_s(12.0, 14.0) == pytest.approx(2.0, abs=2 / FS)  # read up to 14 s
    assert 5.0 <= watch.quiet_s(12.0, 30.0) <= 5.1  # felt as its P wave rises from 17 s
    gap = [v.copy() for v in later]
    gap[2][int(13.5 * FS)] = np.nan
    assert _watch(stations, [(x, y, z), tuple(gap)]).quiet_s(12.0, 30.0) == pytest.approx(
        1.5, abs=2 / FS
    )
    assert _watch(stations, [(x, y, z), tuple(later)], sites=()).quiet_s(12.0, 30.0) == 0.0


def test_a_quiet_bridge_is_farther_and_the_prediction_there_lower():
    est = PWaveEstimate(1.5, 0.02, 6.4, 0.41, 40.0, 0.8, 0.3, 0.4)
    offset = 15_000.0
    assert farther_bound_m(CFG, 1.0, offset) == pytest.approx(6_000.0)  # vp 6 km/s
    assert farther_bound_m(CFG, 10.0, offset) == offset  # at most the far bound
    bounds = [pga_at_mps2(CFG, est, offset, 1.0, f)[2] for f in (0.0, 6_000.0, offset)]
    assert bounds[0] > bounds[1] > bounds[2]
    far = pga_at_mps2(CFG, est, offset, 1.0, offset)[2]
    assert far < pga_at_mps2(CFG, est, 0.0, 1.0)[2]  # farther than the station itself


def _decider_on_far_event(until_s: float, s_after_s: float = 6.0):
    """A decider holding the far event at a station 15 km up the line (its prediction stands)
    and a bridge station the waves reach 5 s later, read to ``until_s``."""
    x, y, z = _far_event(s_after_s)
    delay = int(5.0 * FS)
    later = tuple(np.concatenate((np.zeros(delay), v[:-delay])) for v in (x, y, z))
    records = StationRecords([("EW", -15_000.0), ("A", 0.0)], FS)
    _add(records, ["EW", "A"], [(x, y, z), later], int(until_s * FS) + 1)
    d = Decider(
        load_policy(),
        records,
        SimpleNamespace(update=lambda sample: []),  # type: ignore[arg-type]
        lookahead_available=True,
        bridge_end_m=480.0,
    )
    est = PWaveEstimate(1.5, 0.02, 6.4, 0.41, 60.0, 0.8, 0.3, 0.4)
    d.alert_seen(
        AlertSeen(
            "p_wave_estimate",
            "EW",
            0.05,
            math.nan,
            received_s=15.0,
            trigger_model_s=15.0,
            prediction=est,
            p_onset_model_s=12.0,
        )
    )
    d.model_time = until_s
    return d, est


def test_the_prediction_gives_way_at_the_s_pick_plus_its_travel_to_the_bridge():
    d, est = _decider_on_far_event(15.5)
    near = pga_at_mps2(CFG, est, 15_000.0, CFG.upper_z)[2]
    bound, said = d.predicted_bound()
    assert 0.0 < bound < near and "still quiet, 15.0 km farther" in said  # quiet 3.5 s
    picked = _decider_on_far_event(29.0)[0].arrivals.s_picked_s("EW", 12.0, 29.0)
    assert 18.0 < picked < 18.1
    gives_way = s_wave_at_site_s(CFG, picked, 15_000.0)
    assert gives_way < 12.0 + s_wave_delay_s(CFG, est, 15_000.0)  # sooner than the far bound
    d, _ = _decider_on_far_event(gives_way - 0.05)
    assert d.predicted_bound()[0] > 0.0
    d, _ = _decider_on_far_event(gives_way + 0.05)
    assert d.predicted_bound() == (0.0, "")


def test_the_forecast_beyond_the_record_is_its_newest_window_and_quiet_ground_is_not_raised():
    fs, delay = 100.0, 5.0
    rec = StationRecords([("EW", -15_000.0), ("A", 0.0)], fs, wave_delays_s=(0.0, delay))
    t = np.arange(int(3 * fs)) / fs
    p_wave = 0.01 * np.sin(2 * math.pi * 3.0 * t)  # 3 s at the station; the bridge still quiet
    rec.add("EW", 0, np.zeros(t.size), p_wave, 2.0 * p_wave)
    rec.add("A", 0, *np.zeros((3, t.size)))
    acc = rec.support_accelerations(0.0, 12.0, np.array([0.0]), 1.0, floor_mps2=1.0)
    quiet = slice(0, int(delay * fs))  # the bridge's record, then the waves not yet there
    np.testing.assert_array_equal(acc[quiet], 0.0)
    lead = slice(int(delay * fs), int((delay + 3) * fs))  # the station's 3 s, shifted
    np.testing.assert_allclose(acc[lead, 0], p_wave)
    ahead = acc[int((delay + 3) * fs) :, 0]
    newest = p_wave[-int(fs) :]  # the station's newest second repeats, raised to the floor
    np.testing.assert_allclose(ahead[: int(fs)], newest / np.max(np.abs(newest)), atol=1e-9)
    np.testing.assert_allclose(ahead[int(fs) : 2 * int(fs)], ahead[: int(fs)])


def test_a_span_of_samples_is_the_kept_record_with_nan_where_none_is():
    rng = np.random.default_rng(5)
    rec = StationRecords([("A", 0.0)], 100.0, keep_s=3.0)
    k = 0
    while k < 700:  # blocks of uneven length; older than 3 s let go
        n = int(rng.integers(1, 40))
        rec.add("A", k, *rng.normal(size=(3, n)))
        k += n
    base, nxt = rec._base[0], rec._next[0]
    assert base > 0
    joined = rec.samples(0)
    for k0, k1 in [(base - 50, base + 10), (base + 3, nxt - 7), (nxt - 5, nxt + 20), (0, 5)]:
        got = rec.span(0, k0, k1)
        for row, kk in enumerate(range(k0, k1)):
            want = joined[kk - base] if base <= kk < nxt else np.full(3, np.nan)
            np.testing.assert_array_equal(got[row], want)
