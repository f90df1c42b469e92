"""HMAC-SHA256 tags with monotonic counters: who signed a message, and that it is not a copy.

A signer holds one key (id ``KIND:NAME``); its counter starts at the wall clock in
nanoseconds and grows by one per message, so it keeps growing across restarts. The tag
covers the bytes the caller gives (the ROS adapter: the message serialised with its tag
empty, key id and counter included). A verifier holds the key folder: a message verifies
when its key id is one it expects, its tag is that key's over the bytes, and its counter is
above the last one it took from that key on that channel (a replay is refused).
"""

from __future__ import annotations

import hashlib
import hmac
import time

from tstbi_ros.security.keys import KeyRing

TAG_BYTES = 32


def tag(key: bytes, payload: bytes) -> bytes:
    return hmac.new(key, payload, hashlib.sha256).digest()


class Signer:
    def __init__(self, key_id: str, key: bytes) -> None:
        self.key_id = key_id
        self._key = key
        self._counter = time.time_ns()

    def next_counter(self) -> int:
        self._counter += 1
        return self._counter

    def tag(self, payload: bytes) -> bytes:
        return tag(self._key, payload)


class Verifier:
    def __init__(self, keys: KeyRing) -> None:
        self.keys = keys
        self._last: dict[tuple[str, str], int] = {}  # (key id, channel) -> counter

    def problem(
        self,
        key_id: str,
        counter: int,
        payload: bytes,
        tag_bytes: bytes,
        *,
        expected: str | tuple[str, ...],
        channel: str,
    ) -> str:
        """Why the message does not verify ('' if it does, and its counter is taken)."""
        allowed = (expected,) if isinstance(expected, str) else expected
        if not key_id or not tag_bytes:
            return "not signed"
        if key_id not in allowed:
            return f"signed by {key_id!r}, not {' or '.join(repr(a) for a in allowed)}"
        key = self.keys.get(key_id)
        if key is None:
            return f"signed by {key_id!r}, a key this node does not have"
        if len(tag_bytes) != TAG_BYTES or not hmac.compare_digest(tag(key, payload), tag_bytes):
            return f"tag does not verify with {key_id!r} (forged or altered)"
        last = self._last.get((key_id, channel))
        if last is not None and counter <= last:
            return f"counter {counter} not above {last} (a replayed message)"
        self._last[(key_id, channel)] = counter
        return ""
