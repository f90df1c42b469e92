"""The REDUCE_SPEED target from the model: what-if runs of the coupled TSTBI core at candidate
speeds over a look-ahead horizon.

A what-if at speed v starts ``warmup_s`` before the newest ground-motion sample, with the
train running at v so that its leading axle is where the train is now, the cars moving with
the ground under them and the bridge's dynamic part at rest (the warm-up builds the bridge's
response up again: its lateral modes decay with 1 / (zeta omega) ~ 1.5 s), and continues
``horizon_s`` beyond it on a persistence forecast (the last ``forecast_window_s`` of each
station's motion repeated). The indices of the horizon are evaluated by the limit set's
rules; a candidate is safe when every safety index peaks below ``margin`` x its limit. The
target is the highest safe candidate of v_now - k step (k = 1, 2, ...) down to
``min_speed_kmh``; none safe: 0 (STOP).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tstbi_ros.control.braking import BrakingParams, BrakingPlan, default_braking
from tstbi_ros.criteria.limits import LimitSet
from tstbi_ros.groundmotion.pwave import default_pwave_config
from tstbi_ros.model.irregularity import TrackIrregularity
from tstbi_ros.model.modal import ModalStructure
from tstbi_ros.model.seismic import SupportMotion
from tstbi_ros.model.simulation import (
    DEFAULT_DT_S,
    RESPONSE_INTERVAL_S,
    DivergedError,
    Simulation,
    TrainPath,
    steps_per,
)
from tstbi_ros.model.train import Consist
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import ResponseSample, SafetyMonitor
from tstbi_ros.safety.policy import Lookahead


@dataclass(frozen=True)
class WhatIf:
    speed_mps: float
    peak_ratios: dict[str, float]  # safety index -> peak evaluated value / limit over horizon
    safe: bool
    wall_s: float
    current: bool = False  # the what-if at the train's current speed


class SpeedLookahead:
    def __init__(
        self,
        modal: ModalStructure,
        consist: Consist,
        limits: LimitSet,
        cfg: Lookahead,
        irregularity: TrackIrregularity | None,
        dt_s: float = DEFAULT_DT_S,
        output_every: int | None = None,
        braking: BrakingParams | None = None,
    ) -> None:
        self.modal, self.consist, self.limits, self.cfg = modal, consist, limits, cfg
        self.irr = irregularity
        # the braking a REDUCE_SPEED starts, unless a request says the train's own
        self.braking = braking or default_braking()
        if output_every is None:  # the simulator node's response rate
            output_every = steps_per(RESPONSE_INTERVAL_S, dt_s)
        self.pause: Any = None  # an Event: set while the live simulator is behind (a worker's)
        self.dt, self.every = dt_s, output_every
        s = modal.structure
        self.support_x = np.arange(s.n_supports) * s.span_length_m
        self.bridge_end = s.bridge_end_m
        self.p_static = consist.static_wheel_loads()

    def warm_up(self) -> None:
        """Load the compiled kernels now (a few steps of the model at rest): the first what-if
        of a process would otherwise take ~0.4 s more, after the alert."""
        v = 1.0
        sim = Simulation(
            self.modal, self.consist, TrainPath(-5.0, np.array([0.0]), np.array([v])),
            self.irr, None, self.dt,
        )  # fmt: skip
        monitor = SafetyMonitor(self.limits, self.bridge_end, -self.consist.axle_offsets_m[-1])
        names = [ix.name for ix in self.limits.indices]
        for o in sim.advance(2 * self.every, self.every):
            sample = ResponseSample.from_step(o, v, self.consist.n_cars, self.p_static)
            monitor.ratios(sample, names)

    def run(
        self,
        records: StationRecords,
        t_now_s: float,
        front_m: float,
        speed_mps: float,
        current_speed_mps: float | None = None,
        braking: BrakingParams | None = None,
        forecast_floor_mps2: float = 0.0,
    ) -> WhatIf:
        """One what-if at candidate ``speed_mps`` (``braking``: the train's, if it says them;
        else the packaged rates; ``forecast_floor_mps2``: a P-wave prediction's bound at the
        bridge, the persistence forecast's least lateral peak). On the bridge (the leading
        axle at most ``approach_lead_m`` before it) the train runs at the candidate from
        ``warmup_s`` before now for ``horizon_s`` beyond now. Before the bridge the train
        follows the braking it would do from ``current_speed_mps`` (service braking toward
        the candidate after the brake delay) and the crossing ahead is simulated: from
        ``warmup_s`` before the leading axle is ``approach_lead_m`` from the bridge until the
        last axle has left it (at most ``max_window_s``); a train that stops before that is
        safe."""
        import time

        wall0 = time.perf_counter()
        cfg = self.cfg
        v_now = speed_mps if current_speed_mps is None else current_speed_mps
        b = braking or self.braking
        plan = BrakingPlan(t_now_s, front_m, v_now, speed_mps, b.service_mps2, b.delay_s)
        if front_m >= -cfg.approach_lead_m:  # on the bridge: the candidate speed from t0
            k0 = max(0, int(np.floor((t_now_s - cfg.warmup_s) * records.fs)))
            t0 = k0 / records.fs
            t_end = t_now_s + cfg.horizon_s
            t_count = t_now_s
            path = TrainPath(
                front_m - speed_mps * (t_now_s - t0), np.array([0.0]), np.array([speed_mps])
            )
        else:  # approaching: the crossing ahead under the braking plan
            t_near = plan.time_at(-cfg.approach_lead_m)
            if not math.isfinite(t_near):  # stops before the bridge
                return WhatIf(speed_mps, {}, True, time.perf_counter() - wall0)
            tail_room = self.modal.structure.line_x_m[0] - self.consist.axle_offsets_m[-1] + 1.0
            t0 = max(t_near - cfg.warmup_s, t_now_s, plan.time_at(tail_room))
            t0 = np.floor(t0 * records.fs) / records.fs
            t_count = t0 + min(cfg.warmup_s, t_near - t0)
            t_leave = plan.time_at(self.bridge_end - self.consist.axle_offsets_m[-1])
            t_end = min(t_leave + 0.2, t0 + cfg.max_window_s)
            times, speeds = plan.profile(t0)
            path = TrainPath(plan.position_at(t0), times, speeds)
        # the support motion integrated from the start of the record as the simulator does, so
        # that velocities and displacements at t0 are the real ones; what-if time 0 = record t0
        accel = records.support_accelerations(
            0.0,
            t_end,
            self.support_x,
            cfg.forecast_window_s,
            forecast_floor_mps2,
            default_pwave_config().forecast_vertical_ratio,
        )
        ground = SupportMotion.causal(accel, 1.0 / records.fs, t0_s=-t0)
        sim = Simulation(self.modal, self.consist, path, self.irr, ground, self.dt)
        n = round((t_end - t0) / self.dt)
        monitor = SafetyMonitor(self.limits, self.bridge_end, -self.consist.axle_offsets_m[-1])
        peaks = {ix.name: 0.0 for ix in self.limits.indices if not ix.comfort_only}
        try:
            outs = self._advance_throttled(sim, n)
        except DivergedError:
            return WhatIf(speed_mps, dict.fromkeys(peaks, np.inf), False, 0.0)
        for o in outs:
            ratios = monitor.ratios(
                ResponseSample.from_step(o, path.speed(o.t_s), self.consist.n_cars, self.p_static),
                peaks,
            )
            if o.t_s + t0 < t_count:
                continue
            for name, r in ratios.items():
                peaks[name] = max(peaks[name], r)
        safe = all(r < cfg.margin for r in peaks.values())
        return WhatIf(speed_mps, peaks, safe, time.perf_counter() - wall0)

    def _advance_throttled(self, sim: Simulation, n: int) -> list:
        """``sim.advance`` in short chunks, sleeping between them so that the what-ifs use
        at most ``duty_cycle`` of a core: on a machine whose cores the live simulator shares
        (a VM's vCPUs, SMT siblings), a busy neighbour slows it whatever the priority; and
        not at all while ``pause`` is set (the safety node sets it when the simulator's
        responses lag the ground motion). The chunking does not change the result (the fused
        stepper is blocking-independent)."""
        import time

        duty = self.cfg.duty_cycle
        pause = self.pause
        if duty >= 1.0 and pause is None:
            return sim.advance(n, self.every)
        chunk = 10 * self.every  # 50 steps: ~2.5 ms of compute
        outs = []
        done = 0
        while done < n:
            while pause is not None and pause.is_set():  # the live simulator is behind
                time.sleep(0.002)
            k = min(chunk, n - done)
            t0 = time.perf_counter()
            outs += sim.advance(k, self.every)
            time.sleep((time.perf_counter() - t0) * (1.0 - duty) / duty)
            done += k
        return outs

    def target_speed(
        self,
        records: StationRecords,
        t_now_s: float,
        front_m: float,
        speed_mps: float,
        standing_mps: float = math.nan,
        braking: BrakingParams | None = None,
        forecast_floor_mps2: float = 0.0,
    ) -> tuple[float, list[WhatIf]]:
        """(target speed in m/s, 0 if none is safe; the what-ifs run; ``standing_mps``: the
        target in force, see :func:`candidate_speeds`; ``braking``: the train's;
        ``forecast_floor_mps2``: see :meth:`run`). A train
        before the bridge is tried first at its current speed (unsafe: the safety node asks for
        REDUCE_SPEED at once; on the bridge the indices' own triggers are quicker, and the
        search is not slowed by it); the candidates below it are searched on the premise that a
        speed safe under this forecast is safe below it too: the highest first, then the
        lowest, then bisection between them (at most 2 + log2(n) what-ifs instead of n)."""
        current = None
        if front_m < -self.cfg.approach_lead_m:  # approaching: nothing else would warn
            current = replace(
                self.run(
                    records, t_now_s, front_m, speed_mps, speed_mps, braking, forecast_floor_mps2
                ),
                current=True,
            )
        cands = candidate_speeds(self.cfg, speed_mps, standing_mps)
        runs: dict[int, WhatIf] = {}

        def safe(i: int) -> bool:
            if i not in runs:
                runs[i] = self.run(
                    records, t_now_s, front_m, cands[i], speed_mps, braking, forecast_floor_mps2
                )
            return runs[i].safe

        target = search(cands, safe, speed_mps, current)
        return target, ([current] if current else []) + [runs[i] for i in sorted(runs)]


def candidate_speeds(
    cfg: Lookahead, speed_mps: float, standing_mps: float = math.nan
) -> list[float]:
    """The candidates below the current speed v: v - step, v - 2 step, ... down to the lowest.
    With a target in force (``standing_mps``, finite) they start from it, or from v once the
    train has slowed to it: T, T - step, ... - the next search keeps the target where it is
    still safe instead of asking for v - step again as the train brakes (which lowered the
    target by the speed lost since the last search, at every search)."""
    step, v_min = cfg.step_kmh / 3.6, cfg.min_speed_kmh / 3.6
    cands = []
    v = min(standing_mps, speed_mps) if standing_mps > 0 else speed_mps - step
    while v >= v_min - 1e-9:
        cands.append(v)
        v -= step
    return cands


def probe_order(n: int) -> list[int]:
    """Indices of ``n`` descending candidates in the order :func:`search` may ask for them:
    the highest, the lowest, then the bisection's midpoints level by level (both outcomes of
    each probe), so that a worker that runs ahead runs what is likely needed next."""
    order = [0, n - 1] if n > 1 else list(range(n))
    spans = [(0, n - 1)]  # the search's (lo, hi): cands[hi] safe, cands[lo - 1] not
    while spans:
        nxt = []
        for lo, hi in spans:
            if lo >= hi:
                continue
            mid = (lo + hi) // 2
            if mid not in order:
                order.append(mid)
            nxt += [(lo, mid), (mid + 1, hi)]
        spans = nxt
    return order


def search(cands: list[float], safe, speed_mps: float, current: WhatIf | None) -> float:
    """The target among ``cands`` (descending) by ``safe(i)``: the highest if safe, none (0) if
    the lowest is not, else bisection between them (the premise: a speed safe under the
    forecast is safe below it too). One rule for the serial and the parallel search."""
    if not cands:
        return speed_mps if current and current.safe else 0.0
    if safe(0):
        return cands[0]
    if not safe(len(cands) - 1):
        return 0.0
    lo, hi = 0, len(cands) - 1  # cands[hi] is safe
    while lo < hi:
        mid = (lo + hi) // 2
        if safe(mid):
            hi = mid
        else:
            lo = mid + 1
    return cands[hi]


@dataclass(frozen=True)
class LookaheadSetup:
    """What a look-ahead process needs to build its model (picklable)."""

    cars: tuple[str, ...] | None
    limit_set: str
    limits_file: str | None
    policy_file: str | None
    irregularity: str  # low, high, none
    irregularity_seed: int
    start_m: float
    niceness: int = -3  # the look-ahead processes' nice value (see _lookahead_priority)
    approach_length_m: float | None = None  # None: the bridge file's


def build_lookahead(setup: LookaheadSetup) -> SpeedLookahead:
    from tstbi_ros.criteria.limits import load_limit_set
    from tstbi_ros.model.basis import default_modal
    from tstbi_ros.model.irregularity import line_irregularity
    from tstbi_ros.model.train import build_consist
    from tstbi_ros.safety.policy import load_policy

    modal = default_modal(None, None, setup.approach_length_m)
    irr = None
    if setup.irregularity != "none":  # the simulator's sample: same origin, length and seed
        irr = line_irregularity(
            modal.structure.line_x_m[-1],
            setup.start_m,
            level=setup.irregularity,
            seed=setup.irregularity_seed,
        )
    la = SpeedLookahead(
        modal,
        build_consist(list(setup.cars) if setup.cars else None),
        load_limit_set(setup.limit_set, setup.limits_file),
        load_policy(setup.policy_file).lookahead,
        irr,
    )
    la.warm_up()
    return la


def _lookahead_priority(setup: LookaheadSetup) -> None:
    """A share of the CPU above ordinary work and below the live nodes: nice
    ``setup.niceness`` (-3), while the simulator and the safety node run real-time (or at
    nice -5 where that is not allowed): beside a busy neighbour at nice 0 it still gets
    its share (under SCHED_IDLE it got next to nothing; the figures, both ways, are in
    docs/performance.md: `tstbi bench --decision --background-load 1`). Where a negative
    nice is not allowed it stays at ordinary priority."""
    import contextlib
    import os

    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, setup.niceness)


def _serve(setup: LookaheadSetup, conn, pause) -> None:
    _lookahead_priority(setup)
    la = build_lookahead(setup)
    la.pause = pause
    conn.send("ready")
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        try:
            conn.send(la.target_speed(*job))
        except Exception as exc:  # reported to the node, which stays safe
            conn.send(exc)


class LookaheadProcess:
    """The look-ahead in a process of its own, at a lower priority: its what-ifs use a core
    and hold no lock of the node's (a thread would share the node's GIL and the simulator's
    core). ``target_speed`` blocks the calling thread until the answer comes."""

    def __init__(self, setup: LookaheadSetup) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")  # no fork of a process with DDS threads
        self._conn, child = ctx.Pipe()
        self.pause = ctx.Event()  # set: the live simulator is behind, the what-ifs wait
        self._proc = ctx.Process(target=_serve, args=(setup, child, self.pause), daemon=True)
        self._proc.start()
        self.ready = False

    def target_speed(
        self,
        records: StationRecords,
        t_now_s: float,
        front_m: float,
        speed: float,
        standing_mps: float = math.nan,
        braking: BrakingParams | None = None,
        forecast_floor_mps2: float = 0.0,
    ):
        if not self.ready:
            msg = self._conn.recv()
            if msg != "ready":
                raise RuntimeError(f"look-ahead process failed to start: {msg!r}")
            self.ready = True
        self._conn.send(
            (records, t_now_s, front_m, speed, standing_mps, braking, forecast_floor_mps2)
        )
        out = self._conn.recv()
        if isinstance(out, Exception):
            raise out
        return out

    def problem(self) -> str:
        """Why it cannot answer ('' while its process lives)."""
        if self._proc.is_alive():
            return ""
        return f"the look-ahead process has exited (code {self._proc.exitcode})"

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._conn.send(None)
        self._proc.join(timeout=0.2)  # idle: it ends at once; busy in a search: not waited for
        if self._proc.is_alive():
            self._proc.terminate()  # (it holds nothing to save: the node must exit within 1 s)
            self._proc.join(timeout=0.2)
        if self._proc.is_alive():
            self._proc.kill()


# -- what-ifs in parallel: a local pool of processes or a dask.distributed cluster ----------

_WORKER: dict = {}  # in a worker process: the look-ahead model, built once per setup


def _pool_init(setup: LookaheadSetup, pause) -> None:
    _lookahead_priority(setup)
    la = build_lookahead(setup)
    la.pause = pause
    _WORKER[setup] = la


def _worker_lookahead(setup: LookaheadSetup) -> SpeedLookahead:
    la = _WORKER.get(setup)
    if la is None:  # a dask worker: built at its first task (or by warm_up)
        la = _WORKER[setup] = build_lookahead(setup)
    return la


def _worker_ready(setup: LookaheadSetup) -> bool:
    _worker_lookahead(setup)
    return True


def _worker_run(
    setup: LookaheadSetup,
    records,
    t_now_s: float,
    front_m: float,
    v: float,
    v_now: float,
    braking: BrakingParams | None = None,
    forecast_floor_mps2: float = 0.0,
) -> WhatIf:
    return _worker_lookahead(setup).run(
        records, t_now_s, front_m, v, v_now, braking, forecast_floor_mps2
    )


class ParallelLookahead:
    """The search with every what-if evaluated at once, concurrently: on a pool of local
    worker processes (``workers``), or on a dask.distributed cluster when given its
    ``scheduler`` address (the deployment where the what-ifs run on compute next to the
    dispatch centre) - one code path, an executor's submit and result. Each worker builds
    the look-ahead model once, before the first search (``__init__`` waits for it). The
    target is chosen from the what-ifs by the serial search's rule (:func:`search`): the
    same answer as :class:`SpeedLookahead`, in the time of the slowest what-if when there
    are as many workers as candidates."""

    def __init__(self, setup: LookaheadSetup, workers: int = 2, scheduler: str = "") -> None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        from tstbi_ros.safety.policy import load_policy

        self.setup = setup
        self.cfg = load_policy(setup.policy_file).lookahead
        self.client = None
        self.pool = None
        self.pause = None
        if scheduler:
            from distributed import Client

            self.client = Client(scheduler, timeout=10)
            self.client.run(_worker_ready, setup)  # every worker builds its model now
            self.workers = len(self.client.scheduler_info()["workers"])
        else:
            ctx = mp.get_context("spawn")  # no fork of a process with DDS threads
            self.pause = ctx.Event()
            self.pool = ProcessPoolExecutor(
                workers, mp_context=ctx, initializer=_pool_init, initargs=(setup, self.pause)
            )
            self.workers = workers
            for f in [self.pool.submit(_worker_ready, setup) for _ in range(workers)]:
                f.result()

    def _submit(self, records, t_now_s, front_m, v, v_now, braking, floor):
        args = (self.setup, records, t_now_s, front_m, v, v_now, braking, floor)
        if self.client is not None:
            return self.client.submit(_worker_run, *args, pure=False)
        assert self.pool is not None
        return self.pool.submit(_worker_run, *args)

    def target_speed(
        self,
        records: StationRecords,
        t_now_s: float,
        front_m: float,
        speed_mps: float,
        standing_mps: float = math.nan,
        braking: BrakingParams | None = None,
        forecast_floor_mps2: float = 0.0,
    ) -> tuple[float, list[WhatIf]]:
        """The serial search's answer, its what-ifs run concurrently: each worker is kept busy
        with the what-if the search needs now and then the ones it may need next
        (:func:`probe_order`), and the answer is given as soon as the search has what it needs
        (with as many workers as candidates: every one at once, the time of the slowest; with
        one: the serial search's what-ifs only). What-ifs not yet started are cancelled."""
        cands = candidate_speeds(self.cfg, speed_mps, standing_mps)
        approaching = front_m < -self.cfg.approach_lead_m
        data = records
        if self.client is not None:  # sent to the cluster once per search, not per what-if
            data = self.client.scatter(records, broadcast=True)
        jobs: dict[int, Any] = {}  # candidate index (-1: the current speed) -> future
        order = ([-1] if approaching else []) + probe_order(len(cands))

        def submit(i: int) -> None:
            if i not in jobs:
                v = speed_mps if i < 0 else cands[i]
                jobs[i] = self._submit(
                    data, t_now_s, front_m, v, speed_mps, braking, forecast_floor_mps2
                )

        def fill() -> None:  # the free workers take the next likely what-ifs
            busy = sum(not f.done() for f in jobs.values())
            for i in order:
                if busy >= self.workers:
                    break
                if i not in jobs:
                    submit(i)
                    busy += 1

        def result(i: int) -> WhatIf:
            submit(i)
            fill()
            return jobs[i].result()

        try:
            current = replace(result(-1), current=True) if approaching else None
            target = search(cands, lambda i: result(i).safe, speed_mps, current)
        finally:  # (a finished dask future is released by cancel: kept)
            for f in jobs.values():
                if not f.done():
                    f.cancel()
        runs = [
            f.result()
            for i, f in sorted(jobs.items())
            if i >= 0 and f.done() and not f.cancelled() and f.exception() is None
        ]
        return target, ([current] if current else []) + runs

    def problem(self) -> str:
        """Why it cannot answer ('' while every local worker lives; a cluster is not checked
        here: its futures fail, and the search with them)."""
        if self.pool is None:
            return ""
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        dead = [p for p in procs if not p.is_alive()]
        if dead or getattr(self.pool, "_broken", False):
            codes = ", ".join(str(p.exitcode) for p in dead) or "?"
            return f"a look-ahead worker has exited (code {codes}): the pool is broken"
        return ""

    def close(self) -> None:
        if self.pool is not None:
            procs = list((getattr(self.pool, "_processes", None) or {}).values())
            self.pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()  # a search in flight holds nothing to save
        if self.client is not None:
            self.client.close()
