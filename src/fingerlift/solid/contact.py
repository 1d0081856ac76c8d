"""Quasi-static frictional contact of a solid with two rounded fingertips and the table.

Section IV-A of the paper computes "the contact configuration at both fingers using the
event driven algorithm" for any finger motion. This module is that algorithm.

The object is the plane-stress mesh of :mod:`fingerlift.fem.solid`, condensed once onto its
``nb`` boundary nodes (one sparse factorization, :class:`~fingerlift.fem.mechanics.Condensation`):

    F_b = S u_b + F0,        S (2nb x 2nb) dense, symmetric, three rigid null modes V,

F_b the external forces on the boundary nodes. Every boundary node is in one mode:

* FREE   no force;
* TABLE  on the frictionless table y = 0: u_y = -y, F_x = 0, F_y >= 0;
* STICK  glued to fingertip j at a fixed offset r from its centre (|r| = R up to the event
         tolerance: a node is glued where the event finds it): the node
         translates with the finger, its force stays inside the Coulomb cone |F_t| <= mu F_n;
* SLIP   on fingertip j's circle |p + u - c_j| = R, with F = F_n (n + mu sigma t), F_n >= 0,
         sigma = +-1 opposite to the slip (n points from the centre to the node, t = rot90 n).

For a fixed set of modes the equilibrium is a small saddle-point system in the contact
forces only. With S+ the pseudo-inverse of S (computed once), u_b = S+ (D lam - F0) + V a,

    [ B S+ D   B V ] [lam]   [g + B S+ F0]       constraints  B u_b = g   (the modes)
    [ V^T D     0  ] [ a ] = [  V^T F0   ]       equilibrium of the rigid modes (eq. 2),

so every solve costs O(m^3 + nb m) for m contact unknowns: the paper's eqs. (1)-(3) with
the contact set changing. With a frictionless table and no finger contact the
x-translation is free; it is then held at its current value (a gauge whose reaction is
zero because gravity has no x component).

As the fingertip centres move linearly, c(lam) = c_a + lam (c_b - c_a), the solution is
linear in lam between events, up to the curvature of the circles under slipping nodes.
:func:`simulate` steps from event to event: it solves the rates at the current state,
predicts the first event (a free node reaches a fingertip or the table, a force stops
pushing, a sticking force reaches the cone edge, the aggregate finger force reaches the
cone narrowed by kappa, a fingertip reaches the table), steps there, re-solves the state
exactly (Newton on the circle constraints of slipping nodes), and switches modes until
the rates are consistent (a slipping node whose slip would reverse sticks again). Slipping
nodes re-linearize the circle geometry at least every ``SLIP_ANGLE`` radians of slip.

Contact between nodes. The contact is node-to-circle; what lies between nodes is checked,
not modelled: a motion stops (a validity violation, like a finger force leaving its narrowed
cone) where a fingertip would cut a boundary segment away from its patch
(:func:`segment_clearance`) or touch the other fingertip. These checks never shorten a
step by a prediction; the step's crossing test locates them. A fingertip at most as wide as
the boundary spacing near its node is refused by the scenario (``grasp.finger_radius``), so
no fingertip fits between two nodes; graded meshes (``[object] grading``) make the spacing
under a patch a fraction of its width.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import FingerliftError
from ..fem.mechanics import Condensation, rigid_modes

FREE, TABLE, STICK, SLIP = 0, 1, 2, 3

#: Tolerances relative to the weight (forces) and the size (lengths) of the object.
FORCE_TOL = 1e-10
LENGTH_TOL = 1e-10
#: Largest slip (radians of the fingertip) between two re-linearizations of the circle.
SLIP_ANGLE = 0.05
#: Largest condition number of the equilibrated contact system.
MAX_CONDITION = 1e12
MAX_STEPS = 1000
#: A node that starts sticking within this many length tolerances of the fingertip circle is glued
#: where it is (no force jump); farther off, it is put on the circle.
STICK_SNAP = 100


class ContactError(FingerliftError, RuntimeError):
    """The quasi-static contact problem has no (unique) solution along the motion."""


def rot90(v: np.ndarray) -> np.ndarray:
    """Rotate (..., 2) vectors by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


@dataclass(frozen=True, eq=False)
class BoundaryModel:
    """The object's stiffness condensed onto its boundary, with the fingertip geometry.

    Build it with :meth:`BoundaryModel.of`.

    Attributes
    ----------
    reference : (nb, 2) ndarray
        Undeformed boundary node positions (m), counter-clockwise.
    S : (2nb, 2nb) ndarray
        Boundary Schur complement of K (N/m).
    F0 : (2nb,) ndarray
        Boundary forces (N) at u_b = 0 (minus the condensed gravity load).
    S_plus : (2nb, 2nb) ndarray
        Pseudo-inverse of S (m/N).
    V : (2nb, 3) ndarray
        Orthonormal rigid modes of the boundary: x, y translation, rotation.
    mu : float
        Finger friction coefficient.
    radius : float
        Fingertip radius R (m).
    weight, size : float
        Weight (N) and largest extent (m) of the object: the scales of every tolerance.
    """

    reference: np.ndarray
    S: np.ndarray
    F0: np.ndarray
    S_plus: np.ndarray
    V: np.ndarray
    w0: np.ndarray  # S+ F0
    condensation: Condensation = field(repr=False)
    mu: float
    radius: float
    weight: float
    size: float

    @classmethod
    def of(cls, obj, mu: float, radius: float) -> "BoundaryModel":
        """Condense ``obj`` (a :class:`~fingerlift.fem.solid.SolidObject`) onto its boundary dofs."""
        nb = len(obj.boundary)
        cond = Condensation.of(obj.stiffness(), obj.gravity(), np.arange(2 * nb))
        S = cond.C
        ref = np.asarray(obj.nodes[:nb], float)
        V = rigid_modes(ref)
        s0 = float(np.trace(S)) / (2 * nb)
        S_plus = np.linalg.inv(S + s0 * V @ V.T) - V @ V.T / s0  # S V = 0, V orthonormal
        S_plus = 0.5 * (S_plus + S_plus.T)
        size = float(np.ptp(obj.nodes, axis=0).max())
        return cls(ref, S, cond.F0, S_plus, V, S_plus @ cond.F0, cond, float(mu), float(radius),
                   float(obj.weight), size)

    @property
    def nb(self) -> int:
        return len(self.reference)

    @property
    def tol_f(self) -> float:
        """Force tolerance (N)."""
        return FORCE_TOL * self.weight

    @property
    def tol_x(self) -> float:
        """Length tolerance (m)."""
        return LENGTH_TOL * self.size

    def full_displacement(self, state: "ContactState") -> np.ndarray:
        """Displacement (n, 2) of every mesh node (m) in equilibrium with the boundary's."""
        return self.condensation.displacement(state.u.ravel()).reshape(-1, 2)

    def full_forces(self, state: "ContactState") -> np.ndarray:
        """External contact force (n, 2) on every mesh node (N): zero off the boundary contacts."""
        F = np.zeros((self.condensation.n_dofs // 2, 2))
        F[: self.nb] = state.force
        return F


@dataclass(frozen=True, eq=False)
class ContactState:
    """The contact state at one fingertip position.

    Attributes
    ----------
    centres : (2, 2) ndarray
        Fingertip centres (m).
    u : (nb, 2) ndarray
        Boundary displacements (m).
    mode : (nb,) int8 ndarray
        FREE, TABLE, STICK or SLIP per boundary node.
    finger : (nb,) int8 ndarray
        The fingertip (0 or 1) of STICK and SLIP nodes, -1 otherwise.
    offset : (nb, 2) ndarray
        STICK nodes: the node's fixed position relative to its fingertip centre (m), |r| = R.
    sigma : (nb,) int8 ndarray
        SLIP nodes: the sign of the friction force along t (opposite to the slip).
    force : (nb, 2) ndarray
        External force on each boundary node (N).
    work : float
        Work done by the fingers since the start (J), sum over fingers of integral F_j . dc_j.
    """

    centres: np.ndarray
    u: np.ndarray
    mode: np.ndarray
    finger: np.ndarray
    offset: np.ndarray
    sigma: np.ndarray
    force: np.ndarray
    work: float = 0.0

    def nodes_of(self, finger: int) -> np.ndarray:
        """Boundary nodes touching fingertip ``finger`` (sticking or slipping), sorted."""
        return np.flatnonzero((self.finger == finger) & (self.mode >= STICK))

    @property
    def table_nodes(self) -> np.ndarray:
        return np.flatnonzero(self.mode == TABLE)

    @property
    def slipping(self) -> np.ndarray:
        return np.flatnonzero(self.mode == SLIP)

    def finger_force(self, finger: int) -> np.ndarray:
        """Total force (2,) of fingertip ``finger`` on the object (N)."""
        return self.force[self.nodes_of(finger)].sum(axis=0)


def contact_normals(model: BoundaryModel, state: ContactState) -> np.ndarray:
    """Unit normals (nb, 2) from each finger contact node's fingertip centre to the node
    (the object's inward normal there); zero for FREE and TABLE nodes."""
    n = np.zeros((model.nb, 2))
    stick = state.mode == STICK
    n[stick] = state.offset[stick] / model.radius
    slip = np.flatnonzero(state.mode == SLIP)
    if len(slip):
        q = model.reference[slip] + state.u[slip] - state.centres[state.finger[slip]]
        n[slip] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return n


def aggregate_forces(model: BoundaryModel, state: ContactState) -> np.ndarray:
    """F_a of Section IV-B for both fingers, (2, 2): (tangential, normal) sums of the node
    forces, each rotated so that its node's normal is (0, 1)."""
    n = contact_normals(model, state)
    t = rot90(n)
    out = np.zeros((2, 2))
    for j in range(2):
        idx = state.nodes_of(j)
        f = state.force[idx]
        out[j] = [np.sum(f * t[idx]), np.sum(f * n[idx])]
    return out


# -- the equilibrium for fixed modes ----------------------------------------------------
@dataclass
class _System:
    """Constraints B u_c = g0 + Gc c (+ E lam), forces D lam on the contact dofs cd.

    Unknowns lam: TABLE F_y; STICK F_x, F_y; SLIP (F_n, delta), the Newton update delta of
    the node's angle on its circle: position c + R (n + delta t), force
    F_n (n + mu sigma t) + F_n0 delta (t - mu sigma n), linearized at (n, F_n0).
    """

    nodes: np.ndarray  # contact nodes, sorted
    cd: np.ndarray  # their dofs (2 per node)
    B: np.ndarray  # (m, 2k) constraint rows on cd
    D: np.ndarray  # (2k, m) force columns on cd
    E: np.ndarray  # (m, m) direct dependence of the constraints on lam (slip angles)
    g0: np.ndarray  # (m,) constraint values at c = 0
    Gc: np.ndarray  # (m, 4) dependence of the constraint values on the centres
    angle: np.ndarray  # (m,) True at the unknowns that are slip angle updates


def _system(model: BoundaryModel, state: ContactState) -> _System:
    nodes = np.flatnonzero(state.mode != FREE)
    k = len(nodes)
    cd = np.empty(2 * k, dtype=np.int64)
    cd[0::2], cd[1::2] = 2 * nodes, 2 * nodes + 1
    kinds = state.mode[nodes]
    width = np.where(kinds == TABLE, 1, 2)
    m = int(np.sum(width))
    B, D, E = np.zeros((m, 2 * k)), np.zeros((2 * k, m)), np.zeros((m, m))
    g0, Gc, angle = np.zeros(m), np.zeros((m, 4)), np.zeros(m, bool)
    R, mu, p = model.radius, model.mu, model.reference
    row0 = np.concatenate([[0], np.cumsum(width)[:-1]]).astype(np.int64)  # first row of each node
    a = 2 * np.arange(k)  # its first local dof
    tab, fin = kinds == TABLE, kinds != TABLE
    # TABLE: u_y = -y, force F_y
    rt, at = row0[tab], a[tab] + 1
    B[rt, at] = D[at, rt] = 1.0
    g0[rt] = -p[nodes[tab], 1]
    # STICK and SLIP: the node's position follows its fingertip centre
    rf, af, nf = row0[fin], a[fin], nodes[fin]
    j = state.finger[nf].astype(np.int64)
    for d in range(2):
        B[rf + d, af + d] = 1.0
        Gc[rf + d, 2 * j + d] = 1.0
    st = kinds[fin] == STICK
    rs, as_, ns = rf[st], af[st], nf[st]
    D[as_, rs] = D[as_ + 1, rs + 1] = 1.0
    g0[rs], g0[rs + 1] = (state.offset[ns] - p[ns]).T
    sl = ~st
    if np.any(sl):  # SLIP on the circle at angle theta + delta
        rl, al, nl = rf[sl], af[sl], nf[sl]
        n = contact_normals(model, state)[nl]
        t = rot90(n)
        sg = state.sigma[nl].astype(float)[:, None]
        fn0 = (state.force[nl][:, None, :] @ n[:, :, None])[:, 0]  # as the scalar dot, to the last bit
        c0, c1 = n + mu * sg * t, fn0 * (t - mu * sg * n)
        for d in range(2):
            D[al + d, rl] = c0[:, d]
            D[al + d, rl + 1] = c1[:, d]
            E[rl + d, rl + 1] = -R * t[:, d]
            g0[rl + d] = R * n[:, d] - p[nl, d]
        angle[rl + 1] = True
    return _System(nodes, cd, B, D, E, g0, Gc, angle)


def _solve(model: BoundaryModel, sys: _System, rhs_c: np.ndarray, rhs_e: np.ndarray, a_x: float,
           homogeneous: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve the saddle-point system: boundary u (nb, 2), forces (nb, 2) and lam."""
    V = model.V
    Vc = V[sys.cd]
    Sc = model.S_plus[np.ix_(sys.cd, sys.cd)]
    m = sys.B.shape[0]
    W = model.weight
    d = W / (np.trace(model.S) / len(model.S))  # displacement scale (m), to equilibrate
    unit = np.where(sys.angle, d / model.radius, W)  # scale of each unknown
    A = np.zeros((m + 3, m + 3))
    A[:m, :m] = (sys.B @ Sc @ sys.D + sys.E) * (unit / d)
    BV = sys.B @ Vc
    A[:m, m:] = BV
    A[m:, :m] = (Vc.T @ sys.D) * (unit / W)
    b = np.concatenate([rhs_c / d, rhs_e / W])
    x_free = m == 0 or np.linalg.norm(BV[:, 0]) <= 1e-9 * max(np.linalg.norm(BV), 1e-300)
    if x_free:  # hold the x translation: a_x given, its equilibrium row must hold by itself
        keep = np.r_[np.arange(m), m + 1, m + 2]
        b = b - A[:, m] * (a_x / d)
        Ar = A[:, keep]
        sol, *_ = np.linalg.lstsq(Ar, b, rcond=None)
        if np.linalg.cond(Ar) > MAX_CONDITION or np.linalg.norm(Ar @ sol - b) > 1e-9 * max(np.linalg.norm(b), 1.0):
            raise ContactError("the contact set does not hold the object (a free rigid-body motion)")
        x = np.insert(sol, m, a_x / d)
    else:
        if np.linalg.cond(A) > MAX_CONDITION:
            raise ContactError("the contact set does not hold the object (a free rigid-body motion)")
        x = np.linalg.solve(A, b)
    lam, a = x[:m] * unit, x[m:] * d
    f_c = sys.D @ lam
    u = model.S_plus[:, sys.cd] @ f_c + V @ a
    if not homogeneous:
        u = u - model.w0
    F = np.zeros(2 * model.nb)
    F[sys.cd] = f_c
    return u.reshape(-1, 2), F.reshape(-1, 2), lam


def solve_state(model: BoundaryModel, state: ContactState, centres: np.ndarray, guess: np.ndarray | None = None) -> ContactState:
    """The equilibrium with ``state``'s modes at fingertip centres ``centres`` (2, 2), in m.

    Slipping nodes are put on their circles by Newton iterations on their angles,
    starting from ``guess`` (nb, 2) or ``state.u``. The work is not updated.
    """
    centres = np.asarray(centres, float)
    trial = replace(state, centres=centres, u=state.u if guess is None else guess)
    a_x = float(model.V[:, 0] @ state.u.ravel())
    for _ in range(30):
        sys = _system(model, trial)
        g = sys.g0 + sys.Gc @ centres.ravel()
        u, F, lam = _solve(model, sys, g + sys.B @ model.w0[sys.cd], model.V.T @ model.F0, a_x, homogeneous=False)
        trial = replace(trial, u=u, force=F)
        if not np.any(sys.angle):
            return trial
        if np.abs(lam[sys.angle]).max() <= 1e-12:
            break
    else:
        raise ContactError("slipping nodes did not settle on the fingertip circles")
    # the slipping forces exactly on the cone edge, at the final normals
    idx = trial.slipping
    n = contact_normals(model, trial)[idx]
    fn = lam[np.flatnonzero(sys.angle) - 1]
    F = F.copy()
    F[idx] = fn[:, None] * (n + model.mu * trial.sigma[idx, None] * rot90(n))
    return replace(trial, force=F)


def solve_rates(model: BoundaryModel, state: ContactState, cdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rates (du/dlam, dF/dlam), each (nb, 2), of the equilibrium with fixed modes when the
    centres move at ``cdot`` (2, 2) per unit lam (slipping nodes turning on their circles)."""
    sys = _system(model, state)
    du, dF, _ = _solve(model, sys, sys.Gc @ np.asarray(cdot, float).ravel(), np.zeros(3), 0.0, homogeneous=True)
    return du, dF


# -- the start: fingertips touching the resting object ------------------------------------
def outward_normals(points: np.ndarray) -> np.ndarray:
    """Outward unit normals (k, 2) of a counter-clockwise closed polyline at its nodes,
    along rot(-90) of the chord between each node's two neighbours."""
    chord = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    n = np.column_stack([chord[:, 1], -chord[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def touching_state(model: BoundaryModel, rest, finger_nodes) -> ContactState:
    """The start: the object at rest on the table, both fingertips tangent to it, no force.

    Each fingertip centre sits at distance R from its finger node along the deformed
    outward normal; the finger node sticks to it with zero force, which pins the
    x-translation once the fingers move.

    Parameters
    ----------
    rest : SolidRest
        The resting state (:func:`fingerlift.fem.rest.solid_rest`).
    finger_nodes : (2,) ints
        Boundary node of each finger contact.

    Raises
    ------
    ContactError
        A fingertip would overlap the object or the table.
    """
    nb, R = model.nb, model.radius
    u = np.asarray(rest.displacement, float)[:nb].copy()
    P = model.reference + u
    n_out = outward_normals(P)
    mode = np.full(nb, FREE, np.int8)
    mode[np.asarray(rest.table_nodes, int)] = TABLE
    finger = np.full(nb, -1, np.int8)
    offset = np.zeros((nb, 2))
    centres = np.zeros((2, 2))
    for j, i in enumerate(finger_nodes):
        if mode[i] != FREE:
            raise ContactError(f"finger {j + 1} is placed on a node that touches the table or the other finger")
        centres[j] = P[i] + R * n_out[i]
        offset[i] = -R * n_out[i]
        mode[i], finger[i] = STICK, j
    st = ContactState(centres, u, mode, finger, offset, np.zeros(nb, np.int8), np.zeros((nb, 2)))
    st = solve_state(model, st, centres)
    P = model.reference + st.u
    for j in range(2):
        gap = np.linalg.norm(P - centres[j], axis=1) - R
        gap[st.nodes_of(j)] = 0.0
        if gap.min() < -1e-6 * model.size:
            raise ContactError(f"fingertip {j + 1} (radius {R:g} m) overlaps the object at node {int(np.argmin(gap))}")
        if centres[j, 1] < R:
            raise ContactError(f"fingertip {j + 1} (radius {R:g} m) would cut into the table")
    if np.linalg.norm(centres[0] - centres[1]) < 2 * R:
        raise ContactError(f"the two fingertips (radius {R:g} m) overlap each other")
    clear, _, first, which = segment_clearance(model, st, np.zeros_like(st.u), np.zeros((2, 2)))
    if len(clear) and clear.min() < -1e-6 * model.size:
        k = int(np.argmin(clear))
        raise ContactError(f"fingertip {int(which[k]) + 1} (radius {R:g} m) cuts the boundary between nodes "
                           f"{int(first[k])} and {(int(first[k]) + 1) % nb}")
    return st


# -- events -------------------------------------------------------------------------------
(Q_HEIGHT, Q_TABLE, Q_NORMAL, Q_CONE_POS, Q_CONE_NEG, Q_GRASP_POS, Q_GRASP_NEG, Q_FINGER_TABLE, Q_GAP,
 Q_SEGMENT, Q_FINGERS) = range(11)
_VALIDITY = (Q_GRASP_POS, Q_GRASP_NEG, Q_FINGER_TABLE, Q_SEGMENT, Q_FINGERS)
#: Quantities checked after each step only (never shorten a step by a prediction): they stop a
#: motion where they cross, located by the step's crossing test.
_CHECKED = (Q_SEGMENT, Q_FINGERS)


def segment_clearance(model: BoundaryModel, st: ContactState, du: np.ndarray, cdot: np.ndarray):
    """Distance (m) from each fingertip circle to the boundary segments away from its patch,
    with its rate: the contact between nodes.

    Node-to-circle contact keeps every node out of the fingertips; a fingertip could still cut
    into a boundary segment between two free nodes (or pass between them). For fingertip j and
    every segment (i, i + 1) with neither end touching fingertip j, the clearance is
    |c_j - x| - R with x the segment's point nearest the centre (clamped to the segment); its
    rate along the motion is q^ . (cdot_j - xdot) (the nearest point's own motion along the
    segment does not change the distance to first order). Segments of the patch itself (an
    end touching fingertip j) are left out: between two contact nodes on the circle a segment
    lies inside it by the sag h^2 / (8 R), the discretization's.

    Returns
    -------
    value, rate : (k,) ndarrays
    first : (k,) ints, the segment's first node i
    finger : (k,) ints
    """
    P = model.reference + st.u
    nb = model.nb
    nxt = (np.arange(nb) + 1) % nb
    vals, rates, firsts, fingers = [], [], [], []
    for j in range(2):
        on = (st.finger == j) & (st.mode >= STICK)
        seg = np.flatnonzero(~on & ~on[nxt])
        a, b = P[seg], P[nxt[seg]]
        e = b - a
        t = np.clip(np.einsum("ij,ij->i", st.centres[j] - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0, 1)
        x = a + t[:, None] * e
        q = st.centres[j] - x
        d = np.linalg.norm(q, axis=1)
        xd = du[seg] + t[:, None] * (du[nxt[seg]] - du[seg])
        vals.append(d - model.radius)
        rates.append(np.einsum("ij,ij->i", q, cdot[j] - xd) / np.maximum(d, 1e-300))
        firsts.append(seg)
        fingers.append(np.full(len(seg), j))
    return tuple(np.concatenate(v) for v in (vals, rates, firsts, fingers))


@dataclass
class _Monitor:
    """Every quantity that must stay >= 0 while the modes are fixed, with its rate."""

    value: np.ndarray
    rate: np.ndarray
    tol: np.ndarray
    kind: np.ndarray
    node: np.ndarray  # boundary node, or finger for the grasp and fingertip-table quantities
    finger: np.ndarray  # gaps: the fingertip; -1 otherwise
    gap_q: np.ndarray  # gaps: relative position and velocity (k, 2) for the exact event time
    gap_qd: np.ndarray


def _monitor(model: BoundaryModel, st: ContactState, du: np.ndarray, dF: np.ndarray, cdot: np.ndarray,
             kappa: float | None) -> _Monitor:
    mu, R = model.mu, model.radius
    tf, tx = model.tol_f, model.tol_x
    vals, rates, tols, kinds, nodes, fingers = [], [], [], [], [], []

    def add(v, r, tol, kind, node, finger=None):
        v = np.atleast_1d(np.asarray(v, float))
        vals.append(v)
        rates.append(np.atleast_1d(np.asarray(r, float)))
        tols.append(np.full(len(v), tol))
        kinds.append(np.full(len(v), kind))
        nodes.append(np.atleast_1d(np.asarray(node, int)))
        fingers.append(np.full(len(v), -1) if finger is None else np.atleast_1d(np.asarray(finger, int)))

    P = model.reference + st.u
    free = np.flatnonzero(st.mode == FREE)
    add(P[free, 1], du[free, 1], tx, Q_HEIGHT, free)
    tab = st.table_nodes
    add(st.force[tab, 1], dF[tab, 1], tf, Q_TABLE, tab)
    n = contact_normals(model, st)
    t = rot90(n)
    # local components and their rates; a slipping node's frame turns at dtheta = t . (du - dc) / R
    turn = np.zeros(model.nb)
    slip = st.slipping
    turn[slip] = np.sum(t[slip] * (du[slip] - cdot[st.finger[slip]]), axis=1) / R
    f_n, f_t = np.sum(st.force * n, 1), np.sum(st.force * t, 1)
    df_n, df_t = np.sum(dF * n, 1) + turn * f_t, np.sum(dF * t, 1) - turn * f_n
    touch = np.flatnonzero(st.mode >= STICK)
    add(f_n[touch], df_n[touch], tf, Q_NORMAL, touch)
    stick = np.flatnonzero(st.mode == STICK)
    fn_s, dfn_s, ft_s, dft_s = f_n[stick], df_n[stick], f_t[stick], df_t[stick]
    add(mu * fn_s - ft_s, mu * dfn_s - dft_s, tf, Q_CONE_POS, stick)
    add(mu * fn_s + ft_s, mu * dfn_s + dft_s, tf, Q_CONE_NEG, stick)
    for j in range(2):
        idx = st.nodes_of(j)
        if kappa is not None and len(idx):
            an, dan, at, dat = f_n[idx].sum(), df_n[idx].sum(), f_t[idx].sum(), df_t[idx].sum()
            k = kappa * mu
            add(k * an - at, k * dan - dat, tf, Q_GRASP_POS, j)
            add(k * an + at, k * dan + dat, tf, Q_GRASP_NEG, j)
        add(st.centres[j, 1] - R, cdot[j, 1], tx, Q_FINGER_TABLE, j)
    # free nodes against both fingertips
    q = P[free][None, :, :] - st.centres[:, None, :]  # (2, k, 2)
    qd = du[free][None, :, :] - cdot[:, None, :]
    dist = np.linalg.norm(q, axis=2)
    gap_rate = np.einsum("fki,fki->fk", q, qd) / np.maximum(dist, 1e-300)
    for j in range(2):
        add(dist[j] - R, gap_rate[j], tx, Q_GAP, free, np.full(len(free), j))
    # contact between nodes: the fingertips against the segments away from their patches, and
    # against each other
    sv, sr, sn, sf = segment_clearance(model, st, du, cdot)
    add(sv, sr, tx, Q_SEGMENT, sn, sf)
    dc = st.centres[0] - st.centres[1]
    dist_c = float(np.linalg.norm(dc))
    add(dist_c - 2 * R, dc @ (cdot[0] - cdot[1]) / max(dist_c, 1e-300), tx, Q_FINGERS, 0)
    mon = _Monitor(*(np.concatenate(a) for a in (vals, rates, tols, kinds, nodes, fingers)),
                   q.reshape(-1, 2), qd.reshape(-1, 2))
    return mon


def _event_step(model: BoundaryModel, mon: _Monitor, st: ContactState, du: np.ndarray, cdot: np.ndarray) -> float:
    """Largest lam-step (<= inf) before the first predicted event, with the rates fixed."""
    h = np.inf
    lin = (mon.kind != Q_GAP) & ~np.isin(mon.kind, _CHECKED) & (mon.value > mon.tol) & (mon.rate < 0)
    if np.any(lin):
        h = float(np.min(mon.value[lin] / -mon.rate[lin]))
    gaps = np.flatnonzero(mon.kind == Q_GAP)
    if len(gaps):
        q, qd = mon.gap_q, mon.gap_qd  # same order as the gap entries
        c = np.einsum("ki,ki->k", q, q) - model.radius**2
        b = 2 * np.einsum("ki,ki->k", q, qd)
        a = np.einsum("ki,ki->k", qd, qd)
        disc = b * b - 4 * a * c
        hit = (mon.value[gaps] > mon.tol[gaps]) & (b < 0) & (disc >= 0)
        if np.any(hit):
            h = min(h, float(np.min(2 * c[hit] / (-b[hit] + np.sqrt(disc[hit])))))
    slip = st.slipping
    if len(slip):  # re-linearize the circles every SLIP_ANGLE of slip
        t = rot90(contact_normals(model, st)[slip])
        v = np.abs(np.sum(t * (du[slip] - cdot[st.finger[slip]]), axis=1)).max()
        if v > 0:
            h = min(h, SLIP_ANGLE * model.radius / v)
    return h


def _switches(model: BoundaryModel, st: ContactState, mon: _Monitor, du: np.ndarray, cdot: np.ndarray):
    """Mode changes demanded by inconsistent rates at a state: (node, mode, finger, sigma, urgency)."""
    out = {}
    at = (mon.value <= mon.tol) & (mon.rate < -1e-2 * mon.tol)
    for k in np.flatnonzero(at):
        kind, i = mon.kind[k], int(mon.node[k])
        urgency = float(-mon.rate[k] / mon.tol[k])
        if kind == Q_HEIGHT:
            out.setdefault(i, (i, TABLE, -1, 0, urgency))
        elif kind in (Q_TABLE, Q_NORMAL):
            out[i] = (i, FREE, -1, 0, urgency)  # separation overrides slip
        elif kind in (Q_CONE_POS, Q_CONE_NEG):
            out.setdefault(i, (i, SLIP, int(st.finger[i]), 1 if kind == Q_CONE_POS else -1, urgency))
        elif kind == Q_GAP:
            out.setdefault(i, (i, STICK, int(mon.finger[k]), 0, urgency))
    slip = st.slipping
    if len(slip):
        t = rot90(contact_normals(model, st)[slip])
        v = np.sum(t * (du[slip] - cdot[st.finger[slip]]), axis=1)
        scale = 1e-2 * model.tol_x
        for i, vi in zip(slip, v):
            if st.sigma[i] * vi > scale and int(i) not in out:  # the slip would reverse: stick
                out[int(i)] = (int(i), STICK, int(st.finger[i]), 0, float(st.sigma[i] * vi / scale))
    return list(out.values())


def _apply(model: BoundaryModel, st: ContactState, changes) -> ContactState:
    mode, finger, sigma, offset = st.mode.copy(), st.finger.copy(), st.sigma.copy(), st.offset.copy()
    P = model.reference + st.u
    for i, new, j, s, _ in changes:
        mode[i], finger[i], sigma[i] = new, j, s
        if new == STICK:  # glued where it is: snapping a node that the event located within
            q = P[i] - st.centres[j]  # tolerance of the circle onto it would jump its force by
            r = np.linalg.norm(q)  # stiffness x gap, far above the force tolerance
            offset[i] = q if abs(r - model.radius) <= STICK_SNAP * model.tol_x else model.radius * q / r
    return replace(st, mode=mode, finger=finger, sigma=sigma, offset=offset)


def _settle(model: BoundaryModel, st: ContactState, cdot: np.ndarray, kappa: float | None):
    """Switch modes at a state until the rates are consistent; returns (state, du, dF, monitor, switches).

    Inconsistent modes are switched all at once. If that cycles (a node touching a fingertip
    may neither stick nor separate consistently, but slip), the modes of the nodes that took
    part are enumerated (free, stick, slip either way) for a consistent combination.
    """
    seen, count, touched = set(), 0, {}
    for _ in range(8 * model.nb + 16):
        st, du, dF, mon, changes = _consistency(model, st, cdot, kappa)
        if not changes:
            return st, du, dF, mon, count
        key = st.mode.tobytes() + st.finger.tobytes() + st.sigma.tobytes()
        if key in seen:
            return (*_enumerate(model, st, touched, cdot, kappa), count + 1)
        seen.add(key)
        touched.update({c[0]: c[2] if c[2] >= 0 else int(st.finger[c[0]]) for c in changes})
        st = _apply(model, st, changes)
        count += len(changes)
    raise ContactError("the contact modes did not settle")


def _consistency(model: BoundaryModel, st: ContactState, cdot: np.ndarray, kappa: float | None):
    st = solve_state(model, st, st.centres)
    du, dF = solve_rates(model, st, cdot)
    mon = _monitor(model, st, du, dF, cdot, kappa)
    return st, du, dF, mon, _switches(model, st, mon, du, cdot)


def _enumerate(model: BoundaryModel, st: ContactState, touched: dict, cdot: np.ndarray, kappa: float | None):
    nodes = [i for i, j in sorted(touched.items()) if j >= 0]
    if not 0 < len(nodes) <= 4:
        raise ContactError("the contact modes cycle: no consistent stick/slip pattern")
    options = [(FREE, -1, 0)] + [(STICK, 0, 0), (SLIP, 0, 1), (SLIP, 0, -1)]
    for combo in itertools.product(options, repeat=len(nodes)):
        changes = [(i, mode, touched[i] if mode != FREE else -1, s, 0.0) for i, (mode, _, s) in zip(nodes, combo)]
        try:
            cand, du, dF, mon, left = _consistency(model, _apply(model, st, changes), cdot, kappa)
        except ContactError:
            continue
        if not left:
            return cand, du, dF, mon
    raise ContactError("the contact modes cycle: no consistent stick/slip pattern")


@dataclass
class Segment:
    """The simulated motion of the fingertip centres from ``start`` toward ``target``.

    Attributes
    ----------
    t : float
        Fraction of the motion that was simulated and stayed valid, in [0, 1].
    state : ContactState
        The state at ``t``.
    violation : str or None
        Why the motion stopped before ``t = 1``.
    events : int
        Mode switches along the motion.
    steps : list of (lam0, ContactState, lam1)
        The accepted steps, each with its (settled) start state, for :meth:`state_at`.
    """

    model: BoundaryModel = field(repr=False)
    start: np.ndarray
    target: np.ndarray
    t: float
    state: ContactState
    violation: str | None
    events: int
    steps: list = field(repr=False)

    def centres(self, lam: float) -> np.ndarray:
        return self.start + lam * (self.target - self.start)

    def state_at(self, lam: float) -> ContactState:
        """The state at fraction ``lam`` <= ``t`` of the motion (dense output, same trajectory)."""
        if lam >= self.t or not self.steps:
            return self.state
        for l0, s0, l1 in self.steps:
            if l0 <= lam <= l1:
                return _advance(self.model, s0, self.centres(lam), s0.u)
        raise ValueError(f"lam = {lam} outside the simulated motion")


def _advance(model: BoundaryModel, st: ContactState, centres: np.ndarray, guess: np.ndarray) -> ContactState:
    new = solve_state(model, st, centres, guess)
    dc = centres - st.centres
    work = sum(0.5 * (st.finger_force(j) + new.finger_force(j)) @ dc[j] for j in range(2))
    return replace(new, work=st.work + float(work))


def _violation(mon: _Monitor, nb: int) -> str | None:
    bad = np.isin(mon.kind, _VALIDITY) & (mon.value <= mon.tol) & (mon.rate < -1e-2 * mon.tol)
    if not np.any(bad):
        return None
    k = int(np.flatnonzero(bad)[0])
    j = int(mon.node[k]) + 1
    if mon.kind[k] == Q_FINGER_TABLE:
        return f"fingertip {j} reaches the table"
    if mon.kind[k] == Q_FINGERS:
        return "the fingertips touch each other"
    if mon.kind[k] == Q_SEGMENT:
        i = int(mon.node[k])
        return f"fingertip {int(mon.finger[k]) + 1} would cut the boundary between nodes {i} and {(i + 1) % nb}"
    return f"finger {j}'s force leaves the friction cone narrowed by kappa"


def simulate(model: BoundaryModel, state: ContactState, target: np.ndarray, kappa: float | None = None) -> Segment:
    """Move the fingertip centres straight from ``state.centres`` to ``target`` (2, 2), in m.

    Event-driven quasi-static stepping (module docstring). With ``kappa``, the motion also
    stops where an aggregate finger force would leave the friction cone narrowed by kappa
    (eqs. 29, 30: |F_ax| <= kappa mu F_ay), as it does where a fingertip would reach the
    table or the contact problem has no consistent solution; :attr:`Segment.t` is then
    the valid fraction.
    """
    start = np.asarray(state.centres, float)
    target = np.asarray(target, float)
    cdot = target - start
    steps, events, lam, stalled = [], 0, 0.0, 0

    def stop(st, why):
        return Segment(model, start, target, lam, st, why, events, steps)

    try:
        st, du, dF, mon, events = _settle(model, state, cdot, kappa)
    except ContactError as exc:
        return stop(state, str(exc))
    while True:
        why = _violation(mon, model.nb)
        if why is not None:
            return stop(st, why)
        if lam >= 1.0:
            return stop(st, None)
        if len(steps) >= MAX_STEPS:
            return stop(st, "too many events along the motion")
        h = min(_event_step(model, mon, st, du, cdot), 1.0 - lam)
        if not (np.isfinite(h) and h > 0.0):  # never step by NaN or backwards
            return stop(st, "the contact rates are degenerate (no finite event step)")
        for _ in range(30):
            lam1 = 1.0 if lam + h >= 1.0 - 1e-12 else lam + h
            try:
                new = _advance(model, st, start + lam1 * cdot, st.u + h * du)
            except ContactError:  # no equilibrium with these modes this far: shorter
                h *= 0.5
                continue
            after = _monitor(model, new, np.zeros_like(du), np.zeros_like(dF), cdot, kappa)
            if len(after.value) != len(mon.value):
                break
            # A quantity crosses when it ends below -10 tol, or, if it started already below zero
            # (a settled state may start slightly outside, e.g. the force jump of a node snapped
            # onto the fingertip when it sticks), when it gets worse by more than that: a
            # recovering quantity never blocks the step. Every crossing has v0 > v1 + 10 tol.
            over = after.value < np.minimum(mon.value, 0.0) - 10 * after.tol
            if not np.any(over):
                break
            k = np.flatnonzero(over)
            v0, v1 = mon.value[k], after.value[k]
            ratio = np.maximum(v0, 0.0) / (v0 - v1)  # secant to the first crossing
            h *= float(np.clip(np.min(ratio), 0.05, 0.95))
        else:
            return stop(st, "cannot locate an event along the motion")
        steps.append((lam, st, lam1))
        stalled = stalled + 1 if lam1 - lam <= 1e-9 else 0
        if stalled > 20:
            return stop(new, "the motion stalls at an event (no consistent progress)")
        lam = lam1
        try:
            st, du, dF, mon, n = _settle(model, new, cdot, kappa)
        except ContactError as exc:
            return stop(new, str(exc))
        events += n
