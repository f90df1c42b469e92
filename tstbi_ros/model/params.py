"""Typed, immutable parameters of the track and the bridge, loaded from TOML and validated
once: every key must be known, present and a positive number (``poisson_ratio`` and
``damping_ratio`` below 1, ``spans`` a positive integer). Units are in the names (SI)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar, cast

from tstbi_ros.datafiles import (
    DataFileError,
    from_table,
    load_packaged,
    load_toml,
    reject_unknown,
)

T = TypeVar("T")


def _fraction(value: Any, where: str) -> float:
    """A ratio in (0, 1): Poisson's ratio, a damping ratio."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
        raise DataFileError(f"{where} = {value!r} must be a number in (0, 1)")
    return float(value)


_FRACTIONS = {"poisson_ratio": _fraction, "damping_ratio": _fraction}


@dataclass(frozen=True)
class Layout:
    spans: int
    span_length_m: float
    element_length_m: float
    approach_length_m: float


@dataclass(frozen=True)
class Girder:
    youngs_modulus_pa: float
    poisson_ratio: float
    i_vertical_m4: float
    i_lateral_m4: float
    torsion_constant_m4: float
    mass_per_m: float
    polar_radius_of_gyration_m: float
    centroid_above_bearing_m: float
    top_above_centroid_m: float
    damping_ratio: float


@dataclass(frozen=True)
class Bearing:
    vertical_stiffness_n_per_m: float
    vertical_damping_ns_per_m: float
    lateral_stiffness_n_per_m: float
    half_spacing_m: float


@dataclass(frozen=True)
class Pier:
    youngs_modulus_pa: float
    i_lateral_m4: float
    mass_per_m: float
    height_m: float
    element_length_m: float


@dataclass(frozen=True)
class Bridge:
    layout: Layout
    girder: Girder
    bearing: Bearing
    pier: Pier

    @property
    def length_m(self) -> float:
        return self.layout.spans * self.layout.span_length_m


@dataclass(frozen=True)
class Rail:
    youngs_modulus_pa: float
    i_vertical_m4: float
    i_lateral_m4: float
    mass_per_m: float
    half_gauge_m: float


@dataclass(frozen=True)
class Fastener:
    spacing_m: float
    vertical_stiffness_n_per_m: float
    lateral_stiffness_n_per_m: float
    vertical_damping_ns_per_m: float
    lateral_damping_ns_per_m: float


@dataclass(frozen=True)
class Slab:
    youngs_modulus_pa: float
    i_vertical_m4: float
    i_lateral_m4: float
    mass_per_m: float


@dataclass(frozen=True)
class CaMortar:
    vertical_stiffness_n_per_m2: float
    lateral_stiffness_n_per_m2: float
    damping_ns_per_m2: float


@dataclass(frozen=True)
class Track:
    rail: Rail
    fastener: Fastener
    slab: Slab
    ca_mortar: CaMortar


def _load(doc: dict, where: str, cls: type[T]) -> T:
    hints = {f.name: f.type for f in fields(cast(Any, cls))}
    reject_unknown(doc, set(hints), where)
    parts: dict[str, Any] = {}
    for name, sub in hints.items():
        sub_cls = {
            "Layout": Layout,
            "Girder": Girder,
            "Bearing": Bearing,
            "Pier": Pier,
            "Rail": Rail,
            "Fastener": Fastener,
            "Slab": Slab,
            "CaMortar": CaMortar,
        }[sub if isinstance(sub, str) else sub.__name__]
        if name not in doc:
            raise DataFileError(f"{where}: missing table [{name}]")
        parts[name] = from_table(sub_cls, doc[name], f"{where} [{name}]", parsers=_FRACTIONS)
    return cls(**parts)


def load_bridge(path: Path | str | None = None) -> Bridge:
    """The default bridge (``data/model/bridge.toml``) or a bridge file."""
    if path is None:
        return _load(
            load_packaged("model/bridge.toml"), "tstbi_ros/data/model/bridge.toml", Bridge
        )
    return _load(load_toml(path), str(path), Bridge)


def load_track(path: Path | str | None = None) -> Track:
    """The default slab track (``data/model/track.toml``) or a track file."""
    if path is None:
        return _load(load_packaged("model/track.toml"), "tstbi_ros/data/model/track.toml", Track)
    return _load(load_toml(path), str(path), Track)


def replace(obj: T, **changes: Any) -> T:
    """A copy with fields replaced (parameters are immutable)."""
    return cast(T, dataclasses.replace(cast(Any, obj), **changes))
