"""The least-work lift-off goal (eqs. 19-23) against dense scans of the lift-off line."""

import numpy as np
import pytest

from fingerlift.cspace import HollowCSpace
from fingerlift.goal import least_work_goal, straight_squeeze_goal
from fingerlift.motion import check_segment

from hollow_checker import DirectModel


def space_for(scenario, mu=None, kappa=None):
    g = scenario.spec.grasp
    return HollowCSpace.build(scenario.build_object(), scenario.finger_nodes, scenario.support_nodes,
                              g.mu if mu is None else mu, g.kappa if kappa is None else kappa)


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
