"""Planning under exact mechanics ([mechanics] model = "nonlinear") for hollow objects."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.hollow.exact import exact_grasp, nonlinear_report
from fingerlift.hollow.exact_edge import check_edge
from fingerlift.hollow.exact_plan import exact_goal, lift_off_family
from fingerlift.plan import plan

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"


@pytest.fixture(scope="module")
def nonlinear_plan():
    sc = fl.load_scenario(EXAMPLE).replace(mechanics={"model": "nonlinear"})
    return plan(sc, do_replay=False)


def test_exact_goal_is_the_least_work_valid_lift_off(nonlinear_plan):
    p = nonlinear_plan
    sp_ = p.space
    assert p.feasible
    psi = p.goal.psi
    assert 1e3 * psi == pytest.approx([7.8, 13.2, -7.8, 13.2], abs=0.05)  # the (7.8, 13.2, -7.8, 13.2) mm
    grasp = exact_grasp(p.scenario.build_object(), sp_)
    at = grasp.solve(psi)
    assert at.support_forces.sum() <= 1e-6 * sp_.weight  # it lifts
    # on the lift-off family: a little less squeeze leaves the narrowed cone, a little more costs more work
    s = psi[0]
    less, goal, more = lift_off_family(grasp, [s - 1e-4, s, s + 1e-4], sp_)
    assert less[3] < 0 <= goal[3] < 1e-6 and more[3] > 0
    assert more[2] > goal[2] > less[2]
    assert goal[2] == pytest.approx(p.goal.work, rel=1e-9)


def test_work_is_the_integral_of_the_finger_forces(nonlinear_plan):
    """W = Pi(goal) - Pi(rest) (the exact goal's work) equals the trapezoid integral of the exact
    finger forces along the straight squeeze: the model is conservative."""
    p = nonlinear_plan
    grasp = exact_grasp(p.scenario.build_object(), p.space)
    ts = np.linspace(0, 1, 201)
    states = [grasp.rest_state()]
    for t in ts[1:]:
        states.append(grasp.solve(t * p.goal.psi, states[-1]))
    F = np.array([s.finger_forces.ravel() for s in states])
    work = float(np.sum(0.5 * (F[1:] + F[:-1]) @ p.goal.psi) / (len(ts) - 1))
    assert work == pytest.approx(p.goal.work, rel=1e-4)


def test_nonlinear_plan_holds_under_a_dense_exact_replay(nonlinear_plan):
    p = nonlinear_plan
    data = p.to_json()
    r = data["nonlinear"]
    assert r["model"] == "nonlinear" and r["ok"] is True and r["lifts_at_goal"] is True
    assert data["straight"]["feasible"] is True  # the straight squeeze holds under exact mechanics
    dense = nonlinear_report(p.scenario.build_object(), p.space, p.path.path, model="nonlinear", states_per_segment=80)
    assert dense["min_cone_margin_deg"] >= -1e-6 and dense["lifts_at_goal"] is True
    assert dense["table_force_at_goal"] <= 1e-6 * p.space.weight
    assert dense["min_true_cone_margin_deg"] > 2.0


def test_edge_check_rejects_what_leaves_the_cone(ellipse_plan):
    """The linear goal, reached straight under exact mechanics, leaves the narrowed cone: the
    adaptive continuation stops there."""
    sp_ = ellipse_plan.space
    grasp = exact_grasp(ellipse_plan.scenario.build_object(), sp_)
    goal = exact_goal(grasp, sp_, ellipse_plan.goal.psi[0]).psi
    beyond = goal * np.array([0.8, 1.0, 0.8, 1.0])  # less squeeze at the same height: the forces tilt out
    edge = check_edge(grasp, sp_, np.zeros(4), beyond, grasp.rest_state())
    assert not edge.valid and 0 < edge.t_exit <= 1
    k = math.degrees(math.atan(sp_.kappa * sp_.mu))
    last = edge.states[-1]
    f, a = last.finger_forces, last.normals
    th = np.degrees(np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1))))
    assert (k - th).min() < 0


def test_unstable_rest_is_no_plan_with_a_reason():
    sc = fl.load_scenario(EXAMPLE).replace(mechanics={"model": "nonlinear"}, material={"young": 1.25e7})  # E/4
    p = plan(sc, do_replay=False)
    assert not p.feasible and "not stable" in p.reason
    data = p.to_json()
    assert data["feasible"] is False and data["nonlinear"]["rest_stable"] is False and data["nonlinear"]["ok"] is False


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(height=st.floats(0.35, 0.6), width=st.floats(0.12, 0.2))
def test_random_rings_exact_plans_lift_and_stay_in_their_cones(height, width):
    sc = fl.Scenario.from_dict({
        "name": "random-ring", "seed": 2,
        "object": {"kind": "hollow", "shape": "ellipse", "width": width, "height": 0.118, "nodes": 48,
                   "wall": 0.0018, "depth": 0.012},
        "material": {"young": 5e7, "poisson": 0.3, "density": 1000.0},
        "grasp": {"mu": 0.8, "kappa": 0.9, "fingers": [[-width / 2, height * 0.118], [width / 2, height * 0.118]]},
        "mechanics": {"model": "nonlinear"},
    })
    p = plan(sc, do_replay=False)
    assume(p.feasible)
    r = nonlinear_report(sc.build_object(), p.space, p.path.path, model="nonlinear", states_per_segment=40)
    assert r["lifts_at_goal"] and r["table_force_at_goal"] <= 1e-6 * p.space.weight
    assert r["min_cone_margin_deg"] >= -1e-6
