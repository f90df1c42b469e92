"""The node's reliability on the TSTBI responses: a crossing under a site-II motion with a
station up the line gives predictions during the alert paired with the model's own outcome."""

import math

import pytest

from tstbi_ros.evaluate.matrix import MotionSpec, ScenarioKey, load_matrix


@pytest.mark.slow
def test_a_crossing_pairs_each_known_reliability_with_what_happened():
    from dataclasses import replace

    from tstbi_ros.evaluate.reliability_check import crossing_pairs

    motion = MotionSpec(name="site_II_seed3", site_class="II", seed=3)
    matrix = replace(load_matrix(None), motions=(motion,))
    run = crossing_pairs(matrix, ScenarioKey(motion.name, 0.3, 300.0, 10.0), 7)
    assert run["crossed"]
    pairs = run["pairs"]
    assert set(pairs) == {"derailment_factor", "wheel_unloading", "wheelset_lateral_force"}
    n = {len(v) for v in pairs.values()}
    assert len(n) == 1 and n.pop() > 10  # every 0.5 s of the alert, each index
    known = [r for v in pairs.values() for r, _ in v if math.isfinite(r)]
    assert known and all(0.0 <= r <= 1.0 for r in known)
    # with 10 s of warning the rest of the crossing is recorded ahead once the train is on
    # the bridge: known within 2 s of the motion reaching it
    assert run["known_after_s"] <= 2.0
