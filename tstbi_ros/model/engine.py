"""The streaming engine: the coupled model advanced as seismograph blocks arrive, clocked by
the samples, never ahead of the data.

Every block is taken through the station's :class:`~tstbi_ros.groundmotion.station_input.
StationInput` before a sample is used: checked, put back in order (a reorder window, late
blocks dropped and counted, a station that resumes after a silence re-admitted at its new
index). Every support takes the station nearest to it (or the first, for uniform input).
``advance()`` steps the model up to the newest sample time that every live station has
delivered.

The gap rule: samples that are missing (a gap, a malformed block) or cannot be trusted (an
invalid block) are never integrated as measurements; the station's support motion is held
there - zero acceleration, its velocity and displacement carried on by the integration - and
the status is DEGRADED, naming the station and the reason, until the station has delivered
valid samples for ``recovery_hold_s``. A station silent for longer than ``station_timeout_s``
of model time (measured against the others) is stale: the model goes on with its motion held
and DEGRADED. A state that goes non-finite or grows without bound stops the engine with status
DIVERGED.

The ground accelerations are integrated online (causal, deterministic): a second-order
Butterworth high-pass at 0.05 Hz, then the trapezoidal rule to velocity and displacement.
Memory is bounded: only the last samples needed for interpolation are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from tstbi_ros.codes import ResponseStatus
from tstbi_ros.groundmotion.record import QUALITY_OK
from tstbi_ros.groundmotion.station_input import LATE, Offer, StationInput, ahead_limit
from tstbi_ros.model.irregularity import TrackIrregularity
from tstbi_ros.model.modal import ModalStructure
from tstbi_ros.model.seismic import highpass_sos, trapezoid_continued
from tstbi_ros.model.simulation import (
    DEFAULT_DT_S,
    DivergedError,
    Simulation,
    StepOutput,
    TrainPath,
)
from tstbi_ros.model.train import Consist

STATUS_OK, STATUS_DEGRADED, STATUS_DIVERGED = ResponseStatus


@dataclass
class _Station:
    input: StationInput
    chainage_m: float
    stale: bool = False

    @property
    def station_id(self) -> str:
        return self.input.station_id

    @property
    def next_index(self) -> int:
        return self.input.next_index


class StreamingSupportMotion:
    """Ground motion at the supports, fed sample by sample; ``at(t)`` interpolates the
    filtered acceleration, velocity and displacement (zero before the first sample; after a
    stale station's last sample its displacement is held). Samples the model has passed are
    discarded (:meth:`discard_before`), so memory holds only the data ahead of the model."""

    def __init__(
        self,
        n_supports: int,
        station_of_support: np.ndarray,
        n_stations: int,
        sample_rate_hz: float,
        highpass_hz: float = 0.05,
    ) -> None:
        self.fs = sample_rate_hz
        self.dt = 1.0 / sample_rate_hz
        self.n_supports = n_supports
        self.station_of_support = station_of_support
        self._sos = highpass_sos(highpass_hz, sample_rate_hz)
        self._zi = [
            np.zeros((self._sos.shape[0], 2, 2)) for _ in range(n_stations)
        ]  # [sec, state, y|z]
        self._base = [0] * n_stations  # sample index of the first record kept
        self._rec: list[list[np.ndarray]] = [[] for _ in range(n_stations)]  # [a y, a z, v.., u..]
        self._last: list[np.ndarray | None] = [None] * n_stations

    def push(self, station: int, index: int, y: np.ndarray, z: np.ndarray) -> None:
        """Append samples ``index``, ``index + 1``, ... (lateral y, vertical z, m/s^2): the
        filter runs on from its state, the trapezoidal sums in sample order (the same
        numbers however the samples are split into calls)."""
        a_in = np.column_stack([y, z]).astype(float)
        a, self._zi[station] = signal.sosfilt(self._sos, a_in, axis=0, zi=self._zi[station])
        rows = [] if self._last[station] is not None else [np.concatenate([a[0], np.zeros(4)])]
        if rows:  # the station's first sample: at rest
            self._base[station] = index
            a = a[1:]
        last = self._last[station]
        prev = last if last is not None else rows[0]
        if a.shape[0]:
            v, u = trapezoid_continued(prev[0:2], prev[2:4], prev[4:6], a, self.dt)
            rows.extend(np.hstack([a, v, u]))
        self._last[station] = rows[-1]
        self._rec[station].extend(rows)

    def discard_before(self, t: float) -> None:
        """Drop the records no interpolation at or after time t needs."""
        keep_from = int(np.floor(t * self.fs))
        for st, recs in enumerate(self._rec):
            drop = min(keep_from - self._base[st], len(recs) - 1)
            if drop > 256:  # trim in batches: cheap amortised
                del recs[:drop]
                self._base[st] += drop

    def _station_state(self, station: int, t: float):
        recs = self._rec[station]
        if not recs:
            z = np.zeros(2)
            return z, z, z
        s = t * self.fs - self._base[station]
        if abs(s - round(s)) < 1e-9:  # t = n dt lands on a sample up to rounding: snap to it
            s = float(round(s))
        if s < 0:
            first = recs[0]
            return first[4:6], first[2:4], first[0:2]
        k = int(s)
        if k >= len(recs) - 1:
            last = recs[-1]
            if s == len(recs) - 1:
                return last[4:6], last[2:4], last[0:2]
            zero = np.zeros(2)  # beyond the newest sample of a stale station
            return last[4:6], zero, zero
        w = s - k
        r = (1 - w) * recs[k] + w * recs[k + 1]
        return r[4:6], r[2:4], r[0:2]

    def _station_states(self, station: int, times: np.ndarray) -> np.ndarray:
        """(n, 6) [a, v, u] (y, z each) at many times: :meth:`_station_state` vectorised."""
        recs = self._rec[station]
        out = np.zeros((times.size, 6))
        if not recs:
            return out
        r = np.array(recs)
        last = r.shape[0] - 1
        s = times * self.fs - self._base[station]
        snap = np.abs(s - np.round(s)) < 1e-9
        s = np.where(snap, np.round(s), s)
        before = s < 0
        out[before] = r[0]
        after = (s >= last) & ~before
        at_last = after & (s == last)
        out[at_last] = r[-1]
        beyond = after & ~at_last  # beyond a stale station's newest sample: held, at rest
        out[beyond, 4:6] = r[-1, 4:6]
        inside = ~before & ~after
        k = s[inside].astype(np.int64)
        w = (s[inside] - k)[:, None]
        out[inside] = (1 - w) * r[k] + w * r[k + 1]
        return out

    def at_many(self, times: np.ndarray):
        """(u, v, a) arrays (n, 2 n_supports) at many times, as :meth:`at` at each."""
        times = np.asarray(times, dtype=float)
        u = np.zeros((times.size, 2 * self.n_supports))
        v = np.zeros_like(u)
        a = np.zeros_like(u)
        cache: dict[int, np.ndarray] = {}
        for sup in range(self.n_supports):
            st = int(self.station_of_support[sup])
            if st not in cache:
                cache[st] = self._station_states(st, times)
            r = cache[st]
            a[:, 2 * sup : 2 * sup + 2] = r[:, 0:2]
            v[:, 2 * sup : 2 * sup + 2] = r[:, 2:4]
            u[:, 2 * sup : 2 * sup + 2] = r[:, 4:6]
        return u, v, a

    def at(self, t: float):
        u = np.zeros(2 * self.n_supports)
        v = np.zeros_like(u)
        a = np.zeros_like(u)
        cache = {}
        for sup in range(self.n_supports):
            st = int(self.station_of_support[sup])
            if st not in cache:
                cache[st] = self._station_state(st, t)
            us, vs, as_ = cache[st]
            u[2 * sup : 2 * sup + 2], v[2 * sup : 2 * sup + 2], a[2 * sup : 2 * sup + 2] = (
                us,
                vs,
                as_,
            )
        return u, v, a


class StreamingEngine:
    """The coupled model fed by ground-motion blocks and train states (see module doc)."""

    def __init__(
        self,
        modal: ModalStructure,
        consist: Consist,
        stations: list[tuple[str, float]],
        sample_rate_hz: float,
        *,
        start_m: float,
        speed_mps: float,
        irregularity: TrackIrregularity | None,
        uniform: bool = False,
        dt_s: float = DEFAULT_DT_S,
        station_timeout_s: float = 0.5,
        output_every: int = 50,
        reorder_window_s: float = 0.1,
        recovery_hold_s: float = 2.0,
    ) -> None:
        if not stations:
            raise ValueError("the engine needs at least one ground-motion station")
        s = modal.structure
        window = round(reorder_window_s * sample_rate_hz)
        hold = round(recovery_hold_s * sample_rate_hz)
        self.stations = [
            _Station(StationInput(sid, sample_rate_hz, window, hold), ch) for sid, ch in stations
        ]
        chainages = np.array([ch for _, ch in stations])
        support_x = np.arange(s.n_supports) * s.span_length_m
        if uniform:
            station_of_support = np.zeros(s.n_supports, int)
        else:
            station_of_support = np.array(
                [int(np.argmin(np.abs(chainages - x))) for x in support_x]
            )
        self.ground = StreamingSupportMotion(
            s.n_supports, station_of_support, len(stations), sample_rate_hz
        )
        self.fs = sample_rate_hz
        self.substeps = round(1.0 / (dt_s * sample_rate_hz))
        if self.substeps < 1 or abs(self.substeps * dt_s * sample_rate_hz - 1) > 1e-9:
            raise ValueError(
                f"dt = {dt_s} s must divide the sample interval "
                f"{1 / sample_rate_hz} s into whole steps"
            )
        self.path = TrainPath(start_m, np.array([0.0]), np.array([speed_mps]))
        self.sim = Simulation(modal, consist, self.path, irregularity, None, dt_s)
        self.sim.ground = self.ground  # clocked by the samples from here on
        self.timeout = station_timeout_s
        self.output_every = output_every
        self.unknown_station_blocks = 0
        self.last_offer: Offer | None = None  # what became of the block offered last
        self.status = STATUS_OK
        self.detail = ""
        self._diverged = ""
        self.station_index = {sid: i for i, (sid, _) in enumerate(stations)}

    @property
    def model_time_s(self) -> float:
        return self.sim.t

    @property
    def dropped(self) -> int:
        """Blocks dropped: unknown station, duplicate or later than the reorder window."""
        return self.unknown_station_blocks + sum(st.input.late for st in self.stations)

    def add_block(
        self,
        station_id: str,
        first_sample_index: int,
        y: np.ndarray,
        z: np.ndarray,
        *,
        x: np.ndarray | None = None,
        sample_rate_hz: float | None = None,
        quality: int = QUALITY_OK,
        quality_detail: str = "",
        writer_seq: int | None = None,
        writer: str = "",
    ) -> bool:
        """Offer one block (lateral y, vertical z, m/s^2; the along-line x and the block's
        sample rate are checked when given). False if it was dropped (unknown station,
        malformed, duplicate or late); an invalid block is accepted as a gap of its length
        (the gap rule, see the module doc). ``last_offer`` says what became of it."""
        i = self.station_index.get(station_id)
        if i is None:
            self.unknown_station_blocks += 1
            self.last_offer = Offer(False, LATE, f"unknown station {station_id!r}: dropped", [])
            return False
        st = self.stations[i]
        offer = st.input.offer(
            first_sample_index,
            np.zeros_like(np.asarray(y, dtype=float)) if x is None else x,
            y,
            z,
            sample_rate_hz=sample_rate_hz,
            quality=quality,
            quality_detail=quality_detail,
            writer_seq=writer_seq,
            writer=writer,
            ahead_limit=ahead_limit([st.input for st in self.stations], i),
        )
        self.last_offer = offer
        self._release(i, offer.runs)
        return offer.accepted

    def end_station(self, station_id: str) -> None:
        """The station has sent its last block: release what waits in its reorder window."""
        i = self.station_index.get(station_id)
        if i is not None:
            self._release(i, self.stations[i].input.flush())

    def _release(self, i: int, runs) -> None:
        for run in runs:
            if run.gap:  # the gap rule: the support held at zero acceleration
                self.ground.push(i, run.first, np.zeros(run.n), np.zeros(run.n))
            else:
                self.ground.push(i, run.first, run.payload[:, 1], run.payload[:, 2])
            self.stations[i].stale = False

    def note_conflict(self, station_id: str, text: str) -> None:
        """A second writer for the station, found by the receiver (a tag that does not
        verify): not trusted for the recovery hold."""
        i = self.station_index.get(station_id)
        if i is not None:
            self.stations[i].input.note_conflict(text)

    def station_conflicts(self) -> list[str]:
        """The stations written by two writers within the recovery hold, and why."""
        return [
            f"{st.station_id}: {st.input.conflict}"
            for st in self.stations
            if st.input.in_conflict()
        ]

    def station_problems(self) -> list[str]:
        """Why each station is not (yet) trusted: stale, or a problem within the hold."""
        out = []
        for st in self.stations:
            if st.stale:
                out.append(f"{st.station_id} silent > {self.timeout:g} s")
            elif not st.input.trusted():
                out.append(f"{st.station_id}: {st.input.problem}")
        return out

    def set_train_speed(self, model_time_s: float, speed_mps: float) -> None:
        """The train's speed from ``model_time_s`` on (applied when the model gets there)."""
        self.path.set_speed_at(max(model_time_s, self.sim.t), max(speed_mps, 0.0))

    def data_horizon_s(self) -> float:
        """Newest model time that every live station covers (s)."""
        live = [st for st in self.stations if not st.stale]
        if not live:
            self._update_status()
            return self.sim.t
        newest = max(st.next_index for st in self.stations)
        for st in live:  # a station far behind the others is silent: mark it, go on without
            if (newest - st.next_index) / self.fs > self.timeout:
                st.stale = True
        live = [st for st in self.stations if not st.stale]
        self._update_status()
        return (min(st.next_index for st in live) - 1) / self.fs

    def fail(self, reason: str) -> None:
        """Stop the engine as failed (status DIVERGED with ``reason``): no further steps."""
        self._diverged = reason
        self._update_status()

    def _update_status(self) -> None:
        if self._diverged:
            self.status, self.detail = STATUS_DIVERGED, self._diverged
            return
        problems = self.station_problems()
        self.status = STATUS_DEGRADED if problems else STATUS_OK
        self.detail = "; ".join(problems)

    def advance(self) -> list[StepOutput]:
        """Step up to the data horizon; returns every ``output_every``-th step's output."""
        if self.status == STATUS_DIVERGED:
            return []
        horizon_steps = round(self.data_horizon_s() * self.fs) * self.substeps
        out: list[StepOutput] = []
        try:
            out = self.sim.advance(horizon_steps - self.sim.steps, self.output_every)
        except DivergedError as exc:
            out = getattr(exc, "outputs", [])
            self._diverged = str(exc)
            self._update_status()
        self.ground.discard_before(self.sim.t)
        return out


def load_kernels(
    modal: ModalStructure,
    consist: Consist,
    stations: list[tuple[str, float]],
    sample_rate_hz: float,
    **engine_args,
) -> None:
    """Load every compiled kernel a stream's first steps use (compile them, on an empty
    numba cache: ~10 s) on a scratch engine with the ground at rest for 0.3 s. The simulator
    node does this before it subscribes, so that the stream does not begin before the model
    can keep up with it."""
    engine = StreamingEngine(modal, consist, stations, sample_rate_hz, **engine_args)
    rest = np.zeros(round(0.3 * sample_rate_hz))
    for sid, _ in stations:
        engine.add_block(sid, 0, rest, rest)
        engine.end_station(sid)
    engine.advance()
