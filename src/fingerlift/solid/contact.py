"""Quasi-static frictional contact of a solid with two rounded fingertips and the table: the
boundary model, the contact state, and the equilibrium for fixed contact modes.

Section IV-A of the paper computes "the contact configuration at both fingers using the
event driven algorithm" for any finger motion. That algorithm, which switches the modes along
a motion, is :mod:`fingerlift.solid.events`; this module solves one state and its rates for
given modes, with the node contacts here and the contact points between nodes in
:mod:`fingerlift.solid.segments`.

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

With mu = 0 nothing sticks (the cone is a line): a contact that would stick slips, and a slip
that reverses only flips sigma (both signs are the same equations).

and the fingertips may also touch the segments between nodes (:mod:`fingerlift.solid.segments`).

For a fixed set of modes the equilibrium is a small saddle-point system in the contact
forces only. With S+ the pseudo-inverse of S (computed once), u_b = S+ (D lam - F0) + V a,

    [ B S+ D   B V ] [lam]   [g + B S+ F0]       constraints  B u_b = g   (the modes)
    [ V^T D     0  ] [ a ] = [  V^T F0   ]       equilibrium of the rigid modes (eq. 2),

so every solve costs O(m^3 + nb m) for m contact unknowns: the paper's eqs. (1)-(3) with
the contact set changing. With a frictionless table and no finger contact the
x-translation is free; it is then held at its current value (a gauge whose reaction is
zero because gravity has no x component).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import FingerliftError
from ..fem.mechanics import Condensation, rigid_modes
from ..scenario import Friction
from .modes import FREE, SLIP, STICK, TABLE, rot90
from .segments import (FLAT_SAG, VERTEX_ANGLE, VERTEX_RATIO, segment_distance, segment_forces, segment_frames,
                       segment_residual, segment_rows, segment_turn, slip_turn_forces)


#: Tolerances relative to the weight (forces) and the size (lengths) of the object.
FORCE_TOL = 1e-10
LENGTH_TOL = 1e-10
#: Largest slip (radians of the fingertip) between two re-linearizations of the circle.
SLIP_ANGLE = 0.05
#: Largest condition number of the equilibrated contact system.
MAX_CONDITION = 1e12
MAX_STEPS = 1000
#: Most iterations of :func:`solve_state` with a slipping segment contact (its force direction lagged,
#: the iteration converges linearly, on a notch by a factor of about 0.75 per iteration).
SEGMENT_ITERATIONS = 200
#: Largest motion of a fingertip centre in one step, in fingertip radii.
MAX_STEP_RADIUS = 0.5
#: A node that starts sticking within this many length tolerances of the fingertip circle is glued
#: where it is (no force jump); farther off, it is put on the circle.
STICK_SNAP = 100


class ContactError(FingerliftError, RuntimeError):
    """The quasi-static contact problem has no (unique) solution along the motion."""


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
    friction : Friction
        The fingertips' friction, mu and kappa (the one value of the scenario's grasp; the
        contact law uses mu, the planner's narrowed cone kappa mu); ``mu`` is ``friction.mu``.
    radius : float
        Fingertip radius R (m).
    weight, size : float
        Weight (N) and largest extent (m) of the object: the scales of every tolerance.
    long_segments : (nb,) bool
        Segment (i, i + 1) at least ``VERTEX_RATIO`` R long (undeformed): :func:`fingerlift.solid.events.vertex_clearance`.
    vertices : (nb,) bool
        Node i where the undeformed outline turns by at least ``VERTEX_ANGLE`` (a convex corner);
        the others are on straight stretches or at concave corners: :func:`fingerlift.solid.events.vertex_clearance`.
    pairs : ((k,) ints, (k,) ints, (k,) floats)
        Every two boundary segments (a, a + 1), (b, b + 1) that share no node, with their
        undeformed distance d0 (m), sorted by d0: :func:`self_contact`.
    """

    reference: np.ndarray
    S: np.ndarray
    F0: np.ndarray
    S_plus: np.ndarray
    V: np.ndarray
    w0: np.ndarray  # S+ F0
    condensation: Condensation = field(repr=False)
    friction: Friction
    radius: float
    weight: float
    size: float
    long_segments: np.ndarray = field(repr=False, default=None)
    vertices: np.ndarray = field(repr=False, default=None)
    pairs: tuple = field(repr=False, default=None)

    @classmethod
    def of(cls, obj, friction: Friction, radius: float) -> "BoundaryModel":
        """Condense ``obj`` (a :class:`~fingerlift.fem.solid.SolidObject`) onto its boundary dofs,
        with the fingertips' ``friction`` (:class:`~fingerlift.scenario.Friction`) and radius (m)."""
        if not isinstance(friction, Friction):  # a bare mu would fail far from here
            raise TypeError(f"friction must be a Friction(mu, kappa), not {type(friction).__name__}")
        nb = len(obj.boundary)
        cond = Condensation.of(obj.stiffness(), obj.gravity(), np.arange(2 * nb))
        S = cond.C
        ref = np.asarray(obj.nodes[:nb], float)
        V = rigid_modes(ref)
        s0 = float(np.trace(S)) / (2 * nb)
        S_plus = np.linalg.inv(S + s0 * V @ V.T) - V @ V.T / s0  # S V = 0, V orthonormal
        S_plus = 0.5 * (S_plus + S_plus.T)
        size = float(np.ptp(obj.nodes, axis=0).max())
        nxt = np.roll(ref, -1, axis=0)
        long_segments = np.linalg.norm(nxt - ref, axis=1) >= VERTEX_RATIO * radius
        e_in, e_out = ref - np.roll(ref, 1, axis=0), nxt - ref
        turn = np.arctan2(e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0], np.sum(e_in * e_out, axis=1))
        vertices = turn >= VERTEX_ANGLE  # convex corners of the counter-clockwise outline
        a, b = np.triu_indices(nb, 2)
        keep = (b - a) <= nb - 2  # the last segment and the first share node 0
        a, b = a[keep], b[keep]
        d0 = segment_distance(ref[a], nxt[a], ref[b], nxt[b])
        order = np.argsort(d0, kind="stable")
        return cls(ref, S, cond.F0, S_plus, V, S_plus @ cond.F0, cond, friction, float(radius),
                   float(obj.weight), size, long_segments, vertices, (a[order], b[order], d0[order]))

    @property
    def mu(self) -> float:
        """Finger friction coefficient (``friction.mu``)."""
        return self.friction.mu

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

    @property
    def flat_turn(self) -> float:
        """The angle s* (rad) by which a segment next to a fingertip riding on a single node of a
        straight stretch may turn into the circle before the node hands its contact over to the
        segments (:func:`fingerlift.solid.events.vertex_clearance`): the segment, a chord of the
        circle from the node, then lies inside it by R (1 - cos s*) = ``FLAT_SAG`` tol_x."""
        return float(np.arccos(1.0 - min(FLAT_SAG * self.tol_x / self.radius, 1.0)))

    def full_displacement(self, state: "ContactState") -> np.ndarray:
        """Displacement (n, 2) of every mesh node (m) in equilibrium with the boundary's."""
        return self.condensation.displacement(state.u.ravel()).reshape(-1, 2)

    def full_forces(self, state: "ContactState") -> np.ndarray:
        """External contact force (n, 2) on every mesh node (N): the node contacts' forces plus
        each segment contact's force shared by its two nodes (eq. 2's load vector); zero off
        the boundary contacts."""
        F = np.zeros((self.condensation.n_dofs // 2, 2))
        F[: self.nb] = boundary_forces(self, state)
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
    seg_first : (k,) ints
        Segment contacts (contact between nodes): the first node i of the boundary segment
        (i, i + 1 mod nb) that fingertip ``seg_finger`` touches at the point
        x = (1 - xi) P_i + xi P_{i+1}, ``seg_xi`` in [0, 1] (:func:`segment_frames`).
    seg_finger, seg_mode, seg_sigma : (k,) int8
        Its fingertip, STICK or SLIP, and for SLIP the sign of the friction force along t.
    seg_xi : (k,) floats
        The contact point's position on the segment (the shape-function coordinate).
    seg_force : (k, 2)
        The contact point's force on the object (N); node i receives (1 - xi) of it and node
        i + 1 xi of it (these shares are not in ``force``, which holds the node contacts').
    """

    centres: np.ndarray
    u: np.ndarray
    mode: np.ndarray
    finger: np.ndarray
    offset: np.ndarray
    sigma: np.ndarray
    force: np.ndarray
    work: float = 0.0
    seg_first: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    seg_finger: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    seg_mode: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    seg_sigma: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    seg_xi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    seg_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def nodes_of(self, finger: int) -> np.ndarray:
        """Boundary nodes touching fingertip ``finger`` (sticking or slipping), sorted."""
        return np.flatnonzero((self.finger == finger) & (self.mode >= STICK))

    def segments_of(self, finger: int) -> np.ndarray:
        """Indices (into the ``seg_*`` arrays) of the segment contacts of fingertip ``finger``."""
        return np.flatnonzero(self.seg_finger == finger)

    @property
    def n_segments(self) -> int:
        return len(self.seg_first)

    @property
    def table_nodes(self) -> np.ndarray:
        return np.flatnonzero(self.mode == TABLE)

    @property
    def slipping(self) -> np.ndarray:
        return np.flatnonzero(self.mode == SLIP)

    def finger_force(self, finger: int) -> np.ndarray:
        """Total force (2,) of fingertip ``finger`` on the object (N): its nodes and its segment
        contact points."""
        return self.force[self.nodes_of(finger)].sum(axis=0) + self.seg_force[self.segments_of(finger)].sum(axis=0)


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


def boundary_forces(model: BoundaryModel, state: ContactState, force: np.ndarray | None = None,
                    seg_force: np.ndarray | None = None) -> np.ndarray:
    """External force (nb, 2) on every boundary node (N): the node contacts' plus the segment
    contacts' shared by the linear shape functions, (1 - xi) f to node i and xi f to node i + 1."""
    F = np.array(state.force if force is None else force, float, copy=True)
    if state.n_segments:
        S = state.seg_force if seg_force is None else seg_force
        i = np.asarray(state.seg_first, np.int64)
        xi = state.seg_xi[:, None]
        np.add.at(F, i, (1 - xi) * S)
        np.add.at(F, (i + 1) % model.nb, xi * S)
    return F


def aggregate_forces(model: BoundaryModel, state: ContactState, force: np.ndarray | None = None,
                     seg_force: np.ndarray | None = None) -> np.ndarray:
    """F_a of Section IV-B for both fingers, (2, 2): (tangential, normal) sums of the contact
    forces, each rotated so that its contact's normal is (0, 1): F_a = sum_i R_i F_i over the
    finger's nodes and its segment contact points (normal n of the segment). ``force`` (nb, 2)
    and ``seg_force`` (k, 2) replace the state's forces (N), at the state's normals (F_a is
    linear in the forces)."""
    F = state.force if force is None else force
    n = contact_normals(model, state)
    t = rot90(n)
    out = np.zeros((2, 2))
    for j in range(2):
        idx = state.nodes_of(j)
        f = F[idx]
        out[j] = [np.sum(f * t[idx]), np.sum(f * n[idx])]
    if state.n_segments:
        S = state.seg_force if seg_force is None else seg_force
        fr = segment_frames(model, state)
        ns, ts = fr.n, fr.t
        for j in range(2):
            k = state.segments_of(j)
            out[j] += [np.sum(S[k] * ts[k]), np.sum(S[k] * ns[k])]
    return out


# -- the equilibrium for fixed modes ----------------------------------------------------
@dataclass
class _System:
    """Constraints B u_c + E lam = g0 + Gc c, forces D lam on the contact dofs cd.

    Unknowns lam, first the node contacts' (``m_node`` of them): TABLE F_y; STICK F_x, F_y;
    SLIP (F_n, delta), the Newton update delta of the node's angle on its circle: position
    c + R (n + delta t), force F_n (n + mu sigma t) + F_n0 delta (t - mu sigma n), linearized
    at (n, F_n0). Then two per segment contact (:func:`segment_rows`): STICK f_x, f_y; SLIP
    (F_n, dxi), the Newton update of the contact point's coordinate on the segment.
    """

    nodes: np.ndarray  # contact nodes and the ends of contact segments, sorted
    cd: np.ndarray  # their dofs (2 per node)
    B: np.ndarray  # (m, 2k) constraint rows on cd
    D: np.ndarray  # (2k, m) force columns on cd
    E: np.ndarray  # (m, m) direct dependence of the constraints on lam (slip angles, dxi)
    g0: np.ndarray  # (m,) constraint values at c = 0
    Gc: np.ndarray  # (m, 4) dependence of the constraint values on the centres
    angle: np.ndarray  # (m,) True at the unknowns that are node slip angle updates
    dxi: np.ndarray  # (m,) True at the unknowns that are segment slip updates dxi
    ell: np.ndarray  # (m,) length scale (m) of the update unknowns: R for angles, L for dxi
    m_node: int  # number of node-contact unknowns


def _system(model: BoundaryModel, state: ContactState) -> _System:
    cn = np.flatnonzero(state.mode != FREE)
    si, si2 = np.asarray(state.seg_first, np.int64), (np.asarray(state.seg_first, np.int64) + 1) % model.nb
    nodes = np.union1d(cn, np.concatenate([si, si2])).astype(np.int64) if len(si) else cn
    k = len(nodes)
    loc = np.full(model.nb, -1, np.int64)
    loc[nodes] = np.arange(k)
    cd = np.empty(2 * k, dtype=np.int64)
    cd[0::2], cd[1::2] = 2 * nodes, 2 * nodes + 1
    kinds = state.mode[cn]
    width = np.where(kinds == TABLE, 1, 2)
    m_node = int(np.sum(width))
    m = m_node + 2 * len(si)
    B, D, E = np.zeros((m, 2 * k)), np.zeros((2 * k, m)), np.zeros((m, m))
    g0, Gc, angle = np.zeros(m), np.zeros((m, 4)), np.zeros(m, bool)
    dxi, ell = np.zeros(m, bool), np.ones(m)
    R, mu, p = model.radius, model.mu, model.reference
    row0 = np.concatenate([[0], np.cumsum(width)[:-1]]).astype(np.int64)  # first row of each node
    a = 2 * loc[cn]  # its first local dof
    tab, fin = kinds == TABLE, kinds != TABLE
    # TABLE: u_y = -y, force F_y
    rt, at = row0[tab], a[tab] + 1
    B[rt, at] = D[at, rt] = 1.0
    g0[rt] = -p[cn[tab], 1]
    # STICK and SLIP: the node's position follows its fingertip centre
    rf, af, nf = row0[fin], a[fin], cn[fin]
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
        ell[rl + 1] = R
    if len(si):
        segment_rows(model, state, loc, m_node, B, D, E, g0, Gc, dxi, ell)
    return _System(nodes, cd, B, D, E, g0, Gc, angle, dxi, ell, m_node)


def _solve(model: BoundaryModel, sys: _System, rhs_c: np.ndarray, rhs_e: np.ndarray, a_x: float,
           homogeneous: bool, f_extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Solve the saddle-point system: boundary u (nb, 2) and lam.

    ``f_extra`` (2k,) is a known force (N, or N per unit lam) on the contact dofs ``sys.cd`` besides
    ``D lam`` (the turn of the slipping segment forces in :func:`state_rates`)."""
    V = model.V
    Vc = V[sys.cd]
    Sc = model.S_plus[np.ix_(sys.cd, sys.cd)]
    m = sys.B.shape[0]
    W = model.weight
    d = W / (np.trace(model.S) / len(model.S))  # displacement scale (m), to equilibrate
    unit = np.where(sys.angle | sys.dxi, d / sys.ell, W)  # scale of each unknown
    A = np.zeros((m + 3, m + 3))
    A[:m, :m] = (sys.B @ Sc @ sys.D + sys.E) * (unit / d)
    BV = sys.B @ Vc
    A[:m, m:] = BV
    A[m:, :m] = (Vc.T @ sys.D) * (unit / W)
    if f_extra is not None:
        rhs_c = rhs_c - sys.B @ (Sc @ f_extra)
        rhs_e = rhs_e - Vc.T @ f_extra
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
    f_c = sys.D @ lam if f_extra is None else sys.D @ lam + f_extra
    u = model.S_plus[:, sys.cd] @ f_c + V @ a
    if not homogeneous:
        u = u - model.w0
    return u.reshape(-1, 2), lam


def _node_forces(model: BoundaryModel, sys: _System, lam: np.ndarray) -> np.ndarray:
    """The node contacts' forces (nb, 2) from lam (without the segment contacts' shares)."""
    F = np.zeros(2 * model.nb)
    F[sys.cd] = sys.D[:, : sys.m_node] @ lam[: sys.m_node]
    return F.reshape(-1, 2)


def solve_state(model: BoundaryModel, state: ContactState, centres: np.ndarray, guess: np.ndarray | None = None) -> ContactState:
    """The equilibrium with ``state``'s modes at fingertip centres ``centres`` (2, 2), in m.

    Slipping nodes are put on their circles by Newton iterations on their angles, segment
    contacts made tangent to their fingertips (eq. S1) by Newton iterations on u and, for
    slipping ones, xi, starting from ``guess`` (nb, 2) or ``state.u``. A slipping segment contact's
    force direction n + mu sigma t is lagged one iteration (no derivative of n in eq. S2), so its
    iteration converges linearly; it stops once the forces put on the new normals move by under
    1e-2 of the force tolerance (equilibrium and the cone edge then both hold to it), after at most
    ``SEGMENT_ITERATIONS``. The work is not updated.
    """
    centres = np.asarray(centres, float)
    trial = replace(state, centres=centres, u=state.u if guess is None else guess)
    a_x = float(model.V[:, 0] @ state.u.ravel())
    segs = state.n_segments > 0
    seg_slip = segs and bool(np.any(state.seg_mode == SLIP))
    for it in range(SEGMENT_ITERATIONS if seg_slip else 30):
        sys = _system(model, trial)
        g = sys.g0 + sys.Gc @ centres.ravel()
        u, lam = _solve(model, sys, g + sys.B @ model.w0[sys.cd], model.V.T @ model.F0, a_x, homogeneous=False)
        xi = trial.seg_xi
        if segs and np.any(sys.dxi):
            xi = xi.copy()
            xi[trial.seg_mode == SLIP] += lam[sys.dxi]
        trial = replace(trial, u=u, force=_node_forces(model, sys, lam), seg_xi=xi,
                        seg_force=segment_forces(model, trial, sys, lam))
        if not np.any(sys.angle) and not segs:
            return trial
        # a slipping segment contact's force direction is lagged one iteration (no derivative of n
        # in (S2)): the iteration has settled only once putting the forces on the new normals moves
        # them by less than a hundredth of the force tolerance (else equilibrium or the cone edge
        # is off by F_n |dn|, and on a notch that converges linearly |dn| ~ |du| / L is far larger
        # than the contacts' own motion)
        lag = (float(np.abs(segment_forces(model, trial, sys, lam) - trial.seg_force).max())
               if seg_slip else 0.0)
        settled = lag <= 1e-2 * model.tol_f
        upd = np.abs(lam[sys.angle | sys.dxi]).max() if np.any(sys.angle | sys.dxi) else 0.0
        if upd <= 1e-12 and settled and segment_residual(model, trial) <= 1e-2 * model.tol_x:
            break
        # the updates of two contact points close together (the flanks of a notch, eq. S3 of
        # fingerlift.solid.events) stall at their roundoff: accept them once they move the
        # contacts by less than a hundredth of the length tolerance
        if it >= 10 and segs and settled and np.any(sys.angle | sys.dxi):
            moved = float(np.max(np.abs(lam) * sys.ell, where=sys.angle | sys.dxi, initial=0.0))
            if moved <= 1e-2 * model.tol_x and segment_residual(model, trial) <= 1e-2 * model.tol_x:
                break
    else:
        raise ContactError("slipping nodes did not settle on the fingertip circles")
    F = trial.force
    idx = trial.slipping
    if len(idx):  # the slipping forces exactly on the cone edge, at the final normals
        n = contact_normals(model, trial)[idx]
        fn = lam[np.flatnonzero(sys.angle) - 1]
        F = F.copy()
        F[idx] = fn[:, None] * (n + model.mu * trial.sigma[idx, None] * rot90(n))
    S = segment_forces(model, trial, sys, lam) if segs else trial.seg_force
    return replace(trial, force=F, seg_force=S)


@dataclass
class Rates:
    """Rates along the motion (per unit lam) of the equilibrium with fixed modes.

    Attributes
    ----------
    du, dF : (nb, 2)
        Boundary displacements (m) and node-contact forces (N).
    dS : (k, 2)
        Segment contact forces (N).
    dxi : (k,)
        Segment contact coordinates (zero for STICK).
    """

    du: np.ndarray
    dF: np.ndarray
    dS: np.ndarray
    dxi: np.ndarray

    @classmethod
    def zero(cls, model: BoundaryModel, state: ContactState) -> "Rates":
        k = state.n_segments
        return cls(np.zeros((model.nb, 2)), np.zeros((model.nb, 2)), np.zeros((k, 2)), np.zeros(k))


def state_rates(model: BoundaryModel, state: ContactState, cdot: np.ndarray) -> Rates:
    """:class:`Rates` of the equilibrium with fixed modes when the centres move at ``cdot``
    (2, 2) per unit lam (slipping nodes turning on their circles, slipping segment contacts
    moving along their segments).

    A slipping segment contact's force F_n (n + mu sigma t) turns with its segment: its rate
    holds F_n0 turn (t - mu sigma n), turn = n . (du_i2 - du_i) / L (:func:`segment_turn`), a
    force on the segment's nodes (shared as in eq. S2) that depends on du itself. It is taken
    into the equilibrium by a fixed-point iteration on du (the same linear contraction that
    :func:`solve_state` iterates on the force directions), to ``RATE_TOL`` of the rates' scale;
    without it the force rates of a notch's flanks are wrong by their own size, and the events
    predicted from them miss (a sticking flank's cone edge reached while its rate says it
    recedes).
    """
    sys = _system(model, state)
    rhs = sys.Gc @ np.asarray(cdot, float).ravel()
    k = state.n_segments
    du, lam = _solve(model, sys, rhs, np.zeros(3), 0.0, homogeneous=True)
    if k and np.any(state.seg_mode == SLIP):
        loc = {int(v): q for q, v in enumerate(sys.nodes)}
        for _ in range(RATE_ITERATIONS):
            extra = slip_turn_forces(model, state, du, loc, len(sys.cd))
            du_new, lam = _solve(model, sys, rhs, np.zeros(3), 0.0, homogeneous=True, f_extra=extra)
            change = float(np.abs(du_new - du).max())
            du = du_new
            if change <= RATE_TOL * max(float(np.abs(du).max()), 1e-300):
                break
        else:
            raise ContactError("the rates of the slipping segment contacts did not converge")
    dF = _node_forces(model, sys, lam)
    if not k:
        return Rates(du, dF, np.zeros((0, 2)), np.zeros(0))
    lam_s = lam[sys.m_node:].reshape(k, 2)
    fr = segment_frames(model, state)
    n, t = fr.n, fr.t
    slip = state.seg_mode == SLIP
    sg = state.seg_sigma[:, None].astype(float)
    fn = np.sum(state.seg_force * n, axis=1)[:, None]
    turn = segment_turn(model, state, du)[:, None]
    w, dw = n + model.mu * sg * t, turn * (t - model.mu * sg * n)
    dS = np.where(slip[:, None], lam_s[:, :1] * w + fn * dw, lam_s)
    return Rates(du, dF, dS, np.where(slip, lam_s[:, 1], 0.0))


#: Most fixed-point iterations, and their relative tolerance, of the slipping segment forces'
#: turn in :func:`state_rates`.
RATE_ITERATIONS = 200
RATE_TOL = 1e-12


# -- the start: fingertips touching the resting object ------------------------------------
def outward_normals(points: np.ndarray) -> np.ndarray:
    """Outward unit normals (k, 2) of a counter-clockwise closed polyline at its nodes,
    along rot(-90) of the chord between each node's two neighbours."""
    chord = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    n = np.column_stack([chord[:, 1], -chord[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)
