"""Cut a scenario into GroundMotion blocks, with their quality, and pace them drift-free.

Block k of a station holds samples [k B, (k + 1) B); it is due when its last sample exists,
at t0 + (k + 1) B / fs (scaled by the playback rate). The schedule is computed from t0, never
from the previous block, so lateness does not accumulate.
"""

from __future__ import annotations

from tstbi_ros.groundmotion.blocks import Block, block_quality
from tstbi_ros.groundmotion.scenario import Scenario


def blocks(scenario: Scenario, clip_level_mps2: float = 0.0, max_samples: int | None = None):
    """Yield blocks in time order: all stations' block 0, then all stations' block 1, ...
    A station whose stream is shorter ends earlier (``end_of_stream`` on its last block)."""
    b = scenario.block_samples
    lengths = [
        st.motion.n if max_samples is None else min(max_samples, st.motion.n)
        for st in scenario.stations
    ]
    counts = [-(-n // b) for n in lengths]
    for k in range(max(counts)):
        for i, st in enumerate(scenario.stations):
            if k >= counts[i]:
                continue
            lo, hi = k * b, min((k + 1) * b, lengths[i])
            m = st.motion
            x, y, z = m.x[lo:hi], m.y[lo:hi], m.z[lo:hi]
            q, detail = block_quality(x, y, z, m.quality[lo:hi], clip_level_mps2)
            yield Block(
                i, st.station_id, st.chainage_m, lo, x, y, z, q, detail, k == counts[i] - 1
            )


def due_time_s(
    first_sample_index: int, n_in_block: int, sample_rate_hz: float, rate: float = 1.0
) -> float:
    """Seconds after stream start at which a block is due (its last sample exists)."""
    return (first_sample_index + n_in_block) / sample_rate_hz / rate
