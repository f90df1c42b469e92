"""A packaged ground-motion scenario written out with another record or scale: the file
the pipeline's nodes all load, so that they stream, simulate and decide on one motion."""

from __future__ import annotations

import json
from pathlib import Path

from tstbi_ros.datafiles import load_packaged


def _toml_value(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def write_scenario(
    out: Path,
    record: str | None,
    pga_g: float | None,
    base: str = "ground_motion",
    *,
    source: dict | None = None,
    spatial: dict | None = None,
) -> Path:
    """A packaged ground-motion scenario (``data/scenarios/<base>.toml``, default: the
    default scenario) with its source replaced by ``record`` (a file, or ``@name`` for an
    embedded record) and scaled to ``pga_g``, or replaced whole by ``source`` (a [source]
    table), its [spatial] table by ``spatial``; written to ``out``."""
    doc = load_packaged(f"scenarios/{base}.toml")
    src = dict(source) if source is not None else dict(doc["source"])
    if record:
        src.pop("record", None)
        src.pop("files", None)
        if record.startswith("@"):
            src["record"] = record[1:]
        else:
            src["files"] = [str(Path(record).resolve())]
        src.pop("scale_pga_g", None)
    if pga_g is not None:
        src["scale_pga_g"] = pga_g
    lines = []
    for table in ("stream", "source", "spatial"):
        t = {"source": src, "spatial": spatial or doc["spatial"]}.get(table, doc[table])
        lines.append(f"[{table}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    for st in doc["station"]:
        lines.append("[[station]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in st.items()]
    path = out / "ground_motion.toml"
    path.write_text("\n".join(lines) + "\n")
    return path
