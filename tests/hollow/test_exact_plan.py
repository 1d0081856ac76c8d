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


def test_found_by_names_the_exact_path_source(nonlinear_plan):
    """An exact-model plan says which candidate held: the straight squeeze when it is valid under
    exact mechanics, else the re-targeted linear path (two or more segments) or the tree."""
    p = nonlinear_plan
    assert p.feasible
    assert p.found_by == p.to_json()["found_by"]
    if p.straight is not None and p.straight.valid:
        assert p.found_by == "straight" and len(p.path.path) == 2
    else:
        assert p.found_by in ("retargeted", "tree") and len(p.path.path) > 2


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
    beyond = goal * np.array([1.0, 1.2, 1.0, 1.2])  # more lift at the same squeeze: the forces tilt out
    edge = check_edge(grasp, sp_, np.zeros(4), beyond, grasp.rest_state())
    assert not edge.valid and 0 < edge.t_exit <= 1
    # less squeeze at the same height leaves at once: the start cone's limit margin is negative
    at_once = check_edge(grasp, sp_, np.zeros(4), goal * np.array([0.8, 1.0, 0.8, 1.0]), grasp.rest_state())
    assert not at_once.valid and at_once.t_exit == 0.0 and at_once.solves == 0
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


def test_edge_continuation_keeps_its_prediction_error_within_the_tolerance(nonlinear_plan):
    """On the example's straight squeeze: re-solved independently at every step's midpoint, the
    cone margins lie within the tolerance of the chord through the step's accepted end states
    (the step control's estimate), and a tighter tolerance takes more steps."""
    from fingerlift.hollow.exact_edge import ANGLE_TOL, check_edge

    p = nonlinear_plan
    sp_ = p.space
    grasp = exact_grasp(p.scenario.build_object(), sp_)
    goal = p.goal.psi
    edge = check_edge(grasp, sp_, np.zeros(4), goal, grasp.rest_state())
    assert edge.valid and edge.unresolved == 0 and edge.ts[-1] == pytest.approx(1.0)
    k = math.atan(sp_.kappa * sp_.mu)

    def margins(state):
        f, a = state.finger_forces, state.normals
        return k - np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))

    ts = [0.0] + edge.ts
    states = [grasp.rest_state()] + edge.states
    worst = 0.0
    for i in range(1, len(ts) - 1):  # from the second step on (the first starts without force)
        mid = grasp.solve(0.5 * (ts[i] + ts[i + 1]) * goal, states[i])
        chord = 0.5 * (margins(states[i]) + margins(states[i + 1]))
        worst = max(worst, float(np.abs(margins(mid) - chord).max()))
        assert margins(mid).min() >= -1e-8
    assert worst <= ANGLE_TOL
    tight = check_edge(grasp, sp_, np.zeros(4), goal, grasp.rest_state(), angle_tol=ANGLE_TOL / 8)
    assert tight.valid and len(tight.ts) > len(edge.ts)


def test_edge_exit_brackets_the_first_crossing(ellipse_plan):
    """A failing edge's exit: the state before it is inside the narrowed cone, the exit state
    outside, and a bisection on independent solves finds the crossing between them."""
    from fingerlift.hollow.exact_edge import check_edge

    sp_ = ellipse_plan.space
    grasp = exact_grasp(ellipse_plan.scenario.build_object(), sp_)
    goal = exact_goal(grasp, sp_, ellipse_plan.goal.psi[0]).psi
    beyond = goal * np.array([1.0, 1.2, 1.0, 1.2])
    edge = check_edge(grasp, sp_, np.zeros(4), beyond, grasp.rest_state())
    assert not edge.valid and 0 < edge.t_valid < edge.t_exit
    k = math.atan(sp_.kappa * sp_.mu)

    def least(t, start):
        s = grasp.solve(t * beyond, start)
        f, a = s.finger_forces, s.normals
        return float((k - np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))).min()), s

    lo, hi = edge.t_valid, edge.t_exit
    m_lo, s_lo = least(lo, edge.last_valid)
    assert m_lo >= -1e-8 and least(hi, s_lo)[0] < 0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        m, s = least(mid, s_lo)
        lo, hi, s_lo = (mid, hi, s) if m >= 0 else (lo, mid, s_lo)
    assert edge.t_valid <= lo <= edge.t_exit


@pytest.fixture(scope="module")
def tree_plan():
    """A placement of the example where the exact straight squeeze and the linear path re-targeted
    both fail but the exact goal is feasible: the tree search under exact mechanics plans it."""
    from fingerlift.sweep.placements import placement_scenario, trial_seed

    base = fl.load_scenario(EXAMPLE).replace(mechanics={"model": "nonlinear"}, planner={"max_iterations": 200})
    sc = placement_scenario(base, (18, 102))
    return plan(sc, trial_seed(base, (18, 102), 0), do_replay=False)


def test_tree_search_plans_where_straight_and_linear_paths_fail(tree_plan):
    from fingerlift.hollow.exact_edge import check_edge

    p = tree_plan
    assert p.feasible and p.straight is not None and not p.straight.valid
    assert p.found_by == "tree" and p.to_json()["found_by"] == "tree"
    assert p.path.iterations > 0 and len(p.path.path) > 2
    grasp = exact_grasp(p.scenario.build_object(), p.space)
    # every edge valid under exact mechanics, followed again from the state the path reaches
    state = grasp.rest_state()
    for a, b in zip(p.path.path[:-1], p.path.path[1:]):
        edge = check_edge(grasp, p.space, a, b, state)
        assert edge.valid
        state = edge.states[-1]
    # and a dense fixed-step replay (no adaptivity) agrees: it lifts and stays in the cones
    dense = nonlinear_report(p.scenario.build_object(), p.space, p.path.path, model="nonlinear", states_per_segment=80)
    assert dense["ok"] is True and dense["table_force_at_goal"] <= 1e-6 * p.space.weight
    assert dense["min_cone_margin_deg"] >= -1e-6


@pytest.mark.slow
def test_tree_search_is_reproducible_and_draws_only_from_its_generator(tree_plan):
    from fingerlift.hollow.exact_tree import tree_search

    p = tree_plan
    grasp = exact_grasp(p.scenario.build_object(), p.space)
    runs = [tree_search(grasp, p.space, p.goal.psi, p.scenario.spec.planner, np.random.default_rng(7), 12)
            for _ in range(2)]
    assert runs[0].success == runs[1].success and runs[0].iterations == runs[1].iterations
    assert np.array_equal(runs[0].rrt_path, runs[1].rrt_path)


def test_project_is_the_nearest_motion_in_the_linearized_cone():
    from fingerlift.hollow.exact_tree import project

    rng = np.random.default_rng(3)
    for _ in range(50):
        G, h, delta = rng.normal(size=(2, 3)), rng.normal(size=2) * 0.1, rng.normal(size=3)
        d = project(G, h, delta)
        assert d is not None and np.all(G @ d >= h - 1e-9)
        # no feasible point nearer: random feasible points are farther away
        pts = delta + rng.normal(size=(2000, 3))
        ok = np.all(pts @ G.T >= h, axis=1)
        if ok.any():
            assert np.linalg.norm(pts[ok] - delta, axis=1).min() >= np.linalg.norm(d - delta) - 1e-9


@pytest.mark.parametrize("pair", [None, (12, 108), (42, 84)])  # the example's own fingers, two sweep placements
def test_the_goal_search_step_bound_leaves_normal_goals_unchanged(monkeypatch, pair):
    """HANG_STEPS only cuts short a family that is not being followed: where the exact goal exists,
    the bound changes nothing (the same goal, bit for bit, as with the old 2000 steps)."""
    import fingerlift.hollow.exact_plan as ep
    from fingerlift.hollow.cspace import HollowCSpace
    from fingerlift.hollow.goal import least_work_goal
    from fingerlift.sweep.placements import placement_scenario

    sc = fl.load_scenario(EXAMPLE)
    if pair is not None:
        sc = placement_scenario(sc, pair)
    sp_ = HollowCSpace.of(sc)
    hint = float(least_work_goal(sp_).psi[0])
    bounded = exact_goal(exact_grasp(sc.build_object(), sp_), sp_, hint)  # a fresh ring each: its caches start alike
    monkeypatch.setattr(ep, "HANG_STEPS", 2000)
    unbounded = exact_goal(exact_grasp(sc.build_object(), sp_), sp_, hint)
    assert bounded.feasible and unbounded.feasible
    assert np.array_equal(bounded.psi, unbounded.psi) and bounded.work == unbounded.work


def test_constraint_rates_are_the_derivatives_of_the_constraint_values(nonlinear_plan):
    """The rates that drive the step control (the cone margins' and the support forces' along the
    motion, from the tangent of the equilibrium path) equal central differences of the values at
    independent exact solves a little before and after; mid-squeeze, both fingers pushing."""
    from fingerlift.hollow.exact_edge import constraint_values

    p = nonlinear_plan
    sp_ = p.space
    grasp = exact_grasp(p.scenario.build_object(), sp_)
    d = p.goal.psi
    at = grasp.solve(0.5 * d)
    m, dm, s, ds = constraint_values(grasp, at, d, sp_)
    assert np.all(np.isfinite(m)) and np.abs(at.finger_forces).max() > 1e-3 * sp_.weight
    eps = 1e-5
    after = constraint_values(grasp, grasp.solve((0.5 + eps) * d, at), d, sp_)
    before = constraint_values(grasp, grasp.solve((0.5 - eps) * d, at), d, sp_)
    fd_m = (after[0] - before[0]) / (2 * eps)
    fd_s = (after[2] - before[2]) / (2 * eps)
    assert dm == pytest.approx(fd_m, rel=1e-4, abs=1e-6 * np.abs(fd_m).max())
    assert ds == pytest.approx(fd_s, rel=1e-4, abs=1e-6 * sp_.weight)


def test_steps_forced_at_the_smallest_step_are_counted_unresolved(nonlinear_plan):
    """From rest the margins are predicted constant over the first step; with a tolerance a quarter
    of that prediction's error at the smallest step (from independent solves), the first step is
    accepted at MIN_STEP although it misses the tolerance, and counted: 1 <= unresolved, and no
    more than the steps taken at MIN_STEP."""
    from fingerlift.hollow.exact_edge import MIN_STEP, check_edge, constraint_values

    p = nonlinear_plan
    sp_ = p.space
    grasp = exact_grasp(p.scenario.build_object(), sp_)
    goal, rest = p.goal.psi, grasp.rest_state()
    k = math.atan(sp_.kappa * sp_.mu)
    first = grasp.solve(MIN_STEP * goal, rest)
    f, a = first.finger_forces, first.normals
    m1 = k - np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))
    err = float(np.abs(m1 - constraint_values(grasp, rest, goal, sp_)[0]).max())
    assert err > 0
    edge = check_edge(grasp, sp_, np.zeros(4), goal, rest, angle_tol=err / 4)
    steps = np.diff([0.0] + edge.ts)
    assert edge.valid and steps[0] == pytest.approx(MIN_STEP, rel=1e-9)
    assert 1 <= edge.unresolved <= int(np.sum(np.isclose(steps, MIN_STEP, rtol=1e-9)))


def test_a_cone_exit_between_two_computed_states_is_found_by_the_steps_quadratic(nonlinear_plan):
    """With tolerances so loose that the continuation takes its largest steps, a motion on which
    finger 1's force tilts out of its narrowed cone and back within one step (dense independent
    solves show it; every state the check computes lies inside) is still rejected: the quadratic
    through the step's start value, start rate and end value dips out of the cone (the module's
    guarantee), so the exit lies in the rejected step."""
    from fingerlift.hollow.cspace import HollowCSpace
    from fingerlift.hollow.exact_edge import check_edge

    p = nonlinear_plan
    grasp = exact_grasp(p.scenario.build_object(), p.space)
    goal = p.goal.psi
    a, b = goal * np.array([1.789, 0.845, 1.179, 0.049]), goal * np.array([1.347, 1.838, 1.654, 1.771])

    def tilt(state):  # |angle(f_i, N_i)| (rad)
        f, n = state.finger_forces, state.normals
        return np.abs(np.arctan2(f[:, 0] * n[:, 1] - f[:, 1] * n[:, 0], (f * n).sum(axis=1)))

    ts, state, tilts = np.linspace(0.0, 1.0, 401), grasp.solve(a), []
    for t in ts:
        state = grasp.solve(a + t * (b - a), state)
        tilts.append(tilt(state))
    tilts = np.array(tilts)
    worst = int(np.argmax(tilts.max(axis=1)))
    assert 0 < worst < len(ts) - 1
    limit = tilts.max() - 2e-3  # a narrowed cone the worst state leaves by 2e-3 rad (0.11 deg)
    space = HollowCSpace.of(p.scenario.replace(grasp={"kappa": math.tan(limit) / p.space.mu}))
    edge = check_edge(grasp, space, a, b, grasp.solve(a), angle_tol=1.0, force_rtol=1e3)
    assert min(float((limit - tilt(s)).min()) for s in edge.states) > 0  # no computed state is outside
    assert not edge.valid and edge.t_valid < ts[worst] < edge.t_exit
