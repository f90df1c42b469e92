"""The evaluated wheel-force channels, computed at every model step as a measuring wheelset's
processing computes them from its dense signal, before the responses are sampled.

The assessment quantities of UIC 518 / EN 14363:2016 (its table of assessment quantities and
their processing): the wheel forces Y (here Q, lateral) and Q (here P, vertical) low-passed
at 20 Hz; the derailment quotient (Y/Q)_2m and the track-shifting force (sum Y)_2m as 2 m
sliding means over the distance travelled. Evaluated here, per step (dt 1 ms, 8.3 cm of
track at 300 km/h), so that a published response's values do not depend on when it is
sampled:

- forces: Butterworth low-pass of ``order`` at ``lowpass_hz`` on P and Q of every wheel
  (second-order sections at the step rate; starting at rest on the first forces);
- derailment factor Q_lp / max(P_lp, floor P_st) per wheel, floor 5 % of the static load:
  a wheel that has lost its load while the flange pushes keeps a large Q/P instead of none
  (Nadal's limit (tan d - mu) / (1 + mu tan d) bounds Q/P for flange climbing; an unloaded wheel
  under flange force is beyond any such bound), then its 2 m mean;
- wheelset lateral force H = Q_lp,left + Q_lp,right, its 2 m mean;
- wheel unloading (P_st - P_lp) / P_st per wheel, low-passed, no mean (the vertical force is
  assessed low-passed without a sliding mean in the same table);
- climbing: a wheel whose low-passed load P_lp is under the floor while its flange is in
  contact (contact state FLANGE or LOST_FLANGE) at any step. A flange climbs the rail only if
  the lateral force acts on the unloaded wheel for long enough: a derailment quotient over its
  limit is judged with its duration or its time-window mean (Ishida and Matsuo, "Safety
  criteria for evaluation of railway vehicle derailment", 1999; the AAR's wheel-climb duration
  of 50 ms). The 20 Hz low-pass takes 33 ms to fall to the floor on a lost load, so a wheel
  bouncing off the tread for a millisecond at the P2 resonance and landing again does not
  climb, and the flag depends neither on the step resolving such dips nor on when responses
  are sampled.
Each response carries every channel's value at its time and its extreme (largest |value|, or
largest value for the one-sided unloading) since the previous response; the 2 m windows hold at
most ``max_window_s`` of steps (a crawling or standing train: a time mean).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from tstbi_ros.criteria.filters import sos_step
from tstbi_ros.datafiles import DataFileError, load_packaged, reject_unknown, require


@dataclass(frozen=True)
class MeasurementConfig:
    """How the evaluated channels are processed (``data/model/measurement.toml``)."""

    lowpass_hz: float = 20.0
    order: int = 4
    window_m: float = 2.0
    wheel_load_floor: float = 0.05  # fraction of the static wheel load
    max_window_s: float = 1.0


def load_measurement(
    doc: dict | None = None, source: str = "model/measurement.toml"
) -> MeasurementConfig:
    """The processing of the evaluated channels, validated."""
    doc = load_packaged("model/measurement.toml") if doc is None else doc
    keys = {"lowpass_hz", "order", "window_m", "wheel_load_floor", "max_window_s"}
    reject_unknown(doc, keys, source)
    cfg = MeasurementConfig(
        lowpass_hz=float(require(doc, "lowpass_hz", source, positive=True)),
        order=int(require(doc, "order", source, int, positive=True)),
        window_m=float(require(doc, "window_m", source, positive=True)),
        wheel_load_floor=float(require(doc, "wheel_load_floor", source, positive=True)),
        max_window_s=float(require(doc, "max_window_s", source, positive=True)),
    )
    if cfg.order % 2 or cfg.order > 8:
        raise DataFileError(f"{source}: order = {cfg.order} must be even and at most 8")
    if cfg.wheel_load_floor >= 1:
        raise DataFileError(
            f"{source}: wheel_load_floor = {cfg.wheel_load_floor} (fraction of the static "
            "load) must be < 1"
        )
    return cfg


class MeasurementState(NamedTuple):
    """Filter and window state of the evaluated channels, updated in place.

    sos (sections, 6); zi (sections, 2, 2 n_w): P then Q of every wheel; ring (R, C) of the
    windowed values (C = n_w Q/P then n_ws H) and ring_dx (R,) their distance weights, head,
    count and steps done in ``ring_pos`` (3,), running sums ``sums`` (C + 1,) (the last: the
    weights);
    outputs: lp (2 n_w) P_lp then Q_lp, value (C + n_w) Q/P_2m, H_2m, unloading at the last step,
    peak (C + n_w) extremes since the last reset, climbing (n_w); p_static (n_w); the window
    (m), the wheel-load floor (fraction of the static load) and the low-pass cut-off (Hz)."""

    sos: np.ndarray
    zi: np.ndarray
    ring: np.ndarray
    ring_dx: np.ndarray
    ring_pos: np.ndarray
    sums: np.ndarray
    lp: np.ndarray
    value: np.ndarray
    peak: np.ndarray
    climbing: np.ndarray
    p_static: np.ndarray
    window_m: float
    floor: float
    lowpass_hz: float


def new_state(
    cfg: MeasurementConfig, dt_s: float, p_static_n: np.ndarray, p_n: np.ndarray, q_n: np.ndarray
) -> MeasurementState:
    """A state at rest on the forces ``p_n``, ``q_n`` (the run's first)."""
    from scipy import signal  # here: the nodes that only read Evaluated start ~1 s sooner

    fs = 1.0 / dt_s
    if not cfg.lowpass_hz < 0.45 * fs:
        raise ValueError(
            f"low-pass {cfg.lowpass_hz} Hz is not below 0.45 x the step rate {fs:g} Hz"
        )
    sos = signal.butter(cfg.order, cfg.lowpass_hz, "lowpass", fs=fs, output="sos")
    n_w = p_static_n.size
    x0 = np.concatenate([p_n, q_n]).astype(float)
    zi = np.ascontiguousarray(signal.sosfilt_zi(sos)[:, :, None] * x0[None, None, :])
    n_ch = n_w + n_w // 2
    r = max(2, int(np.ceil(cfg.max_window_s / dt_s)) + 1)
    state = MeasurementState(
        np.ascontiguousarray(sos),
        zi,
        np.zeros((r, n_ch)),
        np.zeros(r),
        np.zeros(3, np.int64),
        np.zeros(n_ch + 1),
        x0.copy(),
        np.zeros(n_ch + n_w),
        np.full(n_ch + n_w, -np.inf),
        np.zeros(n_w, np.uint8),
        np.array(p_static_n, dtype=float),  # a copy: the caller's loads change
        float(cfg.window_m),
        float(cfg.wheel_load_floor),
        float(cfg.lowpass_hz),
    )
    reset_peaks(state)
    return state


def reset_peaks(state: MeasurementState) -> None:
    """Start a new interval: the extremes and the climbing flags from the next step."""
    state.peak[:] = -np.inf
    state.climbing[:] = 0


@nb.njit(cache=True, nogil=True)
def measure_step(p, q, flags, dx, state) -> None:
    """One model step of the evaluated channels (see the module docstring): p, q (n_w) raw
    wheel forces, flags (n_w) contact states, dx the distance travelled in the step (m)."""
    sos, zi, ring, ring_dx, ring_pos, sums, lp, value, peak, climbing, p_st, window, floor, _ = (
        state
    )
    n_w = p.size
    n_ws = n_w // 2
    n_ch = n_w + n_ws
    sos_step(sos, zi[:, :, :n_w], p, lp[:n_w])  # P, then Q, of every wheel
    sos_step(sos, zi[:, :, n_w:], q, lp[n_w:])
    r = ring_dx.size
    head, count, steps = ring_pos[0], ring_pos[1], ring_pos[2] + 1
    if count == r:  # the window is at its longest in time: the oldest step leaves
        old = (head - count) % r
        for c in range(n_ch):
            sums[c] -= ring[old, c] * ring_dx[old]
        sums[n_ch] -= ring_dx[old]
        count -= 1
    w = max(dx, 1e-9)  # a standing train: equal weights, a time mean
    for i in range(n_w):
        ring[head, i] = lp[n_w + i] / max(lp[i], floor * p_st[i])
        if (flags[i] == 3 or flags[i] == 1) and lp[i] < floor * p_st[i]:
            climbing[i] = 1
    for j in range(n_ws):
        ring[head, n_w + j] = lp[n_w + 2 * j] + lp[n_w + 2 * j + 1]
    ring_dx[head] = w
    for c in range(n_ch):
        sums[c] += ring[head, c] * w
    sums[n_ch] += w
    head = (head + 1) % r
    count += 1
    # drop whole steps beyond the window, then weigh the oldest by its part inside it
    while count > 1:
        old = (head - count) % r
        if sums[n_ch] - ring_dx[old] < window:
            break
        for c in range(n_ch):
            sums[c] -= ring[old, c] * ring_dx[old]
        sums[n_ch] -= ring_dx[old]
        count -= 1
    old = (head - count) % r
    total = sums[n_ch]
    excess = max(total - window, 0.0) if count > 1 else 0.0
    span = total - excess
    for c in range(n_ch):
        m = (sums[c] - excess * ring[old, c]) / span
        value[c] = m
        peak[c] = max(peak[c], abs(m))
    for i in range(n_w):
        u = (p_st[i] - lp[i]) / p_st[i]
        value[n_ch + i] = u
        peak[n_ch + i] = max(peak[n_ch + i], u)
    ring_pos[0], ring_pos[1], ring_pos[2] = head, count, steps
    if steps % 8192 == 0:  # bound the running sums' rounding: recompute them now and then
        for c in range(n_ch + 1):
            sums[c] = 0.0
        for k in range(count):
            idx = (head - 1 - k) % r
            for c in range(n_ch):
                sums[c] += ring[idx, c] * ring_dx[idx]
            sums[n_ch] += ring_dx[idx]


@dataclass(frozen=True)
class Evaluated:
    """The evaluated channels of one response: values at its time and extremes since the
    previous response (n_w per-wheel, n_ws per-wheelset arrays), and how they were processed
    (low-pass cut-off Hz, sliding window m, wheel-load floor)."""

    derailment_factor: np.ndarray
    derailment_factor_peak: np.ndarray
    wheel_unloading: np.ndarray
    wheel_unloading_peak: np.ndarray
    wheelset_lateral_force_n: np.ndarray
    wheelset_lateral_force_peak_n: np.ndarray
    climbing: np.ndarray
    lowpass_hz: float
    window_m: float
    wheel_load_floor: float

    @classmethod
    def from_arrays(
        cls, state: MeasurementState, value: np.ndarray, peak: np.ndarray, climbing: np.ndarray
    ) -> Evaluated:
        """The channels of one output, from rows laid out as ``state.value`` / ``state.peak``
        (Q/P per wheel, H per wheelset, unloading per wheel) and the processing of ``state``."""
        n_w = state.p_static.size
        n_ch = n_w + n_w // 2
        return cls(
            value[:n_w],
            peak[:n_w],
            value[n_ch:],
            peak[n_ch:],
            value[n_w:n_ch],
            peak[n_w:n_ch],
            climbing,
            state.lowpass_hz,
            state.window_m,
            state.floor,
        )

    @classmethod
    def from_state(cls, state: MeasurementState) -> Evaluated:
        """A copy of the channels as they stand in ``state``."""
        return cls.from_arrays(state, state.value.copy(), state.peak.copy(), state.climbing.copy())


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`measure_step` now."""
    st = new_state(MeasurementConfig(), 2e-4, np.ones(2), np.ones(2), np.zeros(2))
    measure_step(np.ones(2), np.zeros(2), np.zeros(2, np.uint8), 0.01, st)
