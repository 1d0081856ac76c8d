"""Reduced stiffness (eqs. 1-4), its rank lemmas, and the resting state of a ring."""

import numpy as np
import pytest
from conftest import hollow_dict
from hypothesis import given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.fem.mechanics import (
    Condensation,
    PinnedFlexibility,
    reduced_stiffness_eigen,
    rigid_modes,
    solve_constrained,
    solve_small,
)
from fingerlift.fem.rest import ring_rest


def small_ring(nodes=24, fingers=((-0.082, 0.057), (0.082, 0.057))):
    sc = fl.Scenario.from_dict(hollow_dict(object={"nodes": nodes}, grasp={"fingers": [list(f) for f in fingers]}))
    return sc, sc.build_object()


def contact_dofs(sc):
    (f1, f2), (s1, s2) = sc.finger_nodes, sc.support_nodes
    return np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1])


def test_condensation_equals_the_papers_eigenvector_formula():
    sc, obj = small_ring(24)
    K, G = obj.stiffness(), obj.gravity()
    dofs = contact_dofs(sc)
    cond = Condensation.of(K, G, dofs)
    C_eig, F0_eig = reduced_stiffness_eigen(K, G, dofs)
    scale = np.abs(cond.C).max()
    assert np.abs(cond.C - C_eig).max() < 1e-8 * scale
    assert np.abs(cond.F0 - F0_eig).max() < 1e-8 * obj.weight


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-5e-3, 5e-3), min_size=6, max_size=6))
def test_condensation_equals_a_direct_constrained_solve(values):
    sc, obj = small_ring(32)
    K, G = obj.stiffness(), obj.gravity()
    dofs = contact_dofs(sc)
    cond = Condensation.of(K, G, dofs)
    u, F = solve_constrained(K, G, dofs, values)
    assert np.abs(cond.forces(np.array(values)) - F).max() < 1e-9 * max(obj.weight, np.abs(F).max())
    assert np.abs(cond.displacement(np.array(values)) - u).max() < 1e-9 * max(np.abs(u).max(), 1e-12)
    # equilibrium residual of the direct solve, relative to the weight
    full = np.zeros_like(G)
    full[dofs] = F
    assert np.linalg.norm(K @ u - G - full) < 1e-9 * obj.weight


def test_lemma_1_C_symmetric_psd_rank_3(ellipse_space):
    C = ellipse_space.C
    assert np.allclose(C, C.T, rtol=0, atol=1e-12 * np.abs(C).max())
    lam = np.linalg.eigvalsh(C)
    tol = 1e-9 * lam.max()
    assert np.all(lam > -tol)
    assert np.sum(lam > tol) == 3


def test_lemma_2_C1_rank_3_with_null_vector_1010(ellipse_space):
    C1 = ellipse_space.C1
    lam = np.linalg.eigvalsh(C1)
    assert np.all(lam > -1e-9 * lam.max())
    assert np.sum(lam > 1e-9 * lam.max()) == 3
    assert np.abs(C1 @ np.array([1.0, 0, 1, 0])).max() < 1e-9 * np.abs(C1).max()


def test_theorem_3_C2_rank_2(ellipse_space):
    s = np.linalg.svd(ellipse_space.C2, compute_uv=False)
    assert s[1] > 1e-6 * s[0]
    assert np.abs(ellipse_space.C2 @ np.array([1.0, 0, 1, 0])).max() < 1e-9 * s[0]


@pytest.mark.parametrize("fingers", [((-0.082, 0.057), (0.082, 0.057)), ((-0.05, 0.105), (0.07, 0.03)),
                                     ((0.0, 0.118), (0.06, 0.1))])
def test_rank_lemmas_hold_for_other_placements(fingers):
    sc, obj = small_ring(40, fingers)
    cond = Condensation.of(obj.stiffness(), obj.gravity(), contact_dofs(sc))
    lam = np.linalg.eigvalsh(cond.C)
    assert np.sum(lam > 1e-9 * lam.max()) == 3
    assert np.linalg.matrix_rank(cond.C[:4, :4], tol=1e-9 * lam.max()) == 3
    assert np.linalg.matrix_rank(cond.C[4:, :4], tol=1e-9 * lam.max()) == 2


def test_ring_rest_supports_carry_the_weight_in_equilibrium(ellipse):
    obj = ellipse.build_object()
    K, G = obj.stiffness(), obj.gravity()
    rest = ring_rest(K, G, ellipse.support_nodes)
    assert rest.support_forces.sum() == pytest.approx(obj.weight, rel=1e-9)
    assert np.all(rest.support_forces > 0)
    assert abs(rest.gauge_force) < 1e-9 * obj.weight  # frictionless: no x reaction
    F = np.zeros_like(G)
    s1, s2 = ellipse.support_nodes
    F[[2 * s1 + 1, 2 * s2 + 1]] = rest.support_forces
    assert np.linalg.norm(K @ rest.displacement.ravel() - G - F) < 1e-9 * obj.weight
    assert rest.displacement[[s1, s2], 1] == pytest.approx([0, 0], abs=1e-15)
    # symmetric ellipse, symmetric supports: equal shares, mirror-symmetric sag
    assert rest.support_forces[0] == pytest.approx(rest.support_forces[1], rel=1e-8)


def test_condensed_rest_forces_are_zero_at_fingers(ellipse_space):
    sp_ = ellipse_space
    # eq. (4) at Psi = 0: fingers carry nothing, supports carry the weight
    assert np.abs(sp_.finger_forces(np.zeros(4))).max() == 0
    assert sp_.J.sum() == pytest.approx(sp_.weight, rel=1e-9)


# -- the pinned flexibility ----------------------------------------------------------------
def pinned_ring(n=32):
    sc, obj = small_ring(n)
    s1, s2 = sc.support_nodes
    return sc, obj, np.array([2 * s1 + 1, 2 * s2 + 1, 2 * s1])


def test_pinned_flexibility_solves_the_pinned_equilibrium_and_its_reactions_are_statics():
    sc, obj, pins = pinned_ring()
    K, N = obj.stiffness(), 2 * obj.n
    flex = PinnedFlexibility.of(K, obj.nodes, pins)
    rng = np.random.default_rng(4)
    F = rng.normal(size=N) * obj.weight
    F[pins] = 0.0  # loads on the free dofs
    u = flex.columns(np.arange(N)) @ F
    assert np.all(u[pins] == 0)
    F_P = flex.reactions.T @ F  # (3,): the pins' reactions
    full = F.copy()
    full[pins] += F_P
    # K u = F + F_P: the pinned equilibrium, relative to the size of the terms
    assert np.abs(K @ u - full).max() < 1e-9 * np.abs(F).max()
    # eq. (2): the rigid-body modes see no net load
    assert np.abs(rigid_modes(obj.nodes).T @ full).max() < 1e-12 * np.abs(F).max()
    # a load straight onto a pin goes into it
    assert np.allclose(flex.reactions[pins], -np.eye(3), rtol=0, atol=1e-12)


def test_pinned_flexibility_dense_and_sparse_agree(monkeypatch):
    sc, obj, pins = pinned_ring(40)
    K = obj.stiffness()
    dense = PinnedFlexibility.of(K, obj.nodes, pins)
    monkeypatch.setattr(PinnedFlexibility, "DENSE_MAX_DOFS", 0)
    sparse = PinnedFlexibility.of(K, obj.nodes, pins)
    assert dense._dense is not None and sparse._dense is None
    dofs = [5, 6, 40, 41, *pins]  # pinned dofs give zero columns in both
    a, b = dense.columns(dofs), sparse.columns(dofs)
    assert np.array_equal(a, b)  # the same solves: a sweep's placement equals a single plan's
    assert np.all(b[:, -3:] == 0)
    assert np.array_equal(dense.reactions, sparse.reactions)


def test_pinned_flexibility_refuses_pins_that_leave_a_rigid_mode_free():
    sc, obj, _ = pinned_ring()
    s1, s2 = sc.support_nodes
    with pytest.raises(np.linalg.LinAlgError):  # three x pins: the y translation is free
        PinnedFlexibility.of(obj.stiffness(), obj.nodes, [2 * s1, 2 * s2, 2 * (obj.n // 2)])


def test_solve_small_matches_numpy_and_refuses_singular():
    rng = np.random.default_rng(5)
    A, B = rng.normal(size=(5, 5)), rng.normal(size=(5, 6))
    assert np.allclose(solve_small(A, B), np.linalg.solve(A, B), rtol=1e-12, atol=0)
    A[4] = A[3]
    with pytest.raises(np.linalg.LinAlgError):
        solve_small(A, B)


def test_ring_rest_by_the_flexibility_equals_its_own_factorization(ellipse):
    obj = ellipse.build_object()
    K, G = obj.stiffness(), obj.gravity()
    s1, s2 = ellipse.support_nodes
    flex = PinnedFlexibility.of(K, obj.nodes, [2 * s1 + 1, 2 * s2 + 1, 2 * s1])
    a, b = ring_rest(K, G, (s1, s2)), ring_rest(K, G, (s1, s2), flex)
    # round-off of two factorizations, cond(K_ff) eps ~ 1.6e-8; the reactions K u - G cancel most
    assert np.abs(a.displacement - b.displacement).max() < 1e-9 * np.abs(a.displacement).max()
    assert np.abs(a.support_forces - b.support_forces).max() < 1e-8 * obj.weight
    with pytest.raises(ValueError, match="other dofs"):
        ring_rest(K, G, (s1, s2), PinnedFlexibility.of(K, obj.nodes, [2 * s1 + 1, 2 * s2 + 1, 2 * s2]))
