"""Audit: the goal's minimizer may be interior; the RRT connects new states to the goal."""

import numpy as np
import pytest

from fingerlift.hollow.goal import minimize_on_line
from fingerlift.planning.rrt import RRTOptions, rrt


def test_least_work_minimizer_is_the_vertex_when_no_constraint_binds():
    # work (b - 0.2)^2 on the feasible set |b| <= 1 (1 - b^2 >= 0): the unconstrained vertex 0.2 wins;
    # a root of a constraint (+-1) is never cheaper than a feasible vertex
    poly = np.array([[1.0, 0.0, -1.0]])
    beta, intervals = minimize_on_line(poly, np.array([0.04, -0.4, 1.0]), 1e-12)
    assert beta == pytest.approx(0.2)
    assert intervals == [(-1.0, 1.0)]


class Wall:
    """Unit square with a wall at x = 0.5 except for a gap 0.45 < y < 0.55 (edges cut before the wall)."""

    def extend(self, payload, a, b):
        if (a[0] - 0.5) * (b[0] - 0.5) > 0:
            return 1.0, None
        t = (0.5 - a[0]) / (b[0] - a[0])
        y = a[1] + t * (b[1] - a[1])
        return (1.0, None) if 0.45 < y < 0.55 else (0.9 * t, None)


def test_rrt_reaches_the_goal_without_goal_bias():
    # samples never hit the goal exactly: success relies on every new state trying a direct edge to it
    res = rrt(np.array([0.1, 0.9]), np.array([0.9, 0.8]), lambda r: r.uniform(0, 1, 2), Wall(),
              np.random.default_rng(0), RRTOptions(max_iterations=3000, goal_bias=0.0, step=0.1))
    assert res.success
    assert np.array_equal(res.path[-1], [0.9, 0.8])
