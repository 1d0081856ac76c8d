"""A verdict for a hollow placement: a certified path, a proof that none exists, or unknown.

The RRT (Section III-D) can only fail to find a path; this module decides. The C-space of a
hollow placement is cut by eight quadratic constraints g_j(Psi) = Psi^T Q_j Psi + b_j . Psi + c_j
(the factorized eqs. 17-18 and the support forces of eq. 19, scaled dimensionless: see
:meth:`~fingerlift.hollow.cspace.HollowCSpace.quadratic_forms`); a state is valid when every
g_j >= -rtol. Translating both fingers along x (V1) changes nothing, so everything lives in
the 3-D planning coordinates q, Psi = U q.

:func:`certify` returns

* ``reachable`` with a polyline from rest to the goal whose every segment passes the exact
  segment test :func:`~fingerlift.hollow.motion.check_segment`;
* ``unreachable`` with a :class:`Certificate`: a tiling of a region around rest by cells, every
  removed cell proven invalid on the whole closed cell, and the start's group of kept cells
  touching neither the region's boundary nor the lift-off line (both support forces zero,
  eq. 19). Then no continuous path of valid states from rest reaches any valid lift-off state,
  however far the fingers move;
* ``unreachable_within`` with a :class:`Certificate` of the bounded claim: the start's group,
  inside the box |q_i| <= R |q_goal|, meets no point of the line there; no path along which the
  fingers stay within ``within_mm`` of rest reaches a valid lift-off state (the box grows by
  :data:`BOX_GROWTH` where the start's valid set reaches its boundary, up to ``max_box``);
* ``unknown`` when the budget (cells, seconds) runs out first, or when a witness reaches a valid
  lift-off state other than the goal.

Certificates are bound to their scenario (the validated dict, the placement, the ring's nodes, a
digest) and re-checked by :mod:`fingerlift.certcheck`, which derives the model itself.

Method (docs/certificates.md has the soundness argument step by step):

1. Cell coordinates. With the force map A = U^T C1 U (finger forces per unit q, eq. 16) the
   thin valid cone at rest becomes wide in z = A q. The box |q_i| <= R |q_goal| maps into a box
   of half-widths W_i in z; cells live in normalized w = z / W in [-1, 1]^3, q = P w with
   P = A^-1 diag(W). Each constraint becomes a quadratic in w, with a bound on the rounding of
   that change of coordinates.
2. Bounds on a cell (centre m, half-width h): g(m + h u) = g(m) + h p . u + h^2 u^T Q u with
   p = 2 Q m + b; each coordinate's part a_i u_i^2 + p_i u_i is bounded exactly on [-1, 1] and
   the cross terms by |Q_ik| h^2. A cell is removed when some g_j is < -rtol on the whole cell
   (upper bound plus rounding allowance), or when a convex combination
   lambda g_j + (1 - lambda) g_k is (then no point of the cell satisfies both); for the bounded
   claim also when it lies outside the box. A cell is *full* when every lower bound is >= -rtol
   (all of it valid), else *mixed*. The allowance includes 1e-8 of every term for the float
   model's difference from the exact one the checker derives.
3. Connectivity: kept cells touching at a face, an edge or a corner are neighbours. The cheapest
   chains of kept cells from the start's cells to the targets (cells the lift-off line may meet;
   for the global claim also the region's boundary cells; fewest mixed cells) are found; their
   mixed cells are split in eight; repeat. No chain: a proof.
4. Witnesses: whenever the cells have tripled, a roadmap over the kept cells (each cell's most
   interior valid point, joined to its neighbours' by the exact segment test, rest and the goal
   to every point they see) is searched for a path; found: reachable. Before any cell, the
   straight segment and two-segment polylines along the start cone's most interior ray are tried.

The modules: :mod:`.bounds` (steps 1 and 2: the constraints in cell coordinates and their bounds),
:mod:`.tree` (step 3: the octree, its touching graph and cheapest chains), :mod:`.witness` (step 4),
:mod:`.search` (the options and the resumable :class:`Certifier`), :mod:`.record` (the verdict, the
certificate and its reduced model) and :mod:`.scenarios` (a scenario's placement certified, a
sweep's verdict). This package re-exports their public names.
"""

from __future__ import annotations

from .bounds import (
    MODEL_ALLOWANCE,
    cell_bounds,
    cell_boxes,
    cell_coordinates,
    classify_cells,
    term_sizes,
    transformed_forms,
)
from .record import (
    FORMAT,
    REACHABLE,
    TABLE_MODELS,
    UNKNOWN,
    UNREACHABLE,
    UNREACHABLE_WITHIN,
    Certificate,
    Verdict,
    reduced_model,
)
from .scenarios import certify_scenario, not_certifiable_reason, placement_verdict
from .search import BOX_GROWTH, Certifier, CertifyOptions, certify

__all__ = [
    "BOX_GROWTH", "FORMAT", "MODEL_ALLOWANCE", "REACHABLE", "TABLE_MODELS", "UNKNOWN", "UNREACHABLE",
    "UNREACHABLE_WITHIN", "Certificate", "Certifier", "CertifyOptions", "Verdict", "cell_bounds", "cell_boxes",
    "cell_coordinates", "certify", "certify_scenario", "classify_cells", "not_certifiable_reason",
    "placement_verdict", "reduced_model", "term_sizes", "transformed_forms",
]
