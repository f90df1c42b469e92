"""A run report a person reads: PNG plots and one self-contained HTML page from a bag.

Read with rosbags (no ROS needed): the ground motion per station with the alert times; every
safety index over its limit against model time, the advisory levels as background bands;
the train's speed against time and chainage with the bridge marked; a verdict in words
("STOP at 3.08 s; lateral wheelset force peaked at 143 % of its limit at 3.22 s ..."). The
page embeds its images (base64), so it opens offline and can be mailed as one file.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tstbi_ros.codes import AdvisoryLevel, trigger_label
from tstbi_ros.ros.convert import seconds as stamp_seconds

LEVEL_NAMES = tuple(level.name for level in AdvisoryLevel)
LEVEL_COLOURS = ("#c8e6c9", "#fff59d", "#ffcc80", "#ef9a9a")
INDEX_WORDS = {
    "derailment_factor": "derailment factor Q/P",
    "wheel_unloading": "wheel unloading",
    "wheelset_lateral_force": "lateral wheelset force H",
    "carbody_accel_vertical": "car-body vertical acceleration",
    "carbody_accel_lateral": "car-body lateral acceleration",
}


@dataclass
class RunRecord:
    """What the report needs of a bag, on the model (sample) clock."""

    stations: dict[str, dict] = field(default_factory=dict)  # id -> t, x, y, z, chainage
    alerts: list[dict] = field(default_factory=list)  # station, trigger, t_s, pga
    advisories: list[dict] = field(default_factory=list)  # t_s, level, target_kmh, reason
    indices: dict[str, dict] = field(default_factory=dict)  # name -> t, ratio, peak, comfort
    train: dict[str, np.ndarray] = field(default_factory=dict)  # t, chainage_m, speed_kmh


def read_run(bag: Path) -> RunRecord:
    """The report's view of ``bag`` (any subset of the pipeline's topics)."""
    from rosbags.highlevel import AnyReader

    rec = RunRecord()
    gm: dict[str, list] = {}
    epoch: dict[str, float] = {}
    ix: dict[str, dict[str, list]] = {}
    train: dict[str, list] = {"t": [], "chainage_m": [], "speed_kmh": []}
    alerts_raw = []
    with AnyReader([bag]) as reader:
        topics = {
            "/ground_motion",
            "/earthquake_alert",
            "/speed_advisory",
            "/safety_indices",
            "/train_response",
        }
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns) if conns else ():
            m = _decode(reader, raw, conn.msgtype)
            if conn.topic == "/ground_motion":
                if not len(m.accel_x):
                    continue
                fs = float(m.sample_rate_hz)
                t0 = int(m.first_sample_index) / fs
                n = len(m.accel_x)
                d = gm.setdefault(m.station_id, [[], [], [], [], float(m.chainage_m)])
                d[0].append(t0 + np.arange(n) / fs)
                d[1].append(np.asarray(m.accel_x))
                d[2].append(np.asarray(m.accel_y))
                d[3].append(np.asarray(m.accel_z))
                if m.station_id not in epoch:
                    ft = m.first_sample_time
                    epoch[m.station_id] = stamp_seconds(ft) - t0
            elif conn.topic == "/earthquake_alert":
                tt = m.trigger_time
                alerts_raw.append((m.station_id, int(m.trigger), stamp_seconds(tt), m.pga_mps2))
            elif conn.topic == "/speed_advisory":
                rec.advisories.append(
                    {
                        "t_s": float(m.model_time_s),
                        "level": int(m.level),
                        "target_kmh": float(m.target_speed_mps) * 3.6,
                        "reason": m.reason,
                        "latched": bool(m.latched),
                    }
                )
            elif conn.topic == "/safety_indices":
                if not m.valid:
                    continue
                for s in m.indices:
                    d2 = ix.setdefault(
                        s.name, {"t": [], "ratio": [], "peak": [], "comfort": s.comfort_only}
                    )
                    d2["t"].append(float(m.model_time_s))
                    d2["ratio"].append(_ratio(s.value, s.limit))
                    d2["peak"].append((_ratio(s.peak_value, s.peak_limit), s.car, s.wheelset))
            else:
                train["t"].append(float(m.model_time_s))
                train["chainage_m"].append(float(m.train_chainage_m))
                train["speed_kmh"].append(float(m.speed_mps) * 3.6)
    for sid, (t, x, y, z, ch) in gm.items():
        rec.stations[sid] = {
            "t": np.concatenate(t),
            "x": np.concatenate(x),
            "y": np.concatenate(y),
            "z": np.concatenate(z),
            "chainage_m": ch,
        }
    for sid, trig, t_abs, pga in alerts_raw:
        t = t_abs - epoch[sid] if sid in epoch else math.nan
        rec.alerts.append({"station": sid, "trigger": trig, "t_s": t, "pga_mps2": pga})
    for name, d2 in ix.items():
        rec.indices[name] = {
            "t": np.asarray(d2["t"]),
            "ratio": np.asarray(d2["ratio"]),
            "peak": d2["peak"],
            "comfort": d2["comfort"],
        }
    rec.train = {k: np.asarray(v) for k, v in train.items()}
    return rec


def _decode(reader, raw: bytes, msgtype: str):
    """A message by rosbags, or, where rosbags refuses it, by rclpy: Fast-CDR (Jazzy) pads an
    empty float64[] to the next 8 bytes, which rosbags' size check rejects (a GroundMotion end
    marker has three such arrays)."""
    try:
        return reader.deserialize(raw, msgtype)
    except Exception:
        from rclpy.serialization import deserialize_message

        from tstbi_ros.ros.msgtypes import message_class

        return deserialize_message(bytes(raw), message_class(msgtype))


def _ratio(value: float, limit: float) -> float:
    return abs(value) / limit if limit and math.isfinite(limit) and limit > 0 else math.nan


def verdict(rec: RunRecord) -> list[str]:
    """The run in sentences: the strongest advisory and when, each safety index's peak over
    its limit and when, the speed at the end."""
    out = []
    timed = [a for a in rec.alerts if math.isfinite(a["t_s"])]
    if timed:
        a = min(timed, key=lambda a: a["t_s"])
        out.append(
            f"First alert: {trigger_label(a['trigger'])} at {a['station']} at {a['t_s']:.2f} s."
        )
    strongest = max((a["level"] for a in rec.advisories), default=None)
    if strongest is None:
        out.append("No advisory was recorded.")
    else:
        first = next(a for a in rec.advisories if a["level"] == strongest)
        what = LEVEL_NAMES[strongest]
        tgt = first["target_kmh"]
        target = f" to {tgt:.0f} km/h" if strongest == 2 and math.isfinite(tgt) else ""
        when = f"at {first['t_s']:.2f} s" if math.isfinite(first["t_s"]) else "before any response"
        out.append(f"{what}{target} {when}: {first['reason']}.")
        if strongest == 3:  # a REDUCE_SPEED before the STOP is said too
            r0 = next(a for a in rec.advisories if a["level"] >= 2)
            if r0["level"] == 2:
                out.append(f"First restriction: REDUCE_SPEED at {r0['t_s']:.2f} s.")
    first_restriction = next((a["t_s"] for a in rec.advisories if a["level"] >= 2), math.nan)
    for name, d in rec.indices.items():
        if d["comfort"] or not d["peak"]:
            continue
        peaks = np.array([p[0] for p in d["peak"]])
        if not np.any(np.isfinite(peaks)):
            continue
        final = float(np.nanmax(peaks))
        k = int(np.nanargmax(d["ratio"])) if np.any(np.isfinite(d["ratio"])) else -1
        t_peak = float(d["t"][k]) if k >= 0 else math.nan
        _, car, ws = d["peak"][-1]
        words = INDEX_WORDS.get(name, name)
        sentence = f"{words[0].upper() + words[1:]} peaked at {100 * final:.0f} % of its limit"
        if math.isfinite(t_peak):
            sentence += f" at {t_peak:.2f} s"
        sentence += f" (car {car}, wheelset {ws})"
        if final >= 1.0:
            sentence += ": at its limit" if final < 1.0 + 1e-9 else ": over its limit"
            if math.isfinite(first_restriction) and t_peak <= first_restriction + 0.5:
                sentence += ", before braking could act"
        out.append(sentence + ".")
    if rec.train.get("speed_kmh") is not None and rec.train["speed_kmh"].size:
        v0, v1 = rec.train["speed_kmh"][0], rec.train["speed_kmh"][-1]
        out.append(
            f"The train ran at {v0:.0f} km/h and was at {v1:.0f} km/h at the end "
            f"({rec.train['t'][-1]:.2f} s)."
        )
    return out


def _bands(ax, advisories: list[dict], t_end: float) -> None:
    """The advisory levels as background bands over model time."""
    # an advisory decided before any response (NaN model time) holds from time 0
    known = [{**a, "t_s": a["t_s"] if math.isfinite(a["t_s"]) else 0.0} for a in advisories]
    for a, b in zip(known, [*known[1:], None], strict=True):
        t1 = b["t_s"] if b is not None else t_end
        ax.axvspan(a["t_s"], max(t1, a["t_s"]), color=LEVEL_COLOURS[a["level"]], zorder=0, lw=0)


def _legend_patches():
    from matplotlib.patches import Patch

    return [Patch(color=c, label=n) for n, c in zip(LEVEL_NAMES, LEVEL_COLOURS, strict=True)]


def write_report(bag: Path, out_dir: Path, bridge_m: tuple[float, float] | None = None) -> Path:
    """Write ``ground_motion.png``, ``indices.png``, ``speed.png`` and ``report.html`` into
    ``out_dir``; returns the HTML page's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tstbi_ros.groundmotion.units import STANDARD_GRAVITY_MPS2 as G

    if bridge_m is None:
        from tstbi_ros.model.params import load_bridge

        lay = load_bridge().layout
        bridge_m = (0.0, lay.spans * lay.span_length_m)
    rec = read_run(Path(bag))
    out_dir.mkdir(parents=True, exist_ok=True)
    has_train = rec.train.get("t") is not None and rec.train["t"].size > 0
    t_end = float(rec.train["t"][-1]) if has_train else 0.0
    images = []

    n = max(1, len(rec.stations))
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.2 * n), sharex=True, squeeze=False)
    for ax, (sid, d) in zip(axes[:, 0], rec.stations.items(), strict=False):
        ax.plot(d["t"], d["y"] / G, lw=0.6, label="lateral y")
        ax.plot(d["t"], d["x"] / G, lw=0.6, alpha=0.6, label="along the line x")
        ax.plot(d["t"], d["z"] / G, lw=0.6, alpha=0.6, label="vertical z")
        for a in rec.alerts:
            if a["station"] == sid and math.isfinite(a["t_s"]):
                ax.axvline(a["t_s"], color="k", lw=0.8, ls="--")
                ax.annotate(
                    trigger_label(a["trigger"]),
                    (a["t_s"], 0.95),
                    xycoords=("data", "axes fraction"),
                    rotation=90,
                    va="top",
                    ha="right",
                    fontsize=7,
                )
        ax.set_ylabel("a (g)")
        ax.set_title(f"station {sid} at chainage {d['chainage_m']:.0f} m", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("record (model) time (s); dashed: alerts")
    fig.tight_layout()
    images.append(_save(fig, out_dir / "ground_motion.png"))
    plt.close(fig)

    names = [k for k, d in rec.indices.items() if not d["comfort"]] or list(rec.indices)
    fig, axes = plt.subplots(
        max(1, len(names)), 1, figsize=(10, 2.0 * max(1, len(names))), sharex=True, squeeze=False
    )
    for ax, name in zip(axes[:, 0], names, strict=False):
        d = rec.indices[name]
        _bands(ax, rec.advisories, t_end)
        ax.plot(d["t"], 100 * d["ratio"], lw=0.8, color="k")
        ax.axhline(100, color="r", lw=1)
        ax.set_ylabel("% of limit")
        ax.set_title(INDEX_WORDS.get(name, name), fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(handles=_legend_patches(), fontsize=7, loc="upper left", ncol=4)
    axes[-1, 0].set_xlabel("model time (s); red: the limit; bands: the advisory in force")
    fig.tight_layout()
    images.append(_save(fig, out_dir / "indices.png"))
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5.5))
    if has_train:
        _bands(a1, rec.advisories, t_end)
        a1.plot(rec.train["t"], rec.train["speed_kmh"], color="k")
        a2.plot(rec.train["chainage_m"], rec.train["speed_kmh"], color="k")
    a1.set_xlabel("model time (s)")
    a1.set_ylabel("speed (km/h)")
    a1.legend(handles=_legend_patches(), fontsize=7, loc="lower left", ncol=4)
    a1.grid(alpha=0.3)
    a2.axvspan(*bridge_m, color="0.85", zorder=0, label="bridge")
    a2.set_xlabel("chainage of the leading axle (m)")
    a2.set_ylabel("speed (km/h)")
    a2.legend(fontsize=7, loc="lower left")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    images.append(_save(fig, out_dir / "speed.png"))
    plt.close(fig)

    page = out_dir / "report.html"
    page.write_text(_html(Path(bag), rec, verdict(rec), images))
    return page


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=100)
    return path


def _row(a: dict) -> str:
    t = f"{a['t_s']:.2f}" if math.isfinite(a["t_s"]) else ""
    target = f"{a['target_kmh']:.0f}" if math.isfinite(a["target_kmh"]) else ""
    level = LEVEL_NAMES[a["level"]] + (" (latched)" if a["latched"] else "")
    return (
        f"<tr><td>{t}</td><td style='background:{LEVEL_COLOURS[a['level']]}'>{level}</td>"
        f"<td>{target}</td><td>{html.escape(a['reason'])}</td></tr>"
    )


def embedded_figures(images: list[Path]) -> str:
    """PNG files as HTML figures with the images inside the page (base64)."""
    return "".join(
        f'<figure><img alt="{p.stem}" src="data:image/png;base64,'
        f'{base64.b64encode(p.read_bytes()).decode()}"></figure>'
        for p in images
    )


def _html(bag: Path, rec: RunRecord, sentences: list[str], images: list[Path]) -> str:
    rows = "".join(_row(a) for a in rec.advisories)
    figs = embedded_figures(images)
    verdict_html = "".join(f"<li>{html.escape(s)}</li>" for s in sentences)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>tstbi_ros run: {html.escape(bag.name)}</title>
<style>body{{font-family:sans-serif;max-width:1050px;margin:1em auto;}}
img{{max-width:100%;}} table{{border-collapse:collapse;}}
td,th{{border:1px solid #bbb;padding:2px 6px;font-size:90%;}}</style></head>
<body><h1>Run report</h1><p>Bag: <code>{html.escape(str(bag))}</code></p>
<h2>Verdict</h2><ul>{verdict_html}</ul>
<h2>Advisories</h2><table><tr><th>model time (s)</th><th>level</th><th>target (km/h)</th>
<th>reason</th></tr>{rows}</table>
<h2>Plots</h2>{figs}
</body></html>
"""
