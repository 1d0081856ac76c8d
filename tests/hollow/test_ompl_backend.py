"""The OMPL backend (``[planner] backend = "ompl"``): same C-space, exact checks, reproducible.

The tests that plan need the optional ``ompl`` package (``pip install 'fingerlift[ompl]'``) and are
skipped without it; the missing-OMPL error is tested either way, by hiding the package.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import EXAMPLES

import fingerlift as fl
from fingerlift.errors import ScenarioError
from fingerlift.hollow.goal import least_work_goal
from fingerlift.hollow.motion import check_segment

ALGORITHMS = ["RRT", "RRTConnect", "RRTstar", "BITstar"]


@pytest.fixture(scope="module")
def ompl():
    return pytest.importorskip("ompl")


@pytest.fixture(scope="module")
def ellipse_goal(ellipse_space):
    goal = least_work_goal(ellipse_space)
    assert goal.feasible
    return goal


def options(ellipse, **planner):
    return ellipse.replace(planner={"backend": "ompl", **planner}).spec.planner


def plan_ompl(space, goal, opts, seed):
    from fingerlift.hollow.ompl_backend import plan_path_ompl

    return plan_path_ompl(space, goal.psi, opts, seed)


def assert_valid_path(space, path, goal_psi):
    """Starts at rest, ends at the goal, and every segment passes the exact test."""
    assert path.ndim == 2 and path.shape[1] == 4 and len(path) >= 2
    np.testing.assert_array_equal(path[0], np.zeros(4))
    np.testing.assert_array_equal(path[-1], goal_psi)
    for a, b in zip(path[:-1], path[1:]):
        chk = check_segment(space, a, b)
        assert chk.valid, (a, b, chk)


def is_subsequence(sub: np.ndarray, full: np.ndarray) -> bool:
    it = iter(range(len(full)))
    return all(any(np.array_equal(s, full[i]) for i in it) for s in sub)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_paths_are_valid_segment_by_segment(ompl, ellipse, ellipse_space, ellipse_goal, algorithm):
    res = plan_ompl(ellipse_space, ellipse_goal, options(ellipse, algorithm=algorithm), 3)
    assert res.success
    for path in (res.rrt_path, res.path, res.sequential_path):
        assert_valid_path(ellipse_space, path, ellipse_goal.psi)
        assert is_subsequence(path, res.rrt_path)
    assert len(res.path) <= len(res.sequential_path) <= len(res.rrt_path)
    assert 1 <= res.iterations <= ellipse.spec.planner.max_iterations
    assert res.segment_tests >= len(res.rrt_path) - 1
    # the planner's tree, as Psi, rooted at the start (not kept for BIT*: its graph export leaks in ompl 2.0.1)
    if algorithm == "BITstar":
        assert res.tree.shape == (0, 4) and res.parents.shape == (0,)
        return
    assert res.tree_size == len(res.tree) == len(res.parents) >= 2
    np.testing.assert_allclose(res.tree[0], 0.0, atol=1e-15)
    assert res.parents[0] == -1 and np.all(res.parents[1:] >= 0) and np.all(res.parents < res.tree_size)
    # states stay in the space orthogonal to V1 and inside the sampler's box
    np.testing.assert_allclose(res.tree @ ellipse_space.V1, 0.0, atol=1e-15)


@pytest.mark.parametrize("algorithm", ["RRT", "RRTConnect"])
def test_same_seed_same_path(ompl, ellipse, ellipse_space, ellipse_goal, algorithm):
    opts = options(ellipse, algorithm=algorithm)
    first = plan_ompl(ellipse_space, ellipse_goal, opts, 11)
    plan_ompl(ellipse_space, ellipse_goal, opts, 12)  # OMPL's seed is process-global: re-seeding must win
    again = plan_ompl(ellipse_space, ellipse_goal, opts, 11)
    for name in ("rrt_path", "path", "sequential_path", "tree", "parents"):
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    assert (first.iterations, first.segment_tests, first.tree_size) == (again.iterations, again.segment_tests,
                                                                         again.tree_size)
    ss = np.random.SeedSequence(5)
    np.testing.assert_array_equal(plan_ompl(ellipse_space, ellipse_goal, opts, ss).rrt_path,
                                  plan_ompl(ellipse_space, ellipse_goal, opts, np.random.SeedSequence(5)).rrt_path)


def test_seeds_change_the_search(ompl, ellipse, ellipse_space, ellipse_goal):
    opts = options(ellipse, algorithm="RRT")
    trees = {plan_ompl(ellipse_space, ellipse_goal, opts, s).tree.tobytes() for s in range(4)}
    assert len(trees) > 1


def test_ompl_seed_is_deterministic_and_nonzero():
    from fingerlift.hollow.ompl_backend import ompl_seed

    assert ompl_seed(1) == ompl_seed(1) == ompl_seed(np.random.SeedSequence(1))
    assert ompl_seed(1) != ompl_seed(2)
    ss = np.random.SeedSequence(9).spawn(3)[2]
    assert ompl_seed(ss) == ompl_seed(ss)  # not advanced
    for s in range(200):
        assert 1 <= ompl_seed(s) <= 2**31 - 1
    assert 1 <= ompl_seed(np.random.default_rng(0)) <= 2**31 - 1


def test_iteration_budget_is_respected(ompl, ellipse, ellipse_space, ellipse_goal):
    # RRT needs tens of iterations here (it has no direct try at the goal after each new state)
    res = plan_ompl(ellipse_space, ellipse_goal, options(ellipse, algorithm="RRT", max_iterations=2), 0)
    assert res.iterations <= 2
    assert not res.success
    assert res.rrt_path.shape == res.path.shape == (0, 4)


def test_plan_with_the_ompl_backend(ompl, ellipse):
    from fingerlift.plan import plan

    sc = ellipse.replace(planner={"backend": "ompl", "algorithm": "RRTConnect"})
    result = plan(sc, 4, do_replay=False)
    assert result.feasible
    data = result.to_json()
    assert data["planner"]["backend"] == "ompl"
    assert_valid_path(result.space, np.array(data["path"]), result.goal.psi)
    again = plan(sc, 4, do_replay=False).to_json()
    assert again["path"] == data["path"] and again["rrt_path"] == data["rrt_path"]


def test_polygon_example_plans_with_both_backends(ompl):
    from fingerlift.plan import plan

    sc = fl.load_scenario(EXAMPLES / "polygon_hollow.toml")
    for backend in ("rrt", "ompl"):
        result = plan(sc.replace(planner={"backend": backend, "algorithm": "RRTConnect"}), 2, do_replay=False)
        assert result.feasible, backend
        assert_valid_path(result.space, result.path.path, result.goal.psi)


def hide_ompl(monkeypatch):
    """Make ``import ompl`` fail as if the package were not installed."""
    for name in list(sys.modules):
        if name == "ompl" or name.startswith("ompl."):
            monkeypatch.delitem(sys.modules, name)
    for name in ("ompl", "ompl.base", "ompl.geometric", "ompl.util"):
        monkeypatch.setitem(sys.modules, name, None)  # None in sys.modules: import raises ImportError


def test_missing_ompl_is_a_scenario_error(monkeypatch, ellipse):
    from fingerlift.hollow import ompl_backend
    from fingerlift.plan import plan

    hide_ompl(monkeypatch)
    assert not ompl_backend.ompl_available()
    sc = ellipse.replace(planner={"backend": "ompl"})
    with pytest.raises(ScenarioError) as info:
        plan(sc, 0, do_replay=False)
    assert info.value.key == "planner.backend"
    assert "OMPL is not installed: pip install 'fingerlift[ompl]'" in str(info.value)


def test_missing_ompl_exits_2_on_the_command_line(monkeypatch, tmp_path, capsys):
    from fingerlift.cli import main

    hide_ompl(monkeypatch)
    scenario = tmp_path / "s.toml"
    text = (EXAMPLES / "ellipse_hollow.toml").read_text()
    scenario.write_text(text + '\n[planner]\nbackend = "ompl"\n')
    out = tmp_path / "out"
    assert main(["plan", str(scenario), "--out", str(out), "--no-figures", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "planner.backend" in err and "pip install 'fingerlift[ompl]'" in err and "Traceback" not in err
    assert not (out / "plan.json").exists()


def test_the_default_backend_is_ours(ellipse):
    assert ellipse.spec.planner.backend == "rrt"
