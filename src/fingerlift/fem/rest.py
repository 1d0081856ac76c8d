"""Objects resting on the frictionless table y = 0 under gravity: a ring on its two supports
(:func:`ring_rest`) and a solid on the nodes it finds (:func:`table_rest`).

A ring rests on two support nodes with u_y = 0 there and x free (eq. 4 with Psi = 0).

For a solid, every boundary node i is a unilateral contact with gap g_i = y_i + u_{y,i}. The resting
state solves

    K u = G + F,   F_{y,i} = lambda_i on boundary nodes, 0 elsewhere,
    g_i >= 0,   lambda_i >= 0,   lambda_i g_i = 0,

the table only pushing and, being frictionless, giving no force along x. The x-translation
stays a null mode of K; it is fixed by a gauge, u_x = 0 at the lowest boundary node, whose
reaction is zero up to round-off because gravity has no x component. A body balanced on a
single node right below its centre of gravity has a neutral rotation too; it is then
fixed by a second gauge, u_x = 0 at the node farthest above the first, also reaction-free.

The contact set is found by a primal-dual active-set iteration: start from the lowest
node(s); solve with u_{y,i} = -y_i on the active set and lambda_i = 0 off it; add the
nodes that penetrate the table and drop the ones that pull it; repeat until the set is
stable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import FingerliftError
from .mechanics import PinnedFlexibility, complement_dofs

GAP_TOL = 1e-11  # penetration tolerance, relative to the object's size
FORCE_TOL = 1e-11  # pulling tolerance, relative to the object's weight
X_TOL = 1e-9  # contact nodes closer than this (relative to size) along x do not pin rotation
GAUGE_TOL = 1e-8  # largest admissible gauge reaction, relative to the weight


class TableContactError(FingerliftError, RuntimeError):
    """The resting state on the table could not be found."""


@dataclass(frozen=True)
class SolidRest:
    """The solid at rest on the frictionless table under gravity.

    Attributes
    ----------
    displacement : (n, 2) ndarray
        Nodal displacements (m); the gauge node has u_x = 0.
    table_nodes : (k,) int ndarray
        Nodes touching the table, sorted.
    table_forces : (k,) ndarray
        Upward table force on each of them (N), >= 0 (a node pulling by more than
        ``FORCE_TOL`` times the weight leaves the set); they sum to the weight.
    residual : float
        Equilibrium residual max |K u - G - F| over all dofs (N), F the table forces.
    gauge_node : int
        The node whose x displacement is held at zero.
    gauge_force : float
        Reaction of the gauge along x (N); zero up to round-off.
    iterations : int
        Active-set iterations used.
    """

    displacement: np.ndarray
    table_nodes: np.ndarray
    table_forces: np.ndarray
    residual: float
    gauge_node: int
    gauge_force: float
    iterations: int

    @property
    def forces(self) -> np.ndarray:
        """External table force on every node (n, 2), N: (0, lambda_i) on table nodes, 0 elsewhere."""
        F = np.zeros_like(self.displacement)
        F[self.table_nodes, 1] = self.table_forces
        return F


def _solve(K: sp.csr_matrix, G: np.ndarray, dofs: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u with u[dofs] = values and K_ff u_f = G_f - K_fc u_c; reactions K u - G at dofs."""
    mask = np.ones(K.shape[0], bool)
    mask[dofs] = False
    free = np.flatnonzero(mask)
    u = np.zeros(K.shape[0])
    u[dofs] = values
    K_f = K[free]
    rhs = G[free] - K_f[:, dofs] @ values
    u[free] = spla.splu(K_f[:, free].tocsc()).solve(rhs)
    return u, K[dofs] @ u - G[dofs]


def _pin_rotation(active: np.ndarray, xb: np.ndarray, yb: np.ndarray, x_load: float, size: float) -> tuple[np.ndarray, bool]:
    """Make the active set pin the rotation: two contacts apart along x.

    With one contact (or several at the same x) the body would rotate about it, towards
    the side of the centre of gravity ``x_load``: the node that a rigid rotation about the
    pivot brings down first, min y_i / |x_i - x_p| on that side, joins the set. When the
    centre of gravity is right above the pivot the rotation is neutral; the set is left
    as is and ``True`` asks for a rotation gauge instead.
    """
    idx = np.flatnonzero(active)
    if len(idx) and np.ptp(xb[idx]) > X_TOL * size:
        return active, False
    pivot = idx[np.argmin(yb[idx])] if len(idx) else int(np.argmin(yb))
    out = active.copy()
    out[pivot] = True
    arm = x_load - xb[pivot]
    if abs(arm) <= X_TOL * size:
        return out, True
    dx = np.sign(arm) * (xb - xb[pivot])
    side = np.flatnonzero(dx > X_TOL * size)
    out[side[np.argmin(yb[side] / dx[side])]] = True
    return out, False


def table_rest(
    K: sp.spmatrix,
    G: np.ndarray,
    nodes: np.ndarray,
    boundary: np.ndarray,
    max_iterations: int = 100,
) -> SolidRest:
    """Resting state on the frictionless table y = 0, by a primal-dual active-set iteration.

    Parameters
    ----------
    K : (2n, 2n) sparse matrix
        Stiffness (N/m), dof order x0, y0, x1, y1, ...; its null space is the rigid modes.
    G : (2n,) ndarray
        Gravity load (N), along -y only.
    nodes : (n, 2) ndarray
        Reference node positions (m), none below y = 0.
    boundary : (nb,) int array
        The nodes that can touch the table.
    max_iterations : int
        Bound on the active-set iterations.

    Raises
    ------
    TableContactError
        The iteration did not settle within ``max_iterations``, or a gauge carries a
        force (the load is not balanced by the table alone).
    ValueError
        The load is not a downward load, or a node lies below the table.
    """
    if max_iterations < 1:
        raise ValueError("max_iterations must be at least 1")
    K = sp.csr_matrix(K)
    G = np.asarray(G, float)
    nodes = np.asarray(nodes, float)
    boundary = np.asarray(boundary, dtype=np.int64)
    size = float(np.ptp(nodes, axis=0).max())  # m
    weight = -float(G[1::2].sum())  # N
    if weight <= 0 or abs(G[0::2].sum()) > GAUGE_TOL * weight:
        raise ValueError("the load must push the object down with no net x component (the table is frictionless)")
    if nodes[:, 1].min() < -GAP_TOL * size:
        raise ValueError("a node lies below the table y = 0")
    xb, yb = nodes[boundary, 0], nodes[boundary, 1]
    x_load = float(G[1::2] @ nodes[:, 0]) / -weight  # x of the centre of gravity (m)
    gauge = int(boundary[np.argmin(yb)])
    # u_x = 0 here too fixes the rotation when it is neutral (balanced on one node)
    top = int(np.argmax(np.abs(nodes[:, 1] - nodes[gauge, 1])))

    active = yb <= yb.min() + GAP_TOL * size  # the lowest node(s)
    for iteration in range(1, max_iterations + 1):
        active, neutral = _pin_rotation(active, xb, yb, x_load, size)
        on = np.flatnonzero(active)
        gauges = [2 * gauge, 2 * top] if neutral else [2 * gauge]
        dofs = np.concatenate([2 * boundary[on] + 1, gauges])
        u, reaction = _solve(K, G, dofs, np.concatenate([-yb[on], np.zeros(len(gauges))]))
        lam = np.zeros(len(boundary))
        lam[on] = reaction[: len(on)]
        gap = yb + u[2 * boundary + 1]  # m
        pulling = active & (lam < -FORCE_TOL * weight)
        penetrating = ~active & (gap < -GAP_TOL * size)
        if not pulling.any() and not penetrating.any():
            break
        active = (active & ~pulling) | penetrating
    else:
        raise TableContactError(
            f"the table contact set did not settle in {max_iterations} active-set iterations "
            f"({int(pulling.sum())} pulling, {int(penetrating.sum())} penetrating nodes left)"
        )
    gauge_forces = reaction[len(on) :]
    if np.abs(gauge_forces).max() > GAUGE_TOL * weight:
        worst = float(np.abs(gauge_forces).max())
        raise TableContactError(f"a gauge carries {worst:.3g} N along x; the load is not balanced by the table")
    order = np.argsort(boundary[on])
    table_nodes, table_forces = boundary[on][order], lam[on][order]
    F = np.zeros(K.shape[0])
    F[2 * table_nodes + 1] = table_forces
    residual = float(np.abs(K @ u - G - F).max())
    return SolidRest(u.reshape(-1, 2), table_nodes, table_forces, residual, gauge, float(gauge_forces[0]), iteration)


#: a rest state whose largest displacement exceeds this fraction of the object's height is refused
COLLAPSE_RATIO = 0.5


def _tips_over(nodes: np.ndarray, G: np.ndarray) -> str | None:
    """Why a ring cannot stand on its bottom, or None: its centre of gravity (the load G's) lies
    beside the nodes at its lowest height, so a rigid body would rotate onto another side."""
    x_load = float(G[1::2] @ nodes[:, 0] / G[1::2].sum())
    size = float(np.ptp(nodes, axis=0).max())
    bottom = nodes[nodes[:, 1] <= nodes[:, 1].min() + X_TOL * size, 0]
    if bottom.min() - X_TOL * size <= x_load <= bottom.max() + X_TOL * size:
        return None
    return (f"the object tips over: its centre of gravity (x = {1e3 * x_load:.3g} mm) lies beside its bottom on the "
            f"table (x from {1e3 * bottom.min():.3g} to {1e3 * bottom.max():.3g} mm); turn the outline so that it "
            "stands on its bottom")


def ring_table_rest(obj) -> SolidRest:
    """A ring at rest on the table with every node a unilateral contact (:func:`table_rest` over
    all its nodes; ``[mechanics] table = "nodes"``).

    Raises
    ------
    TableContactError
        No rest state: the active-set iteration does not settle or the table cannot balance the
        load, or the rest displacement exceeds ``COLLAPSE_RATIO`` of the ring's height (the linear
        model is meaningless there). The reason is "the object tips over" when its centre of
        gravity lies beside the nodes at its lowest height (a rigid body would rotate onto another
        side: the large displacement is that rotation), else "collapses under its own weight"
        (the top may have sunk onto the bottom) or the active set's own reason.
    """
    nodes = np.asarray(obj.nodes, float)
    G = np.asarray(obj.gravity(), float)
    tips = _tips_over(nodes, G)
    try:
        rest = table_rest(obj.stiffness(), G, nodes, np.arange(len(nodes)))
    except TableContactError as exc:
        if tips:
            raise TableContactError(tips) from exc
        raise
    height = float(np.ptp(nodes[:, 1]))
    sag = float(np.abs(rest.displacement).max())
    if sag > COLLAPSE_RATIO * height:
        raise TableContactError(tips or f"the object collapses under its own weight: at rest it would move by "
                                f"{1e3 * sag:.3g} mm, {sag / height:.2g} of its height (use a stiffer material or a "
                                "thicker wall)")
    return rest


def solid_rest(obj) -> SolidRest:
    """Resting state of a :class:`~fingerlift.fem.solid.SolidObject` on the table (see :func:`table_rest`)."""
    return table_rest(obj.stiffness(), obj.gravity(), obj.nodes, obj.boundary)


@dataclass
class RingRest:
    """The ring at rest on the table under gravity (frictionless, two supports).

    Attributes
    ----------
    displacement : (n, 2) ndarray
        Nodal displacements under gravity (m); the x-translation gauge is fixed by
        setting the first support's x displacement to zero (the table is frictionless, so
        the reaction there is zero up to round-off).
    support_forces : (2,) ndarray
        Upward table forces at the two supports (N); they sum to the weight.
    """

    displacement: np.ndarray
    support_forces: np.ndarray
    gauge_force: float


def ring_rest(K: sp.spmatrix, G: np.ndarray, supports, flexibility: PinnedFlexibility | None = None) -> RingRest:
    """Resting state of a ring on two frictionless supports: u_y = 0 there, x free.

    ``flexibility``: a :class:`PinnedFlexibility` of K pinned at the same three dofs (the two
    heights and the x gauge), whose factorization then serves instead of a new one.
    """
    s1, s2 = supports
    dofs = np.array([2 * s1 + 1, 2 * s2 + 1, 2 * s1])  # two heights and the x gauge
    free = complement_dofs(K.shape[0], dofs)
    K = sp.csr_matrix(K)
    u = np.zeros(K.shape[0])
    if flexibility is not None:
        if sorted(flexibility.pinned.tolist()) != sorted(dofs.tolist()):
            raise ValueError("flexibility pinned at other dofs")
        u = flexibility.solve(G)
    else:
        u[free] = spla.splu(K[free][:, free].tocsc()).solve(G[free])
    F = K[dofs] @ u - G[dofs]
    return RingRest(u.reshape(-1, 2), F[:2].copy(), float(F[2]))
