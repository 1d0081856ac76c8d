"""The least-work lift-off state of a hollow object (Section III-C).

Lift-off means both support forces vanish: C2 Psi + J = 0 (eq. 19). Its solutions are
Psi = Psi_c + alpha V1 + beta V2 with Psi_c = -C2^T (C2 C2^T)^{-1} J; alpha (a translation of
both fingers along x) changes neither forces nor normals, so alpha = 0 (eq. 20). On that
line the work 1/2 Psi^T C1 Psi is a quadratic in beta (eq. 21) and every cone constraint a
quadratic in beta (eqs. 22, 23 after the factorization in :mod:`fingerlift.hollow.cspace`). The
goal minimizes the work over the feasible set, a finite union of closed intervals whose
ends are roots of the constraints: the minimizer is the unconstrained vertex, if feasible,
or one of those roots. No grid.

One tolerance rule: a goal reported feasible passes the space's own validity test,
:meth:`~fingerlift.hollow.cspace.HollowCSpace.is_valid` (every constraint >= -rtol, evaluated
at Psi itself). A root of a constraint polynomial is exact only up to round-off, and where the
constraint's terms are large (a soft ring, a goal far from rest) the constraint evaluated at
the rounded Psi can fall a little below -rtol; the goal is then moved from the root into its
feasible interval by the smallest step, doubling from a few ulps of beta, that passes
:meth:`is_valid` (:func:`valid_beta`). The work changes by round-off only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

N_CONE = 6  # the cone constraints come first in HollowCSpace.constraints


@dataclass(frozen=True)
class Goal:
    """The least-work lift-off state.

    Attributes
    ----------
    feasible : bool
        Whether any lift-off state keeps both forces in their narrowed cones.
    psi : (4,) ndarray or None
        The goal state Psi* (m).
    beta : float or None
        Its coordinate along V2 (m).
    work : float or None
        Work done by the fingers, 1/2 Psi*^T C1 Psi* (J).
    intervals : list of (float, float)
        The feasible set of beta (m), as closed intervals (ends may be +-inf).
    active : list of int
        Indices of the constraints that are active (zero) at the goal.
    reason : str or None
        Why there is no goal, when infeasible.
    """

    feasible: bool
    psi: np.ndarray | None
    beta: float | None
    work: float | None
    intervals: list
    active: list
    reason: str | None
    psi_c: np.ndarray
    v2: np.ndarray


def _real_roots(poly: np.ndarray) -> list[float]:
    """The real roots of every row c0 + c1 x + c2 x^2 of ``poly`` (m, 3), sorted, without repeats.

    A row whose c2 is negligible (at most 1e-13 of its largest coefficient) is linear; one
    whose c1 is negligible too is constant and has no root. Quadratics use the stable formula
    q = -(c1 + sign(c1) sqrt(c1^2 - 4 c2 c0)) / 2, roots q / c2 and c0 / q. (Plain floats:
    for a dozen rows numpy's per-call cost would dominate.)
    """
    roots = set()
    for c0, c1, c2 in poly.tolist():
        a1, a2 = abs(c1), abs(c2)
        tiny = 1e-13 * max(abs(c0), a1, a2)
        if a2 > tiny:
            disc = c1 * c1 - 4.0 * c2 * c0
            if disc >= 0:
                q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))
                roots.add(q / c2)
                if q != 0:
                    roots.add(c0 / q)
        elif a1 > tiny:
            roots.add(-c0 / c1)
    return sorted(roots)


def minimize_on_line(poly: np.ndarray, w: np.ndarray, rtol: float):
    """Minimize w0 + w1 b + w2 b^2 (w2 > 0) subject to every poly[j] (c0, c1, c2) >= 0.

    The minimizer is the unconstrained vertex, if feasible, or a root of a constraint. The
    feasible set, reported as closed intervals, is found by testing one point inside each gap
    between consecutive roots. Every candidate and gap point is tested against every constraint
    at once. Returns the minimizer (or None when infeasible) and the intervals.
    """
    roots = _real_roots(poly)
    lo, hi = [-math.inf] + roots, roots + [math.inf]
    if roots:
        far = max(1.0, abs(roots[0]), abs(roots[-1])) * 1e3
        mids = [roots[0] - far] + [0.5 * (a + b) for a, b in zip(roots, roots[1:])] + [roots[-1] + far]
    else:
        mids = [0.0]
    w0, w1, w2 = np.asarray(w, float).tolist()
    points = [-w1 / (2.0 * w2)] + roots + mids  # vertex, roots, one point per gap
    x = np.array(points)[:, None]
    c0, c1, c2 = poly.T
    ok = ((c0 + x * (c1 + x * c2)).min(axis=1) >= -rtol).tolist()
    n_cand = 1 + len(roots)
    intervals = []
    for a, b, good in zip(lo, hi, ok[n_cand:]):
        if not good:
            continue
        if intervals and intervals[-1][1] == a:
            intervals[-1] = (intervals[-1][0], b)
        else:
            intervals.append((a, b))
    feasible = [x for x, good in zip(points[:n_cand], ok) if good]
    if not feasible:
        return None, intervals
    return min(feasible, key=lambda x: w0 + x * (w1 + x * w2)), intervals


def _work_coefficients(space, psi_c, v2) -> np.ndarray:
    """(a0, a1, a2) / 2 of eq. (21): the work 1/2 Psi^T C1 Psi along Psi_c + beta V2 is
    a0/2 + a1/2 beta + a2/2 beta^2 (for the space's own lift-off line also in
    :attr:`~fingerlift.hollow.cspace.HollowCSpace.lift_off_polynomials`)."""
    M = np.array([psi_c, v2])
    (pcp, pcv), (_, vv) = (M @ space.C1 @ M.T).tolist()
    return np.array([0.5 * pcp, pcv, 0.5 * vv])  # eq. (21)


def valid_beta(is_valid, psi_c, v2, beta: float, intervals) -> float | None:
    """``beta`` itself when Psi(beta) passes ``is_valid`` (a space's validity test), else the nearest point inside its
    feasible interval that does (steps doubling from 4 ulps of |beta|, at most to mid-interval);
    None when there is none."""
    if is_valid(psi_c + beta * v2):
        return beta
    inside = [(a, b) for a, b in intervals if a - 1e-9 * max(1.0, abs(a)) <= beta <= b + 1e-9 * max(1.0, abs(b))]
    if not inside:
        return None
    a, b = inside[0]
    span = b - a if math.isfinite(b - a) else 2.0 * max(1.0, abs(beta))
    direction = 1.0 if abs(beta - a) <= abs(b - beta) else -1.0
    step = 4.0 * math.ulp(max(abs(beta), 1e-300))
    while step <= 0.5 * span:
        x = beta + direction * step
        if is_valid(psi_c + x * v2):
            return x
        step *= 2.0
    return None


def _goal(space, psi_c, v2, poly, w, what: str) -> Goal:
    beta, intervals = minimize_on_line(poly, w, space.rtol)
    if beta is not None:
        beta = valid_beta(space.is_valid, psi_c, v2, beta, intervals)
    if beta is None:
        return Goal(False, None, None, None, intervals, [],
                    f"no lift-off state {what} keeps both finger forces inside their friction cones "
                    f"(kappa*mu = {space.k:.4g})", psi_c, v2)
    psi = psi_c + beta * v2
    tol = 1e3 * space.rtol
    active = [j for j, (c0, c1, c2) in enumerate(poly.tolist()) if abs(c0 + beta * (c1 + beta * c2)) <= tol]
    work = 0.5 * float(psi @ space.C1 @ psi)  # eq. (21) at the goal
    return Goal(True, psi, beta, work, intervals, active, None, psi_c, v2)


def _rank_deficient(v2) -> Goal:
    return Goal(False, None, None, None, [], [], "the support forces cannot be zeroed: C2 is rank deficient",
                np.full(4, np.nan), v2)


def least_work_goal(space) -> Goal:
    """The goal state Psi* of a :class:`~fingerlift.hollow.cspace.HollowCSpace` (eqs. 19-23)."""
    psi_c, v2 = space.lift_off_line  # eq. (20); psi_c is None when C2 is rank deficient
    if psi_c is None:
        return _rank_deficient(v2)
    work, poly, _ = space.lift_off_polynomials  # eq. (21); (6, 3), quadratics in beta (eqs. 22, 23)
    return _goal(space, psi_c, v2, poly, work, "")


def straight_squeeze_goal(space) -> Goal:
    """The least-work lift-off state that a straight motion from rest reaches validly.

    Along t Psi(beta) every constraint is t (c1(beta) + t c2(beta)) (all vanish at rest),
    so the whole segment is valid exactly when c1 >= 0 and c1 + c2 >= 0, again quadratics
    in beta: c1(beta) = b_j . Psi(beta) is the constraint's linear part, and c1 + c2 is its
    value at Psi(beta), the polynomial of :func:`least_work_goal`. The work saved by planning
    is this goal's work minus :func:`least_work_goal`'s.
    """
    psi_c, v2 = space.lift_off_line  # eq. (20); psi_c is None when C2 is rank deficient
    if psi_c is None:
        return _rank_deficient(v2)
    work, values, slopes = space.lift_off_polynomials
    poly = np.zeros((2 * N_CONE, 3))
    poly[0::2, :2] = slopes  # c1 (linear in beta)
    poly[1::2] = values  # c1 + c2: the constraint at t = 1
    return _goal(space, psi_c, v2, poly, work, "reachable by a straight squeeze")
