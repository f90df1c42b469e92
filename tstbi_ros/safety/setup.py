"""What the safety loop is built from, loaded once from the safety node's parameters (the
names of ``ros/safety_params.py``, as a plain mapping): the advisory policy, the limit set
(its error kept, not raised: every advisory then says it and the loop stays safe), the
station layout and its records, the blocks' time check, the consist and bridge, the index
monitor, the instant table and the look-ahead's model, and the decider over them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tstbi_ros.criteria.limits import LimitSet, load_limit_set
from tstbi_ros.datafiles import DataFileError
from tstbi_ros.groundmotion.blocktime import BlockClock
from tstbi_ros.safety.decider import Decider
from tstbi_ros.safety.ground import StationRecords
from tstbi_ros.safety.indices import SafetyMonitor, bridge_monitor, support_positions_m
from tstbi_ros.safety.instant import load_instant_advice
from tstbi_ros.safety.lookahead import LookaheadSetup
from tstbi_ros.safety.policy import PolicyConfig, load_policy


@dataclass
class SafetyCore:
    cfg: PolicyConfig
    limits: LimitSet | None  # None: the limit set could not be loaded (``limit_error``)
    limit_error: str
    layout: Any  # groundmotion.scenario.StationLayout
    records: StationRecords
    block_clock: BlockClock  # the station epochs and the blocks' time checks
    consist: Any  # model.train.Consist
    bridge_end_m: float
    monitor: SafetyMonitor | None
    instant_line: str  # what the instant table is, for the log
    lookahead: LookaheadSetup | None  # None: no search (off, no limit set, mode none)
    decider: Decider


def build_safety_core(p: Mapping[str, Any], clock: Callable[[float], float]) -> SafetyCore:
    """The safety loop for the parameters ``p``; ``clock``: the decider's (sample time ->
    the driver's clock)."""
    from tstbi_ros.groundmotion.scenario import load_layout
    from tstbi_ros.model.basis import default_modal
    from tstbi_ros.model.train import build_consist

    cfg = load_policy(p["policy_file"] or None)
    limits: LimitSet | None = None
    limit_error = ""
    try:
        limits = load_limit_set(p["limit_set"], p["limits_file"] or None)
    except DataFileError as exc:
        limit_error = str(exc)
    layout = load_layout(p["scenario"] or None)
    records = StationRecords(
        [(s.station_id, s.chainage_m) for s in layout.stations],
        layout.sample_rate_hz,
        wave_delays_s=layout.wave_delays_s,
        reorder_window_s=p["reorder_window_s"],
        recovery_hold_s=p["recovery_hold_s"],
    )
    block_clock = BlockClock(layout.sample_rate_hz, cfg.fail_safe.ground_motion_max_age_s)
    consist = build_consist(p["cars"] or None)
    modal = default_modal(None, None, p["approach_length_m"] or None)
    bridge_end_m = modal.structure.bridge_end_m
    monitor = bridge_monitor(limits, modal, consist) if limits else None
    lookahead = None
    if limits and cfg.lookahead.enabled and p["lookahead_mode"] != "none":
        lookahead = LookaheadSetup(
            tuple(p["cars"]) or None,
            p["limit_set"],
            p["limits_file"] or None,
            p["policy_file"] or None,
            p["irregularity"],
            p["irregularity_seed"],
            p["start_m"],
            approach_length_m=p["approach_length_m"] or None,
        )
    instant = None
    instant_line = "instant table: off (no limit set)"
    if limits:
        instant, instant_line = load_instant_advice(
            p["instant_table"],
            cars=list(consist.kinds),
            limits=limits,
            site=p["site_class"],
            reliability_target=cfg.indices.reliability_target,
            floor_mps=cfg.lookahead.min_speed_kmh / 3.6,
        )
    decider = Decider(
        cfg,
        records,
        monitor,
        limit_error=limit_error,
        lookahead_available=lookahead is not None,
        instant=instant,
        bridge_end_m=bridge_end_m,
        support_x_m=support_positions_m(modal.structure),
        clock=clock,
    )
    return SafetyCore(
        cfg,
        limits,
        limit_error,
        layout,
        records,
        block_clock,
        consist,
        bridge_end_m,
        monitor,
        instant_line,
        lookahead,
        decider,
    )
