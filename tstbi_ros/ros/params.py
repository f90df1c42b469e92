"""Typed, validated node parameters (declared once, checked at start-up, read-only).

``-p rate_hz:=200`` sets a float parameter from an integer literal, as users expect; any other
type mismatch, or a value outside its bounds, is a :class:`ParameterError` naming the node, the
parameter, the value and what was expected.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node


class ParameterError(ValueError):
    """A node parameter has the wrong type or an invalid value."""


@dataclass(frozen=True)
class Param:
    """A parameter's declaration: name, default (its type is the parameter's type), doc."""

    name: str
    default: Any
    description: str
    check: Callable[[Any], str | None] | None = None  # returns an error text, or None
    hint: Callable[[], str] | None = None  # what a valid value looks like, said with an error


def _expected(default: Any) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "integer"
    if isinstance(default, float):
        return "double"
    if isinstance(default, str):
        return "string"
    if isinstance(default, list):
        return "string array"
    raise TypeError(f"unsupported parameter default {default!r}")


# A unit, from the name's suffix (the project's convention: ``speed_mps``) or else from a
# parenthesis of the description that holds one of these units.
_SUFFIX_UNITS = (
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_kmh", "km/h"),
    ("_hz", "Hz"),
    ("_gal", "gal"),
    ("_ms", "ms"),
    ("_s", "s"),
    ("_m", "m"),
    ("_g", "g"),
    ("_n", "N"),
)
_UNITS = {u for _, u in _SUFFIX_UNITS} | {"messages", "samples", "blocks", "%", "MiB", "bytes"}
_PAREN = re.compile(r"\(([^()]{1,12})\)")


def parameter_unit(spec: Param) -> str:
    """The unit of a parameter ("" for none)."""
    for suffix, unit in _SUFFIX_UNITS:
        if spec.name.endswith(suffix):
            return unit
    return next((u for u in _PAREN.findall(spec.description) if u in _UNITS), "")


def describe_parameters(params: Sequence[Param]) -> str:
    """A table of the parameters a node declares: name, type, default, unit, description."""
    rows = [
        (
            spec.name,
            _expected(spec.default),
            repr(spec.default) if isinstance(spec.default, str) else str(spec.default),
            parameter_unit(spec),
            spec.description,
        )
        for spec in params
    ]
    head = ("parameter", "type", "default", "unit", "description")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(4)]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r[:4], widths, strict=True)) + "  " + r[4]
        for r in [head, *rows]
    )


def _coerce(where: str, spec: Param, value: Any) -> Any:
    kind = _expected(spec.default)
    article = "an" if kind[0] in "aeiou" else "a"
    hint = f" ({spec.hint()})" if spec.hint else ""
    bad = ParameterError(
        f"{where}: parameter {spec.name!r} = {value!r} is not {article} {kind}{hint}"
    )
    if value is None:
        return spec.default
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad
    elif kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
    elif kind == "double":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"{where}: parameter {spec.name!r} = {value!r} is not finite")
    elif kind == "string":
        if not isinstance(value, str):
            raise bad
    elif kind == "string array":
        if isinstance(value, str):
            value = [value] if value else []
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise bad
        value = list(value)
    return value


def validate_parameters(where: str, specs: list[Param], given: dict[str, Any]) -> dict[str, Any]:
    """The values of ``specs`` from ``given`` (name -> value; a missing one takes its
    default), each checked; an unknown name is an error too (a typo must not run at the
    default). ``where`` names the node (and the file) in the errors."""
    known = {spec.name for spec in specs}
    unknown = sorted(set(given) - known - {"use_sim_time"})
    if unknown:
        raise ParameterError(
            f"{where}: unknown parameter {unknown[0]!r}; its parameters are "
            f"{', '.join(sorted(known))}"
        )
    values: dict[str, Any] = {}
    for spec in specs:
        value = _coerce(where, spec, given.get(spec.name))
        if spec.check is not None:
            problem = spec.check(value)
            if problem:
                raise ParameterError(f"{where}: parameter {spec.name!r} = {value!r}: {problem}")
        values[spec.name] = value
    return values


def declare_parameters(node: Node, specs: list[Param]) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` (read-only) and return their validated values by name;
    parameters given to the node that it does not declare are an error."""
    given = {name: None for name in getattr(node, "_parameter_overrides", {})}
    for spec in specs:
        descriptor = ParameterDescriptor(
            description=spec.description, read_only=True, dynamic_typing=True
        )
        given[spec.name] = node.declare_parameter(spec.name, None, descriptor).value
    return validate_parameters(f"node {node.get_name()}", specs, given)


def car_kinds() -> str:
    from tstbi_ros.model.vehicle import load_consist

    return "car kinds: " + ", ".join(sorted(load_consist()[1]))


def known_car_kinds(value: list[str]) -> str | None:
    from tstbi_ros.model.vehicle import load_consist

    kinds = load_consist()[1]
    unknown = [v for v in value if v not in kinds]
    return f"unknown car kind {unknown[0]!r}; {car_kinds()}" if unknown else None


def positive(value: float) -> str | None:
    return None if value > 0 else "must be > 0"


def non_negative(value: float) -> str | None:
    return None if value >= 0 else "must be >= 0"


def non_empty(value: str) -> str | None:
    return None if value else "must not be empty"


def at_least(low: float) -> Callable[[float], str | None]:
    """A check that a value is at least ``low``."""
    return lambda value: None if value >= low else f"must be >= {low:g}"


def zero_or_at_least(low: float) -> Callable[[float], str | None]:
    """A check that a value is 0 (the default it stands for) or at least ``low``."""
    return lambda value: None if value == 0.0 or value >= low else f"0 or >= {low:g}"


def one_of(*choices: str) -> Callable[[str], str | None]:
    """A check that a value is one of ``choices``."""
    return lambda value: None if value in choices else "|".join(choices)


CARS = Param(
    "cars",
    [],
    "car kinds front to back; empty: the Zeng et al. 2015 consist",
    known_car_kinds,
    car_kinds,
)
# the model's approach embankments (simulator and safety node build the same structure)
APPROACH_LENGTH = Param(
    "approach_length_m",
    0.0,
    "slab track on the subgrade at each end (m); 0: the bridge file's (220 m)",
    zero_or_at_least(60.0),
)


# How a receiver of GroundMotion takes a station's stream (the simulator and the safety node
# must agree; see tstbi_ros.groundmotion.station_input).
STATION_INPUT = [
    Param(
        "reorder_window_s",
        0.1,
        "a block ahead of the next expected waits this long (of samples) for the missing one",
        non_negative,
    ),
    Param(
        "recovery_hold_s",
        2.0,
        "a station is trusted again after this much valid data (s of samples)",
        non_negative,
    ),
]


def parameter_arguments(params: dict) -> list[str]:
    """``-p key:=value ...`` for ``params`` (values as JSON, which rcl parses as YAML)."""
    return [a for key, value in params.items() for a in ("-p", f"{key}:={json.dumps(value)}")]
