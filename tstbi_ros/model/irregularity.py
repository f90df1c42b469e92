"""Track irregularities: seeded spatial samples of the German high-speed spectra.

Four processes along the line: vertical profile and alignment (m), cross-level as an angle
(rad; the rails' heights differ by 2 b0 theta, b0 the half distance of the contact points,
see :meth:`TrackIrregularity.rail_profiles`) and gauge (m), each a spectral-representation sample
r(x) = sum_k sqrt(2 S(O_k) dO) cos(O_k x + phi_k) over the wavelength band, phases uniform
and independent per process. Each wheel reads the profiles at its own chainage, so the time
lag between wheels follows from where they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tstbi_ros.datafiles import DataFileError, load_packaged, require


@dataclass(frozen=True)
class GermanSpectra:
    """German spectra coefficients (m^2 rad/m) and break frequencies (rad/m)."""

    av: float
    aa: float
    ag: float
    b_m: float
    omega_c: float
    omega_r: float
    omega_s: float

    def vertical(self, o: np.ndarray) -> np.ndarray:
        return self.av * self.omega_c**2 / ((o**2 + self.omega_r**2) * (o**2 + self.omega_c**2))

    def alignment(self, o: np.ndarray) -> np.ndarray:
        return self.aa * self.omega_c**2 / ((o**2 + self.omega_r**2) * (o**2 + self.omega_c**2))

    def cross_level(self, o: np.ndarray) -> np.ndarray:
        """Cross-level angle spectrum (rad^2 / (rad/m))."""
        return (
            (self.av / self.b_m**2)
            * self.omega_c**2
            * o**2
            / ((o**2 + self.omega_r**2) * (o**2 + self.omega_c**2) * (o**2 + self.omega_s**2))
        )

    def gauge(self, o: np.ndarray) -> np.ndarray:
        return (
            self.ag
            * self.omega_c**2
            * o**2
            / ((o**2 + self.omega_r**2) * (o**2 + self.omega_c**2) * (o**2 + self.omega_s**2))
        )


def german_spectra(level: str = "low") -> GermanSpectra:
    name = "tstbi_ros/data/model/irregularity.toml"
    doc = load_packaged("model/irregularity.toml")
    levels = doc.get("level", {})
    if level not in levels:
        raise DataFileError(
            f"{name}: irregularity level {level!r} is not one of {', '.join(levels)}"
        )
    t = levels[level]
    where = f"{name} [level.{level}]"
    return GermanSpectra(
        require(t, "av", where, positive=True),
        require(t, "aa", where, positive=True),
        require(t, "ag", where, positive=True),
        require(doc, "b_m", name, positive=True),
        require(doc, "omega_c", name, positive=True),
        require(doc, "omega_r", name, positive=True),
        require(doc, "omega_s", name, positive=True),
    )


@dataclass(frozen=True)
class TrackIrregularity:
    """Irregularity samples on a regular grid x0 + i dx: vertical, alignment, gauge (m) and
    cross-level angle (rad); read at any chainage by linear interpolation."""

    x0_m: float
    dx_m: float
    vertical_m: np.ndarray
    alignment_m: np.ndarray
    cross_level_rad: np.ndarray
    gauge_m: np.ndarray

    def at(self, chainage_m: np.ndarray) -> np.ndarray:
        """Shape (4, n): vertical, alignment, cross-level, gauge at the chainages (zero
        outside the sampled stretch)."""
        s = (np.asarray(chainage_m, dtype=float) - self.x0_m) / self.dx_m
        grid = np.arange(self.vertical_m.size)
        return np.array(
            [
                np.interp(s, grid, p, left=0.0, right=0.0)
                for p in (self.vertical_m, self.alignment_m, self.cross_level_rad, self.gauge_m)
            ]
        )

    def rail_profiles(
        self, chainage_m: np.ndarray, half_gauge_m: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Left/right rail vertical and lateral irregularities (m):
        z_l,r = zv +- b theta_c, y_l,r = ya +- g / 2 (gauge opening positive)."""
        zv, ya, theta, g = self.at(chainage_m)
        return (zv + half_gauge_m * theta, zv - half_gauge_m * theta, ya + g / 2, ya - g / 2)


def sample_irregularity(
    length_m: float,
    *,
    level: str = "low",
    seed: int = 0,
    x0_m: float = 0.0,
    wavelength_min_m: float | None = None,
    wavelength_max_m: float | None = None,
    spacing_m: float | None = None,
    taper_m: float = 0.0,
) -> TrackIrregularity:
    """A seeded sample of the four German processes over [x0, x0 + length] (FFT synthesis).
    ``taper_m`` > 0 fades the sample in over its first metres (cosine taper), so that a
    train starting at x0 starts on a smooth track instead of being dropped onto a step."""
    cfg = load_packaged("model/irregularity.toml")["sampling"]
    lam_min = wavelength_min_m or cfg["wavelength_min_m"]
    lam_max = wavelength_max_m or cfg["wavelength_max_m"]
    dx = spacing_m or cfg["spacing_m"]
    if not 0 < lam_min < lam_max:
        raise DataFileError(f"wavelength band {lam_min}-{lam_max} m is empty")
    if dx > lam_min / 4:
        raise DataFileError(f"spacing {dx} m too coarse for {lam_min} m wavelengths")
    spectra = german_spectra(level)
    n = int(np.ceil(length_m / dx)) + 1
    m = 1 << int(np.ceil(np.log2(max(2 * n, 2 * lam_max / dx))))  # grid longer than the band
    omega = 2 * np.pi * np.fft.rfftfreq(m, dx)
    d_omega = omega[1] - omega[0]
    band = (omega >= 2 * np.pi / lam_max) & (omega <= 2 * np.pi / lam_min)
    rng = np.random.default_rng(seed)
    out = []
    for psd in (spectra.vertical, spectra.alignment, spectra.cross_level, spectra.gauge):
        amp = np.where(band, np.sqrt(2 * psd(np.where(band, omega, 1.0)) * d_omega), 0.0)
        coeff = 0.5 * m * amp * np.exp(1j * rng.uniform(0, 2 * np.pi, omega.size))
        out.append(np.fft.irfft(coeff, m)[:n])
    if taper_m > 0:
        x = np.arange(n) * dx
        ramp = np.where(x < taper_m, 0.5 - 0.5 * np.cos(np.pi * np.minimum(x / taper_m, 1)), 1)
        out = [o * ramp for o in out]
    return TrackIrregularity(x0_m, dx, *out)


def line_irregularity(
    line_end_m: float,
    start_m: float,
    *,
    level: str = "low",
    seed: int = 1,
    wavelength_min_m: float | None = None,
    wavelength_max_m: float | None = None,
) -> TrackIrregularity:
    """The track under a run that starts with the leading axle at ``start_m``: the sample
    from 1 m ahead of it to the end of the modelled line, faded in over 30 m, so every wheel
    starts on smooth track and meets the taper in turn. One definition for the simulator,
    the look-ahead's what-ifs, the closed loop and ``tstbi simulate``: the what-ifs see the
    track the live run sees."""
    return sample_irregularity(
        line_end_m - start_m,
        level=level,
        seed=seed,
        x0_m=start_m + 1.0,
        wavelength_min_m=wavelength_min_m,
        wavelength_max_m=wavelength_max_m,
        taper_m=30.0,
    )
