"""One station's blocks put back in sample order, with gaps declared, never a station lost.

Blocks carry the index of their first sample. A block that arrives ahead of the next expected
index waits in a reorder window (``window_samples``, counted from the next expected sample to
the end of the newest waiting block); while it waits, the block that belongs before it may
still come, and both are released in order. Once the waiting blocks reach past the window
the missing samples are given up on: they are released as a **gap** (the receiver applies its
gap rule) and the stream goes on at the new index - a station that resumes after a silence,
or after a lost block, is re-admitted where it resumes. A block behind the next expected index
(a duplicate, or one that came later than the window allowed) is dropped and counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Run:
    """Samples [first, first + n) released in order; ``payload`` None for a gap."""

    first: int
    n: int
    payload: Any

    @property
    def gap(self) -> bool:
        return self.payload is None


class BlockSequencer:
    def __init__(self, window_samples: int, first_index: int = 0) -> None:
        if window_samples < 0:
            raise ValueError(f"reorder window {window_samples} samples must be >= 0")
        self.window = window_samples
        self.next_index = first_index
        self.late = 0  # blocks dropped: duplicate, or behind the window
        self.gaps = 0  # gaps declared
        self.gap_samples = 0
        self._waiting: dict[int, tuple[int, Any]] = {}  # first index -> (n, payload)

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    def push(self, first: int, n: int, payload: Any) -> list[Run]:
        """Offer a block of ``n`` samples from ``first`` (``payload`` None: the samples are
        known to be unusable, a gap of known length). Returns the runs now released."""
        if n <= 0:
            raise ValueError(f"a block of {n} samples")
        if first < self.next_index or first in self._waiting:
            self.late += 1
            return []
        self._waiting[first] = (n, payload)
        out: list[Run] = []
        while self._waiting:
            head = min(self._waiting)
            if head == self.next_index:
                size, data = self._waiting.pop(head)
                out.append(Run(head, size, data))
                self.next_index = head + size
                continue
            reach = max(k + s for k, (s, _) in self._waiting.items()) - self.next_index
            if reach <= self.window:
                break  # the missing block may still come
            out.append(Run(self.next_index, head - self.next_index, None))
            self.gaps += 1
            self.gap_samples += head - self.next_index
            self.next_index = head
        # a waiting block that overlaps what was released is stale: drop it
        for k in [k for k in self._waiting if k < self.next_index]:
            del self._waiting[k]
            self.late += 1
        return out

    def flush(self) -> list[Run]:
        """Release everything waiting (the stream has ended): gaps where blocks are missing."""
        out: list[Run] = []
        while self._waiting:
            head = min(self._waiting)
            if head > self.next_index:
                out.append(Run(self.next_index, head - self.next_index, None))
                self.gaps += 1
                self.gap_samples += head - self.next_index
            size, data = self._waiting.pop(head)
            out.append(Run(head, size, data))
            self.next_index = head + size
        return out
