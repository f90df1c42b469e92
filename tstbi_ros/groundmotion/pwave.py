"""On-site magnitude and shaking from the first seconds of the P wave (the tau_c - P_d method).

From the vertical acceleration, recursively integrated to velocity and displacement, each
high-passed by a causal two-pole Butterworth filter at 0.075 Hz (Wu et al. 2007):

- the predominant period over the first ``window_s`` (3 s) of the P wave (Kanamori 2005),
  ``tau_c = 2 pi / sqrt(r)``, ``r = int v^2 dt / int u^2 dt``;
- the peak displacement ``P_d = max |u|`` over the same window (Wu and Kanamori 2005).

They give a magnitude, ``M = a log10(tau_c) + b`` (Wu and Kanamori 2005), a hypocentral
distance from ``log10 P_d = c0 + c1 M - c2 log10 R`` (Wu and Zhao 2006), and with the ground-
motion model of Si and Midorikawa (1999) a predicted peak horizontal acceleration at the
station or at a site ``offset_m`` along the line from it (the source's direction being
unknown on site, the near bound ``|R - offset|`` of the triangle inequality), standing until
the S wave has reached the site wherever the source lies (the far bound). The prediction
is lognormal: its log10 mean and standard deviation integrate the magnitude's scatter, the
P_d relation's and the ground-motion model's (Gauss-Hermite quadrature over the first two,
with R re-inferred for every magnitude; the model's in quadrature).

On-site limits, said where a prediction is shown: within ~25 km of the source the S wave
arrives inside the 3 s window (the estimate then sees it too); tau_c saturates above about
M 7 in a 3 s window; the point-source distance stands for the model's fault distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

from tstbi_ros.datafiles import from_table, load_packaged

GAL = 0.01  # m/s^2 per gal (cm/s^2)
_QUADRATURE_POINTS = 7


@dataclass(frozen=True)
class PWaveConfig:
    """The estimator's parameters (``data/groundmotion/pwave.toml``, whose comments give each
    relation and its source)."""

    enabled: bool
    window_s: float
    highpass_hz: float
    onset_mps2: float
    tauc_slope: float
    tauc_intercept: float
    magnitude_sigma: float
    magnitude_min: float
    magnitude_max: float
    pd_intercept: float
    pd_magnitude: float
    pd_distance: float
    pd_sigma_log10: float
    distance_min_km: float
    distance_max_km: float
    gm_a: float
    gm_h: float
    gm_d: float
    gm_e: float
    gm_c1: float
    gm_c2: float
    gm_k: float
    gm_sigma_log10: float
    depth_km: float
    site_factor: float
    vp_kmps: float
    vs_kmps: float
    p_window_hv_max: float
    s_window_s: float
    s_hv_min: float
    forecast_vertical_ratio: float
    upper_z: float
    alert_upper_pga_mps2: float

    @staticmethod
    def from_table(table: dict, where: str) -> PWaveConfig:
        cfg = from_table(
            PWaveConfig,
            table,
            where,
            ranges={
                "pd_intercept": (-20.0, 20.0),
                "gm_d": (-5.0, 5.0),
                "gm_h": (-1.0, 1.0),
                "gm_k": (-1.0, 1.0),
                "upper_z": (-1.0, 6.0),
            },
        )
        if cfg.magnitude_min >= cfg.magnitude_max:
            raise ValueError(
                f"{where}: magnitude_min {cfg.magnitude_min} must be < magnitude_max "
                f"{cfg.magnitude_max}"
            )
        if cfg.vs_kmps >= cfg.vp_kmps:
            raise ValueError(
                f"{where}: vs_kmps {cfg.vs_kmps} km/s must be < vp_kmps {cfg.vp_kmps} km/s"
            )
        if cfg.distance_min_km >= cfg.distance_max_km:
            raise ValueError(
                f"{where}: distance_min_km {cfg.distance_min_km} km must be < distance_max_km "
                f"{cfg.distance_max_km} km"
            )
        return cfg


@cache
def default_pwave_config() -> PWaveConfig:
    return PWaveConfig.from_table(
        load_packaged("groundmotion/pwave.toml").get("pwave", {}),
        "tstbi_ros/data/groundmotion/pwave.toml [pwave]",
    )


@dataclass(frozen=True)
class PWaveEstimate:
    """What the first ``window_s`` of a station's P wave say: ``tau_c_s`` (s), ``p_d_m``
    (peak high-passed vertical displacement, m), ``magnitude`` and its standard deviation,
    ``distance_km`` (hypocentral, inferred), ``pga_mps2`` (the predicted peak horizontal
    acceleration at the station, the lognormal median), ``sigma_log10`` (its log10
    standard deviation) and ``hv_ratio``, the window's peak horizontal over its peak vertical
    acceleration: over ``p_window_hv_max`` the S wave (or the strong motion) is in the window,
    the recording already says more than the prediction, and it does not stand."""

    tau_c_s: float
    p_d_m: float
    magnitude: float
    magnitude_sigma: float
    distance_km: float
    pga_mps2: float
    sigma_log10: float
    hv_ratio: float

    def upper_mps2(self, z: float) -> float:
        """The median times ``10^(z sigma)`` (z = 1: the 84th percentile)."""
        return self.pga_mps2 * 10.0 ** (z * self.sigma_log10)


def ground_motion_log10(cfg: PWaveConfig, magnitude, distance_km):
    """log10 of the peak horizontal acceleration (m/s^2) by Si and Midorikawa (1999) with the
    configured site factor; numpy broadcasting over ``magnitude`` and ``distance_km``."""
    m = np.asarray(magnitude, float)
    x = np.asarray(distance_km, float)
    log_gal = (
        cfg.gm_a * m
        + cfg.gm_h * cfg.depth_km
        + cfg.gm_d
        + cfg.gm_e
        - np.log10(x + cfg.gm_c1 * 10.0 ** (cfg.gm_c2 * m))
        - cfg.gm_k * x
    )
    return log_gal + math.log10(cfg.site_factor * GAL)


def distance_from_pd_km(cfg: PWaveConfig, magnitude, log10_pd_cm):
    """Hypocentral distance (km) from the P_d relation of Wu and Zhao (2006), clipped to the
    configured span."""
    log_r = (cfg.pd_intercept + cfg.pd_magnitude * np.asarray(magnitude) - log10_pd_cm) / (
        cfg.pd_distance
    )
    return np.clip(10.0**log_r, cfg.distance_min_km, cfg.distance_max_km)


def predict_log10(
    cfg: PWaveConfig,
    magnitude: float,
    p_d_m: float,
    offset_m: float = 0.0,
    farther_m: float = 0.0,
) -> tuple[float, float]:
    """(mean, standard deviation) of log10 PGA (m/s^2) at a site ``offset_m`` along the line
    from the station: the magnitude's and the P_d relation's scatter integrated by Gauss-
    Hermite quadrature (R re-inferred at every node), the ground-motion model's added in
    quadrature; the site's distance is the near bound ``max(|R - offset|, distance_min)``, or
    where the site is known to be at least ``farther_m`` farther from the source than the
    station (its P wave not yet arrived: :func:`farther_bound_m`) ``R + farther``."""
    nodes, weights = np.polynomial.hermite_e.hermegauss(_QUADRATURE_POINTS)
    weights = weights / weights.sum()
    m = np.clip(
        magnitude + cfg.magnitude_sigma * nodes[:, None], cfg.magnitude_min, cfg.magnitude_max
    )
    log_pd = math.log10(p_d_m * 100.0) + cfg.pd_sigma_log10 * nodes[None, :]
    r = distance_from_pd_km(cfg, m, log_pd)
    x = np.maximum(np.abs(r - abs(offset_m) / 1000.0), cfg.distance_min_km)
    if farther_m > 0.0:
        x = np.maximum(x, r + min(farther_m, abs(offset_m)) / 1000.0)
    log_a = ground_motion_log10(cfg, m, x)
    w = weights[:, None] * weights[None, :]
    mean = float(np.sum(w * log_a))
    var = float(np.sum(w * (log_a - mean) ** 2))
    return mean, math.sqrt(var + cfg.gm_sigma_log10**2)


def estimate(
    cfg: PWaveConfig, tau_c_s: float, p_d_m: float, hv_ratio: float = math.inf
) -> PWaveEstimate | None:
    """The prediction from a window's tau_c (s), P_d (m) and H/V ratio; None when they cannot
    say (not finite, not positive)."""
    if not (math.isfinite(tau_c_s) and math.isfinite(p_d_m) and tau_c_s > 0 and p_d_m > 0):
        return None
    m = cfg.tauc_slope * math.log10(tau_c_s) + cfg.tauc_intercept
    m = min(max(m, cfg.magnitude_min), cfg.magnitude_max)
    r = float(distance_from_pd_km(cfg, m, math.log10(p_d_m * 100.0)))
    mean, sigma = predict_log10(cfg, m, p_d_m)
    return PWaveEstimate(tau_c_s, p_d_m, m, cfg.magnitude_sigma, r, 10.0**mean, sigma, hv_ratio)


def stands(cfg: PWaveConfig, est: PWaveEstimate) -> bool:
    """Whether the window held the P wave alone (H/V at most ``p_window_hv_max``): only then
    does the prediction stand for the shaking to come."""
    return est.hv_ratio <= cfg.p_window_hv_max


def s_wave_delay_s(cfg: PWaveConfig, est: PWaveEstimate, offset_m: float = 0.0) -> float:
    """Seconds after the P onset at the station by which the S wave has reached a site
    ``offset_m`` along the line from it, wherever the source lies: its distance at most
    ``R + offset`` (the far bound; the amplitude takes the near one, so both are on the safe
    side), the origin ``R / vp`` before the onset."""
    far = est.distance_km + abs(offset_m) / 1000.0
    return max(0.0, far / cfg.vs_kmps - est.distance_km / cfg.vp_kmps)


def farther_bound_m(cfg: PWaveConfig, quiet_s: float, offset_m: float) -> float:
    """How much farther from the source (m) a site ``offset_m`` along the line from the
    station is at least, when it has felt no P wave ``quiet_s`` after the station's onset:
    ``vp quiet_s`` (the P wave travels at ``vp`` wherever the source lies: the "not yet
    arrived" constraint of network early warning, e.g. Satriano et al. 2008), at most
    ``|offset|`` (the triangle inequality's far bound)."""
    return min(max(0.0, quiet_s) * cfg.vp_kmps * 1000.0, abs(offset_m))


def s_wave_at_site_s(cfg: PWaveConfig, s_picked_s: float, offset_m: float) -> float:
    """Seconds after the S wave was picked at the station by which it has reached a site
    ``offset_m`` along the line, wherever the source lies (its distance grows by at most
    ``|offset|``)."""
    return s_picked_s + abs(offset_m) / 1000.0 / cfg.vs_kmps


@lru_cache(maxsize=256)  # the decider asks at every response while a prediction stands
def pga_at_mps2(
    cfg: PWaveConfig, est: PWaveEstimate, offset_m: float, z: float, farther_m: float = 0.0
) -> tuple[float, float, float]:
    """(median, log10 standard deviation, the bound at ``z`` standard deviations) of the peak
    horizontal acceleration (m/s^2) at a site ``offset_m`` along the line from the station
    (``farther_m``: see :func:`predict_log10`)."""
    mean, sigma = predict_log10(cfg, est.magnitude, est.p_d_m, offset_m, farther_m)
    return 10.0**mean, sigma, 10.0 ** (mean + z * sigma)


class PWaveWindow:
    """Streaming tau_c and P_d on one station's vertical channel (samples every ``dt_s``).

    The velocity and displacement are kept for every sample (trapezoidal integration, each
    high-passed by a causal second-order Butterworth section), so a window opened at an
    onset has the filters' state of the stream before it. A window opens at an STA/LTA onset
    (:meth:`open`) or at the first sample ``onset_mps2`` above the channel's running mean;
    after ``window_s`` it closes with (tau_c, P_d); :meth:`update` returns them then."""

    def __init__(self, dt_s: float, cfg: PWaveConfig, mean_s: float = 10.0) -> None:
        from scipy.signal import butter

        self.dt, self.cfg = dt_s, cfg
        self.sos = butter(2, cfg.highpass_hz, "highpass", fs=1.0 / dt_s, output="sos")
        self._zi_v = np.zeros((1, 2))
        self._zi_u = np.zeros((1, 2))
        self._last = np.zeros(3)  # previous acceleration, filtered velocity, raw velocity
        self._u_last = 0.0  # previous raw displacement
        self._mean = math.nan  # running mean of the vertical (the onset's reference)
        self._alpha = dt_s / mean_s
        self.n_window = max(2, round(cfg.window_s / dt_s))
        self.count = 0  # samples seen
        self.open_at = -1  # sample index the window opened at; -1: closed
        self._sv = self._su = self._pd = 0.0
        self._h = self._v = 0.0  # peak horizontal and vertical acceleration in the window
        self._taken = 0

    def open(self, sample_index: int) -> None:
        """Open a window at an onset another detector found (if none is open)."""
        if self.open_at < 0 and sample_index >= self.count - 1:
            self._start(sample_index)

    def _start(self, sample_index: int) -> None:
        self.open_at = sample_index
        self._sv = self._su = self._pd = 0.0
        self._h = self._v = 0.0
        self._taken = 0

    def update(
        self, z: np.ndarray, onset_at: int = -1, horizontal: np.ndarray | None = None
    ) -> tuple[float, float, float, int] | None:
        """Consume one block of vertical acceleration (m/s^2; non-finite samples count as 0)
        and, if given, its horizontal acceleration magnitude; ``onset_at``: a sample index of
        this block where an STA/LTA onset fired (-1 none). Returns (tau_c s, P_d m, the
        window's peak H/V, its first sample index) when a window closes in this block."""
        from scipy.signal import sosfilt

        a = np.where(np.isfinite(z), z, 0.0)
        n = a.size
        if n == 0:
            return None
        first = self.count
        if math.isnan(self._mean):
            self._mean = float(a[0])
            self._last[0] = a[0]
        prev_a = np.concatenate(([self._last[0]], a[:-1]))
        v_raw = self._last[2] + np.cumsum(0.5 * (prev_a + a) * self.dt)
        v, self._zi_v = sosfilt(self.sos, v_raw, zi=self._zi_v)
        prev_v = np.concatenate(([self._last[1]], v[:-1]))
        u_raw = self._u_last + np.cumsum(0.5 * (prev_v + v) * self.dt)
        u, self._zi_u = sosfilt(self.sos, u_raw, zi=self._zi_u)
        self._last[:] = (a[-1], v[-1], v_raw[-1])
        self._u_last = float(u_raw[-1])
        # running mean (exponential, the LTA's time constant) of the vertical, sample by sample
        means = self._running_mean(a)
        self.count += n
        result = None
        start = 0
        if self.open_at < 0:
            if onset_at >= first:
                self._start(onset_at)
            else:
                over = np.nonzero(np.abs(a - means) >= self.cfg.onset_mps2)[0]
                if over.size:
                    self._start(first + int(over[0]))
        if self.open_at >= 0:
            start = max(0, self.open_at - first)
            take = min(n - start, self.n_window - self._taken)
            if take > 0:
                vs, us = v[start : start + take], u[start : start + take]
                self._sv += float(np.sum(vs * vs))
                self._su += float(np.sum(us * us))
                self._pd = max(self._pd, float(np.max(np.abs(us))))
                self._v = max(self._v, float(np.max(np.abs(a[start : start + take]))))
                if horizontal is not None:
                    h = horizontal[start : start + take]
                    h = h[np.isfinite(h)]
                    if h.size:
                        self._h = max(self._h, float(np.max(h)))
                self._taken += take
            if self._taken >= self.n_window:
                tau_c = (
                    2.0 * math.pi * math.sqrt(self._su / self._sv) if self._sv > 0 else math.nan
                )
                hv = self._h / self._v if self._v > 0 else math.inf
                result = (tau_c, self._pd, hv, self.open_at)
                self.open_at = -1
        return result

    def _running_mean(self, a: np.ndarray) -> np.ndarray:
        """The running mean before each sample: ``m <- (1 - alpha) m + alpha a`` sample by
        sample (an exponential average with the LTA's time constant)."""
        from scipy.signal import lfilter

        k = 1.0 - self._alpha
        after, _ = lfilter([self._alpha], [1.0, -k], a, zi=[k * self._mean])
        means = np.concatenate(([self._mean], after[:-1]))
        self._mean = float(after[-1])
        return means


def first_window(
    dt_s: float, z: np.ndarray, horizontal: np.ndarray | None, cfg: PWaveConfig
) -> tuple[PWaveEstimate | None, float]:
    """(the prediction of a record's first window, its onset in s; (None, NaN) when no window
    closes) - the streaming estimator over a whole record, as a station would run it."""
    window = PWaveWindow(dt_s, cfg)
    block = 10
    for k in range(0, z.size, block):
        closed = window.update(
            z[k : k + block], -1, None if horizontal is None else horizontal[k : k + block]
        )
        if closed is not None:
            tau_c, p_d, hv, first = closed
            return estimate(cfg, tau_c, p_d, hv), first * dt_s
    return None, math.nan
