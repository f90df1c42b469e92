"""The safety node's parameters (``tstbi node safety --help`` lists them)."""

from __future__ import annotations

from tstbi_ros.ros.params import (
    APPROACH_LENGTH,
    CARS,
    STATION_INPUT,
    Param,
    non_negative,
    one_of,
)

PARAMS = [
    Param("train_id", "T1", "train id"),
    Param("limit_set", "default", "limit set name"),
    Param("limits_file", "", "limit-set TOML; empty: the packaged limits.toml"),
    Param("policy_file", "", "advisory policy TOML; empty: the packaged policy.toml"),
    Param("scenario", "", "ground-motion scenario TOML (stations); empty: the default"),
    CARS,
    Param("irregularity", "low", "track irregularity of the look-ahead model: low, high, none"),
    Param("irregularity_seed", 1, "seed of the irregularity sample (as the simulator's)"),
    Param("start_m", -5.0, "the simulator's start chainage (the irregularity sample's origin)"),
    APPROACH_LENGTH,
    Param(
        "lookahead_mode",
        "process",
        "process (a process of its own), blocking (in the callback: replays decide the "
        "same at any speed) or none",
        one_of("process", "blocking", "none"),
    ),
    Param(
        "lookahead_workers",
        0,
        "process mode: worker processes that run the what-ifs of a search at once; 0: the "
        "cores left after the simulator and this node (at least 1: one process, bisection)",
        non_negative,
    ),
    Param(
        "lookahead_scheduler",
        "",
        "a dask.distributed scheduler address (tcp://host:port): the what-ifs run on its "
        "workers; empty: local processes",
    ),
    Param(
        "instant_table",
        "default",
        "PEM table for an instant REDUCE_SPEED target at an alert until the what-ifs answer: "
        "default (the packaged one, when made for this train and bridge), none, or a file",
    ),
    Param(
        "site_class",
        "",
        "the bridge's site class in the instant table (I, II, III); empty: unknown (the "
        "lowest reliability of every class)",
    ),
    Param("response_topic", "/train_response", "TrainResponse topic"),
    Param("ground_motion_topic", "/ground_motion", "GroundMotion topic"),
    Param("alert_topic", "/earthquake_alert", "EarthquakeAlert topic"),
    Param("train_state_topic", "/train_state", "TrainState topic"),
    Param("advisory_topic", "/speed_advisory", "SpeedAdvisory topic"),
    Param("indices_topic", "/safety_indices", "SafetyIndices topic"),
    *STATION_INPUT,
    Param("lockstep", False, "lockstep replay: sample clock, no watchdog, progress reported"),
    Param(
        "keys_dir",
        "",
        "key folder (tstbi keys create): verify GroundMotion, EarthquakeAlert and "
        "AcknowledgeStop, sign SpeedAdvisory; empty: unauthenticated (said)",
    ),
]
