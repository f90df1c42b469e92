"""A node's message authentication: its keys (the ``keys_dir`` parameter), signing what it
publishes and verifying what it takes (``tstbi_ros.security`` over the CDR bytes).

The tag covers a canonical encoding of every field but ``auth_tag`` (key id and counter
included; :func:`payload`), so no field can be changed, and no message replayed, without the
key. Not the CDR bytes: rclpy's serialiser leaves the alignment padding uninitialised (the
same message serialised in two processes differed in 20 padding bytes, "3.6" and " [safet"
from the heap), so CDR is not canonical. Without a key folder the node runs
unauthenticated: it signs nothing, verifies nothing, and says so (log and ``/diagnostics``
WARN) - never silently.
"""

from __future__ import annotations

import array
import struct

import numpy as np

from tstbi_ros.security.keys import KeyRing, load_keys
from tstbi_ros.security.tags import Signer, Verifier

UNAUTHENTICATED = "unauthenticated (no keys_dir): messages are neither signed nor verified"


def _encode(value, out: list[bytes]) -> None:
    """Append a canonical, unambiguous encoding of a message field's value: nested messages
    field by field (names included), numbers little-endian, strings and sequences with their
    lengths, numeric sequences as float64 or int64 whatever their Python container."""
    if hasattr(value, "get_fields_and_field_types"):
        for name in value.get_fields_and_field_types():
            if name != "auth_tag":
                out.append(name.encode() + b"=")
                _encode(getattr(value, name), out)
        out.append(b";")
    elif isinstance(value, bool):
        out.append(b"\x01" if value else b"\x00")
    elif isinstance(value, int):
        out.append(value.to_bytes(16, "little", signed=True))
    elif isinstance(value, float):
        out.append(struct.pack("<d", value))
    elif isinstance(value, str):
        raw = value.encode()
        out.append(len(raw).to_bytes(8, "little") + raw)
    elif isinstance(value, (bytes, bytearray, array.array, np.ndarray)):
        data = np.asarray(value)
        if data.dtype.kind == "f":
            data = data.astype("<f8")
        elif data.dtype.kind in "iub":
            data = data.astype("<i8")
        else:
            raise TypeError(f"cannot encode an array of {data.dtype}")
        out.append(data.size.to_bytes(8, "little") + data.tobytes())
    elif isinstance(value, (list, tuple)):
        out.append(len(value).to_bytes(8, "little"))
        for v in value:
            _encode(v, out)
    else:
        raise TypeError(f"cannot encode a {type(value).__name__}")


def payload(msg) -> bytes:
    """The bytes a tag covers: every field of ``msg`` but ``auth_tag``, canonically encoded,
    prefixed by the message type (a tag cannot be moved to a message of another type)."""
    out = [type(msg).__module__.encode() + b"." + type(msg).__name__.encode() + b":"]
    _encode(msg, out)
    return b"".join(out)


class MessageAuth:
    def __init__(self, keys_dir: str) -> None:
        self.ring: KeyRing | None = load_keys(keys_dir) if keys_dir else None
        self.verifier = Verifier(self.ring) if self.ring else None
        self._signers: dict[str, Signer] = {}

    @property
    def enabled(self) -> bool:
        return self.ring is not None

    def describe(self) -> str:
        if self.ring is None:
            return UNAUTHENTICATED
        return f"authenticated: {len(self.ring.keys)} keys from {self.ring.folder}"

    def can_sign(self, key_id: str) -> bool:
        return self.ring is not None and self.ring.get(key_id) is not None

    def sign(self, msg, key_id: str) -> None:
        """Sign ``msg`` with ``key_id`` (unauthenticated: leave it unsigned)."""
        if self.ring is None:
            return
        signer = self._signers.get(key_id)
        if signer is None:
            key = self.ring.get(key_id)
            if key is None:
                raise KeyError(f"no key {key_id!r} in {self.ring.folder}")
            signer = self._signers[key_id] = Signer(key_id, key)
        msg.auth_key_id = key_id
        msg.auth_counter = signer.next_counter()
        msg.auth_tag = signer.tag(payload(msg))

    def problem(self, msg, *, expected: str | tuple[str, ...], channel: str) -> str:
        """Why ``msg`` is not taken ('' if it verifies, or the node is unauthenticated)."""
        if self.verifier is None:
            return ""
        return self.verifier.problem(
            msg.auth_key_id,
            int(msg.auth_counter),
            payload(msg),
            bytes(msg.auth_tag),
            expected=expected,
            channel=channel,
        )
