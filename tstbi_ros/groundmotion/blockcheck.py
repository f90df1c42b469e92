"""What a receiver of a GroundMotion block checks before it uses a single sample.

A flag is not a value: the quality field can make a block worse, never better. A block is

- **malformed** when it cannot even be placed in its station's stream (unknown station,
  sample rate not the scenario's, component arrays of different lengths, no samples, more
  than ``MAX_BLOCK_S`` of samples - checked before any other work, so that a block of a
  million samples costs nothing): it is dropped and counted, and the samples it should have
  carried become a gap;
- **invalid** when it can be placed but its values cannot be trusted: a non-finite sample,
  one beyond the physical bound ``MAX_ABS_ACCEL_MPS2``, or the sender's own QUALITY_INVALID
  flag. Its samples are not integrated: they are handled as missing (the gap rule);
- **degraded** when the values are usable but the sender flagged them (clipped, a gap before
  the block): used, and the station reports DEGRADED;
- **ok** otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tstbi_ros.codes import Quality
from tstbi_ros.groundmotion.record import QUALITY_CLIPPED, QUALITY_GAP, QUALITY_INVALID, QUALITY_OK

# Largest |acceleration| accepted as a measurement (m/s^2), about 5.1 g. The largest peak
# ground accelerations ever recorded are about 4 g (Iwate-Miyagi 2008, three components); a
# value beyond this bound is an instrument or transmission fault, not ground motion.
MAX_ABS_ACCEL_MPS2 = 50.0
# Longest block accepted (s of samples): a stream sends blocks of tens of milliseconds (a
# SeedLink record holds about a second); one of minutes is a fault, not data to integrate.
MAX_BLOCK_S = 10.0

OK, DEGRADED, INVALID, MALFORMED = "ok", "degraded", "invalid", "malformed"
# Not a wire code (quality is uint8): the receiver itself found the block's times wrong
# (groundmotion/blocktime.py); the detail is the whole reason.
FOUND_INVALID_ON_RECEIPT = -1

_FLAG_NAMES = {QUALITY_GAP: "gap", QUALITY_CLIPPED: "clipped", QUALITY_INVALID: "invalid"}


@dataclass(frozen=True)
class BlockVerdict:
    kind: str  # ok, degraded, invalid, malformed
    reason: str  # empty when ok
    n_samples: int  # samples the block stands for (0 when malformed: unknown)

    @property
    def usable(self) -> bool:
        return self.kind in (OK, DEGRADED)


def check_block(
    sample_rate_hz: float,
    expected_rate_hz: float,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    quality: int = QUALITY_OK,
    quality_detail: str = "",
    max_abs_mps2: float = MAX_ABS_ACCEL_MPS2,
) -> BlockVerdict:
    """The verdict on one block's content (the station and its order are the caller's); the
    arrays may be any sequence (their lengths are checked before they are read)."""
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        return BlockVerdict(MALFORMED, f"sample_rate_hz = {sample_rate_hz} Hz is not > 0", 0)
    if abs(sample_rate_hz - expected_rate_hz) > 1e-9 * expected_rate_hz:
        return BlockVerdict(
            MALFORMED,
            f"sample_rate_hz = {sample_rate_hz:g} Hz, the scenario's is {expected_rate_hz:g} Hz",
            0,
        )
    longest = round(MAX_BLOCK_S * expected_rate_hz)
    if max(len(x), len(y), len(z)) > longest:
        return BlockVerdict(
            MALFORMED,
            f"{max(len(x), len(y), len(z))} samples in one block, more than {MAX_BLOCK_S:g} s "
            f"({longest}) at {expected_rate_hz:g} Hz",
            0,
        )
    x, y, z = (np.asarray(a, dtype=float) for a in (x, y, z))
    sizes = (x.size, y.size, z.size)
    if len(set(sizes)) != 1:
        return BlockVerdict(
            MALFORMED,
            f"accel_x, accel_y, accel_z have {sizes[0]}, {sizes[1]}, {sizes[2]} samples",
            0,
        )
    n = sizes[0]
    if n == 0:
        return BlockVerdict(MALFORMED, "the block has no samples", 0)
    stacked = np.vstack([x, y, z])
    finite = np.isfinite(stacked)
    if not finite.all():
        axis, k = np.argwhere(~finite)[0]
        return BlockVerdict(
            INVALID,
            f"{int((~finite).sum())} non-finite samples (first accel_{'xyz'[axis]}[{k}] = "
            f"{stacked[axis, k]})",
            n,
        )
    peak = float(np.max(np.abs(stacked)))
    if peak > max_abs_mps2:
        axis, k = np.unravel_index(int(np.argmax(np.abs(stacked))), stacked.shape)
        return BlockVerdict(
            INVALID,
            f"accel_{'xyz'[axis]}[{k}] = {stacked[axis, k]:.4g} m/s^2 is beyond the physical "
            f"bound {max_abs_mps2:g} m/s^2",
            n,
        )
    if quality == FOUND_INVALID_ON_RECEIPT:
        return BlockVerdict(INVALID, quality_detail, n)
    if quality == QUALITY_INVALID:
        return BlockVerdict(INVALID, f"flagged invalid by the source: {quality_detail}", n)
    if quality not in _FLAG_NAMES and quality != QUALITY_OK:
        return BlockVerdict(INVALID, f"unknown quality code {quality}", n)
    if quality != QUALITY_OK:
        name = _FLAG_NAMES[Quality(quality)]
        return BlockVerdict(DEGRADED, f"flagged {name}: {quality_detail or 'no detail'}", n)
    return BlockVerdict(OK, "", n)


def is_end_marker(msg) -> bool:
    """A GroundMotion message with end_of_stream set and no samples at all: the station's
    stream has ended (a live feed cannot know which block was its last). Not a fault."""
    return bool(msg.end_of_stream) and not (
        len(msg.accel_x) or len(msg.accel_y) or len(msg.accel_z)
    )
