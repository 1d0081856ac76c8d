"""Tetrahedral solids (fingerlift.fem.solid3d): closed forms (a column under its own weight, a
P2 cantilever), the patch test, orientation, rigid modes and the condensation."""

from __future__ import annotations

import numpy as np
import pytest
from skfem import MeshTet

from fingerlift.constants import GRAVITY
from fingerlift.fem.mechanics import solve_constrained
from fingerlift.fem.rest3d import rest_state
from fingerlift.fem.solid3d import Solid3D, boundary_triangles, condense, node_dofs, rigid_modes3d, tet_volumes


def brick(lx, ly, lz, nx, ny, nz, rng=None, jitter=0.0):
    """A structured tetrahedral brick [-lx/2, lx/2] x [0, ly] x [-lz/2, lz/2], interior vertices
    moved by up to ``jitter`` of a cell."""
    m = MeshTet.init_tensor(np.linspace(-lx / 2, lx / 2, nx + 1), np.linspace(0, ly, ny + 1),
                            np.linspace(-lz / 2, lz / 2, nz + 1))
    p = m.p.T.copy()
    if jitter:
        inner = np.setdiff1d(np.arange(len(p)), m.boundary_nodes())
        cell = np.array([lx / nx, ly / ny, lz / nz])
        p[inner] += jitter * cell * rng.uniform(-1, 1, (len(inner), 3))
    return p, m.t.T


@pytest.mark.parametrize("order", [1, 2])
def test_stiffness_is_symmetric_with_six_rigid_modes_and_gravity_sums_to_the_weight(order):
    p, t = brick(0.03, 0.02, 0.025, 3, 2, 2)
    obj = Solid3D.from_tets(p, t, 1e5, 0.3, 500.0, order=order)
    K = obj.stiffness()
    assert K.shape == (3 * obj.n, 3 * obj.n)
    assert abs(K - K.T).max() <= 1e-12 * abs(K).max()
    V = rigid_modes3d(obj.nodes)
    assert np.abs(K @ V).max() <= 1e-10 * abs(K).max()
    eig = np.linalg.eigvalsh(K.toarray())
    assert np.sum(eig < 1e-9 * eig.max()) == 6  # exactly the six rigid modes
    G = obj.gravity()
    assert np.isclose(-G[1::3].sum(), obj.weight, rtol=1e-12)
    assert np.isclose(obj.weight, 500.0 * GRAVITY * 0.03 * 0.02 * 0.025, rtol=1e-12)
    assert np.abs(G[0::3]).max() == 0 and np.abs(G[2::3]).max() == 0


def test_tetrahedra_are_positively_oriented_and_the_surface_points_outward():
    rng = np.random.default_rng(np.random.SeedSequence(7))
    p, t = brick(0.04, 0.03, 0.02, 3, 3, 2, rng, 0.2)
    t = t.copy()
    flip = rng.random(len(t)) < 0.5
    t[flip] = t[flip][:, [0, 2, 1, 3]]  # half of them given negatively oriented
    for order in (1, 2):
        obj = Solid3D.from_tets(p, t, 1e5, 0.3, 100.0, order=order)
        assert (tet_volumes(obj.nodes, obj.elements) > 0).all()
        q = obj.nodes[obj.surface]
        enclosed = np.einsum("ij,ij->i", q[:, 0], np.cross(q[:, 1], q[:, 2])).sum() / 6  # divergence theorem
        assert np.isclose(enclosed, obj.volume, rtol=1e-12) and np.isclose(obj.volume, 0.04 * 0.03 * 0.02)
        F = len(obj.surface)
        assert len(obj.surface_nodes()) == (F // 2 + 2 if order == 1 else 2 * F + 2)  # Euler: V, and V + E
    # the P2 mid-edge nodes sit halfway along their edges (scikit-fem's edge order)
    e = obj.elements
    for k, (a, b) in enumerate([(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]):
        assert np.allclose(obj.nodes[e[:, 4 + k]], (obj.nodes[e[:, a]] + obj.nodes[e[:, b]]) / 2, atol=1e-15)
    assert (boundary_triangles(p, t) >= 0).all()


@pytest.mark.parametrize("order", [1, 2])
def test_patch_test_a_linear_field_is_reproduced_exactly(order):
    rng = np.random.default_rng(np.random.SeedSequence(11))
    p, t = brick(0.05, 0.04, 0.03, 3, 3, 3, rng, 0.25)
    obj = Solid3D.from_tets(p, t, 2e5, 0.35, 100.0, order=order, lift=False)
    A = 1e-3 * rng.normal(size=(3, 3))
    exact = obj.nodes @ A.T + 1e-4 * rng.normal(size=3)
    surf = obj.surface_nodes()
    u, _ = solve_constrained(obj.stiffness(), np.zeros(3 * obj.n), node_dofs(surf), exact[surf].ravel())
    assert np.abs(u.reshape(-1, 3) - exact).max() <= 1e-10 * np.abs(exact).max()


def test_column_under_its_own_weight_sinks_rho_g_L2_over_2E():
    """A column standing on the frictionless table, nu = 0: u_y = -(rho g / E)(L y - y^2 / 2),
    quadratic, so P2 is exact; the top sinks rho g L^2 / (2 E) below the bottom."""
    L, rho, E = 0.1, 1000.0, 1e5
    p, t = brick(0.02, L, 0.02, 2, 6, 2)
    obj = Solid3D.from_tets(p, t, E, 0.0, rho, order=2)
    rest = rest_state(obj)
    uy = rest.displacement[:, 1]
    top = np.isclose(obj.nodes[:, 1], L)
    expected = -rho * GRAVITY * L**2 / (2 * E)
    assert np.allclose(uy[top], expected, rtol=1e-9)
    y = obj.nodes[:, 1]
    assert np.allclose(uy, -(rho * GRAVITY / E) * (L * y - y**2 / 2), atol=1e-9 * abs(expected))
    assert np.isclose(rest.table_forces.sum(), obj.weight, rtol=1e-10)


def test_p2_cantilever_tip_deflection_within_one_percent_of_beam_theory():
    """A cantilever L = 1 m of square section h = 0.05 m under its own weight, clamped at x = 0,
    nu = 0: the tip sinks q L^4 / (8 E I) + q L^2 / (2 kappa G A) (bending and shear, kappa = 5/6)."""
    L, h, E, rho = 1.0, 0.05, 1e7, 100.0
    m = MeshTet.init_tensor(np.linspace(0, L, 21), np.linspace(0, h, 3), np.linspace(-h / 2, h / 2, 3))
    obj = Solid3D.from_tets(m.p.T, m.t.T, E, 0.0, rho, order=2, lift=False)
    clamped = np.flatnonzero(np.isclose(obj.nodes[:, 0], 0.0))
    u, _ = solve_constrained(obj.stiffness(), obj.gravity(), node_dofs(clamped), np.zeros(3 * len(clamped)))
    tip = np.isclose(obj.nodes[:, 0], L)
    w = -u.reshape(-1, 3)[tip, 1].mean()
    q, I, A, G = rho * GRAVITY * h * h, h**4 / 12, h * h, E / 2
    beam = q * L**4 / (8 * E * I) + q * L**2 / (2 * 5 / 6 * G * A)
    assert abs(w / beam - 1) < 0.01


def test_condensation_matches_a_direct_constrained_solve():
    rng = np.random.default_rng(np.random.SeedSequence(3))
    p, t = brick(0.03, 0.02, 0.02, 3, 2, 2, rng, 0.2)
    obj = Solid3D.from_tets(p, t, 1e5, 0.3, 800.0, order=1)
    nodes = obj.surface_nodes()[::5]
    cond = obj.condense(nodes)
    u_c = 1e-4 * rng.normal(size=len(cond.dofs))
    u, F = solve_constrained(obj.stiffness(), obj.gravity(), cond.dofs, u_c)
    assert np.allclose(cond.forces(u_c), F, rtol=0, atol=1e-10 * np.abs(F).max())
    assert np.allclose(cond.displacement(u_c), u, rtol=0, atol=1e-10 * np.abs(u).max())
    again = condense(obj.stiffness(), obj.gravity(), cond.dofs)
    assert np.allclose(again.C, cond.C)
    assert np.allclose(cond.C, cond.C.T)
