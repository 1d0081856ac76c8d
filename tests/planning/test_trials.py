"""What a kind's sweeper answers for one placement and the rules every kind shares
(fingerlift.planning.trials): the table-support rule, each trial's seed, the placement's scenario."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from rings import ring_toml

import fingerlift as fl
from fingerlift.planning.trials import TrialRow, VerdictRow, placement_scenario, table_exclusion, trial_seed


@pytest.fixture(scope="module")
def ring():
    return fl.Scenario.from_dict(tomllib.loads(ring_toml()))


def test_a_finger_on_a_support_is_excluded_and_no_other(ring):
    s1, s2 = ring.support_nodes
    free = [i for i in range(len(ring.finger_outline)) if i not in (s1, s2)]
    ex = table_exclusion(ring, (min(s1, free[0]), max(s1, free[0])))
    assert ex is not None and ex.rule == "support" and f"node {s1}" in ex.reason
    assert table_exclusion(ring, (free[0], free[1])) is None


def test_each_trial_has_the_documented_seed(ring):
    seeds = [trial_seed(ring, (2, 8), t) for t in range(3)] + [trial_seed(ring, (8, 2), 0)]
    states = [tuple(s.generate_state(4)) for s in seeds]
    assert len(set(states)) == 4  # trials and finger orders draw different streams
    assert states[1] == tuple(np.random.SeedSequence([ring.seed, 2, 8, 1]).generate_state(4))


def test_the_placement_scenario_has_its_fingers_on_the_pair(ring):
    sc = placement_scenario(ring, (3, 15))
    assert tuple(sc.finger_nodes) == (3, 15)
    assert (sc.grasp, sc.seed) == (ring.grasp, ring.seed)


def test_rows_are_built_from_named_values():
    row = TrialRow.of((1, 5), 2, planned=True, straight=False, work=0.5, goal=[1, 2, 3, 4], straight_work=None,
                      segments=3, iterations=7, min_margin=0.1, seconds=0.0)
    assert (row.finger1, row.finger2, row.trial, row.planned, row.straight) == (1, 5, 2, 1, 0)
    assert (row.goal_1x, row.goal_2y) == (1.0, 4.0) and isinstance(row.goal_1x, float)
    empty = TrialRow.of((1, 5), 0, planned=False, straight=False, work=None, goal=None, straight_work=None,
                        segments=None, iterations=None, min_margin=None, seconds=0.0)
    assert (empty.goal_1x, empty.goal_1y, empty.goal_2x, empty.goal_2y) == (None,) * 4
    assert VerdictRow(1, 5, "planned", "rrt", "x")._fields[:2] == ("finger1", "finger2")
