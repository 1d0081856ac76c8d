"""Tree search under geometrically exact mechanics: the RRT of Section III-D whose edges are grown
by exact continuation from their parent's exact state.

The tree lives in the planning coordinates q of the linear model (Psi = U q; translating both
fingers along x changes no force under exact mechanics either: the energy is translation
invariant, gravity a dead load and the supports frictionless). Every tree state carries its
exact equilibrium (the payload of :class:`~fingerlift.planning.protocols.Extender`): an edge
from it is followed by :func:`~fingerlift.hollow.exact_edge.check_edge` (adaptive continuation
with tangent prediction; its docstring states what that guarantees), and a failing edge is cut
back to an accepted state before its first violation. The targets are uniform in the sampling
box of every backend (:func:`~fingerlift.planning.protocols.sampling_box`), the first one along
the most interior ray of the exact start cone (:func:`exact_start_ray`). A found path is
shortened greedily (each kept edge again followed from the state the shortened path reaches),
so every edge of the returned path is valid under the exact model from the state the path
itself reaches there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from ..errors import ExactSolveError
from ..fem.exact_grasp import ExactGrasp, ExactState
from ..planning.protocols import sampling_box
from ..planning.rrt import RRTOptions
from .exact_edge import ZERO_FORCE_RTOL, EdgeCheck, check_edge, constraint_values

#: Steering keeps this fraction of a tree state's cone margins in the model linearized there
#: (:meth:`ExactExtender.local_constraints`).
LINEAR_KEEP = 0.5
#: A new state tries the goal unless the linearized model puts a margin below GOAL_KEEP times its
#: present value there (negative: the goal's margins are near zero, the model only first order).
GOAL_KEEP = -0.5
#: Shortcuts tried from each kept state of a found path (the farthest states first).
SHORTCUT_TRIES = 3
#: The tree's motion from a state to a point within NEAR_RTOL of an edge's length of the end of
#: an edge already followed from that state (same start point) takes that edge
#: (:meth:`ExactExtender.follow`).
NEAR_RTOL = 1e-6
#: Edges kept per start state for :meth:`ExactExtender.follow` (the latest ones).
NEAR_KEEP = 16


class BoxSampler:
    """Targets uniform in the box [lo, hi] (a :class:`~fingerlift.planning.protocols.BatchSampler`)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)

    def take(self, rng: np.random.Generator, k: int) -> np.ndarray:
        return self.lo + (self.hi - self.lo) * rng.random((k, len(self.lo)))

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        return self.take(rng, 1)[0]


class ExactExtender:
    """Grows the tree's edges under exact mechanics (an
    :class:`~fingerlift.planning.protocols.Extender` whose payload is the ExactState of the edge's
    start, and a :class:`~fingerlift.planning.protocols.MotionValidator`).

    Parameters
    ----------
    grasp : ExactGrasp
    space : HollowCSpace
    backoff : float
        A failing edge keeps its last accepted state at or before ``backoff`` times the last
        valid t (so new states keep a margin from the boundary), else the last valid one.

    Attributes
    ----------
    edges : int
        Edges followed (memoized repeats not counted).
    solves : int
        Exact equilibria computed along them.
    """

    def __init__(self, grasp: ExactGrasp, space, backoff: float = 0.9):
        self.grasp, self.space, self.U = grasp, space, space.U
        self.backoff = backoff
        self.edges = self.solves = 0
        self._memo: dict = {}
        self._near: dict = {}  # id(payload) -> (payload, [(qa, qb, t, state), ...]): the payload kept alive
        self.near_hits = 0
        self._local: dict = {}  # id(payload) -> (payload, (G, h, scaled)): the payload kept alive
        self._cone = None

    def remember(self, payload: ExactState, qa, qb, edge: EdgeCheck) -> None:
        """Record an edge already followed (the straight squeeze), so it is not followed again."""
        self._memo[self._key(payload, qa, qb)] = edge

    @staticmethod
    def _key(payload, qa, qb):
        return id(payload), np.asarray(qa, float).tobytes(), np.asarray(qb, float).tobytes()

    def edge(self, payload: ExactState, qa, qb) -> EdgeCheck:
        """The edge U qa -> U qb followed from the equilibrium ``payload`` at U qa.

        Raises ExactSolveError when Newton fails."""
        key = self._key(payload, qa, qb)
        hit = self._memo.get(key)
        if hit is None:
            hit = check_edge(self.grasp, self.space, self.U @ np.asarray(qa, float), self.U @ np.asarray(qb, float),
                             payload)
            self.edges += 1
            self.solves += hit.solves
            if len(self._memo) > 64:
                self._memo.clear()
            self._memo[key] = hit
        return hit

    def follow(self, payload: ExactState, qa: np.ndarray, d: np.ndarray) -> tuple[float, ExactState, np.ndarray]:
        """:meth:`extend` of the motion qa -> qa + d for the tree's own growth: (t, state at t,
        the motion followed).

        When an edge from the same state (the same object) and the same start point ``qa`` has
        already been followed to a point within NEAR_RTOL of ``|d|`` of qa + d, that edge is
        taken instead and its motion returned (the tree then grows along the motion actually
        checked, and its new state is that edge's accepted state, at its own point). The
        steering's projection onto a start cone without interior returns the same ray for every
        target up to its conditioning (directions differing by about 1e-8 rad, the same length),
        and the tree would otherwise follow that edge anew at every such sample."""
        qa, d = np.asarray(qa, float), np.asarray(d, float)
        qb = qa + d
        hit = self._near.get(id(payload))
        if hit is not None:
            tol = NEAR_RTOL * float(np.linalg.norm(d))
            for qa_m, qb_m, t, state in hit[1]:
                if np.array_equal(qa_m, qa) and float(np.linalg.norm(qb_m - qb)) <= tol:
                    self.near_hits += 1
                    return t, state, qb_m - qa
        try:
            e = self.edge(payload, qa, qb)
        except ExactSolveError:
            return 0.0, payload, d
        if hit is None:
            if len(self._near) > 4096:
                self._near.clear()
            hit = self._near[id(payload)] = (payload, [])
        t, state = self._cut(e, payload)
        hit[1].append((qa.copy(), qb, t, state))  # what the tree takes from the edge, not all its states
        del hit[1][:-NEAR_KEEP]
        return t, state, d

    def extend(self, payload: ExactState, qa: np.ndarray, qb: np.ndarray) -> tuple[float, ExactState]:
        """(t, state at t): the part of qa -> qb valid under exact mechanics, cut back on failure."""
        try:
            e = self.edge(payload, qa, qb)
        except ExactSolveError:
            return 0.0, payload
        return self._cut(e, payload)

    def _cut(self, e: EdgeCheck, payload: ExactState) -> tuple[float, ExactState]:
        """(t, state at t) of a followed edge: its end when valid, else its last accepted state
        at or before ``backoff`` times its last valid t."""
        if e.valid:
            return 1.0, e.states[-1]
        ts = np.array(e.ts[:-1])  # the accepted valid states (the failing one is last)
        keep = np.flatnonzero(ts <= self.backoff * e.t_valid)
        i = int(keep[-1]) if len(keep) else len(ts) - 1
        if i < 0:
            return 0.0, payload
        return float(ts[i]), e.states[i]

    def local_constraints(self, payload: ExactState, length: float, keep: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The exact model linearized at ``payload``: motions d (planning coordinates) whose
        first-order cone margins stay above ``keep`` (LINEAR_KEEP by default) times their present
        values, as G d >= h.

        At rest (no finger force) these are the start cone's rows (:func:`start_cone_rows`) with
        the slack ``keep`` times the start ray's over a motion of ``length``; elsewhere the rows
        are the margins' rates along the axes of q (:func:`~fingerlift.hollow.exact_edge.constraint_values`)."""
        keep = LINEAR_KEEP if keep is None else keep
        hit = self._local.get(id(payload))
        if hit is None:
            floor = ZERO_FORCE_RTOL * self.space.weight
            if np.linalg.norm(payload.finger_forces, axis=1).max() <= floor:
                if self._cone is None:
                    self._cone = (start_cone_rows(self.grasp, self.space), exact_start_ray(self.grasp, self.space)[1])
                A, margin = self._cone
                hit = (A, np.full(len(A), max(margin, 0.0)), True)
            else:
                cols = [constraint_values(self.grasp, payload, self.U[:, j], self.space) for j in range(self.U.shape[1])]
                m = cols[0][0]
                G = np.array([c[1] for c in cols]).T  # (2, 3): margin rates
                has = ~np.isnan(m)
                hit = (G[has], m[has], False)
            if len(self._local) > 4096:
                self._local.clear()
            self._local[id(payload)] = (payload, hit)
        else:
            hit = hit[1]
        G, m, at_rest = hit
        return (G, keep * m * length) if at_rest else (G, -(1.0 - keep) * m)

    def check_motion(self, qa: np.ndarray, qb: np.ndarray) -> tuple[bool, float]:
        """OMPL's motion check: the motion from the equilibrium at U qa (reached by continuation
        along the straight line from rest) to U qb; (valid, last valid fraction)."""
        try:
            start = self.grasp.solve(self.U @ np.asarray(qa, float)) if np.any(qa) else self.grasp.rest_state()
            e = check_edge(self.grasp, self.space, self.U @ np.asarray(qa, float), self.U @ np.asarray(qb, float), start)
        except ExactSolveError:
            return False, 0.0
        return e.valid, 1.0 if e.valid else e.t_valid


def start_cone_rows(grasp: ExactGrasp, space) -> np.ndarray:
    """The exact start cone {q : A q >= 0} (rows normalized), see :func:`exact_start_ray`."""
    rest, U, k = grasp.rest_state(), space.U, space.kappa * space.mu
    R = np.array([grasp.rates(rest, U[:, j])["finger_forces"].ravel() for j in range(U.shape[1])]).T  # (4, 3)
    rows = []
    for i in range(2):
        nx, ny = rest.normals[i]
        fx, fy = R[2 * i], R[2 * i + 1]
        dot, crs = nx * fx + ny * fy, fx * ny - fy * nx
        rows += [k * dot - crs, k * dot + crs]
    A = np.array(rows)
    return A / np.maximum(np.linalg.norm(A, axis=1, keepdims=True), 1e-300)


def exact_start_ray(grasp: ExactGrasp, space) -> tuple[np.ndarray, float]:
    """The most interior direction of the exact model's start cone.

    At rest the finger forces vanish; along Psi = t U q they start as t R_i q, R_i the rows of
    the exact tangent finger stiffness at the sagged rest state (supports held), and each
    narrowed cone about the deformed normal N_i holds to first order when
    k N_i . R_i q -+ N_i x R_i q >= 0 (k = kappa mu). The direction maximizing the least
    normalized slack over the box |q|_inf <= 1 solves a small linear program.

    Returns
    -------
    q : (3,) ndarray
        Unit direction in planning coordinates.
    margin : float
        The least normalized slack at q (<= 0: no direction leaves the rest state valid).
    """
    A = start_cone_rows(grasp, space)
    d = A.shape[1]
    # max s subject to A q >= s, -1 <= q <= 1: variables (q, s), minimize -s
    res = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.hstack([-A, np.ones((len(A), 1))]), b_ub=np.zeros(len(A)),
                  bounds=[(-1, 1)] * d + [(None, None)], method="highs")
    if not res.success:
        return np.zeros(d), -1.0
    q = res.x[:d]
    size = float(np.linalg.norm(q))
    if size == 0:
        return q, 0.0
    q = q / size
    return q, float((A @ q).min())


#: :func:`exact_start_isolated` proves the start isolated only when the least weight of its
#: certificate is at least this (the rows are unit vectors: a dimensionless margin).
ISOLATION_MARGIN = 1e-3


def exact_start_isolated(grasp: ExactGrasp, space) -> tuple[bool, float]:
    """Whether every finger motion from rest pushes a finger force out of its narrowed cone at
    once under exact mechanics (the exact start cone {q : A q >= 0} of :func:`start_cone_rows`
    is the origin alone), proven by a certificate.

    Certificate (Gordan's alternative): weights y >= t > 0 on the cone's rows, summing to 1, with
    A^T y = 0. Then for every motion q, sum_i y_i (A q)_i = 0, so unless A q = 0 some row is
    negative; with A of full column rank, A q = 0 only for q = 0. A negative row is a finger
    whose force rate R_i q points outside its narrowed cone, so along every first edge the
    force leaves the cone at t -> 0+ (the same first-order limit by which
    :func:`~fingerlift.hollow.exact_edge.check_edge` rejects an edge at t = 0): no path leaves
    the rest state. The linear program maximizes t; the start counts as isolated only when
    t >= ISOLATION_MARGIN and A has full column rank (its smallest singular value at least
    ISOLATION_MARGIN of its largest), so that round-off cannot flip the answer.

    Returns (isolated, t): t the certificate's least weight (0 or below: no certificate).
    """
    A = start_cone_rows(grasp, space)
    k, d = A.shape
    sv = np.linalg.svd(A, compute_uv=False)
    if len(sv) < d or sv[-1] < ISOLATION_MARGIN * sv[0]:
        return False, 0.0
    # max t subject to A^T y = 0, sum y = 1, y_i >= t: variables (y, t), minimize -t
    A_eq = np.vstack([np.hstack([A.T, np.zeros((d, 1))]), np.r_[np.ones(k), 0.0][None, :]])
    res = linprog(np.r_[np.zeros(k), -1.0], A_ub=np.hstack([-np.eye(k), np.ones((k, 1))]), b_ub=np.zeros(k),
                  A_eq=A_eq, b_eq=np.r_[np.zeros(d), 1.0], bounds=[(0, None)] * k + [(None, None)], method="highs")
    if not res.success:
        return False, 0.0
    t = float(res.x[-1])
    return t >= ISOLATION_MARGIN, t


def project(G: np.ndarray, h: np.ndarray, delta: np.ndarray) -> np.ndarray | None:
    """The motion d nearest to ``delta`` with G d >= h (a few constraints in a few dimensions:
    every active set is tried); None when no active set gives a feasible d."""
    if np.all(G @ delta >= h - 1e-15 * np.abs(h)):
        return delta
    best, best_dist = None, math.inf
    k = len(G)
    for mask in range(1, 1 << k):
        S = [i for i in range(k) if mask >> i & 1]
        if len(S) > G.shape[1]:
            continue
        GS = G[S]
        try:
            lam = np.linalg.solve(GS @ GS.T, h[S] - GS @ delta)
        except np.linalg.LinAlgError:
            continue
        if np.any(lam < 0):
            continue
        d = delta + GS.T @ lam
        if np.all(G @ d >= h - 1e-12 * (np.abs(h).max() + np.abs(G @ d).max())):
            dist = float(np.linalg.norm(d - delta))
            if dist < best_dist:
                best, best_dist = d, dist
    return best


@dataclass
class TreeResult:
    """Outcome of :func:`tree_search`.

    Attributes
    ----------
    success : bool
    rrt_path : (k, 4) ndarray
        The tree's path in Psi (m), rest first and the goal last (empty on failure).
    path : (j, 4) ndarray
        The shortened path (a subsequence of ``rrt_path``).
    iterations, edges, solves, tree_size : int
        Samples drawn, edges followed, exact equilibria computed, tree states.
    """

    success: bool
    rrt_path: np.ndarray
    path: np.ndarray
    iterations: int
    edges: int
    solves: int
    tree_size: int


def _shorten(ext: ExactExtender, qs: np.ndarray, payloads: list) -> list[int]:
    """Greedy shortcuts: from each kept state, the farthest later state (of SHORTCUT_TRIES tried)
    whose edge holds from the state the kept path reaches; the tree's own next edge otherwise.
    Returns the kept indices, or all of them when a tree edge fails from a shortened path's state
    (several equilibria: the tree's path then stands as it is)."""
    last = len(qs) - 1
    kept, i, state = [0], 0, payloads[0]
    while i < last:
        nxt = None
        for j in range(last, i + 1, -1)[:SHORTCUT_TRIES]:
            try:
                e = ext.edge(state, qs[i], qs[j])
            except ExactSolveError:
                continue
            if e.valid:
                nxt = (j, e.states[-1])
                break
        if nxt is None:
            try:
                e = ext.edge(state, qs[i], qs[i + 1])
            except ExactSolveError:
                return list(range(len(qs)))
            if not e.valid:
                return list(range(len(qs)))
            nxt = (i + 1, e.states[-1])
        i, state = nxt
        kept.append(i)
    return kept


def tree_search(grasp: ExactGrasp, space, goal_psi: np.ndarray, options, rng: np.random.Generator,
                max_iterations: int, known: dict | None = None) -> TreeResult:
    """Plan from rest to ``goal_psi`` (m) under exact mechanics with the RRT.

    Parameters
    ----------
    grasp : ExactGrasp
    space : HollowCSpace
    goal_psi : (4,) ndarray
        The exact goal (finger displacements from the exact rest state, m).
    options : PlannerSpec
        ``goal_bias``, ``step`` and ``sample_scale`` (relative to |goal|).
    rng : numpy.random.Generator
        The only source of randomness.
    max_iterations : int
        The tree's budget (samples drawn).
    known : dict, optional
        ``{"rest": ExactState, "straight": EdgeCheck}``: the straight squeeze already followed
        from that rest state (not followed again).
    """
    U = space.U
    goal_psi = np.asarray(goal_psi, float)
    q_goal = U.T @ goal_psi
    scale = float(np.linalg.norm(q_goal))
    ext = ExactExtender(grasp, space)
    rest = known["rest"] if known else grasp.rest_state()
    if known and known.get("straight") is not None:
        ext.remember(rest, np.zeros(3), q_goal, known["straight"])
    ropts = RRTOptions.from_spec(options, scale, max_iterations=max_iterations)
    ray, margin = exact_start_ray(grasp, space)
    first = [ray * ropts.step] if margin > 0 else []
    sampler = BoxSampler(*sampling_box(q_goal, options.sample_scale))
    res = _grow(ext, q_goal, rest, sampler, rng, ropts, first)
    empty = np.empty((0, 4))
    if res is None or not res[0]:
        return TreeResult(False, empty, empty, res[1], ext.edges, ext.solves, res[2])
    _, iterations, size, qs, payloads = res
    kept = _shorten(ext, qs, payloads)
    rrt_path = qs @ U.T
    rrt_path[0], rrt_path[-1] = 0.0, goal_psi
    return TreeResult(True, rrt_path, rrt_path[kept], iterations, ext.edges, ext.solves, size)


def _grow(ext: ExactExtender, q_goal: np.ndarray, rest: ExactState, sampler, rng: np.random.Generator,
          opts: RRTOptions, first: list):
    """The RRT loop of Section III-D with steering by the exact model linearized at the nearest
    tree state: the motion towards a target (cut to ``opts.step``) is replaced by the nearest one
    whose first-order margins stay in the cones (:meth:`ExactExtender.local_constraints`,
    :func:`project`), then followed exactly (:meth:`ExactExtender.extend`). A new state tries the
    goal directly when the linearized model lets the motion to the goal start. The goal-bias
    coins and the samples come from two generators spawned from ``rng``.

    Returns (success, iterations, tree size, path (k, 3), payloads)."""
    coin_rng, sample_rng = rng.spawn(2)
    qs, parents, pays = [np.zeros(len(q_goal))], [-1], [rest]

    def path_to(i):
        chain = []
        while i >= 0:
            chain.append(i)
            i = parents[i]
        chain.reverse()
        return np.array([qs[j] for j in chain]), [pays[j] for j in chain]

    def try_goal(i) -> bool:
        delta = q_goal - qs[i]
        G, h = ext.local_constraints(pays[i], float(np.linalg.norm(delta)), keep=GOAL_KEEP)
        if np.any(G @ delta < h):  # the linearized model sees the motion leave at once
            return False
        t, pay = ext.extend(pays[i], qs[i], q_goal)
        if t >= 1.0:
            qs.append(q_goal.copy())
            parents.append(i)
            pays.append(pay)
            return True
        return False

    if ext.extend(rest, qs[0], q_goal)[0] >= 1.0:
        qs.append(q_goal.copy()), parents.append(0), pays.append(ext.extend(rest, qs[0], q_goal)[1])
        return True, 0, len(qs), *path_to(len(qs) - 1)
    targets = list(first)
    for it in range(1, opts.max_iterations + 1):
        if targets:
            target = np.asarray(targets.pop(0), float)
        elif coin_rng.random() < opts.goal_bias:
            target = q_goal
        else:
            target = sampler(sample_rng)
        Q = np.array(qs)
        near = int(np.argmin(((Q - target) ** 2).sum(axis=1)))
        delta = target - qs[near]
        dist = float(np.linalg.norm(delta))
        if dist <= opts.min_progress:
            continue
        if dist > opts.step:
            delta *= opts.step / dist
        G, h = ext.local_constraints(pays[near], float(np.linalg.norm(delta)))
        d = project(G, h, delta)
        if d is None:
            continue
        length = float(np.linalg.norm(d))
        if length > opts.step:
            d *= opts.step / length
            length = opts.step
        if length <= opts.min_progress:
            continue
        t, pay, d = ext.follow(pays[near], qs[near], d)
        if t * length < opts.min_progress:
            continue
        qs.append(qs[near] + t * d)
        parents.append(near)
        pays.append(pay)
        if try_goal(len(qs) - 1):
            return True, it, len(qs), *path_to(len(qs) - 1)
    return False, opts.max_iterations, len(qs), None, None
