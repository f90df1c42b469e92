"""The modal basis of a bridge and track: built once (~13 s; ~60 s with 1.8 km of approach)
and cached per process and on disk, since every node, benchmark and test process needs it."""

from __future__ import annotations

import math
import os
from importlib import resources
from pathlib import Path

import numpy as np

from tstbi_ros.datafiles import DataFileError
from tstbi_ros.model.modal import ModalStructure, build_modal
from tstbi_ros.model.params import load_bridge, load_track
from tstbi_ros.model.params import replace as params_replace
from tstbi_ros.model.structure import build_structure
from tstbi_ros.numba_cache import cache_root

_MODAL_CACHE: dict[tuple, ModalStructure] = {}


def _modal_cache_file(
    bridge_file: str | None,
    track_file: str | None,
    approach_length_m: float | None = None,
    pier_height_m: float | None = None,
    overrides: tuple[tuple[str, str, float], ...] = (),
) -> Path:
    """Where the modal basis of these parameter files is kept between processes: the key
    hashes the files, the modules that build the basis and the numpy/scipy versions, so a
    change to any of them builds anew."""
    import hashlib

    import scipy

    from tstbi_ros import datafiles
    from tstbi_ros.model import beam, modal, params, structure

    h = hashlib.sha256()
    for f, default in ((bridge_file, "model/bridge.toml"), (track_file, "model/track.toml")):
        if f:
            h.update(Path(f).read_bytes())
        else:
            h.update((resources.files("tstbi_ros") / "data" / default).read_bytes())
    for module in (beam, modal, params, structure, datafiles):
        h.update(Path(str(module.__file__)).read_bytes())
    h.update(f"{np.__version__} {scipy.__version__}".encode())
    if approach_length_m is not None:
        h.update(f"approach {approach_length_m!r}".encode())
    if pier_height_m is not None:
        h.update(f"pier height {pier_height_m!r}".encode())
    if overrides:
        h.update(f"overrides {overrides!r}".encode())
    return cache_root() / f"modal-{h.hexdigest()[:24]}.pickle"


def override_bridge(bridge, overrides: tuple[tuple[str, str, float], ...]):
    """``bridge`` with (section, key, value) replaced; an unknown section or key is a
    :class:`DataFileError` that names it."""
    import dataclasses

    for section, key, value in overrides:
        part = getattr(bridge, section, None)
        if part is None or not dataclasses.is_dataclass(part):
            raise DataFileError(f"bridge override: no section {section!r}")
        if key not in {f.name for f in dataclasses.fields(part)}:
            raise DataFileError(f"bridge override: no key {key!r} in [{section}]")
        kind = type(getattr(part, key))
        bridge = params_replace(bridge, **{section: params_replace(part, **{key: kind(value)})})
    return bridge


def default_modal(
    bridge_file: str | None = None,
    track_file: str | None = None,
    approach_length_m: float | None = None,
    pier_height_m: float | None = None,
    overrides: tuple[tuple[str, str, float], ...] = (),
) -> ModalStructure:
    """The modal structure of a bridge and track, cached per process and on disk (building
    it takes ~13 s; every node and benchmark process needs it). ``approach_length_m``
    replaces the bridge file's length of slab track on the subgrade at each end (a train
    that approaches from afar: 1.8 km builds in ~60 s, with the same modes below 80 Hz).
    ``pier_height_m`` replaces the piers' height (the random-vibration sweeps);
    ``overrides`` (section, key, value) replace more of the bridge file's values (a line's
    parametric bridges: :mod:`tstbi_ros.line`)."""
    import pickle

    key = (bridge_file, track_file, approach_length_m, pier_height_m, overrides)
    if key in _MODAL_CACHE:
        return _MODAL_CACHE[key]
    cache = _modal_cache_file(bridge_file, track_file, approach_length_m, pier_height_m, overrides)
    modal = None
    if cache.is_file():
        try:
            with open(cache, "rb") as f:
                modal = pickle.load(f)
        except Exception:  # a truncated or foreign file: build anew
            modal = None
    if not isinstance(modal, ModalStructure):
        track = load_track(track_file)
        bridge = load_bridge(bridge_file)
        if approach_length_m is not None:
            if not (math.isfinite(approach_length_m) and approach_length_m >= 60.0):
                raise DataFileError(
                    f"approach_length_m = {approach_length_m} m: at least 60 m of approach needed"
                )
            bridge = params_replace(
                bridge, layout=params_replace(bridge.layout, approach_length_m=approach_length_m)
            )
        bridge = override_bridge(bridge, overrides)
        if pier_height_m is not None:
            if not (math.isfinite(pier_height_m) and 2.0 <= pier_height_m <= 200.0):
                raise DataFileError(f"pier_height_m = {pier_height_m} m: 2-200 m expected")
            bridge = params_replace(
                bridge, pier=params_replace(bridge.pier, height_m=float(pier_height_m))
            )
        from tstbi_ros.progress import bar

        with bar(3, "modal basis (built once, then cached)", "phase") as b:
            structure = build_structure(bridge, track)
            b.update(1)
            modal = build_modal(structure, track, progress=b.update)
        try:
            cache.parent.mkdir(parents=True, exist_ok=True)
            tmp = cache.with_suffix(f".{os.getpid()}.tmp")
            with open(tmp, "wb") as f:
                pickle.dump(modal, f, protocol=pickle.HIGHEST_PROTOCOL)
            tmp.replace(cache)  # atomic: concurrent processes never read a partial file
        except OSError:
            pass  # no writable cache: build each time
    _MODAL_CACHE[key] = modal
    return modal
