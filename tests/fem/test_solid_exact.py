"""The geometrically exact plane-stress solid (fingerlift.fem.solid_exact): invariants, derivatives,
scikit-fem's forms, and closed forms at large strain and large rotation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy.integrate import solve_bvp

from fingerlift.fem.solid import SolidObject
from fingerlift.fem.solid_exact import (
    BoundaryChord,
    Constraints,
    ExactSolid,
    skfem_forms,
    solve_equilibrium,
)

E_, NU, RHO, DEPTH = 1e5, 0.3, 600.0, 0.02


@pytest.fixture(scope="module")
def blob():
    """A small elliptical solid (24 boundary nodes) and its exact model."""
    th = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    outline = np.column_stack([0.05 * np.cos(th), 0.035 * np.sin(th) + 0.035])
    obj = SolidObject.from_outline(outline, E_, NU, RHO, DEPTH)
    return obj, ExactSolid.of(obj)


def rectangle(L, H, nx, ny):
    """Structured mesh of [0, L] x [0, H], counter-clockwise triangles (alternating diagonals)."""
    x, y = np.meshgrid(np.linspace(0, L, nx + 1), np.linspace(0, H, ny + 1), indexing="ij")
    nodes = np.column_stack([x.ravel(), y.ravel()])
    idx = lambda i, j: i * (ny + 1) + j
    tris = []
    for i in range(nx):
        for j in range(ny):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            tris += [[a, b, c], [a, c, d]] if (i + j) % 2 == 0 else [[a, b, d], [b, c, d]]
    return nodes, np.array(tris)


def rotation(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def test_tangent_at_the_reference_is_the_linear_plane_stress_K(blob):
    obj, model = blob
    K0 = model.tangent(np.zeros(model.n_dofs)).toarray()
    K = obj.stiffness().toarray()
    assert np.abs(K0 - K).max() <= 1e-13 * np.abs(K).max()
    assert np.abs(model.internal_force(np.zeros(model.n_dofs))).max() == 0.0


@pytest.mark.parametrize("angle", [0.3, 1.0, np.pi / 2, 2.5])
def test_energy_is_exactly_invariant_under_finite_rigid_motions(blob, angle):
    obj, model = blob
    X = obj.nodes
    u = (X @ rotation(angle).T - X + np.array([0.013, -0.021])).ravel()
    scale = E_ * obj.area * DEPTH  # J: the energy of a unit strain
    assert model.energy(u) <= 1e-20 * scale
    assert np.abs(model.internal_force(u)).max() <= 1e-12 * E_ * DEPTH * 0.1
    # the linear energy of the same motion is not zero: of order (1 - cos a)^2 E V
    linear = 0.5 * u @ (obj.stiffness() @ u)
    assert linear >= 0.1 * (1 - np.cos(angle)) ** 2 * scale
    # a rotated deformed state has the energy of the unrotated one
    rng = np.random.default_rng(7)
    w = rng.normal(scale=5e-4, size=X.shape)
    rotated = ((X + w) @ rotation(angle).T - X).ravel()
    assert model.energy(rotated) == pytest.approx(model.energy(w.ravel()), rel=1e-11)


def test_forces_and_tangent_match_finite_differences(blob):
    _, model = blob
    rng = np.random.default_rng(11)
    u = rng.normal(scale=2e-3, size=model.n_dofs)  # strains of several percent, finite rotations
    f = model.internal_force(u)
    K = model.tangent(u)
    for _ in range(3):
        d = rng.normal(size=model.n_dofs)
        h = 1e-7
        dU = (model.energy(u + h * d) - model.energy(u - h * d)) / (2 * h)
        assert dU == pytest.approx(f @ d, rel=1e-6)
        df = (model.internal_force(u + h * d) - model.internal_force(u - h * d)) / (2 * h)
        assert np.abs(df - K @ d).max() <= 1e-6 * np.abs(K @ d).max()
    assert abs(K - K.T).max() == 0.0


def test_the_kernel_equals_the_scikit_fem_forms(blob):
    from skfem import Basis, ElementTriP1, ElementVector, MeshTri

    obj, model = blob
    u = np.random.default_rng(3).normal(scale=2e-3, size=model.n_dofs)
    basis = Basis(MeshTri(obj.nodes.T.copy(), obj.triangles.T.copy()), ElementVector(ElementTriP1()), intorder=1)
    energy, residual, tangent = skfem_forms(model.lam, model.mu, model.depth)
    field = basis.interpolate(u)
    assert energy.assemble(basis, u=field) == pytest.approx(model.energy(u), rel=1e-12)
    f = model.internal_force(u)
    assert np.abs(residual.assemble(basis, u=field) - f).max() <= 1e-12 * np.abs(f).max()
    K = model.tangent(u)
    assert abs(tangent.assemble(basis, u=field) - K).max() <= 1e-12 * abs(K).max()


@pytest.mark.parametrize("stretch", [0.85, 1.3, 1.6])
def test_uniaxial_plane_stress_stretch_against_the_closed_form(stretch):
    """A rectangle pulled along x with free lateral faces: SVK in uniaxial stress has
    S_11 = E E_11 with E_11 = (l^2 - 1) / 2 and lateral Green strain -nu E_11, so the end
    force is E h H l (l^2 - 1) / 2 and the width becomes H sqrt(1 - nu (l^2 - 1)) (linear
    triangles represent the homogeneous state exactly)."""
    L, H, h = 0.04, 0.04, 0.01  # square: no buckling under 15 % compression
    nodes, tris = rectangle(L, H, 4, 4)
    model = ExactSolid.from_mesh(nodes, tris, E_, NU, h)
    left, right = np.flatnonzero(nodes[:, 0] == 0.0), np.flatnonzero(np.isclose(nodes[:, 0], L))
    fixed = np.r_[2 * left, 2 * right, 1]  # x at both ends, y of the corner at the origin
    values = np.r_[np.zeros(len(left)), np.full(len(right), (stretch - 1) * L), 0.0]
    eq = solve_equilibrium(model, Constraints(fixed, values), np.zeros(model.n_dofs))
    force = eq.reaction[2 * right].sum()
    assert force == pytest.approx(E_ * h * H * stretch * (stretch**2 - 1) / 2, rel=1e-9)
    top = np.flatnonzero(np.isclose(nodes[:, 1], H))
    width = H + eq.u[2 * top + 1]
    assert width == pytest.approx(np.full(len(top), H * np.sqrt(1 - NU * (stretch**2 - 1))), rel=1e-9)


def elastica(alpha):
    """Tip displacement (horizontal, vertical) / L of an inextensible cantilever under a dead end
    load with alpha = P L^2 / EI: theta'' = -alpha cos theta, theta(0) = 0, theta'(1) = 0."""
    sol = solve_bvp(lambda s, y: np.vstack([y[1], -alpha * np.cos(y[0])]),
                    lambda a, b: np.array([a[0], b[1]]), np.linspace(0, 1, 101), np.zeros((2, 101)), tol=1e-10)
    s = np.linspace(0, 1, 20001)
    th = sol.sol(s)[0]
    return 1 - np.trapezoid(np.cos(th), s), np.trapezoid(np.sin(th), s)


@pytest.mark.parametrize("alpha", [1.0, 3.0])
def test_cantilever_large_deflection_against_the_elastica(alpha):
    """A slender strip (L/H = 20) clamped at x = 0 under a dead tip load, within 1 % of the
    elastica. The bending stiffness EI_h is that of the same mesh (from its linear tip
    deflection, PL^3 / (3 EI_h)): coarse linear triangles are stiff in bending, and the test
    is about the large-rotation kinematics, not the mesh's bending error. At alpha = 3 the tip
    turns by about 70 degrees."""
    L, H, h = 1.0, 0.05, 0.01
    nodes, tris = rectangle(L, H, 40, 2)
    model = ExactSolid.from_mesh(nodes, tris, 1e6, NU, h)
    left, tip = np.flatnonzero(nodes[:, 0] == 0.0), np.flatnonzero(np.isclose(nodes[:, 0], L))
    fixed = np.r_[2 * left, 2 * left + 1]
    unit = np.zeros(model.n_dofs)
    unit[2 * tip + 1] = -1.0 / len(tip)
    K = model.tangent(np.zeros(model.n_dofs))
    free = np.setdiff1d(np.arange(model.n_dofs), fixed)
    ul = spla.spsolve(K[free][:, free].tocsc(), unit[free])
    u_lin = np.zeros(model.n_dofs)
    u_lin[free] = ul
    EI_h = L**3 / (3 * -u_lin[2 * tip + 1].mean())
    eq = solve_equilibrium(model, Constraints(fixed, np.zeros(len(fixed))), alpha * EI_h / L**2 * unit)
    dx, dy = -eq.u[2 * tip].mean() / L, -eq.u[2 * tip + 1].mean() / L
    ex, ey = elastica(alpha)
    assert dy == pytest.approx(ey, rel=0.01)
    assert dx == pytest.approx(ex, rel=0.01)
    assert dy < 0.95 * alpha / 3  # below the linear answer alpha / 3 (by 40 % at alpha = 3)


def slider_problem(blob, rho):
    """The blob on a frictionless table pressed by two rigid circles whose contact nodes slide."""
    obj, model = blob
    X = obj.nodes
    low = np.argsort(X[: obj.n_boundary, 1])[:3]  # the lowest node and both neighbours
    side = [int(np.argmin(X[: obj.n_boundary, 0])), int(np.argmax(X[: obj.n_boundary, 0]))]
    R = 0.5  # flat-ish rigid indenters (a node alone on a small convex circle would slide off it)
    centres = X[side] + np.array([[-R + 4e-4, 0.0], [R - 4e-4, 0.0]])  # 0.4 mm into the object
    fixed = 2 * low + 1  # the sliders hold the x translation
    cons = Constraints(fixed, -X[low, 1], side, centres, R, rho)
    return model, cons, obj.gravity()


@pytest.mark.parametrize("rho", [0.0, [0.5, -0.5]])
def test_sliders_lie_on_their_circles_with_the_prescribed_force_ratio(blob, rho):
    model, cons, G = slider_problem(blob, rho)
    eq = solve_equilibrium(model, cons, G)
    x = model.nodes[cons.sliders] + eq.u.reshape(-1, 2)[cons.sliders]
    n = (x - cons.centres) / cons.radius[:, None]
    assert np.linalg.norm(x - cons.centres, axis=1) == pytest.approx(cons.radius, rel=1e-12)
    F = eq.reaction.reshape(-1, 2)[cons.sliders]
    t = np.column_stack([-n[:, 1], n[:, 0]])
    fn, ft = np.sum(F * n, 1), np.sum(F * t, 1)
    assert np.all(fn > 0)  # they push
    assert ft == pytest.approx(cons.rho * fn, abs=1e-9 * np.abs(G).sum())
    free = np.setdiff1d(np.arange(model.n_dofs), np.r_[cons.fixed, 2 * cons.sliders, 2 * cons.sliders + 1])
    assert np.abs(eq.reaction[free]).max() <= 1e-9 * np.abs(G).sum()
    # the fast boundary chord iteration finds the same equilibrium
    chord = BoundaryChord(model, blob[0].n_boundary)
    eq2 = chord.solve(cons, G, eq.u + 1e-6, np.abs(G).sum())
    assert eq2 is not None
    assert np.abs(eq2.u - eq.u).max() <= 1e-9 * np.abs(eq.u).max()
