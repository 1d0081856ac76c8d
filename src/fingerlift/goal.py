"""The least-work lift-off state of a hollow object (Section III-C).

Lift-off means both support forces vanish: C2 Psi + J = 0 (eq. 19). Its solutions are
Psi = Psi_c + alpha V1 + beta V2 with Psi_c = -C2^T (C2 C2^T)^{-1} J; alpha (a translation of
both fingers along x) changes neither forces nor normals, so alpha = 0 (eq. 20). On that
line the work 1/2 Psi^T C1 Psi is a quadratic in beta (eq. 21) and every cone constraint a
quadratic in beta (eqs. 22, 23 after the factorization in :mod:`fingerlift.cspace`). The
goal minimizes the work over the feasible set, a finite union of closed intervals whose
ends are roots of the constraints: the minimizer is the unconstrained vertex, if feasible,
or one of those roots. No grid.
"""

from __future__ import annotations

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


def _real_roots(c: np.ndarray) -> list[float]:
    """Real roots of c0 + c1 x + c2 x^2 (empty for a constant)."""
    c0, c1, c2 = c
    scale = max(abs(c0), abs(c1), abs(c2))
    if scale == 0:
        return []
    if abs(c2) <= 1e-13 * scale:
        return [-c0 / c1] if abs(c1) > 1e-13 * scale else []
    disc = c1 * c1 - 4 * c2 * c0
    if disc < 0:
        return []
    q = -0.5 * (c1 + np.copysign(np.sqrt(disc), c1))
    return [q / c2] + ([c0 / q] if q != 0 else [])


def _minimize(poly: np.ndarray, w: np.ndarray, rtol: float):
    """Minimize w0 + w1 b + w2 b^2 (w2 > 0) subject to every poly[j] (c0, c1, c2) >= 0.

    Returns the minimizer (or None when infeasible) and the feasible set as closed intervals.
    """
    def ok(b: np.ndarray) -> np.ndarray:  # feasibility of many betas at once
        b = b[:, None]
        return np.all(poly[:, 0] + b * (poly[:, 1] + b * poly[:, 2]) >= -rtol, axis=1)

    roots = np.array(sorted({r for c in poly for r in _real_roots(c)}))
    candidates = np.concatenate([[-w[1] / (2 * w[2])], roots])
    feasible = candidates[ok(candidates)]
    # the feasible set as intervals, for the report: test one point inside each gap
    far = max(1.0, np.abs(roots).max(initial=0.0)) * 1e3
    edges = np.concatenate([[-np.inf], roots, [np.inf]])
    lo, hi = edges[:-1], edges[1:]
    mids = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi),
                    np.where(np.isfinite(hi), hi - far, np.where(np.isfinite(lo), lo + far, 0.0)))
    intervals = []
    for a, b in zip(lo[ok(mids)], hi[ok(mids)]):
        if intervals and intervals[-1][1] == a:
            intervals[-1] = (intervals[-1][0], float(b))
        else:
            intervals.append((float(a), float(b)))
    if len(feasible) == 0:
        return None, intervals
    return float(feasible[np.argmin(w[0] + feasible * (w[1] + feasible * w[2]))]), intervals


def _lift_off_line(space):
    """Psi_c and V2 of eq. (20), or None for Psi_c when C2 is rank deficient."""
    C2, J = space.C2, space.J
    s = np.linalg.svd(C2, compute_uv=False)
    psi_c = -C2.T @ np.linalg.solve(C2 @ C2.T, J) if s[-1] > 1e-10 * s[0] else None
    return psi_c, space.V2


def _work_coefficients(space, psi_c, v2) -> np.ndarray:
    C1 = space.C1
    return np.array([0.5 * psi_c @ C1 @ psi_c, psi_c @ C1 @ v2, 0.5 * v2 @ C1 @ v2])  # eq. (21)


def _goal(space, psi_c, v2, poly, what: str) -> Goal:
    beta, intervals = _minimize(poly, _work_coefficients(space, psi_c, v2), space.rtol)
    if beta is None:
        return Goal(False, None, None, None, intervals, [],
                    f"no lift-off state {what} keeps both finger forces inside their friction cones "
                    f"(kappa*mu = {space.k:.4g})", psi_c, v2)
    psi = psi_c + beta * v2
    values = poly[:, 0] + beta * (poly[:, 1] + beta * poly[:, 2])
    active = [int(j) for j in np.flatnonzero(np.abs(values) <= 1e3 * space.rtol)]
    return Goal(True, psi, beta, float(space.work(psi)), intervals, active, None, psi_c, v2)


def least_work_goal(space) -> Goal:
    """The goal state Psi* of a :class:`~fingerlift.cspace.HollowCSpace` (eqs. 19-23)."""
    psi_c, v2 = _lift_off_line(space)
    if psi_c is None:
        return Goal(False, None, None, None, [], [], "the support forces cannot be zeroed: C2 is rank deficient",
                    np.full(4, np.nan), v2)
    poly = space.constraint_polynomials(psi_c, v2)[:N_CONE]  # (6, 3), quadratics in beta
    return _goal(space, psi_c, v2, poly, "")


def straight_squeeze_goal(space) -> Goal:
    """The least-work lift-off state that a straight motion from rest reaches validly.

    Along t Psi(beta) every constraint is t (c1(beta) + t c2(beta)) (all vanish at rest),
    so the whole segment is valid exactly when c1 >= 0 and c1 + c2 >= 0, again quadratics
    in beta (found here by exact interpolation at three values of beta). The work saved by
    planning is this goal's work minus :func:`least_work_goal`'s.
    """
    psi_c, v2 = _lift_off_line(space)
    if psi_c is None:
        return Goal(False, None, None, None, [], [], "the support forces cannot be zeroed: C2 is rank deficient",
                    np.full(4, np.nan), v2)
    scale = float(np.linalg.norm(psi_c)) or 1.0
    betas = np.array([-scale, 0.0, scale])
    psis = psi_c + betas[:, None] * v2
    c = space.constraint_polynomials(np.zeros_like(psis), psis)[:, :N_CONE]  # (3, 6, 3) in t
    ends = np.stack([c[..., 1], c[..., 1] + c[..., 2]], axis=-1).reshape(3, -1)  # c1, c1 + c2 at each beta
    V = np.vander(betas, 3, increasing=True)  # exact quadratic interpolation in beta
    poly = np.linalg.solve(V, ends).T  # (12, 3)
    return _goal(space, psi_c, v2, poly, "reachable by a straight squeeze")
