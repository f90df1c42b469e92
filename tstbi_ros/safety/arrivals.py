"""What the records held by the safety node say of the waves of an alert whose P-wave
prediction stands, on the sample clock (each read up to the model time only):

- **the S wave at the alerting station**: the first window of ``s_window_s`` after the P
  window whose peak horizontal acceleration is at least ``s_hv_min`` x its peak vertical (the
  S wave is mostly horizontal, the P wave mostly vertical: the polarization that S pickers read,
  e.g. Cichowicz 1993); from then on the S wave reaches a site ``offset`` along the line within
  ``offset / vs`` (:func:`~tstbi_ros.groundmotion.pwave.s_wave_at_site_s`);
- **the P wave not yet at the bridge**: how long after the station's onset every station at the
  bridge has stayed quiet (no component ``onset_mps2`` from its level before the onset, the P
  window's onset rule; a sample missing ends the quiet), which makes the bridge at least
  ``vp`` x that farther from the source than the station
  (:func:`~tstbi_ros.groundmotion.pwave.farther_bound_m`).

Both only ever make a standing prediction give way sooner or read lower where the record
proves it; a record that cannot say (missing samples, no station at the bridge) leaves the
prediction as it was.
"""

from __future__ import annotations

import math

import numpy as np

from tstbi_ros.groundmotion.pwave import PWaveConfig
from tstbi_ros.safety.ground import StationRecords

REFERENCE_S = 2.0  # the level before the onset: the mean of this long a stretch


class ArrivalWatch:
    """The S-wave pick per (station, P onset) and the bridge's quiet per P onset, each scanned
    once as samples come (``site_stations``: the record indices of the stations at the
    bridge)."""

    def __init__(
        self, records: StationRecords, cfg: PWaveConfig, site_stations: tuple[int, ...]
    ) -> None:
        self.records, self.cfg, self.sites = records, cfg, site_stations
        self._picks: dict[tuple[str, float], tuple[int, float]] = {}  # -> (scanned to, pick)
        self._quiet: dict[float, tuple[int, bool, np.ndarray | None]] = {}

    def s_picked_s(self, station_id: str, p_onset_s: float, until_s: float) -> float:
        """Model time the S wave was picked at ``station_id`` (the end of the first window
        that reads it) up to ``until_s``; NaN: not (yet)."""
        rec, cfg = self.records, self.cfg
        if station_id not in rec.ids or not math.isfinite(p_onset_s):
            return math.nan
        key = (station_id, p_onset_s)
        fs = rec.fs
        w = max(1, round(cfg.s_window_s * fs))
        first_end = round(p_onset_s * fs) + round(cfg.window_s * fs) + w  # window ends (excl.)
        done, pick = self._picks.get(key, (first_end - 1, math.nan))
        until = math.floor(until_s * fs + 1e-9) + 1  # samples 0 .. until - 1
        if math.isfinite(pick) or until <= done:
            return pick
        i = rec.ids.index(station_id)
        a = rec.span(i, done + 1 - w, until)  # windows ending at done + 1 .. until
        h = np.lib.stride_tricks.sliding_window_view(np.hypot(a[:, 0], a[:, 1]), w).max(axis=1)
        v = np.lib.stride_tricks.sliding_window_view(np.abs(a[:, 2]), w).max(axis=1)
        with np.errstate(invalid="ignore"):
            hit = np.nonzero((v > 0.0) & (h >= cfg.s_hv_min * v))[0]  # NaN: never a hit
        if hit.size:
            pick = (done + 1 + int(hit[0])) / fs
        self._picks[key] = (until, pick)
        return pick

    def quiet_s(self, p_onset_s: float, until_s: float) -> float:
        """Seconds after ``p_onset_s`` that every station at the bridge stayed quiet, read up
        to ``until_s``; 0 when it cannot say (no station there, no level before the onset)."""
        rec, fs = self.records, self.records.fs
        if not self.sites or not math.isfinite(p_onset_s):
            return 0.0
        onset = round(p_onset_s * fs)
        until = math.floor(until_s * fs + 1e-9) + 1
        done, ended, level = self._quiet.get(p_onset_s, (onset, False, None))
        if level is None:
            lo = max(0, onset - round(REFERENCE_S * fs))  # the streams' origin: sample 0
            before = [rec.span(i, lo, max(onset, lo + 1)) for i in self.sites]
            if any(not np.isfinite(b).all() for b in before):
                return 0.0  # the level before the onset is not all there (yet)
            level = np.array([b.mean(axis=0) for b in before])
        if not ended and until > done:
            felt = until
            for s, i in enumerate(self.sites):
                a = rec.span(i, done, until)
                with np.errstate(invalid="ignore"):
                    off = ~(np.abs(a - level[s]) < self.cfg.onset_mps2).all(axis=1)  # NaN: felt
                if off.any():
                    felt = min(felt, done + int(np.argmax(off)))
            ended = felt < until
            done = felt
        self._quiet[p_onset_s] = (done, ended, level)
        return (done - onset) / fs
