"""Parameter files shipped with the package (``tstbi_ros/data/**.toml``), loaded once, and the
one validation mechanism every TOML file goes through: :func:`require` for a single key,
:func:`from_table` for a table that fills a frozen dataclass, :func:`reject_unknown` for keys.
Errors raise :class:`DataFileError` (or a subclass) naming the file, the key path and the value.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import fields
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class DataFileError(ValueError):
    """A parameter file is missing a key, has an unknown key or a value out of range."""


@cache
def load_packaged(relative: str) -> dict[str, Any]:
    """Parse ``tstbi_ros/data/<relative>`` (read where the package is installed)."""
    path = resources.files("tstbi_ros") / "data" / relative
    with path.open("rb") as f:
        return tomllib.load(f)


def load_toml(path: Path | str) -> dict[str, Any]:
    path = Path(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise DataFileError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise DataFileError(f"{path}: a folder, not a TOML file") from None
    except UnicodeDecodeError as exc:
        raise DataFileError(
            f"{path}: not a text file (byte {exc.start}: not UTF-8), so not TOML"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise DataFileError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise DataFileError(f"{path}: cannot read: {exc.strerror}") from None


def require(
    table: dict,
    key: str,
    where: str,
    kind: type | tuple = (int, float),
    *,
    positive: bool = False,
    default: Any = ...,
    error: type[DataFileError] = DataFileError,
) -> Any:
    """``table[key]`` checked for type (and > 0); errors (``error``) name ``where`` and the
    key."""
    if key not in table:
        if default is not ...:
            return default
        raise error(f"{where}: missing key {key!r}")
    value = table[key]
    if (isinstance(value, bool) and kind in (int, float, (int, float))) or not isinstance(
        value, kind
    ):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise error(f"{where}: {key} = {value!r} is not a {names}")
    if positive and not (math.isfinite(float(value)) and value > 0):
        raise error(f"{where}: {key} = {value!r} must be > 0")
    return value


def reject_unknown(
    table: dict, allowed: set[str], where: str, error: type[DataFileError] = DataFileError
) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise error(
            f"{where}: unknown key {unknown[0]!r}; expected one of {', '.join(sorted(allowed))}"
        )


def from_table(
    cls: type[T],
    table: Any,
    where: str,
    *,
    ranges: dict[str, tuple[float, float]] | None = None,
    parsers: Mapping[str, Callable[[Any, str], Any]] | None = None,
    error: type[DataFileError] = DataFileError,
) -> T:
    """Frozen dataclass ``cls`` from a TOML table: every field required, no other key allowed.
    A bool field takes true/false; an int field a positive integer; a float field a finite
    number in its range (``ranges[name]`` = (lo, hi], default (0, inf)); a field named in
    ``parsers`` is converted by ``parsers[name](value, where_key)``. Errors are ``error``s."""
    if not isinstance(table, dict):
        raise error(f"{where}: expected a table")
    reject_unknown(table, {f.name for f in fields(cls)}, where, error)  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for f in fields(cls):  # type: ignore[arg-type]
        if f.name not in table:
            raise error(f"{where}: missing key {f.name!r}")
        v = table[f.name]
        if parsers and f.name in parsers:
            values[f.name] = parsers[f.name](v, f"{where} {f.name}")
        elif f.type in ("bool", bool):
            if not isinstance(v, bool):
                raise error(f"{where}: {f.name} = {v!r} must be true/false")
            values[f.name] = v
        elif f.type in ("int", int):
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise error(f"{where}: {f.name} = {v!r} must be a positive integer")
            values[f.name] = v
        else:
            lo, hi = (ranges or {}).get(f.name, (0.0, math.inf))
            ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
            if not (ok and lo < v <= hi):
                raise error(f"{where}: {f.name} = {v!r} must be a number in ({lo:g}, {hi:g}]")
            values[f.name] = float(v)
    return cls(**values)
