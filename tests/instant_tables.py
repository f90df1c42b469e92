"""A small instant-advice table for tests (the real ones take minutes): for the default bridge,
limit set and data files, R falling with speed and PGA."""

from __future__ import annotations

import math

import numpy as np

from tstbi_ros.criteria.limits import load_limit_set
from tstbi_ros.randomvib.table import (
    TABLE_INDICES,
    InstantTable,
    bridge_inputs,
    data_hashes,
    limit_inputs,
)

G = 9.80665
SPEEDS = (200.0, 250.0, 300.0)
PGAS = (0.0, 0.1, 0.2)


def fake_table(cars=("motor",)) -> InstantTable:
    """R falls with speed and PGA: at 0.1 g 250 km/h meets 0.99, 300 does not; at 0.2 g none
    does at site II; site I meets everywhere."""
    r = np.ones((2, len(TABLE_INDICES), len(SPEEDS), len(PGAS)))
    r[1, 0] = [[1.0, 0.999, 0.95], [1.0, 0.995, 0.9], [1.0, 0.98, 0.5]]
    r[1, 1, 0, 1] = math.nan  # unknown never meets: 200 km/h at 0.1 g fails on H
    inputs = {
        "cars": list(cars),
        "limit_set": "default",
        "limits": limit_inputs(load_limit_set()),
        "bridge": bridge_inputs(None),
        "data_sha256": data_hashes(),
        "reliability_target": 0.99,
    }
    return InstantTable(inputs, np.array(SPEEDS), np.array(PGAS), ("I", "II"), TABLE_INDICES, r)
