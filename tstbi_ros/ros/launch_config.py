"""Launch configuration: which nodes to start, with which parameters, in which ROS setting.

```toml
[launch]
discovery_range = "LOCALHOST"   # default; "SUBNET" only for a real multi-host deployment
domain_id = 17                  # optional, 0..101
stop_timeout_s = 5.0            # SIGINT, then SIGTERM, then SIGKILL after this long
keys_dir = "keys"               # optional (tstbi keys create): given to every node that
                                # signs or verifies (relative: to this file's folder)
contain_failures = ""           # "namespace": a node that fails in a namespace (a train's
                                # node set) ends nothing outside it; "" (default): any failure
                                # ends the launch, after the fail-safe advisory is out

[[node]]
name = "recorder"               # ROS node name, unique
kind = "recorder"               # one of `tstbi node --list`
namespace = ""                  # optional
required = false                # true: this node exiting (even cleanly) ends the launch
[node.parameters]
output = "out/bag"
```
Unknown keys and wrong types are errors that name the file, the table and the key.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tstbi_ros.ros.env import DISCOVERY_RANGES

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class LaunchConfigError(ValueError):
    """The launch file is unreadable or invalid; the message names file, table and key."""


@dataclass(frozen=True)
class NodeSpec:
    name: str
    kind: str
    namespace: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    required: bool = False

    @property
    def ns(self) -> str:
        """The namespace without its slashes (``trains/T1``; '' the root)."""
        return self.namespace.strip("/")

    @property
    def label(self) -> str:
        """The node's fully qualified name without the leading slash (``trains/T1/safety``;
        ``safety`` in the root namespace): unique in a launch, and what its lines are
        prefixed with."""
        return f"{self.ns}/{self.name}" if self.ns else self.name


@dataclass(frozen=True)
class LaunchConfig:
    source: Path
    nodes: tuple[NodeSpec, ...]
    discovery_range: str = "LOCALHOST"
    domain_id: int | None = None
    stop_timeout_s: float = 5.0
    keys_dir: str = ""
    contain_failures: str = ""  # "namespace": a node failing in one ends nothing outside it


def with_keys_dir(config: LaunchConfig, declares_keys: Callable[[str], bool]) -> LaunchConfig:
    """The launch with its ``keys_dir`` given to every node whose kind declares the
    parameter (``declares_keys(kind)``) and does not set its own."""
    if not config.keys_dir:
        return config
    nodes = tuple(
        replace(n, parameters={"keys_dir": config.keys_dir, **n.parameters})
        if declares_keys(n.kind) and "keys_dir" not in n.parameters
        else n
        for n in config.nodes
    )
    return replace(config, nodes=nodes)


def _check_keys(path: Path, where: str, table: dict, allowed: dict[str, type | tuple]) -> None:
    for key, value in table.items():
        if key not in allowed:
            raise LaunchConfigError(
                f"{path}: {where}: unknown key {key!r}; expected one of {', '.join(allowed)}"
            )
        expected = allowed[key]
        ok = isinstance(value, expected) and not (
            isinstance(value, bool) and expected in (int, float, (int, float))
        )
        if not ok:
            names = (
                " or ".join(t.__name__ for t in expected)
                if isinstance(expected, tuple)
                else expected.__name__
            )
            raise LaunchConfigError(
                f"{path}: {where}: key {key!r} = {value!r} has the wrong type; expected {names}"
            )


def _check_parameter(path: Path, where: str, key: str, value: Any) -> None:
    scalar = (bool, int, float, str)
    if isinstance(value, scalar):
        return
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return
    raise LaunchConfigError(
        f"{path}: {where}.parameters: {key!r} = {value!r} is not a bool, integer, double, "
        "string or list of strings"
    )


def parse_launch_config(doc: dict, path: Path, known_kinds: set[str]) -> LaunchConfig:
    _check_keys(path, "top level", doc, {"launch": dict, "node": list})
    launch = doc.get("launch", {})
    _check_keys(
        path,
        "[launch]",
        launch,
        {
            "discovery_range": str,
            "domain_id": int,
            "stop_timeout_s": (int, float),
            "keys_dir": str,
            "contain_failures": str,
        },
    )
    contain = launch.get("contain_failures", "")
    if contain not in ("", "namespace"):
        raise LaunchConfigError(
            f'{path}: [launch]: contain_failures {contain!r} is not "" or "namespace"'
        )
    discovery = launch.get("discovery_range", "LOCALHOST").upper()
    if discovery not in DISCOVERY_RANGES:
        raise LaunchConfigError(
            f"{path}: [launch]: discovery_range {discovery!r} is not one of "
            f"{', '.join(DISCOVERY_RANGES)}"
        )
    domain = launch.get("domain_id")
    if domain is not None and not 0 <= domain <= 101:
        raise LaunchConfigError(f"{path}: [launch]: domain_id {domain} is not in 0..101")
    stop_timeout = float(launch.get("stop_timeout_s", 5.0))
    if stop_timeout <= 0:
        raise LaunchConfigError(f"{path}: [launch]: stop_timeout_s {stop_timeout} must be > 0")
    keys_dir = launch.get("keys_dir", "")
    if keys_dir:
        folder = Path(keys_dir) if Path(keys_dir).is_absolute() else path.parent / keys_dir
        if not folder.is_dir():
            raise LaunchConfigError(
                f"{path}: [launch]: keys_dir {keys_dir!r}: no such folder ({folder}; make one "
                "with tstbi keys create)"
            )
        keys_dir = str(folder)
    nodes = []
    for i, entry in enumerate(doc.get("node", [])):
        where = f"[[node]] #{i + 1}"
        if not isinstance(entry, dict):
            raise LaunchConfigError(f"{path}: {where}: expected a table")
        _check_keys(
            path,
            where,
            entry,
            {
                "name": str,
                "kind": str,
                "namespace": str,
                "parameters": dict,
                "required": bool,
            },
        )
        for required in ("name", "kind"):
            if required not in entry:
                raise LaunchConfigError(f"{path}: {where}: missing key {required!r}")
        name, kind = entry["name"], entry["kind"]
        if not _NAME.match(name):
            raise LaunchConfigError(f"{path}: {where}: name {name!r} is not a valid node name")
        if kind not in known_kinds:
            raise LaunchConfigError(
                f"{path}: {where}: kind {kind!r} is not one of {', '.join(sorted(known_kinds))}"
            )
        params = entry.get("parameters", {})
        for key, value in params.items():
            _check_parameter(path, where, key, value)
        nodes.append(
            NodeSpec(
                name, kind, entry.get("namespace", ""), dict(params), entry.get("required", False)
            )
        )
    if not nodes:
        raise LaunchConfigError(f"{path}: no [[node]] table: nothing to launch")
    names = [n.label for n in nodes]  # node names are unique per namespace (ROS's rule)
    duplicate = sorted({n for n in names if names.count(n) > 1})
    if duplicate:
        raise LaunchConfigError(
            f"{path}: node names are not unique in their namespace: {', '.join(duplicate)}"
        )
    return LaunchConfig(
        path, tuple(nodes), discovery, domain, stop_timeout, keys_dir, contain_failures=contain
    )


def load_launch_config(path: Path | str, known_kinds: set[str]) -> LaunchConfig:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LaunchConfigError(f"{path}: no such launch file") from None
    except tomllib.TOMLDecodeError as exc:
        raise LaunchConfigError(f"{path}: not valid TOML: {exc}") from None
    return parse_launch_config(doc, path, known_kinds)
