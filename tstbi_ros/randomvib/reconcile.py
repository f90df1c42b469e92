"""Our PEM beside Zeng et al. 2015 Tables 4-5: the same cases (site II, DBGA 0.15 g, 150-410 km/h
every 20 km/h), the same quantities (dominant vibration frequency and peak of the time-dependent
PSD of the girder's mid-span and of the motor car body's accelerations), and where the factor
between them lies.

The peaks of a PSD depend on its convention (one- or two-sided, per Hz or per rad/s: factors 2,
2 pi, 4 pi), which the paper does not state. A ratio of two PSDs of one computation at one
frequency does not: a transfer. Three are compared:

- **ground -> girder** (the bridge's amplification at its mode): our girder PSD over our ground
  PSD at the girder's DVF; the paper's girder PSD over Table 2's Clough-Penzien spectrum (its
  S0 as tabulated, the only input the paper gives). A single mode of damping ratio z amplifies
  the absolute acceleration's PSD at resonance by (1 + 4 z^2) / (4 z^2); the damping that would
  give each amplification is reported beside it (``equivalent_damping``; a mode's participation
  at the mid-span, 4 / pi for a simply supported span's first vertical mode, is in it).
- **girder -> car body** at the bridge's frequency (DVF2, the train's response to the shaken
  bridge): both PSDs are the paper's, so the ratio is free of its convention.
- **track -> car body** (DVF1 of the car body's vertical acceleration, the irregularities'): a
  peak of one convention against the other, with the same German spectra as input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tstbi_ros.datafiles import DataFileError, load_packaged, require
from tstbi_ros.randomvib import excitation as exc
from tstbi_ros.randomvib.pem import PemCase, PemResult, run_pem

REFERENCE = "reference/zeng2015_psd.toml"
CONVENTIONS = {  # a one-sided PSD per Hz divided by these is the PSD of the named convention
    "one-sided per Hz": 1.0,
    "two-sided per Hz": 2.0,
    "one-sided per rad/s": 2 * math.pi,
    "two-sided per rad/s": 4 * math.pi,
}
BANDS_HZ = {  # where each dominant frequency is looked for
    "girder_vertical": (4.0, 8.0),
    "girder_lateral": (2.0, 4.5),
    "carbody_vertical_dvf1": (0.5, 2.0),
    "carbody_vertical_dvf2": (4.0, 8.0),
    "carbody_lateral_dvf2": (2.0, 4.5),
}


@dataclass(frozen=True)
class PaperRow:
    """One speed of Tables 4-5 (case A), frequencies in Hz, peaks as printed (m^2/s^3)."""

    speed_kmh: float
    girder_vertical: tuple[float, float]
    girder_lateral: tuple[float, float]
    carbody_vertical_dvf1: tuple[float, float]
    carbody_vertical_dvf2: tuple[float, float]
    carbody_lateral_dvf2: tuple[float, float]


@dataclass(frozen=True)
class PaperTables:
    site: str
    dbga_g: float
    s0_m2_s3: float
    rows: tuple[PaperRow, ...]

    def row(self, speed_kmh: float) -> PaperRow:
        for r in self.rows:
            if r.speed_kmh == speed_kmh:
                return r
        speeds = ", ".join(f"{r.speed_kmh:g}" for r in self.rows)
        raise ValueError(f"Zeng et al. 2015 Tables 4-5 have no {speed_kmh:g} km/h ({speeds})")


def load_paper_tables() -> PaperTables:
    """Tables 4-5 from ``data/reference/zeng2015_psd.toml``, validated."""
    name = f"tstbi_ros/data/{REFERENCE}"
    doc = load_packaged(REFERENCE)
    girder = require(doc, "girder", name, dict)
    carbody = require(doc, "motor_carbody", name, dict)
    if set(girder) != set(carbody):
        raise DataFileError(f"{name}: [girder] and [motor_carbody] name different speeds")

    def numbers(table: dict, key: str, where: str, n: int) -> list[float]:
        values = require(table, key, where, list)
        if len(values) != n or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in values
        ):
            raise DataFileError(f"{where}: {key} = {values!r}: {n} positive numbers are needed")
        return [float(v) for v in values]

    rows = []
    for key in sorted(girder, key=float):
        g = numbers(girder, key, f"{name} [girder]", 4)
        c = numbers(carbody, key, f"{name} [motor_carbody]", 8)
        rows.append(
            PaperRow(
                float(key), (g[0], g[1]), (g[2], g[3]), (c[0], c[1]), (c[2], c[3]), (c[6], c[7])
            )
        )
    s0_cm = require(doc, "s0_cm2_s3", name, positive=True)
    return PaperTables(
        require(doc, "site", name, str),
        require(doc, "dbga_g", name, positive=True),
        s0_cm * 1e-4,
        tuple(rows),
    )


def band_peak(spectrum: dict, band_hz: tuple[float, float]) -> tuple[float, float]:
    """(frequency, value) of the largest time-dependent PSD within a band of frequencies."""
    f = spectrum["freq_hz"]
    psd = spectrum["psd"]
    inside = (f >= band_hz[0]) & (f <= band_hz[1])
    sub = psd[:, inside]
    _, j = np.unravel_index(int(np.argmax(sub)), sub.shape)
    return float(f[inside][j]), float(sub.max())


def single_mode_amplification(damping: float) -> float:
    """PSD amplification of the absolute acceleration of a single mode at resonance."""
    return (1.0 + 4.0 * damping**2) / (4.0 * damping**2)


def equivalent_damping(amplification: float) -> float:
    """The damping ratio whose single mode amplifies a PSD by ``amplification`` at resonance
    (inverse of :func:`single_mode_amplification`; NaN where it is at most 1)."""
    if not amplification > 1.0:
        return math.nan
    return 0.5 / math.sqrt(amplification - 1.0)


def ground_psd_per_hz(
    site: str, f_hz: float, *, vertical: bool, s0_m2_s3: float | None = None, pga_g: float = 0.15
) -> float:
    """Ground acceleration PSD (one-sided per Hz) at ``f_hz``: our excitation's (the PGA
    statement's S0) or, with ``s0_m2_s3``, Table 2's spectrum with that S0 as printed; the
    vertical at the vertical amplitude ratio squared."""
    eq = exc.earthquake(site, pga_g)
    spectrum = eq.lateral
    value = float(spectrum.psd_per_hz(np.array([f_hz]))[0])
    if s0_m2_s3 is not None:
        value *= s0_m2_s3 / spectrum.s0
    return value * (eq.vertical_ratio**2 if vertical else 1.0)


def our_row(result: PemResult) -> dict:
    """The quantities of Tables 4-5 from one of our crossings: per response its DVF and PSD
    peak (one-sided per Hz) in the band of :data:`BANDS_HZ`; the car body's DVF1 from the
    irregularities alone."""
    spectra = result.spectra
    row: dict = {"speed_kmh": result.case.speed_kmh}
    sources = {
        "girder_vertical": "girder_vertical",
        "girder_lateral": "girder_lateral",
        "carbody_vertical_dvf2": "motor_carbody_vertical",
        "carbody_lateral_dvf2": "motor_carbody_lateral",
    }
    for name, channel in sources.items():
        row[name] = band_peak(spectra[channel], BANDS_HZ[name])
    car = spectra["motor_carbody_vertical"]
    row["carbody_vertical_dvf1"] = (car["irregularity_dominant_hz"], car["irregularity_peak_psd"])
    return row


def reconcile_row(ours: dict, paper: PaperRow, tables: PaperTables) -> dict:
    """One speed: each quantity ours beside the paper's with their ratio, and the three
    transfers (module docstring) with the damping a single mode would need for each."""
    out: dict = {"speed_kmh": paper.speed_kmh, "quantities": {}, "transfers": {}}
    for name in BANDS_HZ:
        (f_o, p_o), (f_p, p_p) = ours[name], getattr(paper, name)
        out["quantities"][name] = {
            "ours_hz": f_o, "paper_hz": f_p, "ours_peak": p_o, "paper_peak": p_p,
            "ratio": p_o / p_p,
        }  # fmt: skip
    for axis in ("vertical", "lateral"):
        (f_o, p_o), (f_p, p_p) = ours[f"girder_{axis}"], getattr(paper, f"girder_{axis}")
        g_ours = ground_psd_per_hz(tables.site, f_o, vertical=axis == "vertical")
        g_paper = ground_psd_per_hz(
            tables.site, f_p, vertical=axis == "vertical", s0_m2_s3=tables.s0_m2_s3
        )
        a_o, a_p = p_o / g_ours, p_p / g_paper
        out["transfers"][f"ground_to_girder_{axis}"] = {
            "ours": a_o,
            "paper": a_p,
            "ratio": a_o / a_p,
            "ours_equivalent_damping": equivalent_damping(a_o),
            "paper_equivalent_damping": equivalent_damping(a_p),
            "paper_equivalent_damping_by_convention": {
                conv: equivalent_damping(a_p * k) for conv, k in CONVENTIONS.items()
            },
        }
        car = f"carbody_{axis}_dvf2"
        t_o = ours[car][1] / p_o
        t_p = getattr(paper, car)[1] / p_p
        out["transfers"][f"girder_to_carbody_{axis}"] = {
            "ours": t_o, "paper": t_p, "ratio": t_o / t_p,
        }  # fmt: skip
    p_o, p_p = ours["carbody_vertical_dvf1"][1], paper.carbody_vertical_dvf1[1]
    out["transfers"]["track_to_carbody_vertical"] = {
        conv: p_o / k / p_p for conv, k in CONVENTIONS.items()
    }
    return out


def reproduction_cases(quick: bool = False) -> list[PemCase]:
    """Tables 4-5's crossings (site II, 0.15 g, the default bridge and consist); ``quick``: two
    speeds at a reduced resolution (a check of the machinery: figures not to quote)."""
    tables = load_paper_tables()
    if not quick:
        return [
            PemCase(speed_kmh=r.speed_kmh, site=tables.site, pga_g=tables.dbga_g)
            for r in tables.rows
        ]
    return [
        PemCase(
            speed_kmh=v,
            site=tables.site,
            pga_g=tables.dbga_g,
            cars=("motor", "trailer"),
            irregularity_bins=16,
            ground_bins=16,
            ground_dense_bins=16,
            seconds=5.0,
        )
        for v in (230.0, 310.0)
    ]


def reproduce_case(case: PemCase) -> dict:
    """One crossing analysed and set beside its row of the paper (what a worker returns)."""
    tables = load_paper_tables()
    result = run_pem(case)
    row = reconcile_row(our_row(result), tables.row(case.speed_kmh), tables)
    row["seconds_run"] = result.seconds_run
    return row


def summarise(rows: list[dict]) -> dict:
    """Per quantity and transfer the range over speeds of ours, the paper's and their ratio."""

    def span(values) -> list[float]:
        v = [x for x in values if math.isfinite(x)]
        return [min(v), max(v)] if v else [math.nan, math.nan]

    out: dict = {"quantities": {}, "transfers": {}}
    for name in BANDS_HZ:
        q = [r["quantities"][name] for r in rows]
        out["quantities"][name] = {
            k: span(x[k] for x in q)
            for k in ("ours_hz", "paper_hz", "ours_peak", "paper_peak", "ratio")
        }
    for name in rows[0]["transfers"]:
        t = [r["transfers"][name] for r in rows]
        keys = [k for k, v in t[0].items() if isinstance(v, float)]
        out["transfers"][name] = {k: span(x[k] for x in t) for k in keys}
        if "paper_equivalent_damping_by_convention" in t[0]:
            out["transfers"][name]["paper_equivalent_damping_by_convention"] = {
                conv: span(x["paper_equivalent_damping_by_convention"][conv] for x in t)
                for conv in CONVENTIONS
            }
    return out
