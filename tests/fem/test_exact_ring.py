"""The geometrically exact ring: invariants, derivatives, the linear limit, an elastica, and
the example's numbers recomputed independently (scipy.optimize on a plainly written energy)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize as opt
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc

import fingerlift as fl
from fingerlift.errors import ExactSolveError
from fingerlift.fem.exact_grasp import ExactGrasp
from fingerlift.fem.exact_rest import exact_rest
from fingerlift.fem.exact_ring import ExactRing
from fingerlift.hollow.cspace import HollowCSpace

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"
LINEAR_GOAL = np.array([0.00732519, 0.01210456, -0.00732519, 0.01210456])  # the example plan's goal (m)


@pytest.fixture(scope="module")
def example():
    sc = fl.load_scenario(EXAMPLE)
    obj = sc.build_object()
    ring = ExactRing.from_object(obj)
    rest = exact_rest(ring, sc.support_nodes)
    return sc, obj, ring, rest


def rotation(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


# -- invariants and derivatives ---------------------------------------------------------------
def test_energy_invariant_under_finite_rigid_motions(example):
    _, obj, ring, _ = example
    X = obj.nodes
    rng = np.random.default_rng(7)
    u = 2e-3 * rng.standard_normal(X.shape)
    U0 = ring.energy(u)
    K = obj.stiffness()
    for angle in (0.3, 1.0, np.pi / 2, 2.5):
        moved = (X + u) @ rotation(angle).T + np.array([0.05, -0.02])
        assert ring.energy(moved - X) == pytest.approx(U0, rel=1e-9)
        rigid = (X @ rotation(angle).T + np.array([0.05, -0.02]) - X).ravel()
        linear = 0.5 * rigid @ (K @ rigid)  # invariant only to first order: a finite rotation strains it
        assert linear > ring.weight * ring.size  # more than the work of lifting it by its size
        assert ring.energy(rigid) <= 1e-14 * linear


def test_hessian_at_reference_is_the_linear_stiffness(example):
    _, obj, ring, _ = example
    K = obj.stiffness().toarray()
    H = ring.hessian(np.zeros(2 * obj.n)).toarray()
    assert np.abs(H - K).max() <= 1e-14 * np.abs(K).max()
    assert np.abs(ring.gradient(np.zeros(2 * obj.n))).max() <= 1e-12


def test_finite_difference_gradient_and_hessian(example):
    _, obj, ring, _ = example
    rng = np.random.default_rng(3)
    u = 5e-3 * rng.standard_normal(2 * obj.n)  # a strongly deformed state
    g, H = ring.gradient(u), ring.hessian(u)
    h = 1e-7
    for _ in range(3):
        v = rng.standard_normal(2 * obj.n)
        fd = (ring.energy(u + h * v) - ring.energy(u - h * v)) / (2 * h)
        assert fd == pytest.approx(g @ v, rel=1e-6)
        fd_H = (ring.gradient(u + h * v) - ring.gradient(u - h * v)) / (2 * h)
        assert np.abs(fd_H - H @ v).max() <= 1e-6 * np.abs(H @ v).max()
    assert np.abs((H - H.T).toarray()).max() <= 1e-12 * np.abs(H.data).max()


# -- the linear limit --------------------------------------------------------------------------
def test_small_loads_reproduce_the_linear_forces_with_error_proportional_to_load(example):
    sc, obj, _, _ = example
    g = sc.grasp
    errors = []
    for s in (1e-2, 1e-3):
        small = dataclasses.replace(obj, density=obj.density * s)  # gravity scaled by s
        space = HollowCSpace.build(small, sc.finger_nodes, sc.support_nodes, g.friction)
        ring = ExactRing.from_object(small)
        grasp = ExactGrasp(ring, exact_rest(ring, sc.support_nodes), sc.finger_nodes, sc.support_nodes)
        psi = s * np.array([0.004, -0.001, -0.004, -0.001])  # a squeeze, supports stay loaded
        state = grasp.solve(psi)
        assert state.active.all()
        lin_f, lin_s = space.finger_forces(psi), space.support_forces(psi)
        err = max(np.abs(state.finger_forces - lin_f).max(), np.abs(state.support_forces - lin_s).max())
        scale = max(np.abs(lin_f).max(), np.abs(lin_s).max())
        errors.append(err / scale)
        assert errors[-1] < 0.05 * s / 1e-2
    assert errors[1] == pytest.approx(errors[0] / 10, rel=0.3)  # relative error proportional to the load


# -- a large-deflection closed form -----------------------------------------------------------
def elastica(P: float, EI: float, L: float):
    """Cantilever clamped along +x, dead tip load P along -y: tip rotation theta0 (rad), tip
    coordinates (x along the clamp, y deflection) by elliptic integrals.

    With k^2 = (1 + sin theta0) / 2 and sin phi0 = 1 / (k sqrt 2): sqrt(P L^2 / EI) = K(k) -
    F(phi0, k); x = sqrt(2 EI sin theta0 / P); y = L - 2 sqrt(EI / P) (E(k) - E(phi0, k)).
    """
    a = np.sqrt(P / EI) * L
    m = lambda th: (1 + np.sin(th)) / 2
    f = lambda th: ellipk(m(th)) - ellipkinc(np.arcsin(1 / np.sqrt(2 * m(th))), m(th)) - a
    th0 = opt.brentq(f, 1e-9, np.pi / 2 - 1e-12)
    mm, phi0 = m(th0), np.arcsin(1 / np.sqrt(2 * m(th0)))
    return th0, np.sqrt(2 * EI * np.sin(th0) / P), L - 2 * np.sqrt(EI / P) * (ellipe(mm) - ellipeinc(phi0, mm))


@pytest.mark.parametrize("alpha", [2.0, 8.0])
def test_elastica_of_an_open_chain_matches_the_elliptic_integral_solution(alpha):
    E, w, h, L, N = 1e9, 0.01, 5e-4, 0.2, 40
    EI, EA = E * w * h**3 / 12, E * w * h
    P = alpha * EI / L**2
    # nodes 0 and 1 clamped; the first hinge (node 1) lumps the bending of [a/2, 3a/2], so the
    # continuum beam starts at x = a/2 and ends at the tip node: L = (N + 1/2) a
    a = L / (N + 0.5)
    n = N + 2
    X = np.column_stack([np.arange(n) * a, np.zeros(n)])
    G = np.zeros(2 * n)
    G[-1] = -P
    chain = ExactRing(X, EA, EI, G, closed=False)
    u, R, info = chain.equilibrium(np.zeros(2 * n), np.arange(4), np.zeros(4), load0=np.zeros(2 * n))
    th0, x_tip, y_tip = elastica(P, EI, L)
    tip = X[-1] + u[-2:]
    last = tip - (X[-2] + u[-4:-2])
    assert tip[0] - a / 2 == pytest.approx(x_tip, rel=0.01)
    assert -tip[1] == pytest.approx(y_tip, rel=0.01)
    assert -np.arctan2(last[1], last[0]) == pytest.approx(th0, rel=0.01)
    assert th0 > 0.75  # a large deflection: far outside the linear range
    assert R[1] + R[3] == pytest.approx(P, rel=1e-8)  # the clamp carries the load


# -- the rest state ------------------------------------------------------------------------------
def test_rest_state_is_an_energy_minimum(example):
    sc, obj, ring, rest = example
    s1, s2 = sc.support_nodes
    u = rest.displacement.ravel()
    Pi = ring.potential(u)
    rng = np.random.default_rng(5)
    fixed = [2 * s1 + 1, 2 * s2 + 1, 2 * s1]
    for scale in (1e-6, 1e-4, 1e-3):
        for _ in range(5):
            v = rng.standard_normal(u.size)
            v[fixed] = 0.0
            assert ring.potential(u + scale * v) > Pi
    assert rest.stable and rest.lowest_eigenvalue > 0 and not rest.self_intersecting
    assert rest.support_forces.sum() == pytest.approx(ring.weight, rel=1e-10)
    assert abs(rest.gauge_force) <= 1e-10 * ring.weight


def test_sag_converges_in_the_node_count():
    sags = []
    for n in (60, 120, 240):
        sc = fl.load_scenario(EXAMPLE).replace(object={"nodes": n})
        ring = ExactRing.from_object(sc.build_object())
        sags.append(exact_rest(ring, sc.support_nodes).sag)
    d1, d2 = abs(sags[1] - sags[0]), abs(sags[2] - sags[1])
    assert d2 < 0.5 * d1
    assert d2 < 0.01 * sags[2]


def test_soft_rings_lose_stability_or_cross_themselves(example):
    sc, obj, _, rest = example
    soft = ExactRing.from_object(dataclasses.replace(obj, young=obj.young / 4))
    r = exact_rest(soft, sc.support_nodes)
    assert not r.stable and r.stability < 0 < rest.stability


def test_newton_failure_raises_a_fingerlift_error(example):
    sc, obj, ring, rest = example
    grasp = ExactGrasp(ring, rest, sc.finger_nodes, sc.support_nodes)
    with pytest.raises(ExactSolveError) as info:
        grasp.solve(np.array([0.5, 0.0, -0.5, 0.0]), max_rounds=1)  # fingers 1 m apart through each other
    assert isinstance(info.value, fl.FingerliftError)


# -- independent re-computation of the example's numbers ----------------------------------------
def plain_potential(X, EA, EI, G):
    """The ring's exact potential written out plainly (no code shared with the solver):
    lengths from hypot, turning angles from complex arguments, energy and gradient by the
    chain rule in their simplest form."""
    n = len(X)
    L = np.hypot(*(np.roll(X, -1, axis=0) - X).T)
    z0 = (np.roll(X, -1, axis=0) - X) @ np.array([1, 1j])
    Phi = np.angle(z0 / np.roll(z0, 1))
    s = 0.5 * (L + np.roll(L, 1))

    def f(u):
        x = X + u.reshape(n, 2)
        d = np.roll(x, -1, axis=0) - x
        l = np.hypot(d[:, 0], d[:, 1])
        z = d @ np.array([1, 1j])
        dphi = np.angle(z / np.roll(z, 1) / np.exp(1j * Phi))
        U = 0.5 * np.sum(EA / L * (l - L) ** 2) + 0.5 * np.sum(EI / s * dphi**2)
        # gradient: dl/dx_{i+1} = t_i; dtheta_i/dx_{i+1} = (-d_y, d_x)/l^2; dphi_i = dtheta_i - dtheta_{i-1}
        T = (EA / L * (l - L))[:, None] * d / l[:, None]
        dth = np.column_stack([-d[:, 1], d[:, 0]]) / (l**2)[:, None]
        M = EI / s * dphi  # at node i, between segment i-1 and i
        Fseg = T + (M - np.roll(M, -1))[:, None] * dth  # d/d(d_i) of the energy
        g = np.roll(Fseg, 1, axis=0) - Fseg
        return U - G @ u, g.ravel() - G

    return f


def minimize_with(f, n_dofs, fixed, values, x0=None, metric_at=None):
    """Minimize the plain potential over the dofs not in ``fixed`` (held at ``values``) by
    scipy's BFGS from ``x0``, started with the inverse of the Hessian at ``metric_at`` (default
    ``x0``; a full displacement vector) by central differences of the plain gradient."""
    free = np.setdiff1d(np.arange(n_dofs), fixed)
    base = np.zeros(n_dofs) if x0 is None else x0.copy()
    base[fixed] = values
    at = base if metric_at is None else metric_at

    def full(z):
        u = base.copy()
        u[free] = z
        return u

    def fun(z):
        e, g = f(full(z))
        return e, g[free]

    H, h = np.empty((len(free), len(free))), 1e-9
    for k, j in enumerate(free):
        du = np.zeros(n_dofs)
        du[j] = h
        H[k] = (f(at + du)[1] - f(at - du)[1])[free] / (2 * h)
    inv = np.linalg.inv(0.5 * (H + H.T))
    res = opt.minimize(fun, base[free], jac=True, method="BFGS",
                       options={"gtol": 1e-9, "hess_inv0": 0.5 * (inv + inv.T), "maxiter": 1000})
    u = full(res.x)
    g = f(u)[1]
    assert np.abs(g[free]).max() < 1e-7, res.message  # equilibrium to 1e-6 of the weight
    return u, g


def test_independent_recomputation_of_the_example(example):
    sc, obj, ring, rest = example
    X, n = obj.nodes, obj.n
    G = obj.gravity()
    W = -G.sum()
    f = plain_potential(X, obj.young * obj.depth * obj.wall, obj.young * obj.depth * obj.wall**3 / 12, G)
    s1, s2 = sc.support_nodes
    # rest: supports on y = 0, the first support's x held
    u, g = minimize_with(f, 2 * n, [2 * s1 + 1, 2 * s2 + 1, 2 * s1], [0.0, 0.0, 0.0])
    sag = np.linalg.norm(u.reshape(n, 2), axis=1).max()
    assert sag == pytest.approx(0.0128, abs=0.0002)  # the 12.8 mm
    assert rest.sag == pytest.approx(sag, rel=1e-5)
    # the linear model's sag is 11.7 mm
    space = HollowCSpace.build(obj, sc.finger_nodes, sc.support_nodes, sc.grasp.friction)
    assert np.linalg.norm(space.rest_displacement, axis=1).max() == pytest.approx(0.0117, abs=0.0001)
    # the linear plan's goal, applied to the exact rest state: the table still carries ~0.12 W each
    f1, f2 = sc.finger_nodes
    fdofs = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1]
    fixed = fdofs + [2 * s1 + 1, 2 * s2 + 1]
    values = np.concatenate([u[fdofs] + LINEAR_GOAL, [0.0, 0.0]])
    start = u + space.response @ LINEAR_GOAL  # the linear model's response as the start point
    u_goal, g_goal = minimize_with(f, 2 * n, fixed, values, x0=start, metric_at=u)
    support = g_goal[[2 * s1 + 1, 2 * s2 + 1]]  # reactions: grad U - G at the held dofs
    assert support / W == pytest.approx([0.1228, 0.1228], abs=0.002)
    grasp = ExactGrasp(ring, rest, sc.finger_nodes, sc.support_nodes)
    state = grasp.solve(LINEAR_GOAL)
    assert state.support_forces == pytest.approx(support, rel=1e-4)
    assert state.finger_forces.ravel() == pytest.approx(g_goal[fdofs], rel=1e-4)


@pytest.mark.parametrize("psi_mm", [(3.0, 4.0, -3.0, 5.0), (7.8, 14.5, -7.8, 14.5)])  # on the table; hanging
def test_rates_are_the_derivatives_of_the_equilibrium_path(example, psi_mm):
    """ExactGrasp.rates (the tangent of the equilibrium path) against central differences of
    full equilibrium solves, on the table and hanging from the fingers."""
    sc, obj, ring, rest = example
    grasp = ExactGrasp(ring, rest, sc.finger_nodes, sc.support_nodes)
    W = ring.weight
    psi = 1e-3 * np.array(psi_mm)
    state = grasp.solve(psi)
    d = np.array([1.0, 0.3, -0.7, 0.2])
    h = 1e-6
    r = grasp.rates(state, d)
    plus, minus = grasp.solve(psi + h * d, state), grasp.solve(psi - h * d, state)
    assert np.array_equal(plus.active, state.active) and np.array_equal(minus.active, state.active)
    F = lambda s: s.finger_forces  # noqa: E731
    assert np.allclose(r["finger_forces"], (F(plus) - F(minus)) / (2 * h), rtol=1e-5, atol=1e-3 * W)
    assert np.allclose(r["support_forces"], (plus.support_forces - minus.support_forces) / (2 * h),
                       rtol=1e-5, atol=1e-3 * W)
    assert np.allclose(r["normals"], (plus.normals - minus.normals) / (2 * h), rtol=1e-5, atol=1e-9)
    assert np.allclose(r["displacement"], (plus.displacement - minus.displacement) / (2 * h), rtol=1e-4, atol=1e-8)


# -- the assembly, entry by entry -------------------------------------------------------------
def _element_assembly(ring: ExactRing, u: np.ndarray):
    """grad U and the Hessian's entries on the sparse pattern, assembled element by element in a
    plain loop (segments, then bending nodes; each element's block row by row), every entry
    summed from 0 in that order: the reference the vectorized assembly must equal bit for bit."""
    n, X = ring.n, ring.nodes
    grad, H = np.zeros(2 * n), {}

    def add(i, j, v):
        H[i, j] = H.get((i, j), 0.0) + v

    segs = range(n) if ring.closed else range(n - 1)
    for e in segs:
        a, b = e, (e + 1) % n
        d = (X[b] - X[a]) + (u.reshape(-1, 2)[b] - u.reshape(-1, 2)[a])
        r2 = d[0] ** 2 + d[1] ** 2
        length, L, k = np.sqrt(r2), ring.L[e], ring.k_axial[e]
        f = (k * (1.0 - L / length)) * d
        c = 1.0 - L / length
        Ks = [[k * (c + (1.0 - c) * (d[0] * d[0] / r2)), k * ((1.0 - c) * (d[0] * d[1] / r2))],
              [k * ((1.0 - c) * (d[1] * d[0] / r2)), k * (c + (1.0 - c) * (d[1] * d[1] / r2))]]
        dofs = [2 * a, 2 * a + 1, 2 * b, 2 * b + 1]
        for r in range(4):
            grad[dofs[r]] += -f[r % 2] if r < 2 else f[r % 2]
            for s in range(4):
                add(dofs[r], dofs[s], (1.0 if (r < 2) == (s < 2) else -1.0) * Ks[r % 2][s % 2])
    nodes = range(n) if ring.closed else range(1, n - 1)
    for k_, i in enumerate(nodes):
        p, q = (i - 1) % n, (i + 1) % n
        d1 = (X[i] - X[p]) + (u.reshape(-1, 2)[i] - u.reshape(-1, 2)[p])
        d2 = (X[q] - X[i]) + (u.reshape(-1, 2)[q] - u.reshape(-1, 2)[i])
        phi = np.arctan2(d1[0] * d2[1] - d1[1] * d2[0], d1[0] * d2[0] + d1[1] * d2[1])
        dphi = (phi - ring.Phi[k_] + np.pi) % (2.0 * np.pi) - np.pi
        kb = ring.k_bend[k_]
        m = kb * dphi

        def rate(dv):
            rr = dv[0] ** 2 + dv[1] ** 2
            return np.array([-dv[1] / rr, dv[0] / rr]), rr

        def hess(dv, rr):
            inv = 1.0 / (rr * rr)
            h = 2.0 * dv[0] * dv[1] * inv
            o = (dv[1] * dv[1] - dv[0] * dv[0]) * inv
            return np.array([[h, o], [o, -h]])

        (g1, r1), (g2, r2_) = rate(d1), rate(d2)
        b = np.concatenate([g1, -g1 - g2, g2])
        dofs = [2 * p, 2 * p + 1, 2 * i, 2 * i + 1, 2 * q, 2 * q + 1]
        for r in range(6):
            grad[dofs[r]] += [g1 * m, -(g1 * m) - g2 * m, g2 * m][r // 2][r % 2]
        B = (kb * b)[:, None] * b[None, :]
        mH1, mH2 = m * hess(d1, r1), m * hess(d2, r2_)
        B[0:2, 0:2] -= mH1
        B[0:2, 2:4] += mH1
        B[2:4, 0:2] += mH1
        B[2:4, 2:4] += mH2 - mH1
        B[2:4, 4:6] -= mH2
        B[4:6, 2:4] -= mH2
        B[4:6, 4:6] += mH2
        for r in range(6):
            for s in range(6):
                add(dofs[r], dofs[s], B[r, s])
    return grad, np.array([H[i, j] for i, j in zip(ring._rows, ring._cols)])


@pytest.mark.parametrize("closed, n", [(True, 9), (False, 7), (True, 3)])
def test_assembly_equals_element_by_element_bit_for_bit(closed, n):
    """The vectorized gradient and Hessian are the element-by-element sums exactly (not to a
    tolerance): planning under exact mechanics depends on every bit of them."""
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 2 * np.pi if closed else 1.0, n, endpoint=not closed)
    X = np.column_stack([np.cos(t), 0.6 * np.sin(t)]) if closed else np.column_stack([t, 0.2 * t ** 2])
    ring = ExactRing(X, 3.0, 0.02, rng.standard_normal(2 * n), closed=closed)
    for scale in (0.0, 1e-6, 1e-2, 0.3):
        u = scale * rng.standard_normal(2 * n)
        grad, H = _element_assembly(ring, u)
        assert ring.gradient(u).tobytes() == grad.tobytes()
        assert ring.hessian(u).toarray()[ring._rows, ring._cols].tobytes() == H.tobytes()


def test_held_products_equal_the_full_product(example):
    """The predictor's and the reaction rates' products with a held motion: the same numbers as
    the full sparse product."""
    _, obj, ring, rest = example
    rng = np.random.default_rng(3)
    u = rest.displacement.ravel() + 1e-4 * rng.standard_normal(2 * obj.n)
    fixed = np.sort(rng.choice(2 * obj.n, 6, replace=False))
    H = ring._hessian_data(u)
    free = np.setdiff1d(np.arange(2 * obj.n), fixed)
    dv = np.zeros(2 * obj.n)
    dv[fixed] = rng.standard_normal(6)
    full = np.bincount(ring._rows, H * dv[ring._cols], 2 * obj.n)
    assert ring._product_rows(H, fixed, dv, "free").tobytes() == full[free].tobytes()
    dv[free] = rng.standard_normal(len(free))
    full = np.bincount(ring._rows, H * dv[ring._cols], 2 * obj.n)
    assert ring._product_rows(H, fixed, dv, "held").tobytes() == full[fixed].tobytes()
