"""Parameter files shipped with the package (``tstbi_ros/data/**.toml``), loaded once.

Validation helpers raise :class:`DataFileError` naming the file, the key path and the value.
"""

from __future__ import annotations

import math
import tomllib
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any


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
    except tomllib.TOMLDecodeError as exc:
        raise DataFileError(f"{path}: not valid TOML: {exc}") from None


def require(
    table: dict,
    key: str,
    where: str,
    kind: type | tuple = (int, float),
    *,
    positive: bool = False,
    default: Any = ...,
) -> Any:
    """``table[key]`` checked for type (and > 0); errors name ``where`` and the key."""
    if key not in table:
        if default is not ...:
            return default
        raise DataFileError(f"{where}: missing key {key!r}")
    value = table[key]
    if (isinstance(value, bool) and kind in (int, float, (int, float))) or not isinstance(
        value, kind
    ):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise DataFileError(f"{where}: {key} = {value!r} is not a {names}")
    if positive and not (math.isfinite(float(value)) and value > 0):
        raise DataFileError(f"{where}: {key} = {value!r} must be > 0")
    return value


def reject_unknown(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise DataFileError(
            f"{where}: unknown key {unknown[0]!r}; expected one of {', '.join(sorted(allowed))}"
        )
