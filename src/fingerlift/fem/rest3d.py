"""A 3-D solid resting on the frictionless table y = 0 under gravity (:func:`rest_state`).

Every surface node i is a unilateral contact with the gap g_i = y_i + u_{y,i}. The resting
state solves

    K u = G + F,   F_i = (0, lambda_i, 0) on surface nodes, 0 elsewhere,
    g_i >= 0,   lambda_i >= 0,   lambda_i g_i = 0,

the table only pushing and, being frictionless, giving no horizontal force. A flat bottom
rests on a patch, a round one on a few nodes.

The table leaves three rigid motions free: the translations along x and z and the turn about
the vertical axis y. They are pinned by three dofs (:func:`pin_dofs`: u_x and u_z of one
candidate node, one horizontal component of another), a statically determinate support.
Gravity has no x or z component and no moment about a vertical axis, and the table's vertical
forces have neither, so equilibrium of those three rigid modes N_p (eq. 2),
N_p^T (G + F + R) = 0, leaves N_p^T R = 0 for the pins' reactions R, three equations in their
three unknowns with a regular matrix: R = 0, the pins change no force (``Rest3D.pin_forces``,
zero to round-off). While the contacts lie on one line or at one point, the tilts about the
horizontal axes through them are free too; they are held by gauges on the candidates' u_y,
and a final state still resting on one line or point must have zero gauge reactions (the
object balanced, not tipping over). :meth:`~fingerlift.fem.solid3d.Solid3D.from_tets` places
a mesh on the facet of its convex hull below its centre of mass, so a round object rests on
at least three nodes around its centre of mass.

The problem is condensed (Section II, eq. (3)) onto the surface nodes within a band above
the table (:meth:`~fingerlift.fem.solid3d.Solid3D.condense`: one sparse factorization),
where the contact set is found by a primal-dual active-set iteration on the small dense
system: start from the lowest nodes; solve with g_i = 0 on the active set and lambda_i = 0 off
it; add the nodes that penetrate and drop the ones that pull; repeat until the set is stable.
Every surface node is then checked against the table; the band doubles if one outside it
penetrates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FingerliftError
from .solid3d import Solid3D, condense

GAP_TOL = 1e-11  # penetration tolerance, relative to the object's size
FORCE_TOL = 1e-11  # pulling tolerance, relative to the object's weight
GAUGE_TOL = 1e-8  # largest admissible tilt-gauge reaction, relative to the weight
LINE_TOL = 1e-9  # contacts within this (relative to the size) of one line do not fix the tilts
BAND = 0.02  # first band of candidate nodes above the table, relative to the size
MAX_ITERATIONS = 200


class TableContactError3D(FingerliftError, RuntimeError):
    """The resting state on the table could not be found (the object would tip over)."""


@dataclass(frozen=True)
class Rest3D:
    """The solid at rest on the frictionless table under gravity.

    Attributes
    ----------
    displacement : (n, 3) ndarray
        Nodal displacements (m), with the x, z translation and the turn about y that fit them
        best removed (force-free motions: a gauge, not the pins' values).
    table_contacts : (k,) int ndarray
        Nodes touching the table (gap 0), sorted.
    table_forces : (k,) ndarray
        Upward table force on each (N), >= 0; they sum to the weight.
    pin_forces : (3,) ndarray
        Reactions (N) at the three pinned dofs (:func:`pin_dofs`) of the x and z translations
        and the turn about y; zero to round-off.
    tilt_forces : (t,) ndarray
        Reactions of the tilt gauges (N, the largest nodal force of each), t = 0 when the contacts do not lie
        on one line.
    residual : float
        max |K u - G - F| over all dofs (N), F the table forces.
    candidates : (c,) int ndarray
        The surface nodes the problem was condensed onto.
    iterations : int
        Active-set iterations used.
    """

    displacement: np.ndarray
    table_contacts: np.ndarray
    table_forces: np.ndarray
    pin_forces: np.ndarray
    tilt_forces: np.ndarray
    residual: float
    candidates: np.ndarray
    iterations: int

    @property
    def forces(self) -> np.ndarray:
        """External table force on every node (n, 3), N: (0, lambda_i, 0) on contacts, 0 elsewhere."""
        F = np.zeros_like(self.displacement)
        F[self.table_contacts, 1] = self.table_forces
        return F


@dataclass(frozen=True, eq=False)
class Resting3D:
    """A 3-D object and its resting state: what ``fingerlift show`` draws."""

    obj: Solid3D
    rest: Rest3D

    @classmethod
    def of(cls, obj: Solid3D) -> "Resting3D":
        return cls(obj, rest_state(obj))


def _free_tilts(points: np.ndarray, size: float) -> list[np.ndarray]:
    """Horizontal rotation axes that move no contact vertically (the contacts on one line or point)."""
    c = points.mean(axis=0)
    A = np.column_stack([-(points[:, 2] - c[2]), points[:, 0] - c[0]])  # u_y of rotations about x, z
    _, s, vt = np.linalg.svd(A, full_matrices=True)
    rank = int(np.sum(s > LINE_TOL * size * max(1.0, np.sqrt(len(points)))))
    return [np.array([v[0], 0.0, v[1]]) for v in vt[rank:]]


def rest_state(obj: Solid3D) -> Rest3D:
    """The resting state of ``obj`` on the table (module docstring).

    Raises
    ------
    TableContactError3D
        The active set does not settle, or the object rests on one line or point without
        balancing there.
    """
    size, weight = obj.size, obj.weight
    surf = obj.surface_nodes()
    y_all = obj.nodes[:, 1]
    band = BAND
    while True:
        cand = surf[y_all[surf] <= band * size]
        cand = cand if len(cand) >= 3 else surf[np.argsort(y_all[surf])[:3]]
        rest = _solve_on(obj, cand)
        gaps = y_all[surf] + rest.displacement[surf, 1]
        outside = ~np.isin(surf, cand)
        if not np.any(gaps[outside] < -GAP_TOL * size) or band >= 1.0:
            return rest
        band *= 2


def _centred(nodes: np.ndarray, u: np.ndarray) -> np.ndarray:
    """u (3n,) less the x, z translation and turn about y that fit it best (least squares over
    the nodes): the gauge of those free, force-free motions, so that the object neither drifts
    nor turns about the pinned node."""
    r = nodes - nodes.mean(axis=0)
    modes = np.stack([np.tile([1.0, 0, 0], (len(r), 1)), np.tile([0, 0, 1.0], (len(r), 1)),
                      np.cross([0, 1.0, 0], r)], axis=-1).reshape(-1, 3)
    coef, *_ = np.linalg.lstsq(modes, u, rcond=None)
    return u - modes @ coef


def pin_dofs(points: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """Three dofs that pin the x and z translations and the turn about y, statically
    determinate: u_x and u_z of the first candidate, and at the candidate farthest from it
    horizontally the component across the line between them (u_z if they are apart along x)."""
    d = points[:, [0, 2]] - points[0, [0, 2]]
    b = int(np.argmax(np.hypot(*d.T)))
    across = 2 if abs(d[b, 0]) >= abs(d[b, 1]) else 0
    return np.array([3 * cand[0], 3 * cand[0] + 2, 3 * cand[b] + across])


def _solve_on(obj: Solid3D, cand: np.ndarray) -> Rest3D:
    """The resting state with the table contacts among ``cand``, condensed onto their y dofs."""
    size, weight = obj.size, obj.weight
    pts = obj.nodes[cand]
    y = pts[:, 1]
    c = len(cand)
    pins = pin_dofs(pts, cand)
    cond = condense(obj.stiffness(), obj.gravity(), np.concatenate([3 * cand + 1, pins]))
    C, F0 = cond.C, cond.F0  # dofs: the candidates' u_y, then the three pins
    k = float(np.abs(np.diag(C)).mean())  # constraint rows scaled like C
    active = y <= y.min() + GAP_TOL * size
    seen = set()
    for it in range(1, MAX_ITERATIONS + 1):
        if active.tobytes() in seen:
            raise TableContactError3D("the table contacts cycle without settling: the object does not rest stably "
                                      "(it would tip over)")
        seen.add(active.tobytes())
        ia = np.flatnonzero(active)
        tilts = _free_tilts(pts[ia], size)
        centre = pts[ia].mean(axis=0)
        # a tilt about the horizontal axis a through the centre moves the candidates by u_y = (a x r)_y
        T = np.array([np.cross(a, pts - centre)[:, 1] for a in tilts]).reshape(len(tilts), c)
        T = T / np.abs(T).max(axis=1, keepdims=True) if len(tilts) else T
        B = np.zeros((len(ia) + 3 + len(tilts), c + 3))
        B[np.arange(len(ia)), ia] = 1.0
        B[len(ia) + np.arange(3), c + np.arange(3)] = 1.0
        B[len(ia) + 3:, :c] = T
        B *= k
        m = B.shape[0]
        M = np.block([[C, B.T], [B, np.zeros((m, m))]])
        rhs = np.concatenate([-F0, np.zeros(m)])
        rhs[c + 3 + np.arange(len(ia))] = -k * y[ia]
        sol = np.linalg.solve(M, rhs)
        u_c, nu = sol[:c + 3], sol[c + 3:]
        reaction = -k * nu  # the external forces F_c = C u_c + F0 = -B^T nu, per constraint
        lam = reaction[:len(ia)]
        gaps = y + u_c[:c]
        new = active.copy()
        new[ia[lam < -FORCE_TOL * weight]] = False
        new[(~active) & (gaps < -GAP_TOL * size)] = True
        if np.array_equal(new, active):
            break
        if not new.any():
            new[np.argmin(gaps)] = True
        active = new
    else:
        raise TableContactError3D(f"the table contacts did not settle in {MAX_ITERATIONS} iterations")
    pin, tilt = reaction[len(ia):len(ia) + 3], reaction[len(ia) + 3:]
    if tilt.size and np.abs(tilt).max() > GAUGE_TOL * weight:
        raise TableContactError3D(
            f"the object rests on {len(ia)} table node(s) along one line or at one point and does not balance there "
            f"(a tilting reaction of {np.abs(tilt).max():.3g} N): it would tip over")
    u = _centred(obj.nodes, cond.displacement(u_c))
    F = np.zeros(3 * obj.n)
    F[3 * cand[ia] + 1] = lam
    residual = float(np.abs(obj.stiffness() @ u - obj.gravity() - F).max())
    order = np.argsort(cand[ia])
    return Rest3D(u.reshape(-1, 3), cand[ia][order], lam[order], pin, tilt, residual, cand, it)
