"""Audit: the C-space's constraints carry the physics they claim (table, cone width, cone side)."""

import numpy as np
import pytest
from hollow_checker import DirectModel

from fingerlift.hollow.goal import least_work_goal


def test_states_where_the_table_would_pull_are_invalid(ellipse, ellipse_space):
    sp_ = ellipse_space
    rng = np.random.default_rng(7)
    psi = rng.uniform(-0.02, 0.03, (20000, 4))
    c = sp_.constraints(psi)
    cones_ok = np.all(c[:, :6] >= 0, axis=1)
    pulls = sp_.support_forces(psi).min(axis=1) < -1e-6 * sp_.weight
    witnesses = psi[cones_ok & pulls]
    assert len(witnesses) > 10  # friction alone would accept these states
    assert not np.any(sp_.is_valid(witnesses))
    # independently: the direct FEM solve sees the table pulling at those states
    direct = DirectModel(ellipse.build_object(), sp_)
    for p in witnesses[:3]:
        assert direct.state(p)[1].min() < 0
        assert direct.violation(p) is not None


def test_goal_force_sits_on_the_cone_narrowed_by_kappa(ellipse, ellipse_space):
    g = ellipse.spec.grasp
    goal = least_work_goal(ellipse_space)
    _, _, N = DirectModel(ellipse.build_object(), ellipse_space).state(goal.psi)
    f = ellipse_space.finger_forces(goal.psi)
    theta = np.arctan2(f[:, 0] * N[:, 1] - f[:, 1] * N[:, 0], np.einsum("ki,ki->k", f, N))
    # the least-work lift-off presses against the narrowed cone: atan(kappa mu), not atan(mu)
    assert np.abs(theta).max() == pytest.approx(np.arctan(g.kappa * g.mu), abs=1e-6)


def test_constraint_order_matches_the_side_of_the_cone(ellipse_space):
    # documented order per finger: (k a.f - f x a, k a.f + f x a, a.f); with theta = atan2(f x a, f.a)
    # a pushing force that leaves on the positive-theta side violates the first only, on the other side the second only
    sp_ = ellipse_space
    rng = np.random.default_rng(8)
    psi = rng.uniform(-0.02, 0.02, (5000, 4))
    theta, c = sp_.angles(psi), sp_.constraints(psi)
    edge = np.arctan(sp_.k)
    for k in range(2):
        push = np.abs(theta[:, k]) < np.pi / 2 - 1e-3  # the force pushes: a.f > 0
        pos, neg = push & (theta[:, k] > edge + 1e-3), push & (theta[:, k] < -edge - 1e-3)
        assert pos.sum() > 10 and neg.sum() > 10
        assert np.all(c[pos, 3 * k] < 0) and np.all(c[pos, 3 * k + 1] > 0)
        assert np.all(c[neg, 3 * k + 1] < 0) and np.all(c[neg, 3 * k] > 0)
