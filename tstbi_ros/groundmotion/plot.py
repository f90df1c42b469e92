"""PNG of record components (matplotlib, Agg backend): one panel per component, gaps shaded
and labelled, the time axis from the record's UTC start where the file gives one; on
request the Husid plot (Arias build-up) and the 5 %-damped pseudo-acceleration response
spectrum of every component (:mod:`tstbi_ros.groundmotion.spectra`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tstbi_ros.groundmotion.record import Component
from tstbi_ros.groundmotion.report import gaps
from tstbi_ros.groundmotion.spectra import DEFAULT_PERIODS_S, husid, response_spectrum
from tstbi_ros.groundmotion.units import STANDARD_GRAVITY_MPS2
from tstbi_ros.utc import iso_utc


def plot_components(
    components: list[Component], out: Path, *, arias: bool = False, spectrum: bool = False
) -> Path:
    """Write the PNG of :func:`figure_components`; returns its path."""
    import matplotlib.pyplot as plt

    fig = figure_components(components, arias=arias, spectrum=spectrum)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def figure_components(components: list[Component], *, arias: bool = False, spectrum: bool = False):
    """The figure: one panel per component; a gap (missing samples, NaN) a grey band labelled
    with its length; each panel's title gives the PGA and the UTC start. ``arias`` adds the
    Husid panel (normalised build-up, D5-95 marked), ``spectrum`` the PSA(T) panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    extra = int(arias) + int(spectrum)
    rows = len(components) + extra
    fig, axes = plt.subplots(rows, 1, figsize=(10, 2.4 * rows), squeeze=False)
    time_axes = axes[: len(components), 0]
    for ax in time_axes[1:]:
        ax.sharex(time_axes[0])
    for ax, c in zip(time_axes, components, strict=True):
        a = np.asarray(c.accel_mps2)
        ax.plot(c.time_s, a, lw=0.6, color="tab:blue")
        peak = np.nanargmax(np.abs(a))
        ax.plot(c.time_s[peak], a[peak], "o", color="tab:red", ms=4)
        for g in gaps(c):
            t0, t1 = g["start_s"], g["start_s"] + g["duration_s"]
            ax.axvspan(t0, t1, color="0.85", zorder=0, label="gap")
            ax.annotate(
                f"gap {g['samples']} samples ({g['duration_s']:g} s)",
                xy=(0.5 * (t0 + t1), 0.95),
                xycoords=("data", "axes fraction"),
                ha="center",
                va="top",
                fontsize=8,
                color="0.3",
            )
        ax.set_ylabel("a (m/s$^2$)")
        start = f", start {iso_utc(c.start_time)}" if c.start_time else ", start unknown"
        ax.set_title(
            f"{c.station} {c.component}: PGA {abs(a[peak]):.3f} m/s$^2$ "
            f"({abs(a[peak]) / STANDARD_GRAVITY_MPS2:.4f} g){start}",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
    time_axes[-1].set_xlabel("time from the record's start (s)")
    row = len(components)
    if arias:
        _husid_panel(axes[row, 0], components)
        row += 1
    if spectrum:
        _spectrum_panel(axes[row, 0], components)
    fig.tight_layout()
    return fig


def _husid_panel(ax, components: list[Component]) -> None:
    for c in components:
        cum, total, (t5, t95) = husid(c.accel_mps2, c.dt_s)
        if total <= 0:
            continue
        (line,) = ax.plot(
            c.time_s,
            cum / total,
            lw=1.0,
            label=f"{c.component}: Ia {total:.3f} m/s, D5-95 {t95 - t5:.1f} s",
        )
        ax.axvspan(t5, t95, color=line.get_color(), alpha=0.08)
    ax.axhline(0.05, color="0.6", lw=0.6, ls=":")
    ax.axhline(0.95, color="0.6", lw=0.6, ls=":")
    ax.set_ylim(0, 1.02)
    ax.set_ylabel("Ia(t) / Ia")
    ax.set_xlabel("time from the record's start (s)")
    ax.set_title("Husid plot: Arias intensity build-up (5 % and 95 % dotted)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)


def _spectrum_panel(ax, components: list[Component]) -> None:
    for c in components:
        psa = response_spectrum(c.accel_mps2, c.dt_s, DEFAULT_PERIODS_S, 0.05)
        ax.semilogx(DEFAULT_PERIODS_S, psa / STANDARD_GRAVITY_MPS2, lw=1.0, label=c.component)
    ax.set_xlabel("period T (s)")
    ax.set_ylabel("PSA (g)")
    ax.set_title("pseudo-acceleration response spectrum, 5 % damping", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
