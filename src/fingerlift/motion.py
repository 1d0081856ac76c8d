"""Exact certification of straight segments in C-space (Section III-D).

Along Psi(t) = Psi_a + t (Psi_b - Psi_a) every constraint of
:class:`~fingerlift.cspace.HollowCSpace` is a quadratic p(t) = c0 + c1 t + c2 t^2, so the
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
    c0, c1, c2 = c[..., 0], c[..., 1], c[..., 2]
    p1 = c0 + c1 + c2
    with np.errstate(divide="ignore", invalid="ignore"):
        tv = np.where(c2 > 0, -c1 / (2 * c2), 0.0)
    inside = (c2 > 0) & (tv > 0) & (tv < 1)
    pv = np.where(inside, c0 + tv * (c1 + tv * c2), np.inf)
    return np.minimum(np.minimum(c0, p1), pv)


def first_root_01(c0: float, c1: float, c2: float) -> float:
    """Smallest t in [0, 1] with c0 + c1 t + c2 t^2 = 0 (nan if none)."""
    if abs(c2) <= 1e-14 * (abs(c1) + abs(c0)):
        roots = [-c0 / c1] if c1 != 0 else []
    else:
        disc = c1 * c1 - 4 * c2 * c0
        if disc < 0:
            return float("nan")
        q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))  # stable quadratic formula
        roots = [q / c2] + ([c0 / q] if q != 0 else [])
    roots = [r for r in roots if 0.0 <= r <= 1.0]
    return float(min(roots)) if roots else float("nan")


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
