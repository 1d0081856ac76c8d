"""Quasi-static frictional contact of a 3-D object with rigid fingertips and the table.

The 3-D mirror image of :mod:`fingerlift.solid.contact`. The contact points are

* TABLE contacts: every surface node i on the frictionless table y = 0 (the unilateral gap
  g = y_i + u_iy >= 0, a vertical force f_n >= 0, g f_n = 0);
* FINGER contacts: for every surface triangle near fingertip j, the point of the deformed
  triangle closest to the fingertip's core (the centre of a sphere, the axis of a cylinder).
  It lies on a *feature* of the triangle: its interior (a face contact, the force shared by
  the three nodes by the point's barycentric weights), an edge (shared by the edge's two nodes)
  or a vertex (node-to-fingertip); features shared by neighbouring triangles are one contact.
  So no fingertip passes between nodes: the distance from the fingertip's core to the
  polyhedral surface is kept >= R everywhere, not only at the nodes.

A finger contact at the material point x = sum_a w_a (X_a + u_a) has the normal
n = q / |q| (q the offset of x from the fingertip's core, :meth:`Fingertip.offset`; n points
into the object), the gap g = n . q - R >= 0 and a force f = f_n n + f_t on the object, f_t in
the tangent plane. Its Coulomb cone is circular, |f_t| <= mu f_n (no pyramid); the cone
narrowed by kappa of eq. (14), |F_t| <= kappa mu F_n, bounds the finger's aggregate force
(:func:`aggregate`), as in 2-D.

History. Friction makes the state path-dependent, so a state is reached by a step from the
previous one (:func:`solve_step`). Over the step the fingertips translate by dc; the slip of a
contact point is the tangential part of its material point's motion relative to the fingertip,

    s = T^T [(x(u) - x(u_prev)) - dc]        (T = [t1, t2], the tangent plane at the end),

and each finger contact is FREE (f = 0, g >= 0), STICK (g = 0, s = 0, |f_t| <= mu f_n) or SLIP
(g = 0, f_t = -mu f_n s / |s|: the friction force opposes the slip, whose direction in the
tangent plane is an unknown of the step, not fixed in advance). These are the conditions of
the Alart-Curnier function (f_n = max(0, f_n - rho g), f_t = proj_{|.| <= mu f_n}(f_t - rho s)),
solved exactly by a semi-smooth Newton method for all contact points at once; the geometry
(features, barycentric weights, normals) is re-linearized until it is consistent. A pushing
point moves toward its closest point by relaxed steps (a triangle's foot moves by about R times
its tilt: placed at once it swings back and forth on a fine patch), and a proximal term keeps the
Newton matrix regular where several sticking points of one triangle fix more displacements than
its nodes have (:func:`solve_step`, :func:`_ac_solve`); where every ordinary start of the Newton
iteration fails, proximal-point iterations with trust-region steps on the merit of the residual
are tried (:func:`_proximal_solve`).

Equilibrium. With W the surface compliance (:class:`~fingerlift.solid3d.model.SurfaceCompliance`)
u = W (G + D r) + V a, where D spreads the local forces r onto the nodes and a are the rigid
amplitudes, subject to V^T (G + D r) = 0 (eq. 2 of the paper). A rigid mode that no contact
restrains (on a frictionless table with the fingers at rest: the two horizontal translations
and the turn about the vertical) is held where it is by a minimum-norm Newton step, which
changes no force; once the table is left, the fingers' patches alone hold all six modes (the
torque about the line through the two fingertips is carried by the friction of the patches).
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from ..scenario import Friction
from .model import ContactError, Fingertip, SurfaceCompliance

#: Each failed start of the contact Newton iteration is logged at DEBUG level.
LOG = logging.getLogger(__name__)

FREE, STICK, SLIP = 0, 1, 2
TABLE = -1  # the ``finger`` of a table contact

#: Tolerances relative to the weight (forces) and the size (lengths) of the object.
FORCE_TOL = 1e-10
LENGTH_TOL = 1e-11
#: A feature is a contact candidate while its gap is below this many fingertip radii (plus the
#: step's motion); the whole surface is checked for penetration after every solve.
REACH = 0.05
#: Table candidates: surface nodes lower than this fraction of the size (plus the step's motion).
TABLE_REACH = 0.02
NEWTON_ITERATIONS = 40
#: Newton iterations of a solve with trust-region steps (:func:`_lm_step`: linear convergence far from a root).
TRUST_ITERATIONS = 40
GEOMETRY_ITERATIONS = 40
#: The geometry has settled once an iteration moves no surface node by more than this fraction of the size.
SETTLE = 1e-9
#: A solution of the linearized contact problem may move the surface by at most this many times
#: (the step's motion + the candidates' reach); a root beyond it is a spurious one of the linearization.
VALID_MOTION = 4.0
#: An edge point nearer an end than this fraction of the edge, or a foot on a triangle with a
#: barycentric weight below it, is no contact of its own (:func:`finger_candidates`).
FEATURE_EPS = 0.05
#: Relaxation of the contact points' motion toward their closest points between geometry iterations
#: (the start factor and its lower bound; Aitken's rule adapts it).
RELAX = 0.5
RELAX_MIN = 0.05
#: Proximal regularization of the contact problem, relative to a finger contact's compliance
#: (:func:`_ac_solve`).
PROX = 1e-6
#: The strong proximal term of the proximal-point iterations (:func:`_proximal_solve`), and their number.
PROX_STRONG = 1e-3
PROX_ITERATIONS = 60


@dataclass(frozen=True, eq=False)
class ContactModel:
    """The object's surface compliance with its fingertips and friction.

    Attributes
    ----------
    comp : SurfaceCompliance
    tips : tuple of Fingertip
        One per finger (two for a grasp; one presses in the Hertz test).
    friction : Friction
        The fingertips' friction, mu and kappa (the one value of the scenario's grasp,
        :class:`~fingerlift.scenario.Friction`; the contact law uses mu, the planner's narrowed
        cone kappa mu); the table is frictionless. ``mu`` is ``friction.mu``.
    """

    comp: SurfaceCompliance
    tips: tuple
    friction: Friction
    edges: np.ndarray = field(repr=False, default=None)  # (ne, 2) surface edges, i < j
    edge_pairs: np.ndarray = field(repr=False, default=None)  # (edge, triangle) incidences
    node_pairs: np.ndarray = field(repr=False, default=None)  # (node, triangle) incidences

    @classmethod
    def of(cls, obj, tips, friction: Friction) -> "ContactModel":
        """The contact model of ``obj`` (a :class:`~fingerlift.fem.solid3d.Solid3D`) with the
        fingertips ``tips`` (a Fingertip or a sequence of them) and their ``friction``
        (:class:`~fingerlift.scenario.Friction`)."""
        if not isinstance(friction, Friction):  # a bare mu would fail far from here
            raise TypeError(f"friction must be a Friction(mu, kappa), not {type(friction).__name__}")
        tips = tuple(tips) if isinstance(tips, (list, tuple)) else (tips,)
        comp = SurfaceCompliance.of(obj)
        T = comp.surface
        raw = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
        edges, inv = np.unique(raw, axis=0, return_inverse=True)
        tri = np.tile(np.arange(len(T)), 3)
        edge_pairs = np.column_stack([inv.ravel(), tri])
        node_pairs = np.column_stack([T.T.ravel(), tri])
        return cls(comp, tips, friction, edges, edge_pairs, node_pairs)

    @property
    def mu(self) -> float:
        """Friction coefficient of the fingertips (``friction.mu``)."""
        return self.friction.mu

    @property
    def weight(self) -> float:
        return self.comp.weight

    @property
    def size(self) -> float:
        return self.comp.size

    @property
    def tol_f(self) -> float:
        return FORCE_TOL * self.comp.weight

    @property
    def tol_x(self) -> float:
        return LENGTH_TOL * self.comp.size


@dataclass(frozen=True, eq=False)
class State3D:
    """A contact state of the object.

    Attributes
    ----------
    centres : (nf, 3) ndarray
        Fingertip centres (m).
    u : (n, 3) ndarray
        Displacement of every node (m).
    a : (6,) ndarray
        Rigid amplitudes of the solution u = W (G + F) + V a (m).
    finger : (k,) ints
        Fingertip index of each contact point, ``TABLE`` (-1) for the table.
    nodes, weights : (k, 3) ints, floats
        The nodes sharing the contact point's force and their weights (the point's barycentric
        coordinates on its feature; unused slots have node -1 and weight 0).
    force : (k, 3) ndarray
        Force on the object at each contact point (N).
    mode : (k,) ints
        STICK or SLIP for finger contacts, STICK for pushing table contacts (frictionless:
        only the normal matters); every reported point pushes.
    keys : tuple
        The feature of each contact point: ("v", i), ("e", i, j) or ("f", triangle), with its
        finger; ("t", i) for the table.
    """

    centres: np.ndarray
    u: np.ndarray
    a: np.ndarray
    finger: np.ndarray
    nodes: np.ndarray
    weights: np.ndarray
    force: np.ndarray
    mode: np.ndarray
    keys: tuple = field(default=())

    @property
    def nodal_forces(self) -> np.ndarray:
        """External contact force on every node (n, 3) (N)."""
        F = np.zeros_like(self.u)
        for s in range(3):
            ok = self.nodes[:, s] >= 0
            np.add.at(F, self.nodes[ok, s], self.weights[ok, s, None] * self.force[ok])
        return F

    def finger_force(self, j: int) -> np.ndarray:
        """Total force (3,) of fingertip j on the object (N)."""
        return self.force[self.finger == j].sum(axis=0)

    @property
    def table_force(self) -> float:
        return float(self.force[self.finger == TABLE, 1].sum())

    def points(self, model: ContactModel, u: np.ndarray | None = None) -> np.ndarray:
        """Deformed positions (k, 3) of the contact points (m)."""
        u = self.u if u is None else u
        P = model.comp.nodes + u
        return material_points(P, self.nodes, self.weights)

    def to_json(self, psi=None) -> dict:
        """The state as plain lists (the interfaces' plan.json state of a 3-D object, and what
        :mod:`fingerlift.solid3d.checker` reads)."""
        F = self.nodal_forces
        fing = [sorted({int(i) for k in np.flatnonzero(self.finger == j) for i in self.nodes[k] if i >= 0})
                for j in range(len(self.centres))]
        table = sorted({int(self.nodes[k, 0]) for k in np.flatnonzero(self.finger == TABLE)})
        slipping = sorted({int(i) for k in np.flatnonzero((self.mode == SLIP) & (self.finger >= 0))
                           for i in self.nodes[k] if i >= 0})
        out = {
            "centres": self.centres.tolist(),
            "displacement": self.u.tolist(),
            "forces": F.tolist(),
            "finger_contacts": fing,
            "table_contacts": table,
            "slipping": slipping,
            "contacts": [{"finger": int(self.finger[k]), "nodes": [int(i) for i in self.nodes[k] if i >= 0],
                          "weights": [float(w) for i, w in zip(self.nodes[k], self.weights[k]) if i >= 0],
                          "force": self.force[k].tolist(),
                          "mode": "slip" if self.mode[k] == SLIP else "stick"} for k in range(len(self.finger))],
        }
        if psi is not None:
            out["psi"] = [float(v) for v in psi]
        return out


def material_points(P: np.ndarray, nodes: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sum_a w_a P[nodes_a] for each row (unused slots: node -1, weight 0)."""
    idx = np.where(nodes >= 0, nodes, 0)
    return np.einsum("ka,kai->ki", weights, P[idx])


# -- features: the points of the surface closest to each fingertip -------------------------------
def _closest_on_segments(x, a, b):
    """Parameter t (k,) in [0, 1] of the points of segments a-b (k, 3) closest to x (3,)."""
    e = b - a
    ee = np.maximum(np.einsum("ki,ki->k", e, e), 1e-300)
    return np.clip(np.einsum("ki,ki->k", x - a, e) / ee, 0.0, 1.0)


def _closest_to_line(c, axis, a, b):
    """Parameter t (k,) of the point of segment a-b closest to the line c + s axis; nan where
    the segment is parallel to the line (every point equally close: its vertices stand for it)."""
    e = b - a
    e_p = e - (e @ axis)[:, None] * axis
    w = a - c
    w_p = w - (w @ axis)[:, None] * axis
    ee = np.einsum("ki,ki->k", e_p, e_p)
    par = ee <= 1e-16 * np.maximum(np.einsum("ki,ki->k", e, e), 1e-300)
    t = np.clip(-np.einsum("ki,ki->k", w_p, e_p) / np.where(par, 1.0, ee), 0.0, 1.0)
    return np.where(par, np.nan, t)


def _facing(tip: Fingertip, c, x, P, tris, owner, pairs_tri, n_owner) -> np.ndarray:
    """Whether the fingertip's core lies on the outer side of at least one triangle incident to
    each feature point x (n_owner, 3); ``owner``/``pairs_tri`` list the (feature, triangle) pairs."""
    T = tris[pairs_tri]
    nrm = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    q = tip.offset(x[owner], c)
    cos = -np.einsum("ki,ki->k", q, nrm) / np.maximum(np.linalg.norm(q, axis=1) * np.linalg.norm(nrm, axis=1), 1e-300)
    best = np.full(n_owner, -np.inf)
    np.maximum.at(best, owner, cos)
    return best >= -1e-9


def finger_candidates(model: ContactModel, j: int, c: np.ndarray, P: np.ndarray, reach: float):
    """Finger contact candidates of fingertip j (centre c) on the deformed surface P: every
    feature facing it with a gap below ``reach`` (m).

    The features are the surface nodes (node-to-fingertip), the points of the surface edges
    closest to the fingertip's core and, for a sphere, the feet of its centre on the triangles
    (for a cylinder the nearest point of a triangle it does not cut lies on an edge). An edge
    point is a contact only at least ``FEATURE_EPS`` of the edge from its ends and a foot only
    with every barycentric weight at least ``FEATURE_EPS``: nearer a vertex (or an edge) the
    vertex (the edge) is the contact, and the two would be nearly the same constraint. So the
    surface between the nodes may enter a fingertip only next to a contact node, by the
    discretization's sag, and no fingertip passes between nodes.

    Returns
    -------
    nodes, weights : (k, 3); keys : list of feature keys; gap : (k,) (m)
    """
    tip = model.tips[j]
    R = tip.radius
    tris = model.comp.surface
    eps = FEATURE_EPS
    rows_n, rows_w, keys, gaps = [], [], [], []
    # vertices
    sn = model.comp.surf_nodes
    dist = np.linalg.norm(tip.offset(P[sn], c), axis=1)
    near = np.flatnonzero(dist - R <= reach)
    if len(near):
        nodes = sn[near]
        loc = np.full(len(P), -1)
        loc[nodes] = np.arange(len(nodes))
        own = loc[model.node_pairs[:, 0]]
        sel = own >= 0
        ok = _facing(tip, c, P[nodes], P, tris, own[sel], model.node_pairs[sel, 1], len(nodes))
        rows_n.append(np.column_stack([nodes[ok], np.full(ok.sum(), -1), np.full(ok.sum(), -1)]))
        rows_w.append(np.tile([1.0, 0.0, 0.0], (ok.sum(), 1)))
        keys += [("v", int(i)) for i in nodes[ok]]
        gaps.append(dist[near][ok] - R)
    # edges
    E = model.edges
    A, B = P[E[:, 0]], P[E[:, 1]]
    mid, half = (A + B) / 2, np.linalg.norm(B - A, axis=1) / 2
    near = np.flatnonzero(np.linalg.norm(tip.offset(mid, c), axis=1) - half - R <= reach)
    if len(near):
        a_, b_ = A[near], B[near]
        t = _closest_on_segments(c, a_, b_) if tip.axis is None else _closest_to_line(c, np.asarray(tip.axis), a_, b_)
        inner = np.flatnonzero((t >= eps) & (t <= 1 - eps))  # nan (parallel) is not inner
        x = a_[inner] + t[inner, None] * (b_[inner] - a_[inner])
        d = np.linalg.norm(tip.offset(x, c), axis=1)
        close = d - R <= reach
        inner, x, d = inner[close], x[close], d[close]
        loc = np.full(len(E), -1)
        loc[near[inner]] = np.arange(len(inner))
        own = loc[model.edge_pairs[:, 0]]
        sel = own >= 0
        ok = _facing(tip, c, x, P, tris, own[sel], model.edge_pairs[sel, 1], len(inner))
        e_ok = near[inner[ok]]
        tt = t[inner[ok]]
        rows_n.append(np.column_stack([E[e_ok, 0], E[e_ok, 1], np.full(len(e_ok), -1)]))
        rows_w.append(np.column_stack([1 - tt, tt, np.zeros(len(tt))]))
        keys += [("e", int(p), int(q)) for p, q in E[e_ok]]
        gaps.append(d[ok] - R)
    # triangle interiors (spheres)
    if tip.axis is None:
        A, B, C = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
        nrm = np.cross(B - A, C - A)
        nn = np.maximum(np.einsum("ki,ki->k", nrm, nrm), 1e-300)
        h = np.einsum("ki,ki->k", c - A, nrm) / np.sqrt(nn)  # height of the centre over the plane
        near = np.flatnonzero((h > 0) & (h - R <= reach))
        if len(near):
            A, B, C, nrm, nn = A[near], B[near], C[near], nrm[near], nn[near]
            x = c - (h[near] / np.sqrt(nn))[:, None] * nrm
            b1 = np.einsum("ki,ki->k", np.cross(x - A, C - A), nrm) / nn
            b2 = np.einsum("ki,ki->k", np.cross(B - A, x - A), nrm) / nn
            b0 = 1.0 - b1 - b2
            ok = (b0 >= eps) & (b1 >= eps) & (b2 >= eps)
            f = near[ok]
            rows_n.append(tris[f])
            rows_w.append(np.column_stack([b0[ok], b1[ok], b2[ok]]))
            keys += [("f", int(k)) for k in f]
            gaps.append(h[f] - R)
    if not keys:
        return np.zeros((0, 3), np.int64), np.zeros((0, 3)), [], np.zeros(0)
    return (np.concatenate(rows_n).astype(np.int64), np.concatenate(rows_w), keys, np.concatenate(gaps))


def feature_point(model: ContactModel, j: int, key: tuple, c: np.ndarray, P: np.ndarray):
    """The point of feature ``key`` (("v", i), ("e", i, k) or ("f", triangle)) closest to fingertip
    j's core (centre c) on the deformed surface P, its parameters held ``FEATURE_EPS`` inside the
    feature: the contact point of a feature kept through a step's geometry iterations after it
    stopped being the nearest (:func:`solve_step`).

    Returns
    -------
    nodes (3,) ints, weights (3,) floats
    """
    tip = model.tips[j]
    eps = FEATURE_EPS
    if key[0] == "v":
        return np.array([key[1], -1, -1]), np.array([1.0, 0.0, 0.0])
    if key[0] == "e":
        i, k = key[1], key[2]
        a_, b_ = P[[i]], P[[k]]
        t = _closest_on_segments(c, a_, b_) if tip.axis is None else _closest_to_line(c, np.asarray(tip.axis), a_, b_)
        t = float(np.clip(np.nan_to_num(t[0], nan=0.5), eps, 1 - eps))
        return np.array([i, k, -1]), np.array([1 - t, t, 0.0])
    tri = model.comp.surface[key[1]]
    A, B, C = P[tri]
    nrm = np.cross(B - A, C - A)
    nn = max(float(nrm @ nrm), 1e-300)
    x = c - (float((c - A) @ nrm) / nn) * nrm
    b1 = float(np.cross(x - A, C - A) @ nrm) / nn
    b2 = float(np.cross(B - A, x - A) @ nrm) / nn
    return tri.astype(np.int64), _inside([1.0 - b1 - b2, b1, b2])


def penetration(model: ContactModel, u: np.ndarray, centres: np.ndarray, cands=None) -> float:
    """Deepest penetration (m, >= 0) of any fingertip into the deformed surface (nodes, edges and
    triangle interiors) or of any surface node below the table.

    ``cands`` may give each fingertip's :func:`finger_candidates` on this geometry with any reach
    >= 0 (a superset of the penetrating features: the same result)."""
    P = model.comp.nodes + u
    worst = max(0.0, -float(P[model.comp.surf_nodes, 1].min()))
    for j in range(len(model.tips)):
        _, _, _, gap = finger_candidates(model, j, centres[j], P, 0.0) if cands is None else cands[j]
        if len(gap):
            worst = max(worst, -float(gap.min()))
    return worst


# -- one step ------------------------------------------------------------------------------------
@dataclass
class _Lin:
    """The contact set linearized at one geometry."""

    finger: np.ndarray  # (k,)
    nodes: np.ndarray  # (k, 3)
    weights: np.ndarray  # (k, 3)
    keys: list
    frames: np.ndarray  # (k, 3, 3): rows n, t1, t2 (table: n = +y)
    const_g: np.ndarray  # (k,) gap at zero displacement, with the frames fixed (m)
    prev_t: np.ndarray  # (k, 2) T^T (u_prev + dc) of each material point: s = T^T u - prev_t


def _frame(n: np.ndarray) -> np.ndarray:
    """Orthonormal frames (k, 3, 3), rows n, t1, t2."""
    a = np.where(np.abs(n[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    return np.stack([n, t1, t2], axis=1)


def _linearize(model: ContactModel, u: np.ndarray, centres: np.ndarray, prev: State3D, reach: float,
               keep: tuple = (), anchor: dict | None = None, cands=None) -> _Lin:
    """The contact set at the geometry u: the table candidates, every finger feature within reach
    and the finger features of ``keep`` (keys (j, kind, ...)) that are not among them. A feature
    in ``anchor`` (key -> weights (3,)) has its contact point at those weights, the others at
    their points closest to the fingertip's core. ``cands``: each fingertip's
    :func:`finger_candidates` at this geometry with the reach ``reach + REACH R``, when known."""
    anchor = anchor or {}
    comp = model.comp
    X = comp.nodes
    P = X + u
    fingers, nodes, weights, keys, frames, const = [], [], [], [], [], []
    # the table: every surface node low enough
    low = comp.surf_nodes[P[comp.surf_nodes, 1] <= TABLE_REACH * comp.size + reach]
    fingers.append(np.full(len(low), TABLE))
    nodes.append(np.column_stack([low, np.full(len(low), -1), np.full(len(low), -1)]))
    weights.append(np.column_stack([np.ones(len(low)), np.zeros(len(low)), np.zeros(len(low))]))
    keys += [("t", int(i)) for i in low]
    frames.append(np.broadcast_to(np.eye(3)[[1, 2, 0]], (len(low), 3, 3)))
    const.append(X[low, 1])
    for j, tip in enumerate(model.tips):
        nd, w, ky, _ = finger_candidates(model, j, centres[j], P, reach + tip.radius * REACH) if cands is None \
            else cands[j]
        have = set(ky)
        extra = [k[1:] for k in keep if k[0] == j and k[1:] not in have]
        if extra:
            pts = [feature_point(model, j, k, centres[j], P) for k in extra]
            nd = np.vstack([nd, [p[0] for p in pts]]).astype(np.int64)
            w = np.vstack([w, [p[1] for p in pts]])
            ky = list(ky) + extra
        if anchor:
            w = np.array(w, float)
            for m, k in enumerate(ky):
                held = anchor.get((j, *k))
                if held is not None:
                    w[m] = held
        x = material_points(P, nd, w)
        q = tip.offset(x, centres[j])
        n = q / np.linalg.norm(q, axis=1, keepdims=True)
        fingers.append(np.full(len(nd), j))
        nodes.append(nd)
        weights.append(w)
        keys += [(j, *k) for k in ky]
        frames.append(_frame(n))
        x0 = material_points(X, nd, w)
        const.append(np.einsum("ki,ki->k", n, x0 - centres[j]) - tip.radius)
    finger = np.concatenate(fingers).astype(np.int64)
    nodes = np.concatenate(nodes).astype(np.int64)
    weights = np.concatenate(weights)
    frames = np.concatenate(frames) if len(finger) else np.zeros((0, 3, 3))
    # the previous material positions relative to the fingertips, in the new tangent frames
    dc = np.zeros((len(finger), 3))
    fm = finger >= 0
    dc[fm] = centres[finger[fm]] - prev.centres[finger[fm]]
    x_prev = material_points(prev.u, nodes, weights) + dc  # s = T^T (u - (u_prev + dc))
    prev_t = np.einsum("kai,ki->ka", frames[:, 1:], x_prev)
    return _Lin(finger, nodes, weights, keys, frames, np.concatenate(const), prev_t)


def _assemble(model: ContactModel, lin: _Lin):
    """Local kinematics of the linearized contact set: for local forces r (k, 3) and rigid
    amplitudes a (6,), the local displacements q = q0 + M r + Q a (k, 3) (rows n, t1, t2).

    Returns the dof list, J (3k, ndof: local rows from dof displacements, a sparse matrix), M, Q, q0.
    """
    comp = model.comp
    k = len(lin.finger)
    # the dofs the contacts touch: every dof of a finger contact's nodes, the vertical one of a
    # table contact's node
    fm = lin.finger >= 0
    fnodes = lin.nodes[fm].ravel()
    fnodes = fnodes[fnodes >= 0]
    dofs = np.unique(np.concatenate([(3 * fnodes[:, None] + np.arange(3)).ravel(),
                                     3 * lin.nodes[~fm, 0] + 1]).astype(np.int64))
    pos = np.full(3 * comp.n, -1, np.int64)
    pos[dofs] = np.arange(len(dofs))
    # J is sparse (at most nine entries per local row: three nodes times three dofs)
    ks, ss = np.nonzero(lin.nodes >= 0)
    cols = pos[3 * lin.nodes[ks, ss][:, None] + np.arange(3)]  # (m, 3): the dofs of the node
    vals = lin.weights[ks, ss][:, None, None] * lin.frames[ks]  # (m, 3 rows, 3 dims)
    rows = np.broadcast_to(3 * ks[:, None, None] + np.arange(3)[None, :, None], vals.shape)
    cols = np.broadcast_to(cols[:, None, :], vals.shape)
    ok = cols >= 0
    J = sp.csr_matrix((vals[ok], (rows[ok], cols[ok])), shape=(3 * k, len(dofs)))  # duplicates summed
    Wcols = comp.columns(dofs)
    Wcc = Wcols[comp.rows(dofs)]
    M = np.asarray((J @ (J @ Wcc).T).T) if k else np.zeros((0, 0))
    M = 0.5 * (M + M.T)
    Q = np.asarray(J @ comp.V[dofs])
    q0 = np.asarray(J @ comp.uG[dofs])
    return dofs, J, Wcols, M, Q, q0


def _ac_solve(model: ContactModel, lin: _Lin, M, Q, q0, r0: np.ndarray, rho_factor: float = 1.0,
              a0: np.ndarray | None = None, prox: float = PROX, trust: bool = False):
    """Semi-smooth Newton on the Alart-Curnier function from the forces r0 (None: the stick
    predictor, :func:`_stick_predictor`) and the rigid amplitudes a0 (m; a rigid mode no contact restrains stays at its a0), with the proximal term
    ``prox`` (relative to a finger contact's compliance, 0: none); returns local forces r (k, 3),
    a (6,). Where the full Newton step does not lower the merit |Phi|^2, a backtracking line
    search along it, or with ``trust`` a trust-region step (:func:`_lm_step`)."""
    k = len(lin.finger)
    W = model.weight
    table = lin.finger == TABLE
    diag = np.diag(M)
    cscale = float(np.mean(diag[np.r_[3 * np.flatnonzero(~table)]])) if np.any(~table) else float(np.mean(diag[::3])) if k else 1.0
    d = max(cscale * W, 1e-300)  # displacement scale (m)
    Ms = M * (W / d)
    Qs = Q  # (m per unit a) with a in units of d: q/d = Q a/d
    q0s = q0 / d
    g0 = lin.const_g / d
    pt = lin.prev_t / d
    VG = model.comp.V.T @ model.comp.G / W
    # the augmentation of each contact, 1 / its compliance (bounded below: the nodes pinned to hold
    # the rigid modes have none of their own)
    dn = np.diag(Ms)[0::3]
    rho_k = rho_factor / np.maximum(dn, 0.1 * float(np.mean(dn)) if k else 1.0)
    mu = model.mu
    fr = np.flatnonzero(~table)
    tb = np.flatnonzero(table)
    # unknowns: r_n for table contacts, (r_n, r_t1, r_t2) for finger contacts, then a (6)
    idx = np.concatenate([3 * tb, (3 * fr[:, None] + np.arange(3)).ravel()]).astype(np.int64)
    idx.sort()
    nu = len(idx)
    N = nu + 6
    Msub = Ms[:, idx]  # (3k, nu)
    pos = np.full(3 * k, -1)
    pos[idx] = np.arange(nu)
    x = np.zeros(N)
    if a0 is not None:
        x[nu:] = np.asarray(a0, float) / d
    if r0 is None:
        x = _stick_predictor(Ms, Q, q0 / d, lin.const_g / d, lin.prev_t / d, VG, idx, table, x)
    else:
        x[:nu] = (r0.ravel() / W)[idx]

    # proximal regularization: each local displacement gets PROX (r - r_centre), r_centre the start
    # forces. Several features of one triangle (its vertices, edge points and foot) sticking at once
    # fix more local displacements than its nodes have dofs, so M is singular and the forces are not
    # unique; the term makes the Newton matrix regular and picks the forces nearest the start ones.
    # It vanishes as the geometry iterations of solve_step converge (each starts from the last forces)
    Msub = Msub.copy()
    Msub[idx, np.arange(nu)] += prox
    q0s = q0s.copy()
    q0s[idx] -= prox * x[:nu]

    # the local displacements q / d = q0s + A x (3k,), A = [Msub, Qs]; each contact's rows of A
    A = np.hstack([Msub, Qs])
    it_t, rho_t = pos[3 * tb], rho_k[tb]
    i0_f, rho_f = pos[3 * fr], rho_k[fr]
    A_n, A_t = A[3 * fr], A[np.stack([3 * fr + 1, 3 * fr + 2], axis=1)]  # (kf, N), (kf, 2, N)
    g_t, g_f, pt_f = g0[tb], g0[fr], pt[fr]

    def residual(x, jac=False):
        """The Alart-Curnier function Phi (N,) at x and (with ``jac``) its generalized Jacobian,
        every contact at once (table: r_n - max(0, r_n - rho g); fingers: the normal part the
        same, the tangential one rho s inside the cone, r_t - mu max(zn, 0) zt / |zt| on its edge
        (slip), r_t with no normal force)."""
        q = q0s + A @ x  # (3k,) local displacement / d
        Phi = np.zeros(N)
        Jm = np.zeros((N, N)) if jac else None
        # table: the gap g = const + q_n
        if len(tb):
            z = x[it_t] - rho_t * (g_t + q[3 * tb])
            H = z > 0
            Phi[it_t] = x[it_t] - np.maximum(z, 0.0)
            if jac:
                Jm[it_t[H]] = rho_t[H, None] * A[3 * tb[H]]
                Jm[it_t[~H], it_t[~H]] = 1.0
        if len(fr):
            rn = x[i0_f]
            rt = np.stack([x[i0_f + 1], x[i0_f + 2]], axis=1)
            zn = rn - rho_f * (g_f + q[3 * fr])
            s = np.stack([q[3 * fr + 1], q[3 * fr + 2]], axis=1) - pt_f
            zt = rt - rho_f[:, None] * s
            rad = mu * np.maximum(zn, 0.0)
            nz = np.linalg.norm(zt, axis=1)
            Phi[i0_f] = rn - np.maximum(zn, 0.0)
            inside = (rad > 0) & (nz <= rad)
            slip = (rad > 0) & ~inside
            free = ~(rad > 0)
            nzs = np.where(slip, nz, 1.0)
            zh = zt / nzs[:, None]
            ft = np.where(inside[:, None], rho_f[:, None] * s,
                          np.where(slip[:, None], rt - rad[:, None] * zh, rt))
            Phi[i0_f + 1] = ft[:, 0]
            Phi[i0_f + 2] = ft[:, 1]
            if jac:
                Hn = zn > 0
                Jm[i0_f[Hn]] = rho_f[Hn, None] * A_n[Hn]
                Jm[i0_f[~Hn], i0_f[~Hn]] = 1.0
                ii = np.flatnonzero(inside)
                Jm[i0_f[ii] + 1] = rho_f[ii, None] * A_t[ii, 0]
                Jm[i0_f[ii] + 2] = rho_f[ii, None] * A_t[ii, 1]
                sl = np.flatnonzero(slip)
                if len(sl):
                    zs = zh[sl]
                    P_ = (rad[sl] / nz[sl])[:, None, None] * (np.eye(2) - zs[:, :, None] * zs[:, None, :])
                    rows = np.einsum("mab,mbn->man", P_, rho_f[sl, None, None] * A_t[sl])  # - d proj / dx
                    m_ = np.arange(len(sl))[:, None, None]
                    cols = i0_f[sl][:, None, None] + 1 + np.arange(2)[None, None, :]
                    rows[m_, np.arange(2)[None, :, None], cols] += np.eye(2) - P_  # from r_t in zt
                    dzn = -rho_f[sl, None] * A_n[sl]
                    dzn[np.arange(len(sl)), i0_f[sl]] += 1.0
                    rows -= zs[:, :, None] * (mu * dzn)[:, None, :]
                    Jm[i0_f[sl] + 1] = rows[:, 0]
                    Jm[i0_f[sl] + 2] = rows[:, 1]
                fi = np.flatnonzero(free)
                Jm[i0_f[fi] + 1, i0_f[fi] + 1] = 1.0
                Jm[i0_f[fi] + 2, i0_f[fi] + 2] = 1.0
        # equilibrium V^T (G + D r) = 0: D = J^T, so V^T D r = Q^T r (with W-scaled forces)
        Phi[nu:] = VG + Qs.T[:, idx] @ x[:nu]
        if jac:
            Jm[nu:, :nu] = Qs.T[:, idx]
        return Phi, Jm

    Phi, Jm = residual(x, True)
    f = float(Phi @ Phi)
    hist = [f]
    lm = [0.0, 2.0]  # the damping of the trust-region steps (:func:`_lm_step`) and its growth factor
    for it in range(TRUST_ITERATIONS if trust else NEWTON_ITERATIONS):
        scale = max(1.0, float(np.abs(x[:nu]).max(initial=0.0)))  # the force scale, in weights
        if np.abs(Phi).max() <= 1e-13 * scale:
            break
        # a rigid mode that no contact restrains has a zero row (its equilibrium) and a zero
        # column (no gap sees it): a tiny diagonal term on the rigid block holds it where it is
        Jm[nu:, nu:] += 1e-12 * np.eye(6) * max(float(np.abs(Jm).max()), 1.0)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", la.LinAlgWarning)
                dx = la.solve(Jm, -Phi, check_finite=False)
            if not np.all(np.isfinite(dx)):
                raise la.LinAlgError
        except (la.LinAlgError, ValueError):
            dx, *_ = la.lstsq(Jm, -Phi, cond=1e-13, lapack_driver="gelsy")
        ref = max(hist[-8:])  # non-monotone: a full (active-set) step may raise the merit for a while
        if trust:
            xn = x + dx
            Pn, _ = residual(xn)
            fn = float(Pn @ Pn)
            if not (fn <= (1 - 1e-4) * ref or fn <= 1e-26 * scale**2):
                xn, fn, lm = _lm_step(residual, x, Phi, Jm, f, lm)
                if xn is x:  # no step lowers the merit: a stationary point of it that is no root
                    break
            else:
                lm[0] = lm[0] / 3
        else:
            step = 1.0
            for _ in range(12):
                xn = x + step * dx
                Pn, _ = residual(xn)
                fn = float(Pn @ Pn)
                if fn <= (1 - 1e-4 * step) * ref or fn <= 1e-26 * scale**2:
                    break
                step *= 0.5
        hist.append(fn)
        x = xn
        Phi, Jm = residual(x, True)
        f = float(Phi @ Phi)
    if np.abs(Phi).max() > 1e-9 * max(1.0, float(np.abs(x[:nu]).max(initial=0.0))):
        raise ContactError(f"the contact problem did not converge (residual {np.abs(Phi).max():.3g} of the weight): "
                           "the contacts may not hold the object")
    r = np.zeros(3 * k)
    r[idx] = x[:nu]
    return r.reshape(k, 3) * W, x[nu:] * d


def _proximal_solve(model: ContactModel, lin: _Lin, M, Q, q0, r0, rho_factor, a0, prox):
    """The contact problem solved by proximal-point iterations: each a trust-region Newton solve
    (:func:`_ac_solve`) with the strong proximal term ``PROX_STRONG`` about the last forces,
    which keeps its Newton matrix regular where many nearly coincident contact points (a vertex,
    its edge points and triangle feet) stick at once; the term's share of the gaps,
    ``PROX_STRONG`` times the change of the forces, shrinks as they settle. A final solve with
    the ordinary proximal term ``prox`` (from these forces) checks and polishes the root.

    Raises
    ------
    ContactError
        Where any of the solves does not converge.
    """
    r, a = _ac_solve(model, lin, M, Q, q0, r0, rho_factor, a0, PROX_STRONG, trust=True)
    W = model.weight
    for _ in range(PROX_ITERATIONS):
        r_new, a = _ac_solve(model, lin, M, Q, q0, r, rho_factor, a, PROX_STRONG, trust=True)
        change = float(np.abs(r_new - r).max(initial=0.0))
        r = r_new
        if change <= 1e-10 * max(W, float(np.abs(r).max(initial=0.0))):
            break
    return _ac_solve(model, lin, M, Q, q0, r, rho_factor, a, prox)


def _lm_step(residual, x, Phi, Jm, f, lm):
    """A trust-region (Levenberg-Marquardt) step on the merit |Phi|^2 where the full semi-smooth
    Newton step does not lower it: dx minimizes |Phi + J dx|^2 + lam |D dx|^2 (D^2 the diagonal of
    J^T J, Marquardt's scaling), lam grown until the merit falls by at least 1e-4 of the decrease
    the linear model predicts, and shrunk after a step that matches the model (Nielsen's rule).

    Near a set of nearly coincident contact constraints (a vertex, the points of its edges and the
    feet of its triangles) the Newton matrix is nearly singular and its step redistributes forces
    among them by hundreds of weights: a line search along it crawls by steps of 1e-4 through the
    kinks of the complementarity function (the merit then stalls). The damped step leaves out the
    nearly singular directions, and lam -> 0 near a root, where the step is Newton's again.

    ``lm`` = [lam, growth] is updated in place. Returns the new x, its merit and ``lm``.
    """
    JtJ = Jm.T @ Jm
    g = Jm.T @ Phi
    dg = np.maximum(np.diag(JtJ), 1e-12 * max(float(np.diag(JtJ).max(initial=0.0)), 1e-300))
    lam, grow = lm
    if lam <= 0:
        lam = 1e-4
    for _ in range(30):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", la.LinAlgWarning)
                dx = la.solve(JtJ + lam * np.diag(dg), -g, assume_a="pos", check_finite=False)
        except (la.LinAlgError, ValueError):
            lam *= grow
            grow *= 2
            continue
        lin = Phi + Jm @ dx
        pred = f - float(lin @ lin)
        xn = x + dx
        Pn, _ = residual(xn)
        fn = float(Pn @ Pn)
        if pred > 0 and f - fn >= 1e-4 * pred:
            ratio = (f - fn) / pred
            lm[0], lm[1] = lam * max(1 / 3, 1 - (2 * ratio - 1) ** 3), 2.0
            return xn, fn, lm
        lam *= grow
        grow *= 2
    lm[0], lm[1] = lam, grow
    return x, f, lm


def _stick_predictor(Ms, Qs, q0s, g0, pt, VG, idx, table, x0):
    """The start of the Newton iteration at which every candidate contact is closed and every
    finger contact sticks: the least-squares solution (nearest x0 in the rigid modes they leave
    free) of the linear equations g = 0, s = 0 and equilibrium, all in the scaled units of
    :func:`_ac_solve` (forces in weights, displacements in the contact compliance times the
    weight). From there the iteration only opens the contacts that pull and lets slip the ones
    outside their cones: a fingertip that touched and moves in starts gripping, as it does
    physically, where a start at zero force may wander off to a rigid motion of the object out
    of the pinch (a root of the linearized problem far outside its range, refused by
    ``VALID_MOTION``).
    """
    nu = len(idx)
    rhs = -q0s.copy()
    rhs[0::3] -= g0
    fr = np.flatnonzero(~table)
    rhs[3 * fr + 1] += pt[fr, 0]
    rhs[3 * fr + 2] += pt[fr, 1]
    A = np.zeros((nu + 6, nu + 6))
    A[:nu, :nu] = Ms[np.ix_(idx, idx)]
    A[:nu, nu:] = Qs[idx]
    A[nu:, :nu] = Qs.T[:, idx]
    b = np.concatenate([rhs[idx], -VG]) - A @ x0
    dx, *_ = la.lstsq(A, b, cond=1e-12, lapack_driver="gelsd")
    return x0 + dx


def _clamped(key: tuple, w: np.ndarray) -> np.ndarray:
    """Weights w (3,) of feature ``key`` held ``FEATURE_EPS`` inside the feature."""
    eps = FEATURE_EPS
    if key[1] == "e":
        t = float(np.clip(w[1], eps, 1 - eps))
        return np.array([1 - t, t, 0.0])
    if key[1] == "f":
        return _inside(w)
    return np.array([1.0, 0.0, 0.0])


def _inside(b: np.ndarray) -> np.ndarray:
    """Barycentric weights b (3,) moved to the nearest ones with every weight >= FEATURE_EPS (the
    others shifted equally; b itself where it is inside: the map is a projection)."""
    eps = FEATURE_EPS
    b = np.asarray(b, float) / float(np.sum(b))
    low = np.zeros(3, bool)
    for _ in range(3):
        low |= b < eps
        if not low.any() or low.all():
            break
        b = np.where(low, eps, b + (float(np.sum(np.where(low, b - eps, 0.0))) / float(np.sum(~low))))
    return b


def _relax_points(model: ContactModel, lin: _Lin, force: np.ndarray, u: np.ndarray, centres: np.ndarray,
                  kept: set, anchor: dict, omega: float, res_prev: dict):
    """Move the contact points of the kept and anchored features toward their points closest to
    the fingertips on the new geometry u (updates ``anchor`` in place): a pushing one by a relaxed
    step, a free one onto it.

    Returns the largest excess (m) of a pushing point's distance from its closest point over the
    tolerance sqrt(2 R tol_x) (<= 0: settled), the next relaxation factor and the residuals.
    """
    P = model.comp.nodes + u
    res, dist = {}, 0.0
    for k, key in enumerate(lin.keys):
        if key[0] == "t" or key[1] == "v" or (key not in kept and key not in anchor):
            continue
        j = key[0]
        _, exact = feature_point(model, j, key[1:], centres[j], P)
        if np.linalg.norm(force[k]) <= model.tol_f:
            anchor[key] = exact  # no force, no feedback: the closest point itself
            continue
        r = exact - lin.weights[k]
        res[key] = r
        # a contact point delta from the closest point lets that one enter by delta^2 / 2R
        delta = float(np.linalg.norm(material_points(P, lin.nodes[[k]], r[None])[0]))  # sum(r) = 0
        dist = max(dist, delta - np.sqrt(2 * model.tips[j].radius * model.tol_x))
    # Aitken's factor from the last two residuals of the points pushing in both
    common = [key for key in res if key in res_prev]
    if common:
        r1 = np.concatenate([res[k] for k in common])
        r0 = np.concatenate([res_prev[k] for k in common])
        d = r1 - r0
        dd = float(d @ d)
        if dd > 0:
            omega = float(np.clip(-omega * float(r0 @ d) / dd, RELAX_MIN, 1.0))
    for k, key in enumerate(lin.keys):
        if key in res:
            anchor[key] = _clamped(key, lin.weights[k] + omega * res[key])
    return dist if res else 0.0, omega, res


def solve_step(model: ContactModel, prev: State3D, centres: np.ndarray) -> State3D:
    """The state reached from ``prev`` when the fingertips move to ``centres`` (nf, 3) (m).

    The contact points of the pushing features follow their closest points by relaxed steps
    (:func:`_relax_points`); should the geometry not settle so, the step is solved once more
    with every contact point at its closest point of the current geometry in each iteration
    and no proximal term, as before issue 22 (on meshes coarse against the fingertip that
    iteration settles where the relaxed one may not, on fine patches the reverse).

    Raises
    ------
    ContactError
        No equilibrium (the contacts do not hold the object) or the geometry does not settle.
    """
    try:
        return _solve_step(model, prev, centres, relax=True)
    except ContactError as first:
        try:
            return _solve_step(model, prev, centres, relax=False)
        except ContactError:
            raise first from None


def _solve_step(model: ContactModel, prev: State3D, centres: np.ndarray, relax: bool) -> State3D:
    comp = model.comp
    centres = np.asarray(centres, float)
    reach = float(np.linalg.norm(centres - prev.centres, axis=1).max(initial=0.0))
    u = prev.u.copy()
    warm = {key: f for key, f in zip(prev.keys, prev.force)}
    sd = comp.surface_dofs(comp.surf_nodes)
    last_keys = None
    kept: set = set()
    # the contact points of the pushing features: material points that follow the points closest
    # to the fingertips by relaxed steps (start: where they were in the previous state)
    anchor = {key: np.asarray(w, float) for key, w, j in zip(prev.keys, prev.weights, prev.finger) if j >= 0} \
        if relax else {}
    omega, res_prev = RELAX, {}
    a_now = np.asarray(prev.a, float)  # the rigid amplitudes: a mode nothing restrains is held here
    # the linearized contact set describes the surface only near the current geometry: a solution
    # may move the surface by at most this much (the step's motion plus the candidates' reach)
    valid = VALID_MOTION * (reach + REACH * min(t.radius for t in model.tips)) if model.tips else np.inf
    cands = None  # the fingertips' candidates at the current geometry, once known
    for it in range(GEOMETRY_ITERATIONS):
        # a feature once pushing in this step stays a contact candidate: the nearest feature may
        # switch back and forth (a vertex and the edges next to it) as the geometry is re-linearized
        lin = _linearize(model, u, centres, prev, reach if it == 0 else 0.0, tuple(kept), anchor,
                         cands if it > 0 else None)
        dofs, J, Wcols, M, Q, q0 = _assemble(model, lin)
        r0 = np.array([lin.frames[k] @ warm[key] if key in warm else np.zeros(3) for k, key in enumerate(lin.keys)])
        r0 = r0.reshape(-1, 3) if len(r0) else np.zeros((0, 3))
        # the starts: the last forces, no forces, smaller and larger augmentations, and every
        # candidate closed and sticking (None: :func:`_stick_predictor`); then the last forces and
        # the stick predictor again by proximal-point iterations (:func:`_proximal_solve`)
        starts = ((1.0, r0, False), (1.0, 0 * r0, False), (0.1, r0, False), (10.0, r0, False), (0.1, 0 * r0, False),
                  (1.0, None, False), (1.0, r0, True), (1.0, None, True))
        for attempt, (fac, guess, trust) in enumerate(starts):
            try:
                if trust:
                    r, a = _proximal_solve(model, lin, M, Q, q0, guess, fac, a_now, PROX if relax else 0.0)
                else:
                    r, a = _ac_solve(model, lin, M, Q, q0, guess, fac, a_now, PROX if relax else 0.0)
                f_dofs = J.T @ r.ravel()
                u_s = comp.uG[sd] + Wcols @ f_dofs + comp.V[sd] @ a
                jump = float(np.abs(u_s - u.reshape(-1)[sd]).max(initial=0.0))
                if jump > valid:
                    # a root of the linearized problem far outside the region where its frames hold
                    # (a rigid motion that opens every linearized gap at once): not this step's state
                    raise ContactError(f"a contact solution moved the surface by {jump:.3g} m "
                                       f"(the linearization holds to {valid:.3g} m)")
                break
            except ContactError as exc:
                LOG.debug("geometry iteration %d, %d candidates (%d of the fingertips): start %d (%s, "
                          "augmentation x %g%s) failed: %s", it, len(lin.finger), int(np.sum(lin.finger >= 0)),
                          attempt + 1, "stick predictor" if guess is None else "last forces" if np.any(guess)
                          else "no forces", fac, ", proximal points" if trust else "", exc)
                if attempt == len(starts) - 1:
                    raise
        a_now = a
        u_new = u.copy()
        u_new.reshape(-1)[sd] = u_s
        force = np.einsum("kai,ka->ki", lin.frames, r) if len(r) else np.zeros((0, 3))
        warm = {key: f for key, f in zip(lin.keys, force)}
        moved = float(np.abs(u_new - u)[comp.surf_nodes].max())
        u = u_new
        # the candidates of the next linearization (reach REACH R) hold every penetrating feature
        P_now = comp.nodes + u
        cands = [finger_candidates(model, j, centres[j], P_now, tip.radius * REACH) for j, tip in enumerate(model.tips)]
        pen = penetration(model, u, centres, cands)
        active = tuple(key for key, f in zip(lin.keys, force) if np.linalg.norm(f) > model.tol_f)
        new_keys = any(key[0] != "t" and key not in kept for key in active)
        kept.update(key for key in active if key[0] != "t")
        off = 0.0
        if relax:
            off, omega, res_prev = _relax_points(model, lin, force, u, centres, kept, anchor, omega, res_prev)
        # settled: the geometry no longer moves, nothing penetrates, and no feature pushes that was
        # not a candidate before (the force may still be shared differently among nearly coincident
        # features, e.g. a vertex and the edge points next to it: the same state to the tolerances)
        if moved <= SETTLE * model.size and pen <= model.tol_x and off <= 0.0 and (active == last_keys or not new_keys):
            break
        last_keys = active
    else:
        raise ContactError(f"the contact geometry did not settle (penetration {pen:.3g} m)")
    # full displacement: one solve with the final load
    F = np.zeros(3 * comp.n)
    F[dofs] = f_dofs
    u_full = (comp.solve(comp.G + F) + comp.V @ a).reshape(-1, 3)
    # report the pushing contacts, with their modes
    fn = r[:, 0] if len(r) else np.zeros(0)
    keep = np.flatnonzero(fn > model.tol_f)
    mode = np.full(len(keep), STICK)
    for m, k in enumerate(keep):
        if lin.finger[k] >= 0:
            ft = np.linalg.norm(r[k, 1:])
            if model.mu == 0.0 or ft >= model.mu * r[k, 0] * (1 - 1e-9):
                mode[m] = SLIP
    return State3D(centres.copy(), u_full, a, lin.finger[keep], lin.nodes[keep], lin.weights[keep],
                   force[keep], mode, tuple(lin.keys[k] for k in keep))


def aggregate(model: ContactModel, state: State3D, j: int) -> tuple[float, float]:
    """Normal and tangential parts (F_n, |F_t|) (N) of fingertip j's aggregate force F: the
    normal is the direction N = sum f_n n / |sum f_n n| of its patch, so that eq. (14),
    F . N / |F| >= 1 / sqrt(1 + (kappa mu)^2), reads |F_t| <= kappa mu F_n."""
    k = np.flatnonzero(state.finger == j)
    if not len(k):
        return 0.0, 0.0
    x = state.points(model)[k]
    q = model.tips[j].offset(x, state.centres[j])
    n = q / np.linalg.norm(q, axis=1, keepdims=True)
    f = state.force[k]
    fn = np.einsum("ki,ki->k", f, n)
    N = (fn[:, None] * n).sum(axis=0)
    N /= np.linalg.norm(N)
    F = f.sum(axis=0)
    Fn = float(F @ N)
    return Fn, float(np.linalg.norm(F - Fn * N))
