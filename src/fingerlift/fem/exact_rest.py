"""The geometrically exact ring (:class:`~fingerlift.fem.exact_ring.ExactRing`) at rest on its two
frictionless table supports under gravity: the equilibrium by load stepping from the reference,
its support forces and its stability (the lowest eigenvalue of the constrained tangent stiffness
against that of the linear K).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ExactSolveError
from .exact_ring import FORCE_RTOL, ExactRing

#: A support pulling by more than this fraction of the weight is released.
PULL_RTOL = 1e-11
#: The rest state is stable when the constrained tangent stiffness's lowest eigenvalue exceeds
#: this fraction of the same eigenvalue of the linear stiffness K.
STABLE_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class ExactRest:
    """The exact ring at rest on its two frictionless supports under gravity.

    Attributes
    ----------
    positions : (n, 2) ndarray
        Deformed node positions (m).
    displacement : (n, 2) ndarray
        positions - reference (m); the first support's x is held (the gauge, as ring_rest's).
    support_forces : (2,) ndarray
        Upward table forces (N); they sum to the weight. A negative one pulls: the ring would
        tip over, and it is not at rest on the table.
    gauge_force : float
        Reaction of the x gauge (N), zero up to round-off.
    lowest_eigenvalue : float
        Lowest eigenvalue of the tangent stiffness restricted to the admissible motions (both
        supports on the table, the x translation removed by the gauge), N/m.
    stability : float
        ``lowest_eigenvalue`` over the same eigenvalue of the linear K at the reference: 1 for
        the undeformed ring, 0 at the loss of stability.
    stable : bool
        stability > STABLE_RTOL and both supports push.
    self_intersecting : bool
        The deformed ring crosses itself.
    sag : float
        Largest nodal displacement (m).
    info : dict
        Newton iterations and load steps.
    """

    positions: np.ndarray
    displacement: np.ndarray
    support_forces: np.ndarray
    gauge_force: float
    lowest_eigenvalue: float
    stability: float
    stable: bool
    self_intersecting: bool
    sag: float
    info: dict


def exact_rest(ring: ExactRing, supports, *, tol: float = FORCE_RTOL) -> ExactRest:
    """The rest state on two frictionless supports: y = 0 held there, x free, x of the first
    support held as the gauge (its reaction is zero: gravity has no x part); the supports
    hold the rotation. Gravity is applied by load stepping from the reference (continuation
    in the load factor, halved on failure).

    Raises
    ------
    ExactSolveError
        No equilibrium found even with small load steps.
    """
    s1, s2 = (int(s) for s in supports)
    fixed = np.array([2 * s1 + 1, 2 * s2 + 1, 2 * s1])
    values = np.array([-ring.nodes[s1, 1], -ring.nodes[s2, 1], 0.0])  # on y = 0; the x gauge
    try:
        u, R, info = ring.equilibrium(np.zeros(2 * ring.n), fixed, values, load0=np.zeros(2 * ring.n), tol=tol,
                                      max_halvings=16)
    except ExactSolveError as exc:
        raise ExactSolveError(f"no rest state found: {exc}") from None
    R = ring.gradient(u)[fixed] - ring.load[fixed]
    lam_u = ring.tangent_eigenvalues(u, fixed, 1)[0]
    lam_K = ring.tangent_eigenvalues(np.zeros_like(u), fixed, 1)[0]
    stability = float(lam_u / lam_K)
    disp = u.reshape(-1, 2)
    forces = R[:2].copy()
    stable = bool(stability > STABLE_RTOL and np.all(forces >= -PULL_RTOL * ring.weight))
    return ExactRest(ring.nodes + disp, disp, forces, float(R[2]), float(lam_u), stability, stable,
                     ring.self_intersecting(u), float(np.linalg.norm(disp, axis=1).max()), info)
