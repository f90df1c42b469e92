"""Readers of seismograph files into :class:`~tstbi_ros.groundmotion.record.Component`.

``read_component(path)`` picks the reader from the content (AT2, K-NET) or the suffix
(.mseed/.sac via obspy, .csv/.txt two-column text); ``read_components(path)`` gives every
component a file holds (a miniSEED/SAC file may hold a station's three channels).
"""

from __future__ import annotations

from pathlib import Path

from tstbi_ros.groundmotion.errors import RecordError
from tstbi_ros.groundmotion.readers.at2 import read_at2
from tstbi_ros.groundmotion.readers.knet import read_knet
from tstbi_ros.groundmotion.readers.seismic import (
    DEFAULT_PREFILTER,
    read_seismic,
    read_seismic_components,
)
from tstbi_ros.groundmotion.readers.text import read_text
from tstbi_ros.groundmotion.record import Component

SEISMIC_SUFFIXES = {".mseed", ".miniseed", ".ms", ".sac"}
TEXT_SUFFIXES = {".csv", ".txt", ".dat", ".tsv"}


def sniff(path: Path) -> str:
    """The format of ``path``: 'at2', 'knet', 'seismic' or 'text'."""
    if not path.is_file():
        raise RecordError(path, "no such file")
    suffix = path.suffix.lower()
    if suffix in SEISMIC_SUFFIXES:
        return "seismic"
    with open(path, "rb") as f:
        head = f.read(2048)
    text = head.decode("latin-1")
    if suffix == ".at2" or text.upper().startswith("PEER") or "NPTS" in text.upper()[:600]:
        return "at2"
    if text.startswith("Origin Time") or "Scale Factor" in text:
        return "knet"
    if suffix in TEXT_SUFFIXES:
        return "text"
    if head[:8].isascii() and all(c in b"0123456789+-.eE ,;\t\r\n#" for c in head[:64]):
        return "text"
    return "seismic"


def read_component(
    path: Path | str,
    *,
    units: str | None = None,
    station: str | None = None,
    component: str | None = None,
) -> Component:
    """Read one component. ``units`` is required for text files (and for seismic files that
    hold counts without a response); ``station``/``component`` label text files."""
    path = Path(path)
    kind = sniff(path)
    if kind == "at2":
        return read_at2(path)
    if kind == "knet":
        return read_knet(path)
    if kind == "seismic":
        return read_seismic(path, units=units)
    return read_text(path, units=units, station=station, component=component)


def read_components(
    path: Path | str,
    *,
    units: str | None = None,
    inventory: Path | str | None = None,
    prefilter: tuple[float, ...] = DEFAULT_PREFILTER,
    station: str | None = None,
    several: bool = False,
) -> list[Component]:
    """Every component of one file: one for AT2, K-NET and text; a miniSEED/SAC file's
    channels, in m/s^2 - counts with their response removed by ``inventory`` (StationXML)
    through the pre-filter ``prefilter`` (see the seismic reader); one station unless
    ``station`` picks one of several or ``several`` takes them all."""
    path = Path(path)
    if sniff(path) == "seismic":
        return read_seismic_components(
            path,
            units=units,
            inventory=inventory,
            prefilter=prefilter,
            station=station,
            several=several,
        )
    return [read_component(path, units=units)]
