"""Property tests over random rings, materials, friction and finger placements."""

import numpy as np
from conftest import hollow_dict
from hollow_checker import DirectModel
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.hollow.goal import least_work_goal, straight_squeeze_goal
from fingerlift.hollow.motion import check_segment
from fingerlift.output import dumps
from fingerlift.plan import plan


@st.composite
def scenarios(draw):
    width = draw(st.floats(0.06, 0.2))
    height = width * draw(st.floats(0.5, 1.5))
    nodes = draw(st.integers(24, 64))
    d = hollow_dict(
        seed=draw(st.integers(0, 1000)),
        object={"width": width, "height": height, "nodes": nodes,
                "wall": draw(st.floats(0.001, 0.003)) * min(width, height) / 0.06 / 2,
                "depth": draw(st.floats(0.005, 0.02))},
        material={"young": 10 ** draw(st.floats(6, 8)), "density": draw(st.floats(200, 2000))},
        grasp={"mu": draw(st.floats(0.2, 1.5)), "kappa": draw(st.floats(0.5, 1.0)),
               "fingers": [[-width / 2, height / 2], [width / 2, height / 2]]},
        planner={"max_iterations": 2000},
    )
    base = fl.Scenario.from_dict(d)
    supports = set(base.support_nodes)
    i = draw(st.integers(0, nodes - 1).filter(lambda k: k not in supports))
    j = draw(st.integers(0, nodes - 1).filter(lambda k: k not in supports and k != i))
    return base.replace(grasp={"fingers": [base.outline[i].tolist(), base.outline[j].tolist()]})


def dense_lift_off(space, goal, span=5.0, n=20001):
    betas = np.sort(np.concatenate([np.linspace(-span, span, n), np.linspace(-span / 20, span / 20, n)]))
    psi = goal.psi_c + betas[:, None] * goal.v2
    ok = space.is_valid(psi)
    return psi[ok]


def untimed(data: dict) -> dict:
    """plan.json without what is measured rather than computed (the certifier's wall seconds)."""
    if data.get("certificate"):
        data = {**data, "certificate": {k: v for k, v in data["certificate"].items() if k != "seconds"}}
    return data


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
def test_random_scenarios_obey_the_invariants(sc):
    r = plan(sc, do_replay=False)
    sp_, g = r.space, r.goal
    feasible_scan = dense_lift_off(sp_, g)
    if not g.feasible:
        assert len(feasible_scan) == 0  # every reported infeasibility is real
        return
    assert sp_.is_valid(g.psi)
    assert np.abs(sp_.support_forces(g.psi)).max() < 1e-8 * sp_.weight
    if len(feasible_scan):
        assert g.work <= sp_.work(feasible_scan).min() * (1 + 1e-9)
    # the straight-line verdict agrees with dense sampling
    ts = np.linspace(0, 1, 2001)
    dense_ok = sp_.is_valid(ts[:, None] * g.psi).all()
    if r.straight.valid:
        assert dense_ok
    elif not dense_ok:
        first = ts[np.argmin(sp_.is_valid(ts[:, None] * g.psi))]
        assert r.straight.t_exit <= first + 1e-12
    if r.feasible:
        path = r.path.path
        for a, b in zip(path[:-1], path[1:]):
            assert check_segment(sp_, a, b).valid
        assert DirectModel(sc.build_object(), sp_).check_path(path, samples=25) == []
        assert dumps(untimed(plan(sc, do_replay=False).to_json())) == dumps(untimed(r.to_json()))


def issue_case(density=1420.0) -> fl.Scenario:
    """The goal the validity check once refused: a soft, thin ellipse 0.0762 x 0.0381 m on 58 nodes,
    wall 0.387 mm, E = 1e6, mu = kappa = 0.5, fingers at nodes 44 and 46 (its least-work goal
    sits on a cone edge where the constraint's terms are 1e4 times the weight, so the root
    evaluated at the rounded Psi fell to -3e-9 < -rtol)."""
    d = hollow_dict(object={"width": 0.0762, "height": 0.0381, "nodes": 58, "wall": 0.000387, "depth": 0.012},
                    material={"young": 1e6, "density": density},
                    grasp={"mu": 0.5, "kappa": 0.5, "fingers": [[-0.0381, 0.019], [0.0381, 0.019]]})
    base = fl.Scenario.from_dict(d)
    return base.replace(grasp={"fingers": [base.outline[44].tolist(), base.outline[46].tolist()]})


def assert_feasible_goals_are_valid(sc):
    from fingerlift.hollow.cspace import HollowCSpace

    g = sc.grasp
    space = HollowCSpace.build(sc.build_object(), sc.finger_nodes, sc.support_nodes, g.friction)
    for goal in (least_work_goal(space), straight_squeeze_goal(space)):
        if goal.feasible:
            assert space.is_valid(goal.psi), space.constraints(goal.psi)
            assert np.abs(space.support_forces(goal.psi)).max() < 1e-8 * space.weight


def test_the_issue_case_is_a_valid_goal():
    sc = issue_case()
    assert_feasible_goals_are_valid(sc)
    from fingerlift.hollow.cspace import HollowCSpace

    g = sc.grasp
    space = HollowCSpace.build(sc.build_object(), sc.finger_nodes, sc.support_nodes, g.friction)
    goal = least_work_goal(space)
    assert goal.feasible and 0 in goal.active  # on the cone edge: the case where round-off bites


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
@example(issue_case())
def test_every_feasible_goal_passes_is_valid(sc):
    assert_feasible_goals_are_valid(sc)


@pytest.mark.slow
@settings(max_examples=1500, deadline=None, derandomize=False, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
@example(issue_case())
@example(issue_case(1170.0))
def test_every_feasible_goal_passes_is_valid_fresh_seed(sc):
    """The same property with a fresh random seed every run (never derandomized)."""
    assert_feasible_goals_are_valid(sc)
