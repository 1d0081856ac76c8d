"""The compiled kernels of the exact ring (fingerlift.fem.exact_kernels) against the NumPy
reference path of fingerlift.fem.exact_ring: energy, gradient, Hessian, the band LU and solve
on random rings and states, and the equilibria they lead to."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import lapack

import fingerlift as fl
from fingerlift.fem import exact_kernels
from fingerlift.fem.exact_kernels import get as compiled_kernels
from fingerlift.fem.exact_grasp import ExactGrasp
from fingerlift.fem.exact_rest import exact_rest
from fingerlift.fem.exact_ring import ExactRing

pytestmark = pytest.mark.skipif(not exact_kernels.HAVE_NUMBA, reason="numba is not installed")

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"
RTOL = 1e-12


def reference(ring, what, *args):
    """``ring.what(*args)`` by the NumPy path."""
    saved = exact_kernels.ENABLED
    exact_kernels.ENABLED = False
    try:
        ring._cache.clear()
        return getattr(ring, what)(*args)
    finally:
        exact_kernels.ENABLED = saved
        ring._cache.clear()


def compiled(ring, what, *args):
    saved = exact_kernels.ENABLED
    exact_kernels.ENABLED = True
    try:
        ring._cache.clear()
        return getattr(ring, what)(*args)
    finally:
        exact_kernels.ENABLED = saved
        ring._cache.clear()


def random_ring(seed: int, n: int, closed: bool):
    """A ring (or open chain) of n nodes on a wobbly ellipse of 2-20 cm, E A 10-1000 N, E I
    1e-5-1e-2 N m^2, a random dead load of about 1 N; and a random state: a rigid rotation
    (up to a full turn) and translation plus strains of up to 10 % of the size."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * np.pi, n)) if closed else np.linspace(0, 1.5 * np.pi, n)
    t = t + 0.3 * (2 * np.pi / n) * rng.uniform(-1, 1, n) * (not closed)
    a, b = rng.uniform(0.02, 0.2, 2)
    r = 1 + 0.2 * rng.uniform(-1, 1, n)
    X = np.column_stack([a * r * np.cos(t), b * r * np.sin(t)])
    ring = ExactRing(X, 10 ** rng.uniform(1, 3), 10 ** rng.uniform(-5, -2), rng.normal(size=2 * n) / n, closed=closed)
    ang = rng.uniform(-np.pi, np.pi)
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    size = ring.size
    x = X @ R.T + rng.normal(size=2) * size + 0.1 * size * rng.uniform(-1, 1, X.shape)
    return ring, (x - X).ravel(), rng


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(4, 60), st.booleans())
def test_energy_gradient_hessian_agree_with_numpy(seed, n, closed):
    ring, u, _ = random_ring(seed, n, closed)
    e0, e1 = reference(ring, "energy", u), compiled(ring, "energy", u)
    assert abs(e1 - e0) <= RTOL * abs(e0)
    assert rel(compiled(ring, "gradient", u), reference(ring, "gradient", u)) <= RTOL
    assert rel(compiled(ring, "_hessian_data", u), reference(ring, "_hessian_data", u)) <= RTOL
    # and at the reference shape: the gradient vanishes, the Hessian is the same linear K
    zero = np.zeros_like(u)
    assert rel(compiled(ring, "_hessian_data", zero), reference(ring, "_hessian_data", zero)) <= RTOL


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(4, 60), st.booleans())
def test_band_lu_and_solve_agree_with_lapack(seed, n, closed):
    ring, u, rng = random_ring(seed, n, closed)
    k = int(rng.integers(3, min(8, 2 * n - 2)))
    fixed = np.sort(rng.choice(2 * n, k, replace=False)).astype(np.intp)
    H = reference(ring, "_hessian_data", u)
    free, _, place, keep, flat, w = ring._free_pattern(fixed)[:6]
    m = len(free)
    ab, piv, info = compiled_kernels().band_factor(H, keep, flat, w, m)
    band = np.zeros((3 * w + 1, m), order="F")
    band.ravel(order="F")[flat] = H.take(keep)
    lu, lpiv, linfo = lapack.dgbtrf(band, w, w)
    assert info == linfo
    if info:
        return
    scale = np.abs(lu).max()
    assert np.abs(ab - lu.ravel(order="F")).max() <= RTOL * scale
    rhs = rng.normal(size=m)
    x = compiled_kernels().band_solve(ab, piv, w, place, rhs)
    # the free block as a dense matrix, in the free dofs' order: a backward-stable solve's residual
    A = ring.hessian(u).toarray()[np.ix_(free, free)]
    resid = np.abs(A @ x - rhs).max()
    assert resid <= 1e-13 * m * np.abs(A).max() * max(np.abs(x).max(), 1e-300) + 1e-13 * np.abs(rhs).max()
    b = np.empty(m)
    b[place] = rhs
    y, _ = lapack.dgbtrs(lu, w, w, b, lpiv)
    xl = y[place]
    if np.array_equal(piv, lpiv):  # the same pivots: the same arithmetic up to the order of the updates
        assert np.abs(x - xl).max() <= 1e-9 * np.abs(xl).max()


def test_equilibria_agree_with_numpy():
    """The example's exact rest, a held state and a hanging state by both paths: the same
    equilibria (to Newton's tolerance: displacements to 1e-9 of the sag, forces to 1e-8 of the weight)."""
    sc = fl.load_scenario(EXAMPLE)
    obj = sc.build_object()
    out = {}
    for enabled in (False, True):
        saved = exact_kernels.ENABLED
        exact_kernels.ENABLED = enabled
        try:
            ring = ExactRing.from_object(obj)
            rest = exact_rest(ring, sc.support_nodes)
            grasp = ExactGrasp(ring, rest, (30, 90), sc.support_nodes)
            held = grasp.solve([0.003, 0.01, -0.003, 0.01])
            hang = grasp.hang([0.006, 0.02, -0.006, 0.02])
            rates = grasp.rates(held, [1.0, 0.0, -1.0, 0.0])  # a squeeze (a rigid lift changes no force)
            out[enabled] = (rest, held, hang, rates)
        finally:
            exact_kernels.ENABLED = saved
    (r0, h0, g0, d0), (r1, h1, g1, d1) = out[False], out[True]
    sag, W = r0.sag, ring.weight
    for a, b in ((r0.displacement, r1.displacement), (h0.displacement, h1.displacement),
                 (g0.displacement, g1.displacement)):
        assert np.abs(a - b).max() <= 1e-9 * sag
    for a, b in ((r0.support_forces, r1.support_forces), (h0.finger_forces, h1.finger_forces),
                 (h0.support_forces, h1.support_forces), (g0.finger_forces, g1.finger_forces)):
        assert np.abs(a - b).max() <= 1e-8 * W
    assert np.array_equal(h0.active, h1.active)
    assert r0.stability == pytest.approx(r1.stability, rel=1e-7)  # an eigenvalue: sensitive to u
    assert rel(d1["finger_forces"], d0["finger_forces"]) <= 1e-7
    assert rel(d1["displacement"], d0["displacement"]) <= 1e-7


def test_environment_selects_the_numpy_path():
    assert exact_kernels.enabled_by({"FINGERLIFT_EXACT_KERNELS": "numpy"}) is False
    assert exact_kernels.enabled_by({"FINGERLIFT_EXACT_KERNELS": " NumPy "}) is False
    assert exact_kernels.enabled_by({"FINGERLIFT_EXACT_KERNELS": "numba"}) is True
    assert exact_kernels.enabled_by({}) is True


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(4, 60), st.booleans())
def test_tangent_factor_solves_like_lapack(seed, n, closed):
    """The Newton step's factorization (Cholesky where positive definite, else the LU): the
    same solution as LAPACK's band LU, to the conditioning's round-off."""
    ring, u, rng = random_ring(seed, n, closed)
    if rng.uniform() < 0.5:
        u = 1e-3 * u  # near the reference: positive definite with the rigid modes held
    fixed = np.array(sorted({0, 1, 2 * (n // 2) + 1} | set(rng.choice(2 * n, 3).tolist())), np.intp)
    H = reference(ring, "_hessian_data", u)
    free, _, place, keep, flat, w = ring._free_pattern(fixed)[:6]
    m = len(free)
    c, ab, piv, chol, info = compiled_kernels().tangent_factor(H, keep, flat, w, m)
    A = ring.hessian(u).toarray()[np.ix_(free, free)]
    lam = np.linalg.eigvalsh(0.5 * (A + A.T))
    if lam.min() > 1e-8 * np.abs(lam).max():
        assert chol  # clearly positive definite: Cholesky
    if info:
        return
    rhs = rng.normal(size=m)
    x = compiled_kernels().tangent_solve(c, ab, piv, chol, w, place, rhs)
    xd = np.linalg.solve(A, rhs)
    cond = np.abs(lam).max() / np.abs(lam).min()
    assert np.abs(x - xd).max() <= 1e-13 * m * cond * np.abs(xd).max()


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(6, 60))
def test_path_tangent_agrees_with_numpy(seed, n):
    """ExactRing.rate (one compiled call) against the NumPy path, near the reference shape
    (positive definite with the rigid modes held): the same rates to the conditioning's round-off."""
    ring, u, rng = random_ring(seed, n, True)
    u = 1e-3 * u
    fixed = np.array([0, 1, 2 * (n // 2) + 1, 2 * (n // 3), 2 * (n // 3) + 1])[::-1]  # unsorted on purpose
    dv = rng.normal(size=len(fixed)) * ring.size
    du0, dR0 = reference(ring, "rate", u, fixed, dv)
    du1, dR1 = compiled(ring, "rate", u, fixed, dv)
    free = np.setdiff1d(np.arange(2 * n), fixed)
    A = ring.hessian(u).toarray()[np.ix_(free, free)]
    lam = np.abs(np.linalg.eigvalsh(0.5 * (A + A.T)))
    cond = lam.max() / lam.min()
    assert rel(du1, du0) <= 1e-13 * n * cond
    assert rel(dR1, dR0) <= 1e-13 * n * cond


def test_compiled_continuation_is_the_python_loop_bit_for_bit(monkeypatch):
    """ExactRing.equilibrium's continuation in one compiled call (exact_kernels_jit.continuation)
    against its Python loop over the same compiled Newton iterations: the same equilibria, reactions,
    Newton iterations and continuation steps to the last bit, for the rest state (load stepping
    from the reference, with halvings), a chain of held states (each the next one's start, the
    tangent cached between them), a hanging state and a step that cannot be completed."""
    from fingerlift.errors import ExactSolveError

    sc = fl.load_scenario(EXAMPLE)
    obj = sc.build_object()
    rng = np.random.default_rng()
    moves = [rng.uniform(-1, 1, 4) * [0.004, 0.012, 0.004, 0.012] + [0.002, 0.006, -0.002, 0.006] for _ in range(4)]
    out = {}
    for loop in ("compiled", "python"):
        if loop == "python":
            monkeypatch.setattr(ExactRing, "_continue_compiled", lambda self, *a, **k: None)
        saved = exact_kernels.ENABLED
        exact_kernels.ENABLED = True
        try:
            ring = ExactRing.from_object(obj)
            rest = exact_rest(ring, sc.support_nodes)
            grasp = ExactGrasp(ring, rest, (30, 90), sc.support_nodes)
            got, state = [rest.displacement, rest.info], None
            for psi in moves:
                try:
                    state = grasp.solve(psi, state)
                except ExactSolveError as exc:
                    got.append(str(exc))
                    continue
                got += [state.displacement, state.finger_forces, state.support_forces, state.info]
            hang = grasp.hang([0.006, 0.02, -0.006, 0.02])
            got += [hang.displacement, hang.finger_forces, hang.info]
            s1, s2 = sc.support_nodes
            fixed = np.array([60, 61, 180, 181, 2 * s1 + 1, 2 * s2 + 1])
            target = rest.displacement.ravel()[fixed] + [0.05, 0.01, -0.05, 0.01, 0.0, 0.0]
            # Newton cut to 2 and 4 iterations: a continuation of hundreds of steps with halvings
            for its in (2, 4):
                u, R, info = ring.equilibrium(rest.displacement, fixed, target, max_iterations=its)
                got += [u, R, info]
            try:  # and in too few halvings: the same failure
                ring.equilibrium(rest.displacement, fixed, target, max_iterations=2, max_halvings=2)
            except ExactSolveError as exc:
                got.append(str(exc))
            out[loop] = got
        finally:
            exact_kernels.ENABLED = saved
    a, b = out["compiled"], out["python"]
    assert len(a) == len(b) and isinstance(a[-1], str) and a[-5]["steps"] > 100
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y)
        else:
            assert x == y
