"""One station's GroundMotion blocks as a receiver takes them: checked, put in order, and
trusted again only after a hold - the one mechanism the simulator and the safety node share.

Each block is checked (:func:`~tstbi_ros.groundmotion.blockcheck.check_block`) and offered to
the station's :class:`~tstbi_ros.groundmotion.sequencer.BlockSequencer`; what comes out is a
list of runs in sample order, each either samples (``(n, 3)`` x, y, z in m/s^2) or a gap
(``None``: missing, or invalid samples of known length). The receiver applies its own gap
rule to a gap. A station with a problem (an invalid, malformed or flagged block, a gap) is
not trusted until it has delivered ``hold_samples`` valid samples past the problem.

One writer per station. A block for samples already taken is a duplicate: harmless when
its samples are the ones taken (a resend), a **conflict** when they differ - two writers for
one station, one of whose blocks has been used. So is a block whose writer's publication
sequence number (``writer_seq``, counted per writer by DDS) does not grow: blocks from two
writers interleave. A conflict makes the station untrusted until ``hold_samples`` have come
with none (one writer alone for the recovery hold); ``conflict`` says the latest.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from tstbi_ros.groundmotion.blockcheck import INVALID, MALFORMED, OK, check_block
from tstbi_ros.groundmotion.record import QUALITY_OK
from tstbi_ros.groundmotion.sequencer import BlockSequencer, Run

LATE = "late"
CONFLICT = "conflict"
JUMP = "jump"


@dataclass(frozen=True)
class Offer:
    accepted: bool  # False: malformed, a duplicate or late (dropped)
    kind: str  # the block's verdict (ok, degraded, invalid, malformed), late or conflict
    problem: str  # what was wrong with the block ('' if nothing)
    runs: list[Run]  # released in order: payload (n, 3) samples, or None for a gap

    @property
    def bad(self) -> bool:
        """A bad message: dropped, or its samples not usable (a flagged block is not bad)."""
        return self.kind in (INVALID, MALFORMED, LATE, CONFLICT, JUMP)


MAX_LEAD_S = 10.0  # a station may run this far ahead of the most advanced other one (s)


def ahead_limit(inputs: list[StationInput], i: int, max_lead_s: float = MAX_LEAD_S) -> int | None:
    """The highest first sample index station ``i`` may offer: ``max_lead_s`` beyond the most
    advanced of the other stations (live feeds arrive out of step by seconds; a block a
    minute ahead of all of them is a jump). None with no other station."""
    others = [q.next_index for k, q in enumerate(inputs) if k != i]
    if not others:
        return None
    return max(others) + round(max_lead_s * inputs[i].sample_rate_hz)


@dataclass
class StationInput:
    station_id: str
    sample_rate_hz: float
    window_samples: int
    hold_samples: int
    sequencer: BlockSequencer = field(init=False)
    problem: str = ""  # the latest reason its samples were not (fully) trusted
    problem_until: int = 0  # sample index from which it is trusted again
    counts: dict[str, int] = field(default_factory=dict)  # blocks by verdict (not ok)
    conflict: str = ""  # the latest conflict (two writers), '' if none
    conflict_until: int = 0  # sample index from which that conflict no longer counts
    _recent: deque = field(init=False)  # (first index, (n, 3) samples) taken lately
    _writer_seq: int | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.sequencer = BlockSequencer(self.window_samples)
        self._recent = deque()

    def in_conflict(self) -> bool:
        """A conflict within the last ``hold_samples`` (the station is not trusted)."""
        return bool(self.conflict) and self.next_index < self.conflict_until

    @property
    def next_index(self) -> int:
        return self.sequencer.next_index

    @property
    def late(self) -> int:
        return self.sequencer.late

    def trusted(self) -> bool:
        return self.next_index >= self.problem_until

    def offer(
        self,
        first_index: int,
        x,
        y,
        z,
        *,
        sample_rate_hz: float | None = None,
        quality: int = QUALITY_OK,
        quality_detail: str = "",
        writer_seq: int | None = None,
        writer: str = "",
        ahead_limit: int | None = None,
    ) -> Offer:
        """Offer one block; ``writer_seq``: its writer's publication sequence number (None:
        unknown), ``writer``: who the receiver knows sent it (for the reason);
        ``ahead_limit``: the highest first index accepted (a block beyond it is a jump)."""
        if writer_seq is not None:
            last, self._writer_seq = self._writer_seq, writer_seq
            if last is not None and writer_seq <= last:
                return self._conflict(
                    first_index,
                    f"blocks from two writers (publication sequence number {writer_seq} after "
                    f"{last}{', ' + writer if writer else ''})",
                )
        rate = self.sample_rate_hz if sample_rate_hz is None else sample_rate_hz
        v = check_block(rate, self.sample_rate_hz, x, y, z, quality, quality_detail)
        if v.kind != MALFORMED and ahead_limit is not None and first_index > ahead_limit:
            # far ahead of every other station: a jump, not a resumption (which comes where
            # the others are); its samples are not taken, nor the silence before it a gap
            problem = (
                f"block at sample {first_index} jump: "
                f"{(first_index - ahead_limit) / self.sample_rate_hz:.1f} s beyond the lead "
                "the other stations allow: dropped"
            )
            self.counts[JUMP] = self.counts.get(JUMP, 0) + 1
            self._note(self.next_index, problem)
            return Offer(False, JUMP, problem, [])
        if v.kind != MALFORMED:
            x, y, z = (np.asarray(a, dtype=float) for a in (x, y, z))
        problem = "" if v.kind == OK else f"block at sample {first_index} {v.kind}: {v.reason}"
        if problem:
            self.counts[v.kind] = self.counts.get(v.kind, 0) + 1
            self._note(first_index + max(v.n_samples, 1), problem)
        if v.kind == MALFORMED:
            return Offer(False, v.kind, problem, [])  # its samples: a gap when the stream goes on
        late = self.sequencer.late
        payload = np.column_stack([x, y, z]) if v.usable else None
        runs = self.sequencer.push(first_index, v.n_samples, payload)
        if self.sequencer.late > late:
            differs = self._differs(first_index, payload)
            if differs:
                return self._conflict(
                    first_index, differs + (f" (this one from {writer})" if writer else "")
                )
            late_text = f"block at sample {first_index} duplicate or late: dropped"
            return Offer(False, LATE, problem or late_text, [])
        self._note_gaps(runs, first_index)
        self._remember(first_index, payload)
        return Offer(True, v.kind, problem, runs)

    def _remember(self, first_index: int, payload) -> None:
        """Keep the samples of the blocks taken over the last reorder window and hold, to
        tell a resend from another writer's block."""
        if payload is not None:
            self._recent.append((first_index, payload))
        horizon = self.next_index - self.window_samples - self.hold_samples - 1
        while self._recent and self._recent[0][0] + len(self._recent[0][1]) < horizon:
            self._recent.popleft()

    def _differs(self, first_index: int, payload) -> str:
        """How a block for samples already taken differs from them ('' if it does not, or
        they are no longer kept)."""
        if payload is None:
            return ""
        end = first_index + len(payload)
        for k, kept in self._recent:
            lo, hi = max(k, first_index), min(k + len(kept), end)
            if lo >= hi:
                continue
            a, b = kept[lo - k : hi - k], payload[lo - first_index : hi - first_index]
            if not np.array_equal(a, b, equal_nan=True):
                diff = float(np.nanmax(np.abs(a - b))) if np.isfinite(a - b).any() else math.nan
                return (
                    f"two blocks for samples {lo}-{hi - 1} differ (by up to {diff:.3g} m/s^2): "
                    "two writers"
                )
        return ""

    def note_conflict(self, text: str) -> None:
        """A conflict the receiver found itself (a message whose tag does not verify)."""
        self._conflict(self.next_index, text)

    def _conflict(self, first_index: int, text: str) -> Offer:
        problem = f"block at sample {first_index} conflict: {text}"
        self.counts[CONFLICT] = self.counts.get(CONFLICT, 0) + 1
        self.conflict = problem
        self.conflict_until = self.next_index + self.hold_samples
        self._note(self.next_index, problem)
        return Offer(False, CONFLICT, problem, [])

    def flush(self) -> list[Run]:
        """The stream has ended: release what waits in the reorder window."""
        runs = self.sequencer.flush()
        self._note_gaps(runs, None)
        return runs

    def _note_gaps(self, runs: list[Run], offered_first: int | None) -> None:
        for run in runs:  # (an invalid block's own gap was noted with its reason)
            if run.gap and run.first != offered_first:
                self._note(run.first + run.n, f"{run.n} samples missing from sample {run.first}")

    def _note(self, bad_until: int, problem: str) -> None:
        self.problem = problem
        self.problem_until = max(self.problem_until, bad_until + self.hold_samples)
