"""The REDUCE_SPEED target from what-if runs of the model (issue 6)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tstbi_ros.groundmotion.scenario import load_scenario
from tstbi_ros.groundmotion.stream import blocks
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.lookahead import LookaheadSetup, build_lookahead

V = 300.0 / 3.6


@pytest.fixture(scope="module")
def lookahead():
    la = build_lookahead(LookaheadSetup(None, "default", None, None, "low", 1, -5.0))
    la.cfg = dataclasses.replace(la.cfg, duty_cycle=1.0)  # a test has the core to itself
    return la


def records(seconds: float, scale: float) -> StationRecords:
    sc = load_scenario(None)  # El Centro 1940 at 0.3 g, three stations, wave passage
    rec = StationRecords([(s.station_id, s.chainage_m) for s in sc.stations], sc.sample_rate_hz)
    for b in blocks(sc, max_samples=int(seconds * sc.sample_rate_hz) + 1):
        rec.add(b.station_id, b.first_sample_index, b.x * scale, b.y * scale, b.z * scale)
    return rec


def test_warm_start_reproduces_the_full_run(lookahead):
    """With the recorded motion over the horizon (no forecast), a what-if that starts
    mid-crossing after the default 1 s warm-up peaks as one run from the start of the record."""
    rec = records(7.0, 0.75)  # 0.225 g lateral: no wheel at the edge of climbing, where
    # a discrete event (a wheel unloaded under flange force) decides the peak either way
    t_now = 3.0
    runs = {}
    default = lookahead.cfg
    for warm in (3.0, default.warmup_s):
        lookahead.cfg = dataclasses.replace(default, warmup_s=warm)
        runs[warm] = lookahead.run(rec, t_now, -5.0 + V * t_now, V).peak_ratios
    lookahead.cfg = default
    for name, full in runs[3.0].items():
        assert runs[default.warmup_s][name] == pytest.approx(full, rel=0.1), name


def test_a_higher_pga_never_gives_a_higher_target(lookahead):
    t_now = 3.0
    targets = []
    for pga_scale in (0.5, 1.0, 2.0):  # 0.15, 0.3, 0.6 g
        rec = records(t_now, pga_scale)
        target, tried = lookahead.target_speed(rec, rec.newest_time_s(), -5.0 + V * t_now, V)
        assert tried and all(np.isfinite(list(w.peak_ratios.values())).all() for w in tried)
        targets.append(target)
    assert targets == sorted(targets, reverse=True), targets
    assert targets[0] > 0.0 and targets[-1] < targets[0]


def test_candidates_start_from_the_target_in_force():
    """Without a target: the current speed minus 40, 80, ... km/h down to 40. With one in
    force the next search tries it first (a train braking towards 260 km/h from 300 is not
    asked for its current speed minus 40 at every search), and the current speed once the
    train has slowed to it."""
    from tstbi_ros.safety.lookahead import candidate_speeds
    from tstbi_ros.safety.policy import load_policy

    cfg = load_policy().lookahead

    def kmh(v_kmh: float, standing_kmh: float = float("nan")) -> list[float]:
        cands = candidate_speeds(cfg, v_kmh / 3.6, standing_kmh / 3.6)
        return [round(c * 3.6, 6) for c in cands]

    assert kmh(300) == [260, 220, 180, 140, 100, 60]
    assert kmh(297.5, 260) == [260, 220, 180, 140, 100, 60]
    assert kmh(259.5, 260) == [259.5, 219.5, 179.5, 139.5, 99.5, 59.5]
    assert kmh(120, 40) == [40] and kmh(60) == []


def test_probe_order_holds_every_what_if_the_search_asks_for():
    """Whatever speed is the highest safe one, every candidate the bisection asks for is in
    the order the parallel search hands its workers, each once, the first two the ends."""
    from tstbi_ros.safety.lookahead import probe_order, search

    for n in range(1, 10):
        order = probe_order(n)
        assert sorted(order) == list(range(n)) and order[:2] == [0, n - 1][: min(n, 2)]
        for k in range(n + 1):  # candidates k.. safe (k = n: none)
            asked: list[int] = []

            def safe(i: int, asked=asked, k=k) -> bool:
                asked.append(i)
                return i >= k

            search(list(range(n, 0, -1)), safe, 1.0, None)
            # each in the order before the next it asks for: run ahead in this order, the
            # workers are at most a level of the bisection ahead of the search
            at = [order.index(i) for i in dict.fromkeys(asked)]  # (the search asks again)
            assert at == sorted(at)


@pytest.mark.slow  # worker processes or a dask cluster: the full suite
def test_parallel_what_ifs_answer_as_the_serial_search(lookahead):
    """The what-ifs on a local pool of worker processes, and on a dask.distributed cluster (a
    LocalCluster on loopback) by the same code path: the serial search's target, every
    what-if the serial search ran among those run (the workers also run ahead), and each
    what-if's peaks equal to the serial run of that speed."""
    from distributed import LocalCluster

    from tstbi_ros.safety.lookahead import ParallelLookahead

    setup = LookaheadSetup(None, "default", None, None, "low", 1, -5.0)
    t_now = 3.0
    rec = records(t_now, 1.0)
    front = -5.0 + V * t_now
    serial_target, serial_tried = lookahead.target_speed(rec, rec.newest_time_s(), front, V)
    by_speed = {round(w.speed_mps, 6): w for w in serial_tried}
    pool = ParallelLookahead(setup, workers=2)
    try:
        target, tried = pool.target_speed(rec, rec.newest_time_s(), front, V)
    finally:
        pool.close()
    assert target == serial_target
    ran = {round(w.speed_mps, 6): w for w in tried}
    assert set(by_speed) <= set(ran) and len(ran) <= 6  # 260, 220, ..., 60 km/h
    for v, w in ran.items():
        if v in by_speed:
            assert w.peak_ratios == by_speed[v].peak_ratios
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        remote = ParallelLookahead(setup, scheduler=cluster.scheduler_address)
        try:
            assert remote.workers == 2
            target_d, tried_d = remote.target_speed(rec, rec.newest_time_s(), front, V)
        finally:
            remote.close()
    assert target_d == serial_target
    for w in tried_d:
        v = round(w.speed_mps, 6)
        if v in ran:
            assert w.peak_ratios == ran[v].peak_ratios
    assert set(by_speed) <= {round(w.speed_mps, 6) for w in tried_d}
