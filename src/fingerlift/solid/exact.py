"""The exact-mechanics check of a solid plan: every reported state recomputed with the
geometrically exact solid (:mod:`fingerlift.fem.solid_exact`, St. Venant-Kirchhoff plane
stress) under the contact modes of the linear replay, and a report of whether those modes
still hold.

Per reported state (Phi, fingertip centres c_j) the modes of the linear replay become the
constraints of :func:`~fingerlift.fem.solid_exact.solve_equilibrium`:

* STICK node i on fingertip j: carried rigidly, x_i = c_j + r_i with r_i its stored offset;
* SLIP node i on fingertip j: on the circle |x_i - c_j| = R with force F_n (n + mu sigma_i t),
  sigma_i the linear replay's slip sign (the tangential force is mu times the normal force);
* TABLE node i: on the frictionless table, y_i = 0 (x free);
* FREE node: load-free, as is every interior node; gravity G is a dead load;
* segment contact k of fingertip j on the boundary segment (i, i + 1) at xi_k
  (:mod:`fingerlift.solid.contact`, eqs. S1, S2), the force f_k shared (1 - xi_k) f_k by node
  i and xi_k f_k by node i + 1 (eq. X2 of :mod:`fingerlift.fem.solid_exact`):

  - STICK: the material point (1 - xi_k) x_i + xi_k x_{i+1} is carried rigidly by the
    fingertip, at the offset r_k = R n_k^lin from its centre that it has in the linear state
    (n^lin the linear state's segment normal: eq. S1 puts the point at c_j + R n^lin), as a
    STICK node is at its stored offset (eq. X3); f_k free;
  - SLIP: the current segment stays tangent to the fingertip circle at a point xi_k that
    moves, with f_k = F_n (n + mu sigma_k t), n the current segment normal and sigma_k the
    linear replay's slip sign (eq. X4).

The states are solved in order along the path, each from the previous exact state plus the
linear replay's increment (continuation; Newton with load stepping when needed). The modes
are consistent under exact mechanics when, at every state and to the tolerances below,

* every sticking node's force lies inside its Coulomb cone, |F . t| <= mu F . n, F . n >= 0;
* every slipping node's normal force pushes, F . n >= 0;
* every table force pushes, F_y >= 0;
* every sticking segment contact's force lies inside its cone about the current segment
  normal, |f . t| <= mu f . n, f . n >= 0; every slipping one pushes, F_n >= 0, and its
  contact point stays within its segment, 0 <= xi <= 1 (measured as a length, xi L and
  (1 - xi) L);
* no free boundary node lies below the table or inside a fingertip, and no boundary segment
  enters a fingertip between its nodes (distance from the centre to the segment below R)
  unless it is a contact segment of that fingertip or has a node on it (patch chords, which
  lie inside the circle by their sag in the linear model too).

The report (plan.json's ``nonlinear`` key, :func:`nonlinear_report`) also gives the margins of
the aggregate finger forces F_a (Section IV-B: sum of R_i F_i over a finger's contact nodes and
its segment contact points, each rotated by its own normal) to the cone narrowed by kappa and to the mu cone (eqs. 29, 30) along the path, the table force
at the goal (with the table's contact set solved again: nodes that would sink below y = 0 are
put on it), the extra lift needed when the goal does not lift, and the exact resting state
(sag, stability).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse.linalg as spla

from ..fem.solid_exact import (
    BoundaryChord,
    Constraints,
    ExactSolid,
    ExactSolveError,
    solve_equilibrium,
)
from ..planning.trust import SAG_RATIO_LIMIT
from ..scenario import Friction
from .contact import FREE, SLIP, STICK, TABLE, outward_normals, rot90

#: A mode is inconsistent when a force crosses its bound by more than this fraction of the weight...
MODE_FORCE_TOL = 1e-3
#: ... or a free node penetrates the table or a fingertip by more than this fraction of the size.
MODE_LENGTH_TOL = 1e-4
#: The goal lifts when the exact table force is at most this fraction of the weight.
LIFT_FORCE_TOL = 1e-6
#: Equilibria are solved to a largest residual of CHECK_RTOL times the (scaled) weight: a hundred
#: times below the smallest force the check judges (LIFT_FORCE_TOL weights).
CHECK_RTOL = 1e-8
#: Active-set iterations of the table contact set (rest, goal).
TABLE_ITERATIONS = 20


@dataclass
class ExactState:
    """One reported state recomputed under exact mechanics.

    Attributes
    ----------
    phi : (2,) ndarray
        The state (s, l), m.
    centres : (2, 2) ndarray
        Fingertip centres (m).
    displacement : (n, 2) ndarray
        Exact displacement of every node (m).
    forces : (n, 2) ndarray
        External contact force on every node (N), zero off the contacts: the node contacts'
        plus the segment contacts' shares (eq. X2).
    aggregate : (2, 2) ndarray
        Per finger (tangential, normal) aggregate force F_a (N), nodes and segment contacts.
    cone_margin_deg, true_cone_margin_deg : (2,) ndarrays
        atan(kappa mu) - angle(F_a) and atan(mu) - angle(F_a) per finger, degrees (NaN for an
        unloaded finger).
    violations : list of str
        The modes that do not hold, each with its size.
    worst : dict
        The worst value of each consistency quantity (N or m; negative: violated).
    self_intersecting : bool
    seg_forces : (k, 2) ndarray
        The segment contacts' forces (N), in the order of the linear state's ``seg_*``.
    seg_xi : (k,) ndarray
        Their contact points' coordinates.
    """

    phi: np.ndarray
    centres: np.ndarray
    displacement: np.ndarray
    forces: np.ndarray
    aggregate: np.ndarray
    cone_margin_deg: np.ndarray
    true_cone_margin_deg: np.ndarray
    violations: list
    worst: dict
    self_intersecting: bool
    iterations: int = 0
    load_steps: int = 1
    seg_forces: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    seg_xi: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def consistent(self) -> bool:
        return not self.violations


@dataclass
class ExactRest:
    """The exact resting state with the linear rest's table contact set (re-solved if needed)."""

    displacement: np.ndarray
    table_nodes: np.ndarray
    table_forces: np.ndarray
    stable: bool
    negative_pivots: int
    self_intersecting: bool

    @property
    def sag(self) -> float:
        return float(np.linalg.norm(self.displacement, axis=1).max())


@dataclass
class ExactCheck:
    """Everything :func:`check_solid_plan` computed; :attr:`report` is plan.json's ``nonlinear``."""

    rest: ExactRest
    states: list = field(default_factory=list)
    goal_table_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    goal_table_force: float | None = None
    extra_lift: float | None = None
    report: dict = field(default_factory=dict)


# -- constraints from the linear replay's modes ----------------------------------------------------
def mode_constraints(nodes: np.ndarray, radius: float, mu: float, state, table=None) -> Constraints:
    """The exact model's constraints for a :class:`~fingerlift.solid.contact.ContactState`'s modes.

    Parameters
    ----------
    nodes : (n, 2) ndarray
        Reference positions of all mesh nodes (m); boundary nodes first.
    radius, mu : float
        Fingertip radius (m) and friction coefficient.
    state : ContactState
        Modes, fingertip centres, sticking offsets and slip signs.
    table : array of ints, optional
        Table nodes to use instead of ``state``'s.

    Notes
    -----
    Segment contacts (module docstring): STICK ones carry their material point at the offset
    R n^lin (the linear state's segment normal, from ``state.u``: independent of where the
    centres are, so :meth:`Checker.frame`'s shift moves the point with its fingertip), SLIP
    ones keep their segment tangent with force ratio mu sigma; the linear forces and
    coordinates are the solver's starting guess.
    """
    mode, fing = state.mode, state.finger
    tab = state.table_nodes if table is None else np.asarray(table, np.int64)
    stick = np.flatnonzero(mode == STICK)
    slip = np.flatnonzero(mode == SLIP)
    pos = state.centres[fing[stick]] + state.offset[stick]
    fixed = np.concatenate([2 * stick, 2 * stick + 1, 2 * tab + 1])
    values = np.concatenate([pos[:, 0] - nodes[stick, 0], pos[:, 1] - nodes[stick, 1], -nodes[tab, 1]])
    k = state.n_segments
    if not k:
        return Constraints(fixed, values, slip, state.centres[fing[slip]], radius, mu * state.sigma[slip])
    nb = len(state.u)
    i = np.asarray(state.seg_first, np.int64)
    ends = np.column_stack([i, (i + 1) % nb])
    P = nodes[:nb] + state.u
    e = P[ends[:, 1]] - P[ends[:, 0]]
    n_lin = rot90(e) / np.linalg.norm(e, axis=1, keepdims=True)
    return Constraints(fixed, values, slip, state.centres[fing[slip]], radius, mu * state.sigma[slip],
                       seg_nodes=ends, seg_centres=state.centres[state.seg_finger.astype(np.int64)],
                       seg_radius=radius, seg_xi=state.seg_xi, seg_slip=state.seg_mode == SLIP,
                       seg_offset=radius * n_lin, seg_rho=mu * state.seg_sigma.astype(float),
                       seg_force=state.seg_force)


def _normals(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    q = x - centres
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def self_intersecting(model: ExactSolid, u: np.ndarray, nb: int) -> bool:
    """An inverted triangle (det F <= 0) or a deformed outline that crosses itself."""
    from shapely.geometry import LinearRing

    if np.any(model.jacobians(u) <= 0.0):
        return True
    x = model.nodes[:nb] + np.asarray(u).reshape(-1, 2)[:nb]
    return not LinearRing(x).is_simple


def cone_margins(aggregate: np.ndarray, mu: float, kappa: float, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Margins (deg) of aggregate forces (2, 2) = (tangential, normal) to the kappa-narrowed and the mu cone;
    NaN for a finger whose force is at most ``floor`` (N)."""
    at, an = aggregate[:, 0], aggregate[:, 1]
    angle = np.degrees(np.arctan2(np.abs(at), an))  # 0 along the normal, > 90 when pulling
    loaded = np.hypot(at, an) > floor
    narrowed = np.where(loaded, np.degrees(np.arctan(kappa * mu)) - angle, np.nan)
    true = np.where(loaded, np.degrees(np.arctan(mu)) - angle, np.nan)
    return narrowed, true


# -- the pieces of the check ------------------------------------------------------------------------
class Checker:
    """The exact model of a solid plan's object and its contact geometry.

    Parameters
    ----------
    obj : SolidObject
    radius : float
        Fingertip radius (m).
    friction : Friction
        mu and kappa (:class:`~fingerlift.scenario.Friction`; ``mu`` and ``kappa`` are its).
    chord : bool
        Solve by the boundary chord iteration first (fast); False: full Newton only.
    """

    def __init__(self, obj, radius: float, friction: Friction, chord: bool = True):
        self.obj = obj
        self.model = ExactSolid.of(obj)
        self.G = obj.gravity()
        self.nb = int(obj.n_boundary)
        self.radius, self.friction = float(radius), friction
        self.weight = float(obj.weight)
        self.size = float(np.ptp(obj.nodes, axis=0).max())
        self.tol_f = MODE_FORCE_TOL * self.weight
        self.tol_x = MODE_LENGTH_TOL * self.size
        self.chord = BoundaryChord(self.model, self.nb) if chord else None

    @property
    def mu(self) -> float:
        return self.friction.mu

    @property
    def kappa(self) -> float:
        return self.friction.kappa

    # equilibria
    def solve(self, cons: Constraints, guess: np.ndarray, load: float = 1.0):
        """The exact equilibrium: the boundary chord iteration, Newton with load stepping if it stalls."""
        scale = max(load, 1e-300) * self.weight
        if self.chord is not None:
            eq = self.chord.solve(cons, load * self.G, guess, scale, rtol=CHECK_RTOL)
            if eq is not None:
                return eq
        return solve_equilibrium(self.model, cons, load * self.G, guess=guess, scale=scale, rtol=CHECK_RTOL)

    def solve_with_table(self, cons: Constraints, table: np.ndarray, guess: np.ndarray, load: float = 1.0):
        """Solve with the table's contact set re-established: nodes sinking below y = 0 join it,
        nodes pulling on it leave. ``cons`` must not contain table dofs. Returns (Equilibrium, table)."""
        X = self.obj.nodes
        table = np.asarray(table, np.int64)
        for _ in range(TABLE_ITERATIONS):
            c = replace(cons, fixed=np.r_[cons.fixed, 2 * table + 1], values=np.r_[cons.values, -X[table, 1]])
            eq = self.solve(c, guess, load)
            guess = eq.u
            cons = replace(cons, seg_force=eq.seg_forces) if cons.n_segments else cons
            y = X[: self.nb, 1] + eq.u[1: 2 * self.nb: 2]
            fy = eq.reaction[2 * table + 1]
            pulling = table[fy < -LIFT_FORCE_TOL * self.weight * load]
            candidates = np.setdiff1d(np.flatnonzero(y < -1e-9 * self.size), table)
            if not len(pulling) and not len(candidates):
                return eq, table
            table = np.union1d(np.setdiff1d(table, pulling), candidates)
        raise ExactSolveError("the table contact set did not settle under exact mechanics")

    def rest(self, linear_rest) -> ExactRest:
        """The exact rest on the table (frictionless): the linear rest's table set re-solved,
        x held at the linear rest's gauge node (its reaction is zero: gravity has no x part)."""
        g = int(linear_rest.gauge_node)
        gauge = [2 * g]
        if len(linear_rest.table_nodes) < 2:  # balanced on one node: also hold the top's x (as the linear rest)
            top = int(np.argmax(np.abs(self.obj.nodes[:, 1] - self.obj.nodes[g, 1])))
            gauge.append(2 * top)
        lin_u = np.asarray(linear_rest.displacement, float).ravel()
        cons = Constraints(gauge, lin_u[gauge])
        eq, table = self.solve_with_table(cons, np.asarray(linear_rest.table_nodes, np.int64), lin_u)
        forces = eq.reaction[2 * table + 1]
        K = self.model.tangent(eq.u)
        fixed = np.r_[gauge, 2 * table + 1]
        free = np.setdiff1d(np.arange(self.model.n_dofs), fixed)
        negatives = negative_eigenvalues(K[free][:, free])
        stable = bool(negatives == 0 and np.all(forces >= -LIFT_FORCE_TOL * self.weight))
        return ExactRest(eq.u.reshape(-1, 2), table, forces, stable, negatives,
                         self_intersecting(self.model, eq.u, self.nb))

    def place_fingers(self, linear_start, rest: ExactRest) -> None:
        """The exact start: each fingertip tangent to the *exact* resting object at its finger
        node, as the linear start is to the linear one (centre = node + R n_out, n_out the
        outward normal of the deformed outline), so that Phi = 0 carries no force. Every
        later state's centres are moved by the same shift (Psi is the motion from the start),
        and the start's glued finger nodes keep their exact offsets while they stick."""
        x = self.obj.nodes[: self.nb] + rest.displacement[: self.nb]
        n_out = outward_normals(x)
        self.shift = np.zeros((2, 2))
        self.start_offsets = {}  # node -> (linear offset, exact offset)
        for j in range(2):
            (i,) = linear_start.nodes_of(j)
            self.shift[j] = x[i] + self.radius * n_out[i] - linear_start.centres[j]
            self.start_offsets[int(i)] = (linear_start.offset[i].copy(), -self.radius * n_out[i])

    def frame(self, st):
        """A linear state moved to the exact start (:meth:`place_fingers`)."""
        if not hasattr(self, "shift"):
            return st
        offset = st.offset.copy()
        for i, (lin, exact) in self.start_offsets.items():
            if st.mode[i] == STICK and np.array_equal(st.offset[i], lin):
                offset[i] = exact
        return replace(st, centres=st.centres + self.shift, offset=offset)

    def state(self, phi, st, guess: np.ndarray) -> tuple[ExactState, np.ndarray]:
        """Recompute one linear state ``st`` (ContactState) from the displacement ``guess``."""
        cons = mode_constraints(self.obj.nodes, self.radius, self.mu, st)
        eq = self.solve(cons, guess)
        return self.examine(phi, st, eq.u, eq.reaction, eq.iterations, eq.load_steps,
                            eq.seg_forces, eq.seg_xi), eq.u

    def examine(self, phi, st, u: np.ndarray, reaction: np.ndarray, iterations: int = 0,
                load_steps: int = 1, seg_forces: np.ndarray | None = None,
                seg_xi: np.ndarray | None = None) -> ExactState:
        """The consistency of ``st``'s modes at the exact solution (u, reaction; the segment
        contacts' forces (k, 2), N, and coordinates (k,))."""
        nb, R, mu = self.nb, self.radius, self.mu
        X = self.obj.nodes
        x = X[:nb] + u.reshape(-1, 2)[:nb]
        k = st.n_segments
        seg_forces = np.zeros((k, 2)) if seg_forces is None else np.asarray(seg_forces, float).reshape(k, 2)
        seg_xi = np.asarray(st.seg_xi if seg_xi is None else seg_xi, float)
        si = np.asarray(st.seg_first, np.int64)
        si2 = (si + 1) % nb
        sj = st.seg_finger.astype(np.int64)
        # the segment shares (X2), and the node contacts' own forces (the reaction less the shares)
        shares = np.zeros((nb, 2))
        np.add.at(shares, si, (1 - seg_xi)[:, None] * seg_forces)
        np.add.at(shares, si2, seg_xi[:, None] * seg_forces)
        F = np.zeros((len(X), 2))
        contact = np.flatnonzero(st.mode != FREE)
        F[contact] = reaction.reshape(-1, 2)[contact] - shares[contact]  # node contacts' own forces
        touch = np.flatnonzero(st.mode >= STICK)
        n = np.zeros((nb, 2))
        n[touch] = _normals(x[touch], st.centres[st.finger[touch]])
        t = rot90(n)
        fn, ft = np.sum(F[:nb] * n, 1), np.sum(F[:nb] * t, 1)
        stick, slip, tab = (np.flatnonzero(st.mode == m) for m in (STICK, SLIP, TABLE))
        free = np.flatnonzero(st.mode == FREE)
        gaps = np.linalg.norm(x[free][None] - st.centres[:, None], axis=2) - R  # (2, k)
        # segment contacts in the current segment frames
        e = x[si2] - x[si]
        L = np.linalg.norm(e, axis=1)
        sn = rot90(e) / np.maximum(L, 1e-300)[:, None]
        sfn, sft = np.sum(seg_forces * sn, 1), np.sum(seg_forces * rot90(sn), 1)
        s_stick, s_slip = st.seg_mode == STICK, st.seg_mode == SLIP
        worst = {
            "stick_cone": float(np.min(mu * fn[stick] - np.abs(ft[stick]), initial=np.inf)),
            "stick_normal": float(np.min(fn[stick], initial=np.inf)),
            "slip_normal": float(np.min(fn[slip], initial=np.inf)),
            "table_force": float(np.min(F[tab, 1], initial=np.inf)),
            "segment_stick_cone": float(np.min((mu * sfn - np.abs(sft))[s_stick], initial=np.inf)),
            "segment_stick_normal": float(np.min(sfn[s_stick], initial=np.inf)),
            "segment_slip_normal": float(np.min(sfn[s_slip], initial=np.inf)),
            "segment_end": float(np.min(np.minimum(seg_xi, 1 - seg_xi) * L, initial=np.inf)),
            "table_gap": float(np.min(x[free, 1], initial=np.inf)),
            "finger_gap": float(np.min(gaps, initial=np.inf)),
            "segment_gap": self._segment_gap(x, st),
        }
        words = {"stick_cone": ("a sticking node's force leaves its Coulomb cone by", "N", self.tol_f),
                 "stick_normal": ("a sticking node pulls on its fingertip by", "N", self.tol_f),
                 "slip_normal": ("a slipping node pulls on its fingertip by", "N", self.tol_f),
                 "table_force": ("a table node pulls on the table by", "N", self.tol_f),
                 "segment_stick_cone": ("a sticking segment contact's force leaves its Coulomb cone by", "N",
                                        self.tol_f),
                 "segment_stick_normal": ("a sticking segment contact pulls on its fingertip by", "N", self.tol_f),
                 "segment_slip_normal": ("a slipping segment contact pulls on its fingertip by", "N", self.tol_f),
                 "segment_end": ("a segment contact point leaves its segment by", "m", self.tol_x),
                 "table_gap": ("a free node sinks below the table by", "m", self.tol_x),
                 "finger_gap": ("a free node enters a fingertip by", "m", self.tol_x),
                 "segment_gap": ("a boundary segment enters a fingertip between its nodes by", "m", self.tol_x)}
        violations = [f"{w} {-worst[k]:.3g} {unit}" for k, (w, unit, tol) in words.items() if worst[k] < -tol]
        agg = np.zeros((2, 2))
        for j in range(2):
            idx = touch[st.finger[touch] == j]
            ks = sj == j
            agg[j] = [ft[idx].sum() + sft[ks].sum(), fn[idx].sum() + sfn[ks].sum()]
        narrowed, true = cone_margins(agg, mu, self.kappa, self.tol_f)
        F[:nb] += shares  # ExactState.forces: all external contact forces on the nodes
        return ExactState(np.asarray(phi, float), st.centres.copy(), u.reshape(-1, 2).copy(), F, agg, narrowed, true,
                          violations, worst, self_intersecting(self.model, u, nb), iterations, load_steps,
                          seg_forces.copy(), seg_xi.copy())

    def _segment_gap(self, x: np.ndarray, st) -> float:
        """Least distance (m) from a fingertip centre to a boundary segment's interior, less R,
        over the segments that are neither a contact segment of that fingertip nor have a node
        on it (a negative value: the segment cuts into the fingertip between its nodes; where
        the nearest point is an end node, that node's own gap is the measure, ``finger_gap``)."""
        R = self.radius
        nxt = np.roll(x, -1, axis=0)
        e = nxt - x
        worst = np.inf
        for j in range(2):
            on = (st.mode >= STICK) & (st.finger == j)
            skip = on | np.roll(on, -1)  # segment (i, i + 1) with a node on fingertip j
            skip[np.asarray(st.seg_first, np.int64)[st.seg_finger == j]] = True
            q = st.centres[j] - x
            s = np.sum(q * e, 1) / np.maximum(np.sum(e * e, 1), 1e-300)
            d = np.linalg.norm(q - s[:, None] * e, axis=1) - R
            inside = (s > 0.0) & (s < 1.0) & ~skip
            worst = min(worst, float(np.min(d[inside], initial=np.inf)))
        return worst

    def lift_goal(self, st, guess: np.ndarray, basis_l: np.ndarray):
        """Table force at the goal state ``st`` with the table's contact set re-solved, and,
        if it does not lift, the extra rise (m) of the fingertips along b_l (same finger modes)
        until it does: (table force N, table nodes, extra rise m or None, displacement)."""
        finger_only = mode_constraints(self.obj.nodes, self.radius, self.mu, st, table=np.zeros(0, np.int64))
        eq, table = self.solve_with_table(finger_only, st.table_nodes, guess)
        force = float(eq.reaction[2 * table + 1].sum())
        if force <= LIFT_FORCE_TOL * self.weight:
            return force, table, None, eq.u
        up = np.asarray(basis_l, float).reshape(2, 2)  # fingertip motion per unit l
        k = self.weight / (1e-3 * self.size)  # N/m: a force scale per unit of clearance

        def g(dl, u0, tab):
            """T / k - (lowest height): continuous, decreasing in dl, zero at lift-off."""
            c = mode_constraints(self.obj.nodes, self.radius, self.mu, _moved(st, up * dl),
                                 table=np.zeros(0, np.int64))
            e, tb = self.solve_with_table(c, tab, u0)
            y_low = float(np.min(self.obj.nodes[: self.nb, 1] + e.u[1: 2 * self.nb: 2]))
            return float(e.reaction[2 * tb + 1].sum()) / k - max(y_low, 0.0), tb, e.u

        lo, g_lo, u_lo = 0.0, force / k, eq.u
        hi = None
        dl = max(force / k, 1e-4 * self.size)
        for _ in range(40):  # bracket: grow the extra lift until it lifts
            v, tb, u = g(dl, u_lo, table)
            if v <= 0.0:
                hi, g_hi = dl, v
                break
            lo, g_lo, u_lo, table = dl, v, u, tb
            dl *= 2.0
        if hi is None:
            return force, table, None, eq.u
        side = 0
        for _ in range(60):  # Illinois regula falsi to 0.1 % of the lift
            if hi - lo <= 1e-3 * hi:
                break
            mid = hi - g_hi * (hi - lo) / (g_hi - g_lo)
            v, tb, u = g(mid, u_lo, table)
            if v <= 0.0:
                hi, g_hi = mid, v
                if side == -1:
                    g_lo *= 0.5
                side = -1
            else:
                lo, g_lo, u_lo, table = mid, v, u, tb
                if side == 1:
                    g_hi *= 0.5
                side = 1
        return force, table, float(hi * up[0, 1]), eq.u  # the rise of each fingertip (m)


def _moved(st, dc: np.ndarray):
    return replace(st, centres=st.centres + dc)


def negative_eigenvalues(K) -> int:
    """Number of negative eigenvalues of a symmetric sparse matrix (Sylvester's law of inertia
    on a symmetric-mode LU without pivoting, P^T K P = L D L^T); a dense eigen-decomposition
    when SuperLU had to pivot off the diagonal."""
    K = K.tocsc()
    try:
        lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        if np.array_equal(lu.perm_r, lu.perm_c):
            d = lu.U.diagonal()
            return int(np.sum(d < 0)) if np.all(np.isfinite(d)) and np.all(d != 0) else int(np.sum(d <= 0))
    except RuntimeError:  # exactly singular
        return 1
    return int(np.sum(np.linalg.eigvalsh(K.toarray()) < 0))


# -- the check of a plan -----------------------------------------------------------------------------
def check_solid_plan(plan, chord: bool = True) -> ExactCheck:
    """Recompute every reported state of a :class:`~fingerlift.solid.plan.SolidPlan` under exact mechanics.

    Parameters
    ----------
    plan : SolidPlan
        A plan whose space exists (a rest state was found).

    Returns
    -------
    ExactCheck
        Its :attr:`~ExactCheck.report` is plan.json's ``nonlinear`` key.
    """
    space = plan.space
    chk = Checker(space.obj, space.model.radius, space.friction, chord=chord)
    rest = chk.rest(space.rest)
    chk.place_fingers(space.start, rest)
    out, corrections, prev_modes, same = [], [], None, 0
    for rep in plan.states:
        lin_u = space.model.full_displacement(rep.state).ravel()
        modes = (rep.state.mode.tobytes(), rep.state.finger.tobytes())
        same = same + 1 if modes == prev_modes else 1  # states in a row with these modes, this one included
        if not corrections:
            guess = rest.displacement.ravel()
        elif same >= 4:  # continuation: the exact - linear correction extrapolated (quadratic)
            guess = lin_u + 3 * corrections[-1] - 3 * corrections[-2] + corrections[-3]
        elif same == 3:  # (linear)
            guess = lin_u + 2 * corrections[-1] - corrections[-2]
        else:
            guess = lin_u + corrections[-1]
        ex, u = chk.state(rep.phi, chk.frame(rep.state), guess)
        out.append(ex)
        corrections.append(u - lin_u)
        prev_modes = modes
        prev_exact = u
    check = ExactCheck(rest, out)
    if plan.feasible:
        force, table, extra, _ = chk.lift_goal(chk.frame(plan.states[-1].state), prev_exact, space.basis[:, 1])
        check.goal_table_force, check.goal_table_nodes, check.extra_lift = force, table, extra
    check.report = _report(chk, plan, check)
    return check


def scaled_state(chk: Checker, st, lin_u: np.ndarray, eps: float, guess: np.ndarray | None = None):
    """A linear state's modes at ``eps`` times its load: sticking and table dofs prescribed at
    eps u_lin, slipping nodes on circles (radius R) through X + eps u_lin with the linear normals
    and slip signs, gravity eps G. Sticking segment contacts carry their material point at
    X(xi) + eps u_lin(xi) (eq. X3); slipping ones keep their segment tangent to a circle that
    touches it at the linear xi when u = eps u_lin (eq. X4). As eps -> 0 the exact solution
    approaches (eps u_lin, eps F_lin) with a relative error O(eps): the small-load limit of
    the check. (A slipping segment contact's force has the direction of its segment's normal at
    X + eps u_lin, which tends to the undeformed segment's, not to the linear state's: with
    slipping segment contacts the limit is the linear problem about the undeformed segments.)
    Returns the :class:`~fingerlift.fem.solid_exact.Equilibrium`."""
    X, nb = chk.obj.nodes, chk.nb
    x_lin = X[:nb] + lin_u.reshape(-1, 2)[:nb]
    stick, slip, tab = (np.flatnonzero(st.mode == m) for m in (STICK, SLIP, TABLE))
    fixed = np.concatenate([2 * stick, 2 * stick + 1, 2 * tab + 1])
    n = _normals(x_lin[slip], st.centres[st.finger[slip]])
    centres = X[slip] + eps * lin_u.reshape(-1, 2)[slip] - chk.radius * n
    cons = Constraints(fixed, eps * lin_u[fixed], slip, centres, chk.radius, chk.mu * st.sigma[slip])
    if st.n_segments:
        R = chk.radius
        lin = mode_constraints(X, R, chk.mu, st)
        i, i2 = lin.seg_nodes[:, 0], lin.seg_nodes[:, 1]
        xe = X[:nb] + eps * lin_u.reshape(-1, 2)[:nb]  # the scaled linear positions
        xi = st.seg_xi[:, None]
        p = (1 - xi) * xe[i] + xi * xe[i2]
        e = xe[i2] - xe[i]
        n_eps = rot90(e) / np.linalg.norm(e, axis=1, keepdims=True)
        slipping = lin.seg_slip[:, None]
        c = np.where(slipping, p - R * n_eps, p - lin.seg_offset)
        cons = replace(cons, seg_nodes=lin.seg_nodes, seg_centres=c, seg_radius=R, seg_xi=lin.seg_xi,
                       seg_slip=lin.seg_slip, seg_offset=lin.seg_offset, seg_rho=lin.seg_rho,
                       seg_force=eps * lin.seg_force)
    return chk.solve(cons, eps * lin_u if guess is None else guess, load=eps)


def _finite_min(values) -> float | None:
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    return float(v.min()) if len(v) else None


def _report(chk: Checker, plan, check: ExactCheck) -> dict:
    rest = check.rest
    states = check.states
    narrowed = _finite_min(np.concatenate([s.cone_margin_deg for s in states]))
    true = _finite_min(np.concatenate([s.true_cone_margin_deg for s in states]))
    first = next((k for k, s in enumerate(states) if not s.consistent), None)
    lifts = bool(plan.feasible and check.goal_table_force is not None
                 and check.goal_table_force <= LIFT_FORCE_TOL * chk.weight)
    sag = rest.sag
    crossing = bool(rest.self_intersecting or any(s.self_intersecting for s in states))
    consistent = first is None
    with_segments = sum(1 for r in plan.states if r.state.n_segments)  # checked like the node contacts
    ok = bool(lifts and consistent and rest.stable and not crossing and narrowed is not None and narrowed >= 0
              and true is not None and true >= 0 and sag / chk.size <= SAG_RATIO_LIMIT)
    return {
        "model": "linear",
        "lifts_at_goal": lifts,
        "table_force_at_goal": None if check.goal_table_force is None else float(check.goal_table_force),
        "extra_lift": check.extra_lift,
        "min_cone_margin_deg": narrowed,
        "min_true_cone_margin_deg": true,
        "sag": sag,
        "sag_ratio": sag / chk.size,
        "rest_stable": rest.stable,
        "self_intersecting": crossing,
        "ok": ok,
        "modes_consistent": consistent,
        "first_inconsistent_state": first,
        "inconsistency": None if first is None else "; ".join(states[first].violations),
        "mechanics": "St. Venant-Kirchhoff plane stress, total Lagrangian, same mesh",
        "states_with_segment_contacts": with_segments,
    }


def exact_check(plan) -> ExactCheck | None:
    """:func:`check_solid_plan` of ``plan``, computed once per plan (None without a rest state)."""
    if plan.space is None:
        return None
    cached = getattr(plan, "_exact_check", None)
    if cached is None:
        cached = check_solid_plan(plan)
        plan._exact_check = cached
    return cached


def nonlinear_report(plan) -> dict | None:
    """plan.json's ``nonlinear`` key for a solid plan (None without a rest state)."""
    try:
        check = exact_check(plan)
    except ExactSolveError as exc:
        return {"model": "linear", "ok": False, "error": str(exc)}
    return None if check is None else check.report
