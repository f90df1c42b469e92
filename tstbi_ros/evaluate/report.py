"""``report.html`` of a decision-quality run: the table, the goals, and per policy a heat map
of lateral PGA x line speed for each warning time (colour: the share of the motions on which
the policy was unsafe; text: unsafe / stopped / mean time lost). One self-contained page,
its images embedded."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from tstbi_ros.evaluate.matrix import Matrix
from tstbi_ros.evaluate.policies import POLICIES
from tstbi_ros.evaluate.summary import format_table
from tstbi_ros.report import embedded_figures


def _heat_maps(out: Path, matrix: Matrix, rows: list[dict]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pgas, speeds, warnings = matrix.pga_g, matrix.speed_kmh, matrix.warning_s
    paths = []
    for policy in POLICIES:
        fig, axes = plt.subplots(
            1, len(warnings), figsize=(3.6 * len(warnings), 3.2), squeeze=False
        )
        for ax, w in zip(axes[0], warnings, strict=True):
            share = np.full((len(speeds), len(pgas)), np.nan)
            for i, v in enumerate(speeds):
                for j, pga in enumerate(pgas):
                    cell = [
                        r["policies"][policy]
                        for r in rows
                        if r["scenario"]["warning_s"] == w
                        and r["scenario"]["speed_kmh"] == v
                        and r["scenario"]["pga_g"] == pga
                    ]
                    if not cell:
                        continue
                    unsafe = sum(not c["safe"] for c in cell)
                    stops = sum(c["stopped"] for c in cell)
                    lost = np.mean([c["lost_time_s"] for c in cell])
                    share[i, j] = unsafe / len(cell)
                    ax.text(
                        j,
                        i,
                        f"{unsafe}/{stops}\n{lost:.0f} s",
                        ha="center",
                        va="center",
                        fontsize=7,
                    )
            ax.imshow(share, origin="lower", cmap="Reds", vmin=0, vmax=1, aspect="auto")
            ax.set_xticks(range(len(pgas)), [f"{x:g}" for x in pgas])
            ax.set_yticks(range(len(speeds)), [f"{v:g}" for v in speeds])
            ax.set_xlabel("lateral PGA (g)")
            ax.set_ylabel("line speed (km/h)")
            ax.set_title(f"warning {w:g} s")
        fig.suptitle(
            f"{policy}: unsafe / stopped of {len(matrix.motions)} motions, mean time lost"
        )
        fig.tight_layout()
        path = out / f"heat_{policy}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def write_report(out: Path, matrix: Matrix, rows: list[dict], summary: dict, meta: dict) -> Path:
    images = _heat_maps(out, matrix, rows)
    figures = embedded_figures(images)
    lt = matrix.lost_time
    page = out / "report.html"
    page.write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>Decision quality</title>"
        "<style>body{font-family:sans-serif;max-width:1500px;margin:auto}"
        "pre{background:#f4f4f4;padding:8px}</style></head><body>"
        "<h1>Decision quality: the model's advice against the threshold</h1>"
        f"<p>{len(rows)} scenarios: motions {html.escape(', '.join(meta['motions']))}; "
        f"lateral PGA {meta['pga_g']} g; line speed {meta['speed_kmh']} km/h; warning time "
        f"{meta['warning_s']} s. Threshold: emergency braking at {matrix.threshold_gal:g} gal. "
        f"Time lost over {lt.distance_m / 1000:g} km, back to line speed at "
        f"{lt.accel_mps2:g} m/s<sup>2</sup>, {lt.restart_s:g} s for a stop's restart. "
        f"Matrix {html.escape(matrix.source)}; {meta['wall_s']:.0f} s on {meta['workers']}.</p>"
        f"<pre>{html.escape(format_table(summary))}</pre>"
        "<p>unsafe: a running-safety index over its limit; avoidably: unsafe where the best "
        "fixed action in hindsight was safe; unneeded: a stop where line speed kept every "
        "index within its limit.</p>"
        f"{figures}</body></html>\n"
    )
    return page
