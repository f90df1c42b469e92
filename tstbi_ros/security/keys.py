"""Key folders: one secret key per signer, a file each, readable by its owner only.

A key's id is ``KIND:NAME`` and its file ``KIND-NAME.key`` in the folder, 64 hex digits (a
32-byte HMAC-SHA256 key from ``secrets``). Kinds: ``station`` (a seismograph source signs
its station's GroundMotion blocks and EarthquakeAlerts), ``safety`` (the safety node of a
train signs its SpeedAdvisories), ``operator`` (a dispatcher signs AcknowledgeStop
requests). A file that others may read (group or world permission bits) is refused, as ssh
refuses a private key: a key others can read authenticates nobody.
"""

from __future__ import annotations

import os
import re
import secrets
import stat
from dataclasses import dataclass
from pathlib import Path

from tstbi_ros.security.errors import KeyFileError

KINDS = ("station", "safety", "operator")
_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
SUFFIX = ".key"


def key_id(kind: str, name: str) -> str:
    if kind not in KINDS:
        raise KeyFileError(f"key kind {kind!r} is not one of {', '.join(KINDS)}")
    if not _NAME.match(name):
        raise KeyFileError(f"key name {name!r}: 1-64 of A-Z a-z 0-9 _ . -")
    return f"{kind}:{name}"


def _file_name(kid: str) -> str:
    kind, name = kid.split(":", 1)
    return f"{kind}-{name}{SUFFIX}"


@dataclass(frozen=True)
class KeyRing:
    """The keys of one folder, by id."""

    folder: Path
    keys: dict[str, bytes]

    def get(self, kid: str) -> bytes | None:
        return self.keys.get(kid)

    def ids(self, kind: str) -> list[str]:
        return sorted(k for k in self.keys if k.startswith(kind + ":"))


def create_keys(
    folder: Path | str,
    *,
    stations: list[str],
    trains: list[str],
    operators: list[str],
) -> list[Path]:
    """Write a new key for each station source, train's safety node and operator into
    ``folder`` (created 0700 if missing); existing key files are refused, never overwritten.
    Returns the files written."""
    folder = Path(folder)
    wanted = (
        [key_id("station", s) for s in stations]
        + [key_id("safety", t) for t in trains]
        + [key_id("operator", o) for o in operators]
    )
    if len(set(wanted)) != len(wanted):
        raise KeyFileError(f"{folder}: a key named twice in {wanted}")
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    written = []
    for kid in wanted:
        path = folder / _file_name(kid)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            raise KeyFileError(f"{path}: exists; refusing to overwrite a key") from None
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(32) + "\n")
        written.append(path)
    return written


def load_keys(folder: Path | str) -> KeyRing:
    """Every ``*.key`` file of ``folder``, checked: owner-only permissions, 64 hex digits, a
    name that is a key id."""
    folder = Path(folder)
    if not folder.is_dir():
        raise KeyFileError(f"{folder}: no such key folder")
    keys: dict[str, bytes] = {}
    for path in sorted(folder.glob(f"*{SUFFIX}")):
        mode = path.stat().st_mode
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise KeyFileError(
                f"{path}: permissions {stat.filemode(mode)} let others read it; chmod 600 {path}"
            )
        stem = path.name[: -len(SUFFIX)]
        kind, _, name = stem.partition("-")
        kid = key_id(kind, name) if kind in KINDS else None
        if kid is None:
            raise KeyFileError(f"{path}: not a key file name (KIND-NAME.key, KIND one of {KINDS})")
        text = path.read_text().strip()
        if not re.fullmatch(r"[0-9a-f]{64}", text):
            raise KeyFileError(f"{path}: not a key (64 hex digits expected)")
        keys[kid] = bytes.fromhex(text)
    if not keys:
        raise KeyFileError(f"{folder}: no key files (*{SUFFIX}); make them: tstbi keys create")
    return KeyRing(folder, keys)
