"""The ground motion as the safety node keeps it: per station the samples received (bounded),
whether it has subsided (for releasing a latched STOP), and the support accelerations of a
look-ahead window, continued beyond the newest sample by a forecast.

Blocks are taken as the simulator takes them (one
:class:`~tstbi_ros.groundmotion.station_input.StationInput` per station: checked, put in
order, trusted after a hold); samples that are missing or invalid are kept as NaN, so they never
read as quiet ground - a station with NaN in the quiet window has not subsided - and a
station is "not trusted" until it has delivered valid samples for ``recovery_hold_s``. The
look-ahead reads NaN as zero acceleration (the model's gap rule). The forecast:

- wave passage known (the scenario's stations share one motion arriving with known delays):
  a station's future is the motion already recorded at a station the waves reach earlier,
  shifted by the difference of the delays (early warning from stations up the line);
  before the streams' origin the waves had reached no station: quiet, not forecast;
- beyond that, persistence: the last window of the motion recorded for the station (its own,
  or the early station's newest) repeats; while a P-wave prediction stands (``floor_mps2``:
  its bound at the bridge) the repeated window is scaled up so that its lateral peak reaches
  the bound (its vertical to at most ``vertical_ratio`` of it), never down: the recorded
  motion's shape at the predicted amplitude. The recorded part is never raised."""

from __future__ import annotations

import bisect
import math

import numpy as np

from tstbi_ros.groundmotion.record import QUALITY_OK
from tstbi_ros.groundmotion.station_input import LATE, Offer, StationInput, ahead_limit


class StationRecords:
    def __init__(
        self,
        stations: list[tuple[str, float]],
        sample_rate_hz: float,
        keep_s: float = 120.0,
        wave_delays_s: tuple[float, ...] | None = None,
        reorder_window_s: float = 0.1,
        recovery_hold_s: float = 2.0,
    ) -> None:
        if wave_delays_s is not None and len(wave_delays_s) != len(stations):
            raise ValueError(f"{len(wave_delays_s)} wave delays for {len(stations)} stations")
        self.delays = None if wave_delays_s is None else np.asarray(wave_delays_s, float)
        self.ids = [sid for sid, _ in stations]
        self.chainages = np.array([ch for _, ch in stations], dtype=float)
        self.fs = sample_rate_hz
        self.keep = int(keep_s * sample_rate_hz)
        self._index = {sid: i for i, sid in enumerate(self.ids)}
        self._base = [0] * len(stations)  # sample index of the first sample kept
        self._xyz: list[list[np.ndarray]] = [[] for _ in stations]
        window = round(reorder_window_s * sample_rate_hz)
        hold = round(recovery_hold_s * sample_rate_hz)
        self._inputs = [StationInput(sid, sample_rate_hz, window, hold) for sid in self.ids]
        self._peak_h = [0.0] * len(stations)  # largest horizontal |a| so far, per station
        # per station and kept block (as _xyz): its end (sample index, exclusive) and the
        # running peak of |a_y| through it; the running peak of the blocks let go
        self._lat_end: list[list[int]] = [[] for _ in stations]
        self._lat_cum: list[list[float]] = [[] for _ in stations]
        self._lat_gone = [0.0] * len(stations)
        self._joined: list[np.ndarray | None] = [None] * len(stations)  # samples(i), cached
        self._nearest_cache: dict[bytes, list[tuple[int, int]]] = {}

    @property
    def _next(self) -> list[int]:
        return [q.next_index for q in self._inputs]

    def add(
        self,
        station_id: str,
        first_index: int,
        x,
        y,
        z,
        *,
        sample_rate_hz: float | None = None,
        quality: int = QUALITY_OK,
        quality_detail: str = "",
        writer_seq: int | None = None,
        writer: str = "",
    ) -> Offer:
        """Offer one block; what became of it (not accepted when the station is unknown, the
        block malformed, a duplicate or late, a jump far ahead of the other stations, or in
        conflict with another writer's; an invalid block is accepted as a gap)."""
        i = self._index.get(station_id)
        if i is None:
            return Offer(False, LATE, f"unknown station {station_id!r}: dropped", [])
        offer = self._inputs[i].offer(
            first_index,
            x,
            y,
            z,
            sample_rate_hz=sample_rate_hz,
            quality=quality,
            quality_detail=quality_detail,
            writer_seq=writer_seq,
            writer=writer,
            ahead_limit=ahead_limit(self._inputs, i),
        )
        self._keep(i, offer.runs)
        return offer

    def end_station(self, station_id: str) -> None:
        """The station has sent its last block: release what waits in its reorder window."""
        i = self._index.get(station_id)
        if i is not None:
            self._keep(i, self._inputs[i].flush())

    def _keep(self, i: int, runs) -> None:
        for run in runs:  # missing or invalid samples are kept as NaN: never read as quiet
            self._append(i, run.first, np.full((run.n, 3), np.nan) if run.gap else run.payload)

    def problems(self, max_lag_s: float = math.inf) -> dict[str, str]:
        """Stations whose newest data are not (yet) trusted, with the reason: an invalid,
        malformed or missing block within the last ``recovery_hold_s`` of its samples, or
        samples behind the most advanced station's by more than ``max_lag_s`` (on the
        sample clock: whatever arrives, a station that delivers nothing usable is late)."""
        out = {
            q.station_id: q.problem
            for q in self._inputs
            if not q.trusted() and not q.in_conflict()
        }
        newest = max(q.next_index for q in self._inputs)
        for q in self._inputs:
            lag = (newest - q.next_index) / self.fs
            if lag > max_lag_s and q.station_id not in out:
                out[q.station_id] = f"its samples lag the other stations' by {lag:.2f} s"
        return out

    def note_conflict(self, station_id: str, text: str) -> None:
        """A second writer for ``station_id`` found by the receiver (a tag that does not
        verify): not trusted for the recovery hold."""
        i = self._index.get(station_id)
        if i is not None:
            self._inputs[i].note_conflict(text)

    def conflicts(self) -> dict[str, str]:
        """Stations written by two writers within the recovery hold, with the latest
        conflict (not trusted; :meth:`problems` leaves them to this)."""
        return {q.station_id: q.conflict for q in self._inputs if q.in_conflict()}

    def _append(self, i: int, first_index: int, block: np.ndarray) -> None:
        self._joined[i] = None
        if not self._xyz[i]:
            self._base[i] = first_index
        self._xyz[i].append(block)
        h = np.hypot(block[:, 0], block[:, 1])
        if np.isfinite(h).any():
            self._peak_h[i] = max(self._peak_h[i], float(np.nanmax(h)))
        lateral = np.abs(block[:, 1])
        block_peak = float(np.nanmax(lateral)) if np.isfinite(lateral).any() else 0.0
        cum = self._lat_cum[i]
        cum.append(max(cum[-1] if cum else self._lat_gone[i], block_peak))
        self._lat_end[i].append(first_index + block.shape[0])
        kept = self._inputs[i].next_index - self._base[i]
        while kept - self._xyz[i][0].shape[0] >= self.keep:
            kept -= self._xyz[i][0].shape[0]
            self._base[i] += self._xyz[i].pop(0).shape[0]
            self._lat_gone[i] = cum.pop(0)
            self._lat_end[i].pop(0)

    def peak_horizontal_mps2(self) -> float:
        """The largest horizontal acceleration (vector sum of x and y) any station has
        recorded so far (missing samples do not count)."""
        return max(self._peak_h, default=0.0)

    def peak_lateral_until_mps2(self, t_s: float) -> float:
        """The largest lateral (cross-line, y) acceleration any station has recorded at
        record times up to ``t_s`` (the sample clock: samples received ahead of it do not
        count, so a replay reads the same whenever they arrived; missing samples do not
        count): the PGA of the papers and of the instant table."""
        n = math.floor(t_s * self.fs + 1e-9) + 1  # samples 0 .. n - 1
        peak = 0.0
        for i in range(len(self.ids)):
            ends, cum = self._lat_end[i], self._lat_cum[i]
            j = bisect.bisect_right(ends, n) - 1  # the last block wholly before n
            peak = max(peak, cum[j] if j >= 0 else self._lat_gone[i])
            if j + 1 < len(ends):  # the block n falls in
                lateral = np.abs(self._xyz[i][j + 1][:, 1])
                part = lateral[: max(0, n - (ends[j + 1] - lateral.size))]
                if np.isfinite(part).any():
                    peak = max(peak, float(np.nanmax(part)))
        return peak

    def samples(self, i: int) -> np.ndarray:
        """Station ``i``'s kept samples (x, y, z), from sample index ``_base[i]`` on."""
        joined = self._joined[i]
        if joined is None:
            joined = np.concatenate(self._xyz[i]) if self._xyz[i] else np.zeros((0, 3))
            self._joined[i] = joined
        return joined

    def span(self, i: int, k0: int, k1: int) -> np.ndarray:
        """(k1 - k0, 3) station ``i``'s samples ``k0 .. k1 - 1`` (x, y, z); NaN where not
        kept or not received (yet)."""
        out = np.full((max(0, k1 - k0), 3), np.nan)
        lo, hi = max(k0, self._base[i]), min(k1, self._next[i])
        if hi <= lo or not self._xyz[i]:
            return out
        ends = self._lat_end[i]
        j = bisect.bisect_right(ends, lo)  # the block sample lo falls in
        while j < len(ends) and ends[j] - self._xyz[i][j].shape[0] < hi:
            block = self._xyz[i][j]
            first = ends[j] - block.shape[0]
            a, b = max(lo, first), min(hi, ends[j])  # only the blocks it needs, not a join
            out[a - k0 : b - k0] = block[a - first : b - first]
            j += 1
        return out

    def nearest_stations(self, support_x_m: np.ndarray) -> tuple[int, ...]:
        """The stations nearest to any of the supports (indices)."""
        return tuple(i for i, _ in self._nearest(support_x_m))

    def _sample(self, i: int, k: int) -> np.ndarray | None:
        """Station ``i``'s sample ``k`` (x, y, z), None where not kept."""
        ends = self._lat_end[i]
        j = bisect.bisect_right(ends, k)
        if j >= len(ends):
            return None
        block = self._xyz[i][j]
        row = k - (ends[j] - block.shape[0])
        return block[row] if row >= 0 else None

    def drive_at(self, t_s: float, support_x_m: np.ndarray) -> float:
        """The ground's squared acceleration at the bridge at record time ``t_s``: lateral^2
        + vertical^2 at each support from its nearest station, averaged over the supports
        (what drives the reliability's forecast: :mod:`tstbi_ros.safety.growth`); missing
        samples count as zero (the model's gap rule)."""
        k = round(t_s * self.fs)
        total = 0.0
        for i, count in self._nearest(support_x_m):
            row = self._sample(i, k)
            if row is not None and math.isfinite(row[1]) and math.isfinite(row[2]):
                total += count * float(row[1] * row[1] + row[2] * row[2])
        return total / max(support_x_m.size, 1)

    def _nearest(self, support_x_m: np.ndarray) -> list[tuple[int, int]]:
        """(station, how many supports it is nearest to) for the supports (cached)."""
        key = np.asarray(support_x_m, dtype=float).tobytes()
        found = self._nearest_cache.get(key)
        if found is None:
            nearest = [int(np.argmin(np.abs(self.chainages - x))) for x in support_x_m]
            found = self._nearest_cache[key] = [
                (i, nearest.count(i)) for i in sorted(set(nearest))
            ]
        return found

    def drive_ahead(
        self, t_s: float, duration_s: float, support_x_m: np.ndarray, step_s: float
    ) -> tuple[np.ndarray | None, float]:
        """(the ground's squared acceleration at the bridge, as :meth:`drive_at`, averaged
        over steps of ``step_s`` from just after ``t_s`` over ``duration_s``; how far ahead of
        ``t_s`` the recorded motion reaches, s, at most ``duration_s``): the recorded samples
        only - the stations' own, or an earlier station's shifted by the wave passage - never
        the persistence forecast; None where they do not cover the duration."""
        k0 = round(t_s * self.fs) + 1
        n = max(1, math.ceil(duration_s * self.fs))
        idx = np.arange(k0, k0 + n)
        total = np.zeros(n)
        reach = math.inf
        for i, count in self._nearest(support_x_m):
            series = np.zeros((n, 2))
            known = (idx >= self._base[i]) & (idx < self._next[i])
            a = self.samples(i)
            series[known] = np.nan_to_num(a[idx[known] - self._base[i], 1:3], nan=0.0)
            recorded = (
                known | self._from_earlier_station(i, idx, series) | self._before_origin(i, idx)
            )
            reach = min(reach, (int(np.argmin(recorded)) if not recorded.all() else n) / self.fs)
            total += count * (series[:, 0] ** 2 + series[:, 1] ** 2)
        reach = reach if math.isfinite(reach) else 0.0
        if reach < duration_s - 1.0 / self.fs:
            return None, reach
        per = max(1, round(step_s * self.fs))
        m = math.ceil(n / per)
        padded = np.zeros(m * per)
        padded[:n] = total / max(support_x_m.size, 1)
        counts = np.minimum(per, n - per * np.arange(m))
        return padded.reshape(m, per).sum(axis=1) / counts, reach

    def newest_time_s(self) -> float:
        """Record time of the newest sample every station has delivered (NaN: none yet)."""
        if not all(self._xyz):
            return math.nan
        return (min(self._next) - 1) / self.fs

    def subsided(self, window_s: float, threshold_mps2: float) -> tuple[bool, str]:
        """True when every station's peak horizontal acceleration over the last
        ``window_s`` is below the threshold (and each has that much data)."""
        n = round(window_s * self.fs)
        for i, sid in enumerate(self.ids):
            a = self.samples(i)
            if a.shape[0] < n:
                return (
                    False,
                    f"{sid} has {a.shape[0] / self.fs:.1f} s of data, {window_s:g} s needed",
                )
            window = a[-n:, :2]
            if not np.isfinite(window).all():
                bad = int((~np.isfinite(window[:, 0])).sum())
                return False, (
                    f"{sid} has {bad} missing or invalid samples in the last {window_s:g} s: "
                    "the ground motion cannot be shown to have subsided"
                )
            peak = float(np.max(np.hypot(window[:, 0], window[:, 1])))
            if peak >= threshold_mps2:
                return False, (
                    f"{sid} peak {100 * peak:.1f} gal over the last {window_s:g} s "
                    f"(release below {100 * threshold_mps2:.1f} gal)"
                )
        return True, ""

    def support_accelerations(
        self,
        t0_s: float,
        t1_s: float,
        support_x_m: np.ndarray,
        forecast_window_s: float,
        floor_mps2: float = 0.0,
        vertical_ratio: float = 0.5,
    ) -> np.ndarray:
        """(n, 2 n_supports) lateral/vertical accelerations at the sample times of [t0, t1]
        for each support from its nearest station; before the first sample zero, beyond the
        newest the forecast (see the module docstring; ``floor_mps2`` the persistence
        forecast's least lateral peak, m/s^2)."""
        k0, k1 = math.floor(t0_s * self.fs), math.ceil(t1_s * self.fs)
        idx = np.arange(k0, k1 + 1)
        out = np.zeros((idx.size, 2 * support_x_m.size))
        w = max(1, round(forecast_window_s * self.fs))
        per_station: dict[int, np.ndarray] = {}
        for s, x in enumerate(support_x_m):
            i = int(np.argmin(np.abs(self.chainages - x)))
            if i not in per_station:
                per_station[i] = self._forecast(i, idx, w, floor_mps2, vertical_ratio)
            out[:, 2 * s : 2 * s + 2] = per_station[i]
        return out

    def _recorded_until(self, i: int) -> int:
        """The sample index (exclusive) up to which station ``i``'s motion is recorded: its
        own samples, and with wave passage known the early station's shifted by the
        difference of arrivals (before the streams' origin: known quiet)."""
        early = self._early_station(i)
        return (
            self._next[i] if early is None else max(self._next[i], self._next[early[0]] + early[1])
        )

    def _recorded(self, i: int, idx: np.ndarray) -> np.ndarray:
        """(n, 2) lateral/vertical of station ``i`` at sample indices ``idx`` that are
        recorded (:meth:`_recorded_until`); zero where nothing is kept (and NaN: the gap
        rule)."""
        series = np.zeros((idx.size, 2))
        if self._xyz[i]:
            base, nxt = self._base[i], self._next[i]
            known = (idx >= base) & (idx < nxt)
            a = self.samples(i)
            series[known] = np.nan_to_num(a[idx[known] - base, 1:3], nan=0.0)
        self._from_earlier_station(i, idx, series)
        return series

    def _forecast(
        self, i: int, idx: np.ndarray, w: int, floor_mps2: float, vertical_ratio: float
    ) -> np.ndarray:
        """Station ``i``'s lateral/vertical at ``idx``: the recorded motion, and beyond it
        the last ``w`` samples of it repeating (persistence of the motion the station is
        about to feel, which with wave passage known is the early station's newest),
        raised to ``floor_mps2`` (never the recorded part)."""
        end = self._recorded_until(i)
        series = self._recorded(i, idx)
        ahead = idx >= end
        if ahead.any():
            tail = self._recorded(i, np.arange(end - w, end))
            series[ahead] = tail[(idx[ahead] - end) % w]
            _raise_to(series, ahead, floor_mps2, vertical_ratio)
        return series

    def _early_station(self, i: int) -> tuple[int, int] | None:
        """(the station the waves reach first, how many samples later they reach ``i``) when
        wave passage is known, that station is another and has samples; else None."""
        if self.delays is None:
            return None
        j = int(np.argmin(self.delays))
        if j == i or not self._xyz[j]:
            return None
        return j, round((self.delays[i] - self.delays[j]) * self.fs)

    def _before_origin(self, i: int, idx: np.ndarray) -> np.ndarray:
        """The samples of station ``i`` whose motion the station the waves reach first
        recorded before the streams' origin (its sample 0, kept): the streams start together,
        so the waves had reached no station yet - no motion (wave passage known only)."""
        early = self._early_station(i)
        if early is None or self._base[early[0]] != 0:
            return np.zeros(idx.size, bool)
        return (idx >= self._next[i]) & (idx - early[1] < 0)

    def _from_earlier_station(self, i: int, idx: np.ndarray, series: np.ndarray) -> np.ndarray:
        """Overwrite the samples of station ``i`` beyond its newest with the motion recorded
        at the station the waves reach first, delayed by the difference of arrivals; returns
        the mask of the samples so written."""
        early = self._early_station(i)
        if early is None:
            return np.zeros(idx.size, bool)
        j, shift = early
        src = idx - shift
        use = (idx >= self._next[i]) & (src >= self._base[j]) & (src < self._next[j])
        if use.any():
            series[use] = np.nan_to_num(self.samples(j)[src[use] - self._base[j], 1:3], nan=0.0)
        return use


def _raise_to(series: np.ndarray, where: np.ndarray, floor_mps2: float, ratio: float) -> None:
    """Scale ``series[where]`` (columns lateral, vertical) up so that its lateral peak is at
    least ``floor_mps2``, the vertical by the same factor but to at most ``ratio`` x the floor;
    never down, and nothing where the window is all zero (no shape to scale)."""
    if floor_mps2 <= 0.0 or not where.any():
        return
    part = series[where]
    peak = float(np.max(np.abs(part[:, 0])))
    if peak <= 0.0 or peak >= floor_mps2:
        return
    gain = floor_mps2 / peak
    vert = float(np.max(np.abs(part[:, 1])))
    gain_v = gain if vert <= 0.0 else min(gain, max(1.0, ratio * floor_mps2 / vert))
    part[:, 0] *= gain
    part[:, 1] *= gain_v
    series[where] = part
