"""Where the train starts and what is modelled for one crossing of the default bridge under
a scenario: one definition for the simulator, the look-ahead, the closed loop and the
pipeline (their what-ifs must match the live run)."""

from __future__ import annotations

import math
from dataclasses import dataclass

START_M = -5.0  # the leading axle 5 m before the first abutment at model time 0 (Zeng et al. 2015)


@dataclass(frozen=True)
class Crossing:
    """Where the train starts and what is modelled for one crossing under a scenario."""

    start_m: float  # leading axle at model time 0
    approach_length_m: float | None  # None: the bridge file's
    seconds: float  # until the last axle has left the bridge at the initial speed


def crossing_setup(scenario, speed_kmh: float) -> Crossing:
    """The train placed so that at constant speed it enters the bridge as the motion reaches
    the bridge's first station: 5 m before the bridge at model time 0 (Zeng et al. 2015) when the
    motion reaches the bridge first; further back by the lead of a station up the line
    (early warning), with an approach modelled long enough. The run lasts until the last
    axle has left the bridge (+0.2 s), at most until the leading axle nears the end of the
    modelled approach (beyond it the track is rigid ground, and the change of track model
    jolts the wheels)."""
    from tstbi_ros.model.params import load_bridge
    from tstbi_ros.model.train import build_consist

    layout = load_bridge().layout
    length = -build_consist(None).axle_offsets_m[-1]
    v = speed_kmh / 3.6
    lead_s = 0.0
    if scenario is not None and scenario.wave_delays_s is not None:
        on_bridge = [
            d
            for st, d in zip(scenario.stations, scenario.wave_delays_s, strict=True)
            if st.chainage_m >= 0
        ]
        lead_s = min(on_bridge) if on_bridge else 0.0
    start = START_M - v * lead_s
    approach = None
    if start - length < -(layout.approach_length_m - 20.0):
        approach = 100.0 * math.ceil((length - start + 60.0) / 100.0)
    end = layout.spans * layout.span_length_m
    far = end + (approach or layout.approach_length_m) - 15.0
    seconds = min(seconds_to_clear(end, length, start, v), (far - start) / v)
    return Crossing(start, approach, seconds)


def seconds_to_clear(
    bridge_end_m: float, train_length_m: float, start_m: float, speed_mps: float
) -> float:
    """At constant speed from ``start_m`` (leading axle), until the last axle has left the
    bridge, + 0.2 s."""
    return (bridge_end_m + train_length_m - start_m) / speed_mps + 0.2


def crossing_seconds(speed_kmh: float) -> float:
    """The default crossing's duration (see :func:`crossing_setup`)."""
    return crossing_setup(None, speed_kmh).seconds
