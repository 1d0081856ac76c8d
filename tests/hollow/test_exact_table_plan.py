"""Planning under exact mechanics with every node a unilateral table contact
([mechanics] model = "nonlinear", table = "nodes"; fingerlift.hollow.exact_plan).

The plans are re-checked independently: the exact ring is rebuilt with its rest state found from
another start contact set (every node within 1e-3 of the size of the lowest), every state the
planner accepted is solved again by continuation from that rest state along the plan's own dense
replay, and 200 states per segment are checked plainly (heights of every node, table forces,
the angle between each finger force and its deformed inward normal written out here).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.fem.exact_grasp import exact_table_grasp
from fingerlift.fem.exact_ring import ExactRing
from fingerlift.hollow.exact_edge import check_edge

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DENSE = 200  # states per segment
CONE_TOL_DEG = 1e-6  # an accepted state: inside the narrowed cone up to round-off
BETWEEN_TOL_DEG = 0.05  # between accepted states the margins are an estimate of this order


def plain_margins(state, mu, kappa, weight):
    """Narrowed-cone margins (deg) of both fingers, NaN for a finger without force."""
    out = np.full(2, np.nan)
    for i in range(2):
        f, a = state.finger_forces[i], state.normals[i]
        if math.hypot(*f) > 1e-9 * weight:
            th = math.atan2(f[0] * a[1] - f[1] * a[0], f[0] * a[0] + f[1] * a[1])
            out[i] = math.degrees(math.atan(kappa * mu) - abs(th))
    return out


def independent_grasp(obj, fingers):
    """The exact ring with every node on the table, its rest found from another start: the two
    outermost of the reference's lowest nodes (within 1e-3 of the size of the lowest)."""
    y, x = obj.nodes[:, 1], obj.nodes[:, 0]
    size = float(np.ptp(obj.nodes, axis=0).max())
    low = [i for i in np.flatnonzero(y <= y.min() + 1e-3 * size) if i not in fingers]
    start = [low[int(np.argmin(x[low]))], low[int(np.argmax(x[low]))]]
    return exact_table_grasp(ExactRing.from_object(obj), fingers, start, max_rounds=40)


def recheck(plan):
    """Every accepted state and a dense replay of ``plan`` against the independent grasp.

    Returns (least narrowed margin over the accepted states, over the dense replay) in degrees."""
    sc = plan.scenario
    g = sc.grasp
    obj = sc.build_object()
    fingers = tuple(sc.finger_nodes)
    ind = independent_grasp(obj, fingers)
    size, W = ind.ring.size, ind.ring.weight
    from fingerlift.hollow.exact import exact_grasp

    mine = exact_grasp(obj, plan.space, plan.table.rest.table_nodes)  # the planner's grasp
    assert np.array_equal(mine.rest.support_forces > 0, ind.rest.support_forces > 0)  # the same rest contacts
    assert np.abs(mine.rest.positions - ind.rest.positions).max() <= 1e-9 * size
    path = np.asarray(plan.waypoints, float)

    def check_state(st, tol):
        assert st.positions[:, 1].min() >= -1e-9 * size  # no node below the table
        assert st.support_forces.min() >= -1e-9 * W  # no table force pulls
        m = plain_margins(st, g.mu, g.kappa, W)
        if not np.isnan(m).all():
            assert np.nanmin(m) >= -tol
            return float(np.nanmin(m))
        return math.inf

    # the accepted states, as the planner's edge check follows the path, each solved again independently
    accepted, state, warm = math.inf, mine.rest_state(), ind.rest_state()
    for a, b in zip(path[:-1], path[1:]):
        edge = check_edge(mine, plan.space, a, b, state)
        assert edge.valid
        for st in edge.states:
            again = ind.solve(st.psi, warm)
            assert np.abs(again.positions - st.positions).max() <= 1e-9 * size
            assert np.abs(again.finger_forces - st.finger_forces).max() <= 1e-6 * W
            accepted = min(accepted, check_state(again, CONE_TOL_DEG))
            warm = again
        state = edge.states[-1]
    # the goal: the last table node has left (nothing on the table), one or two nodes just touch
    assert warm.support_forces.sum() <= 1e-6 * W
    assert abs(warm.positions[:, 1].min()) <= 1e-9 * size
    # a dense replay of independent solves (continuation from the independent rest)
    dense, st = math.inf, ind.rest_state()
    for a, b in zip(path[:-1], path[1:]):
        for t in np.linspace(0.0, 1.0, DENSE)[1:]:
            st = ind.solve(a + t * (b - a), st)
            dense = min(dense, check_state(st, BETWEEN_TOL_DEG))
    return accepted, dense


def soft_scenario(name):
    """The soft box (E = 10 MPa, a flat bottom) or the example ellipse at E = 20 MPa (a soft ring
    whose rounded bottom rests on a patch), planned under exact mechanics with every node on the table."""
    if name == "soft box":
        sc = fl.load_scenario(EXAMPLES / "box_hollow_soft.toml")
        assert sc.spec.mechanics.table == "nodes"
    else:
        sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").replace(material={"young": 2e7})
    return sc.replace(mechanics={"model": "nonlinear", "table": "nodes"})


@pytest.mark.parametrize("name", ["soft box", "soft ellipse"])
def test_soft_exact_plan_with_every_node_on_the_table(name):
    """A soft object under exact mechanics with every node on the table: a plan, or a refusal
    naming the physical cause; a plan's every accepted state holds in an independent re-check
    (every node on or above the table within 1e-9 of the size, no table force pulling, both
    forces in their narrowed cones) and its dense replay keeps every node above the table;
    plan.json says where the path came from and carries the trust report."""
    p = fl.plan(soft_scenario(name), seed=1)
    if not p.feasible:
        assert p.path is None and any(w in p.reason for w in ("narrowed cone", "not stable", "below the table",
                                                               "no path valid under exact mechanics"))
        return
    data = p.to_json()
    assert data["found_by"] in ("straight", "retargeted", "tree") and data["found_by"] == p.found_by
    assert data["table"]["goal_contacts"] and len(data["table"]["goal_contacts"]) <= 2
    r = data["nonlinear"]
    assert r["model"] == "nonlinear" and r["table"] == "nodes"
    assert r["ok"] is True and r["lifts_at_goal"] is True
    assert r["max_penetration"] <= 1e-9 * p.space.size
    accepted, dense = recheck(p)
    assert accepted >= -CONE_TOL_DEG and dense >= -BETWEEN_TOL_DEG


def test_a_two_support_plan_with_a_node_through_the_table_does_not_hold():
    """The paper's two-support model cannot see the soft box's flat bottom sag through the table:
    its exact plan exists, but its trust report measures the deepest node (an independent look at
    the exact states' heights), is not ``ok`` and does not call the plan "holds", and its warning
    names the penetration in mm and advises ``table = "nodes"``."""
    sc = fl.load_scenario(EXAMPLES / "box_hollow_soft.toml").replace(mechanics={"model": "nonlinear",
                                                                                   "table": "supports"})
    p = fl.plan(sc, seed=1)
    assert p.feasible
    r = p.to_json()["nonlinear"]
    assert r["max_penetration"] > 1e-3 * p.space.size  # millimetres, not round-off
    assert r["ok"] is False and r["verdict"] != "holds"
    assert f"{1e3 * r['max_penetration']:.2g} mm below the table" in r["warning"]
    assert 'table = "nodes"' in r["warning"]


@pytest.mark.parametrize("placement", [None, (5, 70)])
def test_stiff_ring_exact_plan_is_the_two_support_plan(placement):
    """The paper's ellipse (stiff, resting on its two supports, no third node touches), and the
    example ellipse held at an asymmetric placement (its lift-off state tilted): the exact plan
    with every node on the table is the two-support exact plan, to the precision of the goal's
    refinement (the squeeze to 1e-9 of the size: both searches end on the same cone boundary,
    their last regula falsi steps may differ by round-off; on the paper's ellipse they agree to
    1e-13 m)."""
    if placement is None:
        sc = fl.load_scenario(EXAMPLES / "paper_fig3.toml").replace(mechanics={"model": "nonlinear"})
    else:
        from fingerlift.sweep.placements import placement_scenario

        sc = placement_scenario(fl.load_scenario(EXAMPLES / "ellipse_hollow.toml"), placement).replace(
            mechanics={"model": "nonlinear"})
    a = fl.plan(sc, seed=1, do_replay=False)
    b = fl.plan(sc.replace(mechanics={"table": "nodes"}), seed=1, do_replay=False)
    assert a.feasible and b.feasible
    size = a.space.size
    assert b.table.rest.table_nodes.tolist() == sorted(a.space.supports)
    assert sorted(b.goal.active) == sorted(a.space.supports)  # the two supports are the last to leave
    assert np.abs(a.goal.psi - b.goal.psi).max() <= 2e-9 * size
    assert abs(a.goal.work - b.goal.work) <= 1e-6 * a.goal.work  # (dW/ds times the squeeze difference)
    assert a.found_by == b.found_by
    assert a.waypoints.shape == b.waypoints.shape and np.abs(a.waypoints - b.waypoints).max() <= 2e-9 * size
    ra, rb = a.nonlinear_report(), b.nonlinear_report()
    assert rb["table"] == "nodes" and ra["ok"] and rb["ok"]
    assert abs(ra["min_cone_margin_deg"] - rb["min_cone_margin_deg"]) <= 1e-6


def _work(grasp, state):
    """W (J) of a hanging state lowered onto the table: Pi of the lowered state minus Pi at rest."""
    ring = grasp.ring
    u = state.displacement.copy()
    u[:, 1] -= state.positions[list(grasp.supports), 1].min()
    return ring.potential(u.ravel()) - ring.potential(grasp.rest.displacement.ravel())


def _exact_goal(sc):
    from fingerlift.hollow.cspace import HollowCSpace
    from fingerlift.hollow.exact import exact_grasp
    from fingerlift.hollow.exact_plan import exact_table_goal
    from fingerlift.hollow.table import TableSpace

    g = sc.grasp
    obj, space = sc.build_object(), HollowCSpace.of(sc)
    table = TableSpace.build(obj, sc.finger_nodes, g.friction)
    grasp = exact_grasp(obj, space, table.rest.table_nodes)
    linear = table.goal()
    return grasp, space, exact_table_goal(grasp, space, linear.psi[0], [space.supports, linear.active])


@pytest.mark.parametrize("name", ["soft box", "soft ellipse"])
def test_exact_goal_needs_the_least_work_of_its_neighbours(name):
    """The exact goal with every node on the table is an exact lift-off state (hanging, its
    lowest node on the table) with both forces in their narrowed cones, and no lift-off state
    near it (squeeze +-2e-3 and tilt +-4e-3 of the size, each hanging state lowered until its
    lowest node touches) that keeps both forces in their narrowed cones needs less work."""
    grasp, space, goal = _exact_goal(soft_scenario(name))
    assert goal.feasible
    s0, tau0 = goal.psi[0], goal.psi[3] - goal.psi[1]
    base = grasp.hang(np.array([s0, 0.0, -s0, tau0]))
    size = grasp.ring.size
    assert abs(_work(grasp, base) - goal.work) <= 1e-9 * goal.work
    assert abs(base.positions[list(goal.touching), 1] + goal.psi[1]).max() <= 1e-9 * size  # they touch
    assert np.nanmin(plain_margins(base, space.mu, space.kappa, space.weight)) >= -CONE_TOL_DEG
    for ds in np.array([-2e-3, -1e-3, 0.0, 1e-3, 2e-3]) * size:
        for dt in np.array([-4e-3, -1e-3, 0.0, 1e-3, 4e-3]) * size:
            st = grasp.hang(np.array([s0 + ds, 0.0, -(s0 + ds), tau0 + dt]), base)
            if np.nanmin(plain_margins(st, space.mu, space.kappa, space.weight)) >= 0:
                assert _work(grasp, st) >= goal.work * (1 - 1e-9)


def test_the_lift_off_nodes_change_with_the_squeeze():
    """Along the soft box's family of exact lift-off states the hanging box without squeeze
    touches at the two ends of its flat bottom, and squeezed at the middle of its bulging bottom
    (the goal's touching node); on the paper's stiff ellipse the touching nodes are its two
    supports, levelled (a kink of the work in the tilt whose one-sided slopes straddle zero)."""
    from fingerlift.hollow.exact_plan import lift_off_family

    grasp, space, goal = _exact_goal(soft_scenario("soft box"))
    fam = lift_off_family(grasp, [0.0, 0.5 * goal.psi[0], goal.psi[0]], space)
    x = grasp.ring.nodes[:, 0]
    ends = fam[0][6]
    assert len(ends) == 2 and x[ends[0]] * x[ends[1]] < 0 and min(abs(x[list(ends)])) >= 0.3 * grasp.ring.size
    assert len(goal.touching) == 1 and abs(x[goal.touching[0]]) <= 0.05 * grasp.ring.size
    assert fam[2][6] == goal.touching
    sc = fl.load_scenario(EXAMPLES / "paper_fig3.toml").replace(mechanics={"table": "nodes"})
    grasp, space, goal = _exact_goal(sc)
    assert goal.touching == tuple(sorted(space.supports))


@pytest.mark.slow  # (four random rings planned under exact mechanics and re-checked densely: ~1 min)
def test_property_exact_plans_with_every_node_on_the_table_hold():
    """Random rings, soft and stiff: an exact plan with every node on the table passes the
    independent re-check (every accepted state, and 200 states per segment: no node below the
    table by more than 1e-9 of the size, the cones held); a refusal names a physical cause."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    @settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(aspect=st.floats(0.6, 1.5), log_young=st.floats(7.0, 9.0))
    def check(aspect, log_young):
        sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").replace(
            object={"width": 0.1, "height": 0.1 * aspect, "nodes": 48}, material={"young": 10.0**log_young},
            grasp={"fingers": [[-0.05, 0.05 * aspect], [0.05, 0.05 * aspect]]},
            mechanics={"model": "nonlinear", "table": "nodes"}, planner={"max_iterations": 300})
        p = fl.plan(sc, seed=1, do_replay=False)
        if not p.feasible:
            assert p.reason and p.path is None
            return
        accepted, dense = recheck(p)
        assert accepted >= -CONE_TOL_DEG and dense >= -BETWEEN_TOL_DEG

    check()
