"""Planning hollow objects end to end: valid paths, reproducibility, reliability."""

import numpy as np
import pytest

from fingerlift.motion import check_segment
from fingerlift.output import dumps
from fingerlift.plan import plan

from hollow_checker import DirectModel


def is_subsequence(sub, full):
    it = iter(map(tuple, full))
    return all(any(np.allclose(s, f, rtol=0, atol=0) for f in it) for s in map(tuple, sub))


def test_ellipse_plan_is_valid_by_independent_dense_resimulation(ellipse, ellipse_plan):
    p = ellipse_plan
    assert p.feasible
    path = p.path.path
    assert np.array_equal(path[0], np.zeros(4)) and np.array_equal(path[-1], p.goal.psi)
    for a, b in zip(path[:-1], path[1:]):
        assert check_segment(p.space, a, b).valid
    direct = DirectModel(ellipse.build_object(), p.space)
    assert direct.check_path(path, samples=150) == []
    assert direct.check_path(p.path.rrt_path, samples=60) == []


def test_post_processed_paths_are_subsequences_with_fewest_turns(ellipse_plan):
    pr = ellipse_plan.path
    assert is_subsequence(pr.path, pr.rrt_path)
    assert is_subsequence(pr.sequential_path, pr.rrt_path)
    assert len(pr.path) <= len(pr.sequential_path) <= len(pr.rrt_path)


def test_same_seed_gives_byte_identical_plan_json(ellipse):
    a = dumps(plan(ellipse, seed=11, do_replay=False).to_json())
    b = dumps(plan(ellipse, seed=11, do_replay=False).to_json())
    assert a == b


def test_ellipse_plans_reliably_over_100_seeds(ellipse, ellipse_space):
    results = [plan(ellipse, seed=s, do_replay=False, space=ellipse_space) for s in range(100)]
    assert sum(r.feasible for r in results) == 100
    for r in results[:10]:
        for a, b in zip(r.path.path[:-1], r.path.path[1:]):
            assert check_segment(ellipse_space, a, b).valid


def test_fingers_on_the_shoulders_plan_validly(ellipse):
    # fingers high on the shoulders: the straight squeeze fails there too
    sc = ellipse.replace(grasp={"fingers": [[-0.07, 0.09], [0.07, 0.09]]})
    r = plan(sc, seed=5, do_replay=False)
    if not r.goal.feasible:
        pytest.skip("no lift-off state for this placement")
    assert r.feasible
    direct = DirectModel(sc.build_object(), r.space)
    assert direct.check_path(r.path.path, samples=100) == []


def test_infeasible_goal_reports_a_reason(ellipse):
    r = plan(ellipse.replace(grasp={"mu": 0.05}), do_replay=False)
    assert not r.feasible and r.path is None and "friction" in r.reason
    data = r.to_json()
    assert data["feasible"] is False and data["reason"] and data["path"] == [] and data["goal"] is None
    assert data["straight"]["feasible"] is False and data["straight"]["first_violation"] is None
