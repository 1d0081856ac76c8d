"""The least-work lift-off goal of a 3-D object (Section IV-B, eqs. 25-31, in 3-D) and the first
squeeze that finds a contact region to estimate it from (IV-C).

* Glued model (eq. 26). The finger contact points of a state are glued to their fingertips
  where they are (each material point moves with its fingertip in all three directions) and
  the table is removed. With the surface compliance W and the rigid modes V
  (:class:`~fingerlift.solid3d.model.SurfaceCompliance`), the contact forces r (3 per point)
  and the rigid amplitudes a solve the linear system

      D^T (u_G + W D r + V a) = x_glued + dc,      V^T (G + D r) = 0,

  (D spreads a point's force on its nodes by their weights, dc the fingertip motion of the
  point's finger), so every node displacement and every force is an affine function of
  Phi (:func:`glued_model`).
* Lift-off (eqs. 25, 27). On the plane r = 0 of the planner's (s, l, r)
  (:mod:`fingerlift.solid3d.space`: the paper keeps the object's orientation, and a held
  object's tilt is nearly rigid, free of strain energy) the lowest surface node at the table
  is the line Phi = Phi_0 + t V0 in (s, l), raised by LIFT_CLEARANCE of the size.
* Contact set. The paper's estimate holds the contact set T fixed; here every glued point must
  keep pushing along the line (its normal force >= 0), so that the estimated goal lies where T
  is still the contact set (a glued point pulling would be adhesion the fingertips cannot give).
* Cones (eqs. 29, 30, in 3-D). Each finger's aggregate force F_j = sum of its points' forces
  is affine in t; with the patch normal N_j of the glued state held fixed, F_n = N_j . F_j and
  F_t = F_j - F_n N_j are affine too, and the circular cone narrowed by kappa,
  |F_t| <= kappa mu F_n, is one quadratic inequality in t (the 3-D eq. 29) with F_n >= 0
  (eq. 30): an interval of t, since a cone meets a line in an interval
  (:func:`cone_interval`). The fingertips above the table add linear bounds.
* Energy (eq. 31). E = 1/2 d^T K d - G^T d (d the displacement of every node) is a quadratic
  in t; the goal is its minimizer on the interval, the cones narrowed once more by
  GOAL_CONE_MARGIN of kappa mu as in 2-D (:mod:`fingerlift.solid.goal`), so that the goal lies
  inside the cone the motions are checked against. If another node is lower at the goal, it is
  the lowest node of eq. (25) and the estimate is made again.
* Held at two points. The glued points hold the object only if they fix all six rigid modes.
  One point per fingertip leaves the turn about the line through the two points free (a
  point carries no moment): the glued system is then singular, its least-squares solution
  drops gravity's moment about that line, and the "lifted" state it describes has no
  equilibrium; the tracked motion instead turns the object about the line until the table
  carries that moment. :func:`free_turn` finds such a turn and :func:`estimate_goal` refuses the
  region, naming the moment.
* Verified squeeze. The glued estimate holds the contact region fixed; easing the squeeze on
  the way to the goal may shrink a small patch to one point (on a coarse surface mesh, a few
  feature points near one vertex). So where a fingertip of the squeezed state has fewer than
  ``SPAN_POINTS`` contact points (three: fewer span no area), :func:`squeeze_estimate` tracks the motion
  from the squeezed state to a feasible estimate's goal and refuses the estimate when that motion
  reaches the goal resting on the table with a region that leaves a turn free
  (:func:`free_turn`): no round could lift from such a region. It then squeezes further. Any
  other shortfall (a motion that leaves the C-space, a goal just short of lift-off) is left to
  the planning rounds, which re-estimate from the state they reach.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as la

from .contact import TABLE, State3D
from .model import ContactError
from .space import Node3D, Space3D, lifted

#: The verified squeeze tracks the motion to an estimate's goal only where a fingertip of the
#: squeezed state has fewer contact points than this (points that span no area, which easing the
#: squeeze can shrink to a region that leaves a turn free); a larger patch is left to the
#: rounds, as any other shortfall (module docstring, "Verified squeeze").
SPAN_POINTS = 3

#: The goal lifts the lowest node this far above the table, relative to the object's size.
LIFT_CLEARANCE = 1e-3
#: The goal's aggregate forces keep this fraction of kappa mu (in tan) inside the narrowed cones.
GOAL_CONE_MARGIN = 0.03
#: Squeeze explored for the first contact region, relative to the distance between the fingertips.
SQUEEZE_LIMIT = 0.1
#: The glued points leave a rigid turn free when the smallest singular value of their rigid
#: kinematics (rotations scaled by the object's size) is below this fraction of the largest.
FREE_TURN_TOL = 1e-9


@dataclass(frozen=True)
class GoalEstimate3D:
    """The least-energy lift-off state for a contact set held sticking.

    Attributes
    ----------
    feasible : bool
    phi : (3,) ndarray or None
        Phi* = (s*, l*, r*) (m), r* that of the state estimated from (0 for squeezes).
    psi : (6,) ndarray or None
        The six finger displacements of Phi* (m).
    contacts : tuple of two tuples
        The nodes of each finger's glued contact points.
    line : ((2,), (2,))
        Phi_0 and the unit direction V0 of the lift-off line in (s, l), eq. (27).
    interval : (float, float)
        Range of t (m) keeping both aggregate forces in the narrowed cones, eqs. (29), (30).
    t : float or None
    energy : float or None
        Total potential energy at the goal (J), relative to the undeformed object.
    work : float or None
        The goal's energy less the resting state's (J): the fingers' work if nothing slips.
    lowest : int
        The node at the table at lift-off, eq. (25).
    forces : (2, 3) ndarray or None
        The aggregate finger forces at the goal (N), by the glued model.
    reason : str or None
    """

    feasible: bool
    phi: np.ndarray | None
    psi: np.ndarray | None
    contacts: tuple
    line: tuple
    interval: tuple
    t: float | None
    energy: float | None
    work: float | None
    lowest: int
    forces: np.ndarray | None
    reason: str | None

    def to_json(self) -> dict:
        """The estimate as plain lists; numbers that are not finite (no line, an unbounded
        interval) are null."""
        num = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731
        lst = lambda a: None if a is None else [num(v) for v in np.asarray(a, float).ravel()]  # noqa: E731
        line = None if not np.all(np.isfinite(np.concatenate(self.line))) else [lst(v) for v in self.line]
        return {"feasible": bool(self.feasible), "phi": lst(self.phi), "psi": lst(self.psi),
                "contacts": [list(c) for c in self.contacts], "line": line,
                "interval": [num(v) for v in self.interval], "t": self.t, "energy": self.energy,
                "work": self.work, "lowest": int(self.lowest),
                "forces": None if self.forces is None else np.asarray(self.forces, float).tolist(), "reason": self.reason}


def _fail(contacts, reason, line=None, interval=(np.nan, np.nan), low=-1) -> GoalEstimate3D:
    nan2 = (np.full(2, np.nan), np.full(2, np.nan))
    return GoalEstimate3D(False, None, None, contacts, line or nan2, interval, None, None, None, low, None, reason)


@dataclass
class GluedModel:
    """The glued state and its rates (eq. 26): everything affine in Phi.

    Attributes
    ----------
    u : (n, 3) ndarray
        Displacement of every node at the state (m), table removed.
    du : (n, 3, k) ndarray
        d u / d Phi along each column of the basis given.
    force, dforce : (m, 3), (m, 3, k)
        The glued points' forces on the object (N) and their rates.
    finger : (m,) ints
    normals : (2, 3) ndarray
        Each finger's patch normal N_j at the state (into the object).
    point_normals : (m, 3) ndarray
        Each glued point's normal n (into the object).
    """

    u: np.ndarray
    du: np.ndarray
    force: np.ndarray
    dforce: np.ndarray
    finger: np.ndarray
    normals: np.ndarray
    point_normals: np.ndarray


def glued_model(space: Space3D, state: State3D, directions: np.ndarray) -> GluedModel:
    """The finger contact points of ``state`` glued where they are, the table removed
    (module docstring), and the rates along ``directions`` (6, k) of psi.

    Raises
    ------
    ContactError
        A finger touches nothing.
    """
    model, comp = space.model, space.model.comp
    keep = np.flatnonzero(state.finger >= 0)
    fing = state.finger[keep]
    if len(set(fing.tolist())) < len(model.tips):
        raise ContactError("a finger touches nothing: no lift-off with this contact region")
    nodes, weights = state.nodes[keep], state.weights[keep]
    m = len(keep)
    used = nodes[nodes >= 0]
    dofs = np.unique((3 * used[:, None] + np.arange(3)).ravel())
    pos = np.full(3 * comp.n, -1, np.int64)
    pos[dofs] = np.arange(len(dofs))
    Dd = np.zeros((len(dofs), 3 * m))
    for s in range(3):
        ok = np.flatnonzero(nodes[:, s] >= 0)
        for dim in range(3):
            np.add.at(Dd, (pos[3 * nodes[ok, s] + dim], 3 * ok + dim), weights[ok, s])
    Wdd = comp.columns(dofs)[comp.rows(dofs)]
    Vd = comp.V[dofs]
    A = np.block([[Dd.T @ Wdd @ Dd, Dd.T @ Vd], [Vd.T @ Dd, np.zeros((6, 6))]])
    x_now = np.einsum("ka,kai->ki", weights, state.u[np.where(nodes >= 0, nodes, 0)]).ravel()
    k = directions.shape[1]
    rhs = np.zeros((3 * m + 6, 1 + k))
    rhs[: 3 * m, 0] = x_now - Dd.T @ comp.uG[dofs]
    rhs[3 * m:, 0] = -comp.V.T @ comp.G
    for c in range(k):
        dc = directions[:, c].reshape(2, 3)
        rhs[: 3 * m, 1 + c] = dc[fing].ravel()
    sol, *_ = la.lstsq(A, rhs, cond=1e-12, lapack_driver="gelsd")
    r, a = sol[: 3 * m], sol[3 * m:]
    F = np.zeros((3 * comp.n, 1 + k))
    F[dofs] = Dd @ r
    F[:, 0] += comp.G
    U = comp.solve(F) + comp.V @ a
    U = U.reshape(comp.n, 3, 1 + k)
    forces = r.reshape(m, 3, 1 + k)
    # each finger's patch normal at the state: sum f_n n / |.|, as contact.aggregate
    P = comp.nodes + state.u
    x = np.einsum("ka,kai->ki", weights, P[np.where(nodes >= 0, nodes, 0)])
    normals = np.zeros((len(model.tips), 3))
    point_normals = np.zeros((m, 3))
    for j, tip in enumerate(model.tips):
        sel = fing == j
        q = tip.offset(x[sel], state.centres[j])
        n = q / np.linalg.norm(q, axis=1, keepdims=True)
        point_normals[sel] = n
        fn = np.einsum("ki,ki->k", forces[sel, :, 0], n)
        N = (np.maximum(fn, 0.0)[:, None] * n).sum(axis=0)
        if np.linalg.norm(N) == 0:
            N = n.sum(axis=0)
        normals[j] = N / np.linalg.norm(N)
    return GluedModel(U[:, :, 0], U[:, :, 1:], forces[:, :, 0], forces[:, :, 1:], fing, normals, point_normals)


@dataclass(frozen=True)
class FreeTurn:
    """A rigid turn of the object that the glued finger points do not restrain.

    Attributes
    ----------
    axis : (3,) ndarray
        Unit direction of the turn's axis.
    point : (3,) ndarray
        A point of the axis (m), in the state's deformed positions.
    moment : float
        Gravity's moment about the axis (N m): what the table must carry when the fingers hold
        the object at those points only.
    nodes : tuple of tuples
        Each finger's glued points' nodes.
    """

    axis: np.ndarray
    point: np.ndarray
    moment: float
    nodes: tuple

    def describe(self) -> str:
        per = ", ".join(f"finger {j + 1}: {len(n)} node{'s' if len(n) != 1 else ''} {list(n)}"
                        for j, n in enumerate(self.nodes))
        return (f"the finger contact points ({per}) leave the object's turn about the line through them free "
                f"(axis {np.round(self.axis, 3).tolist()}): a point carries no moment, so gravity's moment about that "
                f"line, {abs(self.moment):.3g} N m, rests on the table and no lift-off state holds the object")


def free_turn(space: Space3D, state: State3D) -> FreeTurn | None:
    """The rigid turn the finger contact points of ``state`` leave free, or None when they fix all
    six rigid modes (module docstring, "Held at two points").

    The glued points x_k fix a rigid motion (v, w) when v + w x (x_k - c) = 0 for every k; the
    6 x 6 kinematics [I, -[x_k - c]x / L] (L the object's size) has a null vector when its smallest
    singular value is below ``FREE_TURN_TOL`` of its largest: its w is the free turn's axis, and
    the point of the axis nearest c solves v = -w x (p - c).
    """
    model = space.model
    keep = np.flatnonzero(state.finger >= 0)
    if not len(keep):
        return None
    P = model.comp.nodes + state.u
    nodes, weights = state.nodes[keep], state.weights[keep]
    x = np.einsum("ka,kai->ki", weights, P[np.where(nodes >= 0, nodes, 0)])
    c = x.mean(axis=0)
    L = model.size
    rows = []
    for xk in x - c:
        cross = np.array([[0.0, -xk[2], xk[1]], [xk[2], 0.0, -xk[0]], [-xk[1], xk[0], 0.0]])
        rows.append(np.hstack([np.eye(3), -cross / L]))
    _, sv, vt = np.linalg.svd(np.vstack(rows))
    if sv[-1] > FREE_TURN_TOL * sv[0]:
        return None
    v, w = vt[-1, :3], vt[-1, 3:] / L
    axis = w / np.linalg.norm(w)
    v = v / np.linalg.norm(w)
    point = c + np.cross(axis, v)  # v = -axis x (p - c) with (p - c) normal to the axis
    # gravity's moment about the axis: sum over nodes of ((X_i - p) x G_i) . axis
    G = np.asarray(model.comp.G, float).reshape(-1, 3)
    moment = float(np.sum(np.cross(P - point, G) @ axis))
    contacts = space.contacts(state)
    return FreeTurn(axis, point, moment, contacts)


def cone_interval(A, B, a: float, b: float, k: float) -> tuple[float, float]:
    """The interval of t where the vector A + t B (tangential part) and the scalar a + t b
    (normal part) satisfy |A + t B| <= k (a + t b): a circular cone met by a line.

    The set is convex (a cone is), so an interval, possibly empty (lo > hi) or unbounded. Its
    ends are roots of |A + t B|^2 - k^2 (a + t b)^2 = 0 or of a + t b = 0; each piece between
    consecutive candidates is tested at a point inside it.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    c2 = float(B @ B - k * k * b * b)
    c1 = float(2 * (A @ B - k * k * a * b))
    c0 = float(A @ A - k * k * a * a)
    cand = []
    if abs(c2) > 1e-14 * max(abs(c1), abs(c0), 1e-300) ** 1 and c2 != 0.0:
        disc = c1 * c1 - 4 * c2 * c0
        if disc >= 0:
            sq = np.sqrt(disc)
            cand += [(-c1 - sq) / (2 * c2), (-c1 + sq) / (2 * c2)]
    elif c1 != 0:
        cand.append(-c0 / c1)
    if b != 0:
        cand.append(-a / b)
    cand = sorted(set(float(c) for c in cand if np.isfinite(c)))
    scale = max([abs(c) for c in cand] + [1.0])
    g = lambda t: k * (a + t * b) - float(np.linalg.norm(A + t * B))  # noqa: E731
    tol = 1e-12 * max(abs(k * a), float(np.linalg.norm(A)), k * abs(b) * scale, float(np.linalg.norm(B)) * scale, 1e-300)
    edges = [-np.inf] + cand + [np.inf]
    ok = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        if np.isinf(lo) and np.isinf(hi):
            mid = 0.0
        elif np.isinf(lo):
            mid = hi - scale
        elif np.isinf(hi):
            mid = lo + scale
        else:
            mid = 0.5 * (lo + hi)
        if g(mid) >= -tol:
            ok.append((lo, hi))
    if not ok:
        for c in cand:  # a single touching point
            if g(c) >= -tol:
                return c, c
        return np.inf, -np.inf
    return ok[0][0], ok[-1][1]


def estimate_goal(space: Space3D, state: State3D, phi, max_squeeze: float = np.inf) -> GoalEstimate3D:
    """The goal estimate (module docstring) from the contact region of ``state``, reached at
    ``phi`` (3,). ``max_squeeze`` (m): a goal squeezing farther is infeasible."""
    model = space.model
    phi = np.asarray(phi, float)
    contacts = space.contacts(state)
    try:
        glued = glued_model(space, state, space.basis[:, :2])
    except ContactError as exc:
        return _fail(contacts, str(exc))
    turn = free_turn(space, state)
    if turn is not None:
        return _fail(contacts, turn.describe())
    K, G = space.obj.stiffness(), np.asarray(space.obj.gravity(), float)
    X = model.comp.nodes
    sn = model.comp.surf_nodes
    y = X[:, 1] + glued.u[:, 1]
    clearance = LIFT_CLEARANCE * model.size
    kmu = (1.0 - GOAL_CONE_MARGIN) * space.kappa * model.mu
    du = glued.du  # (n, 3, 2)
    low = int(sn[np.argmin(y[sn])])
    rest_energy = _energy(K, G, space.rest.u.ravel())
    for _ in range(len(sn)):
        D = du[low, 1]  # d y_low / d (s, l), eq. (25)
        if np.linalg.norm(D) == 0:
            return _fail(contacts, "the fingers cannot raise the lowest node", low=low)
        V0 = np.array([-D[1], D[0]]) / np.linalg.norm(D)  # eq. (27)
        if V0[0] < 0:
            V0 = -V0  # t grows with the squeeze
        p0 = phi[:2] + D * (clearance - y[low]) / (D @ D)
        dp = p0 - phi[:2]
        F0 = glued.force + glued.dforce @ dp
        F1 = glued.dforce @ V0
        lo, hi = -np.inf, np.inf
        # every glued point keeps pushing: the contact set the estimate holds stays the contact set
        fn0 = np.einsum("ki,ki->k", F0, glued.point_normals)
        fn1 = np.einsum("ki,ki->k", F1, glued.point_normals)
        ftol = model.tol_f
        for a_, b_ in zip(fn0 + ftol, fn1):
            if b_ > 0:
                lo = max(lo, -a_ / b_)
            elif b_ < 0:
                hi = min(hi, -a_ / b_)
        for j in range(len(model.tips)):
            sel = glued.finger == j
            Fa0, Fa1 = F0[sel].sum(axis=0), F1[sel].sum(axis=0)
            N = glued.normals[j]
            a, b = float(N @ Fa0), float(N @ Fa1)
            l_, h_ = cone_interval(Fa0 - a * N, Fa1 - b * N, a, b, kmu)
            lo, hi = max(lo, l_), min(hi, h_)
            tip = model.tips[j]
            if tip.axis is None or abs(tip.axis[1]) <= 0.5:  # the fingertip above the table
                c0 = space.c0[j, 1] + (space.basis[:, :2] @ p0).reshape(2, 3)[j, 1] - tip.radius
                c1 = (space.basis[:, :2] @ V0).reshape(2, 3)[j, 1]
                if c1 > 0:
                    lo = max(lo, -c0 / c1)
                elif c1 < 0:
                    hi = min(hi, -c0 / c1)
                elif c0 < 0:
                    lo, hi = np.inf, -np.inf
        line = (np.r_[p0, phi[2]], np.r_[V0, 0.0])
        if lo > hi:
            return _fail(contacts, "no lift-off state keeps both finger forces inside the friction cones narrowed by kappa",
                         line, (lo, hi), low)
        d0 = (glued.u + du @ dp).ravel()
        d1 = (du @ V0).ravel()
        e0 = _energy(K, G, d0)
        e1 = float(d1 @ (K @ d0) - G @ d1)
        e2 = 0.5 * float(d1 @ (K @ d1))
        t = -e1 / (2 * e2) if e2 > 0 else (lo if e1 > 0 else hi)
        t = float(np.clip(t, lo, hi))
        if not np.isfinite(t):
            return _fail(contacts, "the lift-off energy is unbounded on the feasible range", line, (lo, hi), low)
        y_goal = X[:, 1] + (glued.u + du @ (dp + t * V0))[:, 1]
        lower = int(sn[np.argmin(y_goal[sn])])
        if y_goal[lower] >= y_goal[low] - 1e-9 * model.size:
            goal = np.r_[p0 + t * V0, phi[2]]
            energy = float(e0 + t * (e1 + t * e2))
            forces = np.array([(F0 + t * F1)[glued.finger == j].sum(axis=0) for j in range(len(model.tips))])
            if goal[0] > max_squeeze:
                return _fail(contacts, f"the lift-off goal squeezes by {goal[0]:.4g} m, beyond the squeeze limit "
                             f"({max_squeeze:.4g} m)", line, (float(lo), float(hi)), low)
            return GoalEstimate3D(True, goal, space.psi(goal), contacts, line, (float(lo), float(hi)), t, energy,
                                  energy - rest_energy, low, forces, None)
        low = lower
    return _fail(contacts, "no lowest node at lift-off")


def _energy(K, G, d) -> float:
    """1/2 d^T K d - G^T d (J), eq. (31)."""
    return float(0.5 * d @ (K @ d) - G @ d)


def squeeze_range(space: Space3D, limit: float = SQUEEZE_LIMIT) -> float:
    """The largest squeeze (m) explored and accepted in a goal: ``limit`` times the distance
    between the fingertip centres at the start."""
    return limit * float(np.linalg.norm(space.c0[1] - space.c0[0]))


def squeeze_estimate(space: Space3D, limit: float = SQUEEZE_LIMIT, samples: int = 10, verify: bool = True):
    """Squeeze (Phi = (s, 0, 0)) in ``samples`` equal motions up to :func:`squeeze_range`,
    estimating the goal from the contact region after each, until the estimate is feasible
    (IV-C, first step) and, with ``verify``, the tracked motion from the squeezed state to its
    goal does not end on the table held by a region that leaves a turn free (module docstring,
    "Verified squeeze"). Returns the estimate
    (the first accepted one, or the last, or None), the squeezed node and a report dict (with
    ``refused``: the squeezes whose feasible estimate was refused so, and why)."""
    s_max = squeeze_range(space, limit)
    node, last, phi_prev = Node3D(space.start), None, np.zeros(3)
    reason, refused = None, []
    for k in range(1, samples + 1):
        phi = np.array([k * s_max / samples, 0.0, 0.0])
        m = space.motion(node, phi_prev, phi)
        if m.t < 1.0:
            reason = (f"squeezing never makes the object liftable (the squeeze stops at s = "
                      f"{phi_prev[0] + m.t * s_max / samples:.4g} m: {m.violation})")
            break
        node, phi_prev = m.node, phi
        last = estimate_goal(space, node.state, phi, s_max)
        points = min(int(np.sum(node.state.finger == j)) for j in range(len(last.contacts)))
        if last.feasible and verify and points < SPAN_POINTS:
            check = space.motion(node, phi, last.phi)
            end = check.node.state
            turn = free_turn(space, end) if check.t >= 1.0 and not lifted(end) else None
            if turn is not None:
                why = f"the tracked goal state rests on the table ({turn.describe()})"
                refused.append({"s": float(phi[0]), "goal": last.phi.tolist(), "reason": why})
                last = replace(last, feasible=False, reason=f"the tracked motion to the estimated goal fails: {why}")
                continue
        if last.feasible:
            return last, node, {"s": float(phi[0]), "contacts": [list(c) for c in last.contacts], "refused": refused}
    else:
        reason = f"squeezing by up to {s_max:.4g} m never makes the object liftable ({last.reason})"
    return (replace(last, reason=reason) if last is not None else None), node, {"s": None, "reason": reason,
                                                                               "refused": refused}


def table_force(state: State3D) -> float:
    """The table's upward force on the object (N)."""
    return float(state.force[state.finger == TABLE, 1].sum())
