"""The least-work lift-off goal (eqs. 19-23) against dense scans of the lift-off line."""

import numpy as np
import pytest
from hollow_checker import DirectModel

from fingerlift.hollow.cspace import HollowCSpace
from fingerlift.hollow.goal import least_work_goal, straight_squeeze_goal
from fingerlift.hollow.motion import check_segment
from fingerlift.scenario import Friction


def space_for(scenario, mu=None, kappa=None):
    g = scenario.grasp
    return HollowCSpace.build(scenario.build_object(), scenario.finger_nodes, scenario.support_nodes,
                              Friction(g.mu if mu is None else mu, g.kappa if kappa is None else kappa))


def lift_off_scan(space, goal, n=20001, span=1.0):
    """Dense scan of Psi_c + beta V2: the betas whose states are valid, and their work.

    beta (m) runs over [-span, span] metres coarsely and over a tenth of it finely.
    """
    betas = np.sort(np.concatenate([np.linspace(-span, span, n), np.linspace(-span / 10, span / 10, n)]))
    psi = goal.psi_c + betas[:, None] * goal.v2
    ok = space.is_valid(psi)
    return betas[ok], space.work(psi[ok])


def test_goal_lifts_the_object_with_valid_forces(ellipse, ellipse_space):
    sp_ = ellipse_space
    g = least_work_goal(sp_)
    assert g.feasible
    assert np.abs(sp_.support_forces(g.psi)).max() < 1e-9 * sp_.weight
    assert sp_.is_valid(g.psi)
    assert abs(g.psi @ np.array([1.0, 0, 1, 0])) < 1e-12  # alpha = 0
    # the fingers carry the weight, checked by a direct solve
    f, s, _ = DirectModel(ellipse.build_object(), sp_).state(g.psi)
    assert f[:, 1].sum() == pytest.approx(sp_.weight, rel=1e-8)
    assert np.abs(s).max() < 1e-8 * sp_.weight
    assert g.work == pytest.approx(0.5 * g.psi @ sp_.C1 @ g.psi)


@pytest.mark.parametrize("mu,kappa", [(0.8, 0.9), (0.5, 1.0), (1.5, 0.5), (0.3, 1.0)])
def test_goal_is_no_worse_than_any_scanned_lift_off_state(ellipse, mu, kappa):
    sp_ = space_for(ellipse, mu, kappa)
    g = least_work_goal(sp_)
    betas, work = lift_off_scan(sp_, g, span=5.0)
    assert g.feasible == (len(betas) > 0)
    if g.feasible:
        assert g.work <= work.min() * (1 + 1e-9)
        assert any(lo - 1e-9 <= g.beta <= hi + 1e-9 for lo, hi in g.intervals)
        for b in betas[:: max(len(betas) // 50, 1)]:  # every scanned feasible beta is inside the intervals
            assert any(lo - 1e-9 <= b <= hi + 1e-9 for lo, hi in g.intervals)


def test_tiny_mu_is_infeasible_and_really_so(ellipse):
    sp_ = space_for(ellipse, mu=0.05)
    g = least_work_goal(sp_)
    assert not g.feasible and "friction" in g.reason
    betas, _ = lift_off_scan(sp_, g, n=40001, span=20.0)
    assert len(betas) == 0


def test_kappa_one_uses_the_full_cone_and_enlarges_the_feasible_set(ellipse):
    narrow = least_work_goal(space_for(ellipse, kappa=0.5))
    full = least_work_goal(space_for(ellipse, kappa=1.0))
    assert full.feasible and narrow.feasible
    assert full.work <= narrow.work
    width = lambda g: sum(hi - lo for lo, hi in g.intervals)  # noqa: E731
    assert width(full) > width(narrow)


def test_goal_on_a_cone_edge_is_active_and_exact(ellipse_space):
    sp_ = ellipse_space
    g = least_work_goal(sp_)
    assert g.active
    c = sp_.constraints(g.psi)
    assert np.all(np.abs(c[g.active]) < 1e-9)
    assert np.degrees(sp_.cone_margin(g.psi)).min() == pytest.approx(0, abs=1e-6)


def test_straight_squeeze_goal_is_reachable_straight_and_costs_more(ellipse_space):
    sp_ = ellipse_space
    g, s = least_work_goal(sp_), straight_squeeze_goal(sp_)
    assert s.feasible
    assert check_segment(sp_, np.zeros(4), s.psi).valid
    assert s.work >= g.work
    # dense scan: no cheaper lift-off state is reachable by a valid straight segment
    betas, work = lift_off_scan(sp_, g, n=801, span=0.1)
    cheaper = [b for b, w in zip(betas, work) if w < s.work * (1 - 1e-6)]
    for b in cheaper:
        assert not check_segment(sp_, np.zeros(4), g.psi_c + b * g.v2).valid


def test_fingers_near_the_supports(ellipse):
    fingers = [list(ellipse.outline[ellipse.support_nodes[0] - 2]), list(ellipse.outline[ellipse.support_nodes[1] + 2])]
    sc = ellipse.replace(grasp={"fingers": fingers})
    sp_ = space_for(sc)
    g = least_work_goal(sp_)
    betas, work = lift_off_scan(sp_, g, n=40001, span=5.0)
    assert g.feasible == (len(betas) > 0)
    if g.feasible:
        assert g.work <= work.min() * (1 + 1e-9)


# -- against a straightforward reference -------------------------------------------------------
def reference_roots(c0, c1, c2):
    """Real roots of c0 + c1 x + c2 x^2, row by row (negligible c2: linear; negligible c1 too: none)."""
    scale = max(abs(c0), abs(c1), abs(c2))
    if abs(c2) > 1e-13 * scale:
        disc = c1 * c1 - 4 * c2 * c0
        if disc < 0:
            return []
        q = -0.5 * (c1 + np.copysign(np.sqrt(disc), c1))
        return [q / c2] + ([c0 / q] if q != 0 else [])
    return [-c0 / c1] if abs(c1) > 1e-13 * scale else []


def reference_goal(space, straight: bool):
    """(feasible, psi, work, active, intervals) by the plainest route.

    The lift-off line from an SVD null space of C2 and a least-squares Psi_c; the polynomials in
    beta from the public constraint_polynomials (the least-work goal: the constraints along
    Psi_c + beta V2; the straight squeeze: also their slopes c1 = b . Psi at rest, linear in
    beta); candidates are the vertex and every root, each tested row by row; the feasible set
    from one test point per gap.
    """
    C2, J, C1 = space.C2, space.J, space.C1
    _, _, vt = np.linalg.svd(C2)
    null = vt[2:].T
    rest = null - np.outer(space.V1, space.V1 @ null)
    v2 = rest[:, np.argmax(np.linalg.norm(rest, axis=0))]
    v2 /= np.linalg.norm(v2)
    v2 = -v2 if v2[1] + v2[3] < 0 else v2
    psi_c = np.linalg.lstsq(C2, -J, rcond=None)[0]  # least norm
    poly = list(space.constraint_polynomials(psi_c, v2)[:6])
    if straight:
        slope = lambda d: space.constraint_polynomials(np.zeros(4), d)[:6, 1]  # noqa: E731
        lin = np.column_stack([slope(psi_c), slope(v2), np.zeros(6)])
        poly = [row for pair in zip(lin, poly) for row in pair]
    work = lambda b: 0.5 * (psi_c + b * v2) @ C1 @ (psi_c + b * v2)  # noqa: E731
    ok = lambda b: all(c0 + b * (c1 + b * c2) >= -space.rtol for c0, c1, c2 in poly)  # noqa: E731
    roots = sorted({r for c in poly for r in reference_roots(*c)})
    w2, w1 = 0.5 * v2 @ C1 @ v2, psi_c @ C1 @ v2
    feasible = [b for b in [-w1 / (2 * w2)] + roots if ok(b)]
    far = 1e3 * max([1.0] + [abs(r) for r in roots])
    edges = [-np.inf] + roots + [np.inf]
    intervals = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        mid = 0.5 * (lo + hi) if np.isfinite(lo) and np.isfinite(hi) else (hi - far if np.isfinite(hi) else
                                                                             lo + far if np.isfinite(lo) else 0.0)
        if ok(mid):
            intervals = intervals[:-1] + [(intervals[-1][0], hi)] if intervals and intervals[-1][1] == lo else \
                intervals + [(lo, hi)]
    if not feasible:
        return False, None, None, [], intervals
    beta = min(feasible, key=work)
    values = [c0 + beta * (c1 + beta * c2) for c0, c1, c2 in poly]
    return True, psi_c + beta * v2, work(beta), [j for j, v in enumerate(values) if abs(v) <= 1e3 * space.rtol], \
        intervals


def many_spaces(obj, supports, count, seed=0):
    from fingerlift.hollow.cspace import PreparedRing

    pre = PreparedRing.of(obj, supports)
    free = [i for i in range(obj.n) if i not in supports]
    rng = np.random.default_rng(seed)
    pairs = [tuple(int(x) for x in rng.choice(free, 2, replace=False)) for _ in range(count)]
    pairs += [(s + 1, s + 2) for s in supports if s + 2 < obj.n] + [(free[5], free[6])]
    return [HollowCSpace.build(obj, p, supports, Friction(0.8, 0.9), prepared=pre) for p in pairs]


@pytest.mark.parametrize("ring", ["ellipse", "circle"])
def test_goals_equal_a_straightforward_reference(ring, ellipse):
    from conftest import circle_ring

    if ring == "ellipse":
        obj, supports = ellipse.build_object(), ellipse.support_nodes
    else:
        obj, supports = circle_ring(24), (17, 19)
    n_feasible = 0
    for sp_ in many_spaces(obj, supports, 150):
        for goal_fn, straight in ((least_work_goal, False), (straight_squeeze_goal, True)):
            g = goal_fn(sp_)
            feasible, psi, work, active, intervals = reference_goal(sp_, straight)
            assert g.feasible == feasible, sp_.fingers
            wide = lambda ivs: [(a, b) for a, b in ivs if b - a > 1e-9 * max(abs(a), abs(b))]  # noqa: E731
            assert len(wide(g.intervals)) == len(wide(intervals))  # slivers narrower are round-off
            for (a, b), (c, d) in zip(wide(g.intervals), wide(intervals)):
                assert a == pytest.approx(c, rel=1e-9) and b == pytest.approx(d, rel=1e-9)
            if feasible:
                n_feasible += 1
                assert np.abs(g.psi - psi).max() <= 1e-9 * np.abs(psi).max(), sp_.fingers
                assert g.work == pytest.approx(work, rel=1e-9)
                assert g.active == active
    assert n_feasible > 50


def test_straight_squeeze_whose_slopes_exclude_each_other_is_infeasible(ellipse):
    """Fingers on nodes 69 and 75: along t Psi(beta) the first cone constraint of finger 1 starts
    rising only for beta <= 0.03077 m and the second only for beta >= 0.03094 m, so no straight
    squeeze from rest lifts validly. (Interpolating the slopes in beta, as an earlier version did,
    gave them a round-off curvature of 1e-12 and a spurious goal at beta = 1.7e12 m.)"""
    from fingerlift.hollow.cspace import PreparedRing

    obj, supports = ellipse.build_object(), ellipse.support_nodes
    sp_ = HollowCSpace.build(obj, (69, 75), supports, Friction(0.8, 0.9), prepared=PreparedRing.of(obj, supports))
    g = straight_squeeze_goal(sp_)
    assert not g.feasible and least_work_goal(sp_).feasible
    slopes = sp_.lift_off_polynomials[2]
    b1, b2 = -slopes[0, 0] / slopes[0, 1], -slopes[1, 0] / slopes[1, 1]
    assert slopes[0, 1] < 0 < slopes[1, 1] and b1 < b2  # c1_0 >= 0 iff beta <= b1, c1_1 >= 0 iff beta >= b2
    for beta in np.concatenate([np.linspace(b1 - 1e-3, b2 + 1e-3, 41), [-1e12, 1.65e12]]):
        assert not check_segment(sp_, np.zeros(4), g.psi_c + beta * g.v2).valid


def test_goals_on_the_held_model_equal_those_on_the_condensation(ellipse):
    from fingerlift.hollow.cspace import PreparedRing

    obj, supports = ellipse.build_object(), ellipse.support_nodes
    pre = PreparedRing.of(obj, supports)
    rng = np.random.default_rng(3)
    free = [i for i in range(obj.n) if i not in supports]
    for pair in [tuple(int(x) for x in rng.choice(free, 2, replace=False)) for _ in range(60)]:
        new = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre)
        ref = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre, reference=True)
        for goal_fn in (least_work_goal, straight_squeeze_goal):
            a, b = goal_fn(new), goal_fn(ref)
            assert a.feasible == b.feasible and a.active == b.active
            if a.feasible:  # the models differ by ~4e-9 in J (the condensation's round-off), Psi* follows J
                assert np.abs(a.psi - b.psi).max() <= 1e-8 * np.abs(b.psi).max()
                assert a.work == pytest.approx(b.work, rel=1e-8)
