"""One station's GroundMotion blocks as a receiver takes them: checked, put in order, and
trusted again only after a hold - the one mechanism the simulator and the safety node share.

Each block is checked (:func:`~tstbi_ros.groundmotion.blockcheck.check_block`) and offered to
the station's :class:`~tstbi_ros.groundmotion.sequencer.BlockSequencer`; what comes out is a
list of runs in sample order, each either samples (``(n, 3)`` x, y, z in m/s^2) or a gap
(``None``: missing, or invalid samples of known length). The receiver applies its own gap
rule to a gap. A station with a problem (an invalid, malformed or flagged block, a gap) is
not trusted until it has delivered ``hold_samples`` valid samples past the problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tstbi_ros.groundmotion.blockcheck import INVALID, MALFORMED, OK, check_block
from tstbi_ros.groundmotion.record import QUALITY_OK
from tstbi_ros.groundmotion.sequencer import BlockSequencer, Run

LATE = "late"


@dataclass(frozen=True)
class Offer:
    accepted: bool  # False: malformed, a duplicate or late (dropped)
    kind: str  # the block's verdict (ok, degraded, invalid, malformed) or late
    problem: str  # what was wrong with the block ('' if nothing)
    runs: list[Run]  # released in order: payload (n, 3) samples, or None for a gap

    @property
    def bad(self) -> bool:
        """A bad message: dropped, or its samples not usable (a flagged block is not bad)."""
        return self.kind in (INVALID, MALFORMED, LATE)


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

    def __post_init__(self) -> None:
        self.sequencer = BlockSequencer(self.window_samples)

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
    ) -> Offer:
        x, y, z = (np.asarray(a, dtype=float) for a in (x, y, z))
        rate = self.sample_rate_hz if sample_rate_hz is None else sample_rate_hz
        v = check_block(rate, self.sample_rate_hz, x, y, z, quality, quality_detail)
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
            late_text = f"block at sample {first_index} duplicate or late: dropped"
            return Offer(False, LATE, problem or late_text, [])
        self._note_gaps(runs, first_index)
        return Offer(True, v.kind, problem, runs)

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
