"""Intensity measures: PGA, Arias intensity, JMA instrumental seismic intensity.

JMA (1996): the three components in gal are filtered in the frequency domain by the period
effect sqrt(1/f), the high-cut (1 + 0.694x^2 + 0.241x^4 + 0.0557x^6 + 0.009664x^8
+ 0.00134x^10 + 0.000155x^12)^-1/2 with x = f/10 Hz, and the low-cut sqrt(1 - exp(-(f/0.5)^3));
a0 is the level the filtered vector magnitude exceeds for 0.3 s in total; I = 2 log10 a0 + 0.94.
"""

from __future__ import annotations

import math

import numpy as np

from tstbi_ros.groundmotion.units import STANDARD_GRAVITY_MPS2


def pga(a: np.ndarray) -> float:
    """Peak absolute acceleration (same unit as ``a``)."""
    return float(np.max(np.abs(a))) if a.size else 0.0


def arias_intensity_mps(a_mps2: np.ndarray, dt_s: float) -> float:
    """Arias intensity Ia = pi / (2 g) * integral a^2 dt (m/s)."""
    return float(math.pi / (2 * STANDARD_GRAVITY_MPS2) * np.sum(np.square(a_mps2)) * dt_s)


def jma_filter(f_hz: np.ndarray) -> np.ndarray:
    """Gain of the combined JMA filter at frequencies ``f_hz`` (0 at f = 0)."""
    f = np.asarray(f_hz, dtype=float)
    x = f / 10.0
    high_cut = (
        1
        + 0.694 * x**2
        + 0.241 * x**4
        + 0.0557 * x**6
        + 0.009664 * x**8
        + 0.00134 * x**10
        + 0.000155 * x**12
    ) ** -0.5
    low_cut = np.sqrt(1 - np.exp(-((f / 0.5) ** 3)))
    with np.errstate(divide="ignore"):
        period = np.where(f > 0, np.sqrt(1 / np.where(f > 0, f, 1)), 0.0)
    return period * high_cut * low_cut


def jma_intensity(
    x_mps2: np.ndarray, y_mps2: np.ndarray, z_mps2: np.ndarray, dt_s: float
) -> float:
    """JMA instrumental intensity of three components (m/s^2); NaN for too short a record."""
    n = x_mps2.size
    if n * dt_s < 0.3 or n < 2:
        return math.nan
    nfft = 1 << math.ceil(math.log2(2 * n))  # zero-pad: no wrap-around of the filter
    f = np.fft.rfftfreq(nfft, dt_s)
    gain = jma_filter(f)
    filtered = [
        np.fft.irfft(np.fft.rfft(np.asarray(c) * 100.0, nfft) * gain, nfft)[:n]
        for c in (x_mps2, y_mps2, z_mps2)
    ]
    magnitude = np.sqrt(filtered[0] ** 2 + filtered[1] ** 2 + filtered[2] ** 2)
    k = round(0.3 / dt_s)
    if k < 1 or k > n:
        return math.nan
    a0 = float(np.sort(magnitude)[::-1][k - 1])  # exceeded by k samples = 0.3 s in total
    if a0 <= 0:
        return -math.inf
    return 2.0 * math.log10(a0) + 0.94


JMA_CLASSES = [
    (0.5, "0"),
    (1.5, "1"),
    (2.5, "2"),
    (3.5, "3"),
    (4.5, "4"),
    (5.0, "5-"),
    (5.5, "5+"),
    (6.0, "6-"),
    (6.5, "6+"),
]


def jma_class(intensity: float) -> str:
    """The JMA seismic intensity class (shindo) of an instrumental intensity."""
    if not math.isfinite(intensity):
        return "0" if intensity == -math.inf else "?"
    value = math.floor(round(intensity, 2) * 10) / 10  # JMA: round to 0.01, cut to 0.1
    for upper, name in JMA_CLASSES:
        if value < upper:
            return name
    return "7"
