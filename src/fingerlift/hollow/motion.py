"""Exact certification of straight segments in C-space (Section III-D).

Along Psi(t) = Psi_a + t (Psi_b - Psi_a) every constraint of
:class:`~fingerlift.hollow.cspace.HollowCSpace` is a quadratic p(t) = c0 + c1 t + c2 t^2, so the
whole segment is valid exactly when min over [0, 1] of every p is >= -rtol. The minimum of
a quadratic on an interval is at an end or at its vertex: no sampling, no root finding
unless the segment fails, and then the first violation is the smallest root of p + rtol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SegmentCheck:
    """Result of the exact segment test.

    Attributes
    ----------
    valid : bool
        True when every state of the segment is valid.
    t_exit : float
        First parameter in [0, 1] where the segment leaves the C-space (1.0 when valid).
    constraint : int
        Index of the constraint that is violated first (-1 when valid).
    """

    valid: bool
    t_exit: float
    constraint: int


def quadratic_min_01(c: np.ndarray) -> np.ndarray:
    """Minimum over t in [0, 1] of c0 + c1 t + c2 t^2, for coefficient arrays (..., 3)."""
    return _min_01_many(c[..., 0], c[..., 1], c[..., 2])


def first_root_01(c0: float, c1: float, c2: float) -> float:
    """Smallest t in [0, 1] with c0 + c1 t + c2 t^2 = 0 (nan if none)."""
    if abs(c2) <= 1e-14 * (abs(c1) + abs(c0)):
        if c1 == 0:
            return math.nan
        r = -c0 / c1
        return r if 0.0 <= r <= 1.0 else math.nan
    disc = c1 * c1 - 4 * c2 * c0
    if disc < 0:
        return math.nan
    q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))  # stable quadratic formula
    r = q / c2
    best = r if 0.0 <= r <= 1.0 else math.inf
    if q != 0:
        r = c0 / q
        if 0.0 <= r <= 1.0 and r < best:
            best = r
    return best if best != math.inf else math.nan


def _min_01(c0: float, c1: float, c2: float) -> float:
    """Minimum over [0, 1] of c0 + c1 t + c2 t^2 (scalar twin of :func:`quadratic_min_01`)."""
    m = min(c0, c0 + c1 + c2)
    if c2 > 0:
        tv = -c1 / (2 * c2)
        if 0 < tv < 1:
            m = min(m, c0 + tv * (c1 + tv * c2))
    return m


def certify(coefficients: np.ndarray, rtol: float) -> SegmentCheck:
    """Decide exactly whether constraints with coefficients (m, 3) stay >= -rtol on [0, 1].

    A handful of constraints per segment: plain floats are faster here than array operations.
    """
    best_t, best_j = 1.0, -1
    for j, (c0, c1, c2) in enumerate(coefficients.tolist()):
        if _min_01(c0, c1, c2) >= -rtol:
            continue
        t = 0.0 if c0 < -rtol else first_root_01(c0 + rtol, c1, c2)
        if t != t:  # nan: cannot happen for a real violation; be conservative
            t = 0.0
        if best_j < 0 or t < best_t:
            best_t, best_j = t, j
    return SegmentCheck(best_j < 0, best_t if best_j >= 0 else 1.0, best_j)


def check_segment(space, a: np.ndarray, b: np.ndarray) -> SegmentCheck:
    """Exact test of the segment from state ``a`` to state ``b`` in ``space``."""
    a = np.asarray(a, float)
    return certify(space.constraint_polynomials(a, np.asarray(b, float) - a), space.rtol)


def segments_valid(space, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched exact test: validity of the segments a[k] -> b[k], arrays (k, 4) -> (k,) bool."""
    a = np.asarray(a, float)
    coeffs = space.constraint_polynomials(a, np.asarray(b, float) - a)
    return np.all(quadratic_min_01(coeffs) >= -space.rtol, axis=-1)



# -- fast exact exit fractions -------------------------------------------------------------
# The RRT asks one question millions of times: how far along a segment does the C-space hold?
# Instead of the eight general quadratic forms, both routines below follow the forces and
# normals themselves, in the planner's coordinates q (Psi = U q): along q(t) = a + t d,
# f_i(t) = f_a + t f_d and a_i(t) = a_a + t a_d (eqs. 15, 16), so f.a and f x a are
# quadratics in t whose coefficients take a handful of products. The scalar routine and the
# batched one perform the same float operations in the same order, so they return identical
# numbers: the RRT may use either for any segment.


@dataclass(frozen=True)
class SegmentModel:
    """The reduced model in planning coordinates q (Psi = U q), for :func:`exit_fraction`
    and :func:`exit_fractions`.

    Attributes
    ----------
    M : (8, 3) ndarray
        q -> (f_1, f_2, L_1 Psi, L_2 Psi) (N/m, 1): forces and normal changes, eqs. (15, 16).
    n : (4,) ndarray
        Resting normals (n_1, n_2) (m).
    k : float
        kappa mu.
    scale : (2,) ndarray
        1 / (|n_i| W) per finger (1 / (N m)), the cone constraints' scaling.
    S, s0 : (2, 3) and (2,) ndarrays
        Support forces / W as S q + s0 (eq. 19).
    rtol : float
    """

    M: np.ndarray
    n: np.ndarray
    k: float
    scale: np.ndarray
    S: np.ndarray
    s0: np.ndarray
    rtol: float

    @classmethod
    def of(cls, space) -> "SegmentModel":
        U = space.U
        return cls(np.vstack([space.C1, space.L.reshape(4, 4)]) @ U, space.n.ravel().copy(), float(space.k),
                   1.0 / (space.normal_scale * space.weight), space.C2 @ U / space.weight, space.J / space.weight,
                   float(space.rtol))

    @property
    def lists(self):
        """The same numbers as Python floats (for the scalar routine)."""
        return (self.M.tolist(), self.n.tolist(), self.k, self.scale.tolist(), self.S.tolist(), self.s0.tolist(),
                self.rtol)


def _cone_coefficients(fa0, fa1, aa0, aa1, fd0, fd1, ad0, ad1):
    """(f.a, f x a) along the segment as (c0, c1, c2) each; works on floats and on arrays."""
    dot = (fa0 * aa0 + fa1 * aa1, (fa0 * ad0 + fa1 * ad1) + (fd0 * aa0 + fd1 * aa1), fd0 * ad0 + fd1 * ad1)
    crs = (fa0 * aa1 - fa1 * aa0, (fa0 * ad1 - fa1 * ad0) + (fd0 * aa1 - fd1 * aa0), fd0 * ad1 - fd1 * ad0)
    return dot, crs


def exit_fraction(model, a, b) -> float:
    """Exact test of one segment a -> b (planning coordinates q, m): 1.0 when valid, else the
    first t in [0, 1) where a constraint drops below -rtol (as :func:`check_segment`'s ``t_exit``).

    ``model`` is :attr:`SegmentModel.lists`. Plain floats: several times faster than array
    operations for a single segment.
    """
    M, n, k, scale, S, s0, rtol = model
    a0, a1, a2 = a
    d0, d1, d2 = b[0] - a0, b[1] - a1, b[2] - a2
    if not math.isfinite(a0 + a1 + a2 + d0 + d1 + d2):  # nan or inf: nothing is certified
        return 0.0
    A = [m0 * a0 + m1 * a1 + m2 * a2 for m0, m1, m2 in M]
    D = [m0 * d0 + m1 * d1 + m2 * d2 for m0, m1, m2 in M]
    polys = []
    for i in (0, 1):
        (p0, p1, p2), (q0, q1, q2) = _cone_coefficients(
            A[2 * i], A[2 * i + 1], A[4 + 2 * i] + n[2 * i], A[5 + 2 * i] + n[2 * i + 1],
            D[2 * i], D[2 * i + 1], D[4 + 2 * i], D[5 + 2 * i])
        s = scale[i]
        polys += ((s * (k * p0 - q0), s * (k * p1 - q1), s * (k * p2 - q2)),
                  (s * (k * p0 + q0), s * (k * p1 + q1), s * (k * p2 + q2)), (s * p0, s * p1, s * p2))
    for (m0, m1, m2), c in zip(S, s0):
        polys.append((m0 * a0 + m1 * a1 + m2 * a2 + c, m0 * d0 + m1 * d1 + m2 * d2, 0.0))
    best, floor = 1.0, -rtol
    for c0, c1, c2 in polys:
        end = c0 + c1 + c2  # _min_01, inlined (comparisons, not min(): the same values, faster)
        low = c0 if c0 <= end else end
        if c2 > 0:
            tv = -c1 / (2 * c2)
            if 0 < tv < 1:
                vertex = c0 + tv * (c1 + tv * c2)
                if vertex < low:
                    low = vertex
        if low >= floor:
            continue
        t = 0.0 if c0 < floor else first_root_01(c0 + rtol, c1, c2)
        if t != t:  # nan cannot happen for a real violation: be conservative
            t = 0.0
        if t < best:
            best = t
        if best == 0.0:
            break
    return best


def _min_01_many(c0, c1, c2):
    """:func:`_min_01` elementwise, the same float operations (:func:`quadratic_min_01` on separate arrays)."""
    m = np.minimum(c0, c0 + c1 + c2)
    with np.errstate(divide="ignore", invalid="ignore"):
        tv = -c1 / (2 * c2)
        inner = (c2 > 0) & (0 < tv) & (tv < 1)
        return np.where(inner, np.minimum(m, c0 + tv * (c1 + tv * c2)), m)


def _first_roots_01(c0, c1, c2):
    """:func:`first_root_01` elementwise, the same float operations (nan where no root)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        linear = np.abs(c2) <= 1e-14 * (np.abs(c1) + np.abs(c0))
        disc = c1 * c1 - 4 * c2 * c0
        q = -0.5 * (c1 + np.copysign(np.sqrt(np.maximum(disc, 0.0)), c1))
        r1 = np.where(linear, np.where(c1 != 0, -c0 / c1, np.nan), np.where(disc >= 0, q / c2, np.nan))
        r2 = np.where(linear | (disc < 0) | (q == 0), np.nan, c0 / q)
    r1 = np.where((r1 >= 0) & (r1 <= 1), r1, np.inf)
    r2 = np.where((r2 >= 0) & (r2 <= 1), r2, np.inf)
    r = np.minimum(r1, r2)
    return np.where(np.isfinite(r), r, np.nan)


@np.errstate(invalid="ignore", over="ignore")  # non-finite rows are rejected below
def exit_fractions(model: SegmentModel, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`exit_fraction` for many segments a[j] -> b[j], (m, 3) arrays -> (m,), identical numbers."""
    a = np.asarray(a, float)
    d = np.asarray(b, float) - a
    M, n, rtol = model.M, model.n, model.rtol
    A = a[:, 0, None] * M[:, 0] + a[:, 1, None] * M[:, 1] + a[:, 2, None] * M[:, 2]
    D = d[:, 0, None] * M[:, 0] + d[:, 1, None] * M[:, 1] + d[:, 2, None] * M[:, 2]
    dot, crs = _cone_coefficients(A[:, 0:4:2], A[:, 1:4:2], A[:, 4::2] + n[0::2], A[:, 5::2] + n[1::2],
                                  D[:, 0:4:2], D[:, 1:4:2], D[:, 4::2], D[:, 5::2])  # each (m, 2): per finger
    k, s = model.k, model.scale
    cones = [np.stack([s * (k * p - q), s * (k * p + q), s * p], axis=-1) for p, q in zip(dot, crs)]  # (m, 2, 3)
    S = model.S
    sup0 = a[:, 0, None] * S[:, 0] + a[:, 1, None] * S[:, 1] + a[:, 2, None] * S[:, 2] + model.s0
    sup1 = d[:, 0, None] * S[:, 0] + d[:, 1, None] * S[:, 1] + d[:, 2, None] * S[:, 2]
    c0 = np.concatenate([cones[0].reshape(-1, 6), sup0], axis=1)  # constraint order of exit_fraction
    c1 = np.concatenate([cones[1].reshape(-1, 6), sup1], axis=1)
    c2 = np.concatenate([cones[2].reshape(-1, 6), np.zeros_like(sup1)], axis=1)
    low = ~(_min_01_many(c0, c1, c2) >= -rtol)  # (nan counts as a violation)
    out = np.ones(len(a))
    out[~np.isfinite(a.sum(axis=1) + d.sum(axis=1))] = 0.0  # nan or inf: nothing is certified, as in exit_fraction
    low[out == 0.0] = False
    rows = np.flatnonzero(low.any(axis=1))
    if len(rows):
        c0, c1, c2, low = c0[rows], c1[rows], c2[rows], low[rows]
        t = np.where(c0 < -rtol, 0.0, _first_roots_01(c0 + rtol, c1, c2))
        t = np.where(np.isnan(t), 0.0, t)
        out[rows] = np.minimum(1.0, np.where(low, t, np.inf).min(axis=1))
    return out
