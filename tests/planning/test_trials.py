"""What a kind's sweeper answers for one placement and the rules every kind shares
(fingerlift.planning.trials): the table-support rule, each trial's seed, the placement's scenario,
the solids' trial loop and verdict."""

from __future__ import annotations

import tomllib
from types import SimpleNamespace

import numpy as np
import pytest
from rings import ring_toml

import fingerlift as fl
from fingerlift.planning.trials import (Exclusion, TrialRow, VerdictRow, placement_scenario, squeeze_trials,
                                       table_exclusion, trial_seed, uncertified_verdict)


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


def _row(pair, trial, result, seconds):
    return TrialRow.of(pair, trial, planned=result.feasible, straight=False, work=None, goal=None, straight_work=None,
                       segments=None, iterations=sum(r["iterations"] for r in result.rounds), min_margin=None,
                       seconds=seconds)


class FakePlans:
    """Plans that record the seeds they are given: round ``found_by`` per trial from ``found``."""

    def __init__(self, found, feasible=True, rounds=True, reason="why"):
        self.found, self.feasible, self.rounds, self.reason, self.seeds = found, feasible, rounds, reason, []

    def __call__(self, seed):
        trial = len(self.seeds)
        self.seeds.append(tuple(seed.entropy))
        by = self.found[trial]
        rounds = [{"found_by": by, "iterations": 0 if by != "rrt" else 5 + trial}] if self.rounds else []
        return SimpleNamespace(rounds=rounds, reason=self.reason, feasible=self.feasible)


def test_trials_served_by_squeeze_then_lift_repeat_trial_0_without_running(ring):
    plans = FakePlans(["squeeze-lift"] * 4)
    rows, excluded = squeeze_trials(ring, (2, 8), 4, plans, _row)
    assert excluded is None and len(plans.seeds) == 1  # the other trials would draw nothing: not run
    assert [r.trial for r in rows] == [0, 1, 2, 3] and [r.seconds for r in rows[1:]] == [0.0] * 3
    assert all(r._replace(trial=0, seconds=0.0) == rows[0]._replace(seconds=0.0) for r in rows)


def test_a_trial_that_used_the_rrt_makes_every_trial_run_with_its_own_seed(ring):
    plans = FakePlans(["rrt", "squeeze-lift", "rrt"])
    rows, excluded = squeeze_trials(ring, (2, 8), 3, plans, _row)
    assert excluded is None and len(plans.seeds) == 3
    assert plans.seeds == [(ring.seed, 2, 8, t) for t in range(3)]  # trial_seed, not one stream for all
    assert [r.iterations for r in rows] == [5, 0, 7]


def test_a_placement_with_no_round_is_excluded_with_the_plans_reason(ring):
    rows, excluded = squeeze_trials(ring, (2, 8), 3, FakePlans(["rrt"] * 3, rounds=False, reason="no squeeze"), _row)
    assert rows == [] and excluded == Exclusion(2, 8, "no-lift-off", "no squeeze")
    _, excluded = squeeze_trials(ring, (2, 8), 3, FakePlans(["rrt"] * 3, rounds=False, reason=None), _row)
    assert excluded.reason == "no feasible goal estimate"  # the row's reason is never NULL


def test_the_verdict_of_a_kind_without_certifier():
    planned = TrialRow.of((1, 5), 0, planned=True, straight=True, work=0.5, goal=None, straight_work=None,
                          segments=1, iterations=0, min_margin=0.1, seconds=0.0)
    failed = planned._replace(planned=0, straight=0)
    assert uncertified_verdict((1, 5), [failed, planned], None, "x").found_by == "rrt"  # trial 0 not straight
    assert uncertified_verdict((1, 5), [planned], None, "x")[2:4] == ("planned", "straight")
    unknown = uncertified_verdict((1, 5), [failed], None, "a solid's C-space")
    assert unknown.verdict == "unknown" and unknown.detail.startswith("not certifiable: a solid's C-space comes")
    ex = uncertified_verdict((1, 5), [], Exclusion(1, 5, "contact", "overlap"), "x")
    assert ex == VerdictRow(1, 5, "excluded", "contact", "overlap")
