"""The samplers of planners whose forces are known only at tree states (fingerlift.planning.samplers):
the box of every backend, and eq. (24) at the nearest tree state against its closed form."""

from __future__ import annotations

import math

import numpy as np

from fingerlift.planning.protocols import sampling_box
from fingerlift.planning.samplers import BoxSampler, TreeVulnerabilitySampler


class Space:
    start = "start"


class Fixed(TreeVulnerabilitySampler):
    """A kind whose states carry their vulnerability D (a dict from state to D)."""

    table = {"start": np.array([0.0, 0.0])}

    def state_vulnerability(self, state):
        return self.table[state]


def test_box_samples_lie_in_the_backends_box():
    goal = np.array([2e-3, -1e-3, 5e-4])
    lo, hi = sampling_box(goal, 1.5)
    x = np.array([BoxSampler(goal, 1.5)(np.random.default_rng(np.random.SeedSequence(4))) for _ in range(200)])
    assert x.shape == (200, 3) and np.all(x >= lo) and np.all(x <= hi)


def test_acceptance_is_the_truncated_normal_of_eq_24():
    s = Fixed(Space(), np.array([1e-3, 2e-3]), 1.5, mean=0.2, sigma=0.5)
    D = np.array([0.5, 0.9])
    assert math.isclose(s.acceptance(D), math.exp(-((0.3**2 + 0.7**2) / (2 * 0.25))), rel_tol=1e-12)
    assert s.acceptance(np.array([0.2, 0.2])) == 1.0
    assert s.acceptance(np.array([-0.1, 0.5])) == 0.0 and s.acceptance(np.array([0.5, 1.2])) == 0.0


def test_the_nearest_tree_state_decides_and_refusals_end_with_the_last_draw():
    goal = np.array([1e-3, 2e-3])
    s = Fixed(Space(), goal, 1.5, max_rejections=7)
    assert len(s.phis) == 1 and np.array_equal(s.phis[0], np.zeros(2))  # the tree starts at Phi = 0
    rng = np.random.default_rng(np.random.SeedSequence(9))
    x = s(rng)  # D = 0 = mean at the only tree state: every draw is accepted
    assert s.rejections == 0 and np.all(x >= s.lo) and np.all(x <= s.hi)
    s.table = {**s.table, "outside": np.array([1.5, 0.0])}
    s.D[0] = np.array([2.0, 2.0])  # now no tree state accepts anything
    s.add(goal, "outside")
    assert len(s.phis) == 2 and np.array_equal(s.D[1], [1.5, 0.0])
    rng = np.random.default_rng(np.random.SeedSequence(9))
    y = s(rng)
    assert s.rejections == 7
    replay = np.random.default_rng(np.random.SeedSequence(9))
    for _ in range(7):  # the last of the 7 uniform draws (each followed by its acceptance draw) is returned
        last = replay.uniform(s.lo, s.hi)
        replay.uniform()
    assert np.array_equal(y, last)
