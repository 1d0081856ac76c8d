"""Cone margins of a hollow C-space that a sweep records and excludes by: the smallest margin along
a path, and whether the resting state is an isolated point of the C-space.
"""

from __future__ import annotations

import numpy as np


# -- the cone margin along a path -------------------------------------------------------
def _max_abs_angles(X: np.ndarray, D: np.ndarray) -> np.ndarray:
    """max over t in [0, 1] of |atan2(X(t), D(t))|, for quadratics given as rows (c0, c1, c2).

    d/dt (X / D) vanishes where X' D - X D' = 0, a quadratic (the cubic terms cancel), so
    the maximum is at an end or at one of its roots. A factor t common to X and D (forces
    vanish at rest, Psi = 0) is divided out first: the angle at t = 0 is then its limit.
    Roots that are complex or outside (0, 1) are replaced by t = 0, an end anyway.
    """
    rest = (X[:, :1] == 0.0) & (D[:, :1] == 0.0)
    shift = lambda c: np.where(rest, np.column_stack([c[:, 1:], np.zeros(len(c))]), c)  # noqa: E731
    X, D = shift(X), shift(D)
    q0 = X[:, 1] * D[:, 0] - X[:, 0] * D[:, 1]
    q1 = 2.0 * (X[:, 2] * D[:, 0] - X[:, 0] * D[:, 2])
    q2 = X[:, 2] * D[:, 1] - X[:, 1] * D[:, 2]
    with np.errstate(all="ignore"):  # stable quadratic formula; degenerate cases give nan or inf
        q = -0.5 * (q1 + np.copysign(np.sqrt(q1 * q1 - 4.0 * q2 * q0), q1))
        roots = np.column_stack([q / q2, q0 / q])
    roots = np.where((roots > 0.0) & (roots < 1.0), roots, 0.0)
    t = np.column_stack([np.zeros(len(X)), np.ones(len(X)), roots])  # (m, 4) candidates
    value = lambda c: c[:, :1] + t * (c[:, 1:2] + t * c[:, 2:])  # noqa: E731
    return np.abs(np.arctan2(value(X), value(D))).max(axis=1)


def path_min_margin(space, path: np.ndarray) -> float:
    """Least cone margin (rad) along a piecewise-linear path of a hollow C-space, exactly.

    The margin of finger i is atan(kappa mu) - |theta_i|, theta_i the angle between its force
    and its deformed normal (:meth:`~fingerlift.hollow.cspace.HollowCSpace.cone_margin`). On a
    segment both f . a and f x a are quadratics in t, read off the constraint polynomials
    (:meth:`~fingerlift.hollow.cspace.HollowCSpace.constraint_polynomials`), so the extreme angle is
    found in closed form (:func:`_max_abs_angles`), not by sampling.

    Parameters
    ----------
    space : HollowCSpace
    path : (k, 4) ndarray
        States Psi (m), k >= 2.
    """
    path = np.asarray(path, float)
    poly = space.constraint_polynomials(path[:-1], np.diff(path, axis=0))[:, :6]  # (k-1, 6, 3)
    cone = poly.reshape(-1, 3, 3)  # per segment and finger: k D - X, k D + X, D (one scale)
    X, D = (cone[:, 1] - cone[:, 0]) / 2, cone[:, 2]
    return float(np.arctan(space.k) - _max_abs_angles(X, D).max())


def start_is_isolated(space, tol: float = 1e-9) -> bool:
    """Whether the resting state Psi = 0 is an isolated point of a hollow C-space.

    At rest every finger force vanishes, so valid motions from rest form the polyhedral cone
    of :meth:`~fingerlift.hollow.cspace.HollowCSpace.start_cone`; when it has no interior (margin <= ``tol``)
    every motion pushes a force out of its narrowed cone at once and no path, straight or
    curved, leaves the start. (A cone with an empty interior but a boundary ray is counted as
    isolated too: the planner could not follow such a ray.)
    """
    return space.start_cone()[1] <= tol
