"""Planning for hollow objects: the sampler and motion validator that drive :func:`~fingerlift.planning.rrt.rrt`.

The tree lives in the 3-D space orthogonal to V1 (translating both fingers along x changes
nothing), with coordinates q and Psi = U q. Samples follow the paper's vulnerability
weighting (eq. 24); edges are certified by the exact segment test.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from weakref import WeakKeyDictionary

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from ..planning.postprocess import minimum_turns, sequential_drop
from ..planning.protocols import SegmentTest, sampling_box
from ..planning.rrt import RRTOptions, RRTResult, rrt
from .cspace import HollowCSpace
from .motion import SegmentModel, exit_fraction, exit_fractions


class HollowMotionValidator:
    """Certifies straight motions exactly; a failing motion is cut back before its first violation.

    Parameters
    ----------
    space : HollowCSpace
    backoff : float
        Fraction of the certified part of a failing motion that is kept, so that new
        states keep a margin from the boundary of the C-space.

    Attributes
    ----------
    tests : int
        Calls of :meth:`valid` (the RRT counts its own extensions).
    """

    def __init__(self, space: HollowCSpace, backoff: float = 0.9):
        self.space = space
        self.backoff = backoff
        self.tests = 0
        self.model = SegmentModel.of(space)
        self._model = self.model.lists

    #: Below this many motions at once, plain floats beat array operations (measured crossover).
    SCALAR_BELOW = 28

    def valid(self, qa: np.ndarray, qb: np.ndarray) -> bool:
        """Whether the whole motion qa -> qb is valid (exactly, as :func:`~fingerlift.hollow.motion.check_segment`)."""
        self.tests += 1
        return exit_fraction(self._model, np.asarray(qa, float).tolist(), np.asarray(qb, float).tolist()) >= 1.0

    def check_motion(self, qa: np.ndarray, qb: np.ndarray) -> tuple[bool, float]:
        """OMPL's motion check, exactly: (valid, the fraction of qa -> qb before the first violation)."""
        self.tests += 1
        t = exit_fraction(self._model, np.asarray(qa, float).tolist(), np.asarray(qb, float).tolist())
        return t >= 1.0, min(t, 1.0)

    def _fraction(self, qa, qb) -> float:
        t = exit_fraction(self._model, qa, qb)
        return 1.0 if t >= 1.0 else self.backoff * t

    def extend_many(self, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        """Certified fractions of the motions qa[k] -> qb[k], (m, 3) -> (m,); the same numbers
        as :meth:`extend` gives one by one."""
        if len(qa) < self.SCALAR_BELOW:
            return np.array([self._fraction(a, b) for a, b in zip(qa.tolist(), qb.tolist())])
        t = exit_fractions(self.model, qa, qb)
        return np.where(t >= 1.0, 1.0, self.backoff * t)

    def extend(self, payload, qa: np.ndarray, qb: np.ndarray):
        return self._fraction(np.asarray(qa, float).tolist(), np.asarray(qb, float).tolist()), None


def force_map(space: HollowCSpace) -> np.ndarray:
    """A = U^T C1 U (3, 3, N/m): the finger forces of eq. (16) in planning coordinates, z = A q.

    C1 V1 = 0 (translating both fingers along x loads nothing), so z holds the whole force
    state: f = C1 U q = U z. A is symmetric, and positive definite for a ring held on its
    supports. At rest the valid motions form a cone {q : A_j . q >= 0} (the slopes of
    :meth:`~fingerlift.hollow.cspace.HollowCSpace.start_cone`), which is thin in q wherever A is
    far from isotropic, and wide in z: to first order the cone constraints depend on the
    forces alone.
    """
    A = _FORCE_MAPS.get(space)
    if A is None:  # once per space (a sweep's trials share it)
        U = space.U
        A = U.T @ space.C1 @ U
        A = _FORCE_MAPS[space] = 0.5 * (A + A.T)
        A.flags.writeable = False
    return A


#: space -> force_map(space), for as long as the space lives
_FORCE_MAPS: WeakKeyDictionary = WeakKeyDictionary()


class MappedMotionValidator:
    """:class:`HollowMotionValidator` for states in other coordinates x, q = T x.

    Every motion x_a -> x_b is mapped to q_a -> q_b and certified by the very same exact test
    (:func:`~fingerlift.hollow.motion.exit_fraction`): a linear map keeps segments segments and
    fractions along them, so the tree's edges are the planning-coordinate segments between the
    mapped states, certified as in the default planner. The goal maps to ``q_goal`` exactly
    (not its round trip through x); the start x = 0 to q = 0.

    Parameters
    ----------
    base : HollowMotionValidator
    basis : (3, 3) ndarray
        T.
    x_goal, q_goal : (3,) ndarrays
        The goal in both coordinates.
    """

    def __init__(self, base: HollowMotionValidator, basis: np.ndarray, x_goal: np.ndarray, q_goal: np.ndarray):
        self.base = base
        self.basis = np.asarray(basis, float)
        self._T = self.basis.tolist()
        self.x_goal, self.q_goal = np.asarray(x_goal, float), np.asarray(q_goal, float)
        self._xg, self._qg = self.x_goal.tolist(), self.q_goal.tolist()

    @property
    def tests(self) -> int:
        return self.base.tests

    def to_q(self, x: list) -> list:
        """q = T x of one state (plain floats), the goal to ``q_goal`` exactly."""
        if x == self._xg:
            return list(self._qg)
        x0, x1, x2 = x
        return [t0 * x0 + t1 * x1 + t2 * x2 for t0, t1, t2 in self._T]

    def to_q_many(self, x: np.ndarray) -> np.ndarray:
        """:meth:`to_q` of states (m, 3): the same float operations, the same numbers."""
        x = np.asarray(x, float)
        T = self.basis
        q = x[:, 0, None] * T[:, 0] + x[:, 1, None] * T[:, 1] + x[:, 2, None] * T[:, 2]
        at_goal = np.all(x == self.x_goal, axis=1)
        q[at_goal] = self.q_goal
        return q

    def extend(self, payload, xa: np.ndarray, xb: np.ndarray):
        return self.base._fraction(self.to_q(np.asarray(xa, float).tolist()),
                                   self.to_q(np.asarray(xb, float).tolist())), None

    def extend_many(self, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
        """As :meth:`HollowMotionValidator.extend_many`, bit for bit equal to :meth:`extend`."""
        return self.base.extend_many(self.to_q_many(xa), self.to_q_many(xb))


def support_polytope(space: HollowCSpace, lo: np.ndarray, hi: np.ndarray, basis: np.ndarray | None = None,
                     q_box: tuple[np.ndarray, np.ndarray] | None = None):
    """The box [lo, hi] (planning coordinates, m) cut to where both supports push, as tetrahedra.

    The support forces are affine, F_sy = C2 U q + J (eq. 19), so the region is a convex
    polytope; the resting state q = 0 lies strictly inside it (the supports carry the
    weight, J > 0). Its vertices come from a half-space intersection about q = 0, its
    tetrahedra from the hull's triangles and the vertices' centroid.

    With ``basis`` T the box [lo, hi] is one of other coordinates x, q = T x (the force
    coordinates of :func:`force_map`: x in N), the support forces are C2 U T x + J, and
    ``q_box`` = (q_lo, q_hi) cuts the region further to q_lo <= T x <= q_hi: still a convex
    polytope about x = 0.

    Returns
    -------
    tetrahedra : (k, 4, 3) ndarray or None
        None when the region cannot be built (x = 0 not strictly inside, or degenerate).
    volumes : (k,) ndarray or None
        Their volumes (units of x cubed: m^3 for planning coordinates).
    """
    if np.any(space.J <= 0) or np.any(lo >= 0) or np.any(hi <= 0):
        return None, None
    scale = float(np.max(hi - lo))
    S = space.C2 @ space.U  # support forces per unit q (N/m)
    if basis is None:
        A = np.vstack([np.eye(3), -np.eye(3), -S * scale])  # rows: A x + b <= 0, with q = scale x
        b = np.concatenate([-hi / scale, lo / scale, -space.J])
    else:
        q_lo, q_hi = q_box
        if np.any(q_lo >= 0) or np.any(q_hi <= 0):
            return None, None
        T = np.asarray(basis, float)
        # rows: x in [lo, hi], q = T x in [q_lo, q_hi] (each row scaled to the q box), both supports push
        qs = np.maximum(q_hi, -q_lo)
        A = np.vstack([np.eye(3), -np.eye(3), T * scale / qs[:, None], -T * scale / qs[:, None], -S @ T * scale])
        b = np.concatenate([-hi / scale, lo / scale, -q_hi / qs, q_lo / qs, -space.J])
    norm = np.linalg.norm(A, axis=1)
    try:
        hs = HalfspaceIntersection(np.column_stack([A, b]) / norm[:, None], np.zeros(3))
        hull = ConvexHull(hs.intersections)
    except (QhullError, ValueError):
        return None, None
    pts = hull.points * scale
    centre = pts[hull.vertices].mean(axis=0)
    tets = np.concatenate([np.broadcast_to(centre, (len(hull.simplices), 1, 3)), pts[hull.simplices]], axis=1)
    edges = tets[:, 1:] - tets[:, :1]
    volumes = np.abs(np.linalg.det(edges)) / 6.0
    keep = volumes > 1e-12 * volumes.sum()
    if not keep.any():
        return None, None
    return tets[keep], volumes[keep]


#: space -> {box: support_polytope(space, box)}, for as long as the space lives
_POLYTOPES: WeakKeyDictionary = WeakKeyDictionary()


class VulnerabilitySampler:
    """Rejection sampler whose vulnerability D = (|theta_3|, |theta_4|) / atan(mu) follows a
    normal of mean ``mean`` and deviation ``sigma`` truncated to [0, 1]^2 (eq. 24).

    The sampling region is a box around the segment from the start to the goal (centre
    q*/2, half-width ``scale`` |q*| per axis). A state there is kept with probability
    exp(-|D - e|^2 / (2 sigma^2)) when both forces push and lie in the (un-narrowed) friction
    cone and the supports push, i.e. D in [0, 1]^2; otherwise it is rejected. After
    ``max_rejections`` rejected candidates in a row the next candidate is returned as is.

    Candidates are drawn uniformly from the part of the box where both supports push: a
    convex polytope (the box cut by the two support half-spaces, eq. 19), split into
    tetrahedra. The kept states are distributed exactly as with candidates from the whole
    box (the weight vanishes outside the polytope), and far fewer candidates are wasted at
    placements where the supports let go over most of the box. Only the
    fallbacks differ: they too push on the table, and they are rarer (runs of rejections are).

    Candidates are drawn and judged in batches (``batch`` first, then twice as many each time,
    up to 16 ``batch``) and served in order, so one call of :meth:`weight` serves many
    samples; the stream depends only on the generator, not on how many samples each call
    (:meth:`take`) asks for.

    ``coordinates = "force"`` ([planner] coordinates): samples live in the force coordinates
    z = A q of :func:`force_map` (N) and are drawn uniformly from the force box (centre z*/2,
    half-width ``scale`` |z*|) cut to the displacements |q_i| <= 2 ``scale`` |q*| (which hold
    the displacement sampling box; with the default 1.5, the certifier's box |q_i| <= 3 |q*|)
    and to where both supports push; the weight is that of q = A^-1 z. :attr:`basis` is
    A^-1 (None in displacement coordinates), :attr:`lo`, :attr:`hi` the box in the sampler's
    coordinates.
    """

    def __init__(self, space: HollowCSpace, q_goal: np.ndarray, scale: float, sigma: float, mean: float,
                 max_rejections: int = 200, batch: int = 1024, coordinates: str = "displacement"):
        self.space = space
        self.U = space.U
        self.coordinates = coordinates
        self.basis = self.q_box = None
        if coordinates == "force":
            A = force_map(space)
            self.basis = np.linalg.inv(A)
            A = force_map(space)
            self.basis = np.linalg.inv(A)
            self.lo, self.hi = sampling_box(A @ q_goal, scale)
            half = 2.0 * scale * float(np.linalg.norm(q_goal))
            self.q_box = (np.full(3, -half), np.full(3, half))
        elif coordinates == "displacement":
            self.lo, self.hi = sampling_box(q_goal, scale)
        else:
            raise ValueError(f"unknown coordinates {coordinates!r}")
        self.sigma, self.mean = sigma, mean
        self.max_rejections, self.batch = max_rejections, batch
        self.drawn = self.fallbacks = self.refills = 0
        self._q = np.empty((0, len(self.lo)))  # candidates not yet decided
        self._ok = np.empty(0, bool)
        self._served = np.empty((0, len(self.lo)))  # decided samples, served from _pos on
        self._pos = 0
        self._polytope = None

    @property
    def tetrahedra(self):
        """The tetrahedra of :func:`support_polytope` (built on first use), or None."""
        if self._polytope is None:  # shared by every sampler of this space and box (a sweep's trials)
            cache = _POLYTOPES.setdefault(self.space, {})
            key = (self.coordinates, self.lo.tobytes(), self.hi.tobytes())
            if key not in cache:
                cache[key] = support_polytope(self.space, self.lo, self.hi, self.basis, self.q_box)
            self._polytope = cache[key]
        return self._polytope[0]

    @property
    def volumes(self):
        """Their volumes (m^3), or None."""
        return self._polytope[1] if self.tetrahedra is not None else None

    def candidates(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` states uniform in the box where both supports push, (n, 3), in the sampler's coordinates."""
        if self.tetrahedra is None:  # fall back to the whole box (in force coordinates: the image of q's box)
            if self.basis is None:
                return self.lo + (self.hi - self.lo) * rng.random((n, len(self.lo)))
            q_lo, q_hi = self.q_box
            return np.linalg.solve(self.basis, (q_lo + (q_hi - q_lo) * rng.random((n, 3))).T).T
        if not hasattr(self, "_table"):
            self._cum = np.cumsum(self.volumes)
            v = self.tetrahedra  # (k, 4, 3): corner v0 and edges v1 - v0, v2 - v0, v3 - v0 as 12 rows
            self._table = np.ascontiguousarray(np.concatenate([v[:, :1], v[:, 1:] - v[:, :1]], axis=1)
                                               .reshape(len(v), 12).T)
        x = self._cum[-1] * rng.random(n)
        tet = np.zeros(n, np.intp)
        for edge in self._cum[:-1]:  # a handful of tetrahedra: comparisons beat searchsorted
            tet += x >= edge
        # uniform in a tetrahedron: the spacings of three sorted uniforms are its barycentric weights
        a, b, c = rng.random((3, n))
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        mid = a + b + c - lo - hi
        T = np.take(self._table, tet, axis=1)  # (12, n)
        out = T[0:3] + T[3:6] * lo + T[6:9] * (mid - lo) + T[9:12] * (hi - mid)  # (3, n)
        return out.T

    def weight(self, psi: np.ndarray) -> np.ndarray:
        """Acceptance probability of states (n, 4), zero outside D in [0, 1]^2.

        Translating both fingers along x changes no force and no normal, so this is
        :meth:`_weight_q` of q = U^T Psi.
        """
        return self._weight_q(np.asarray(psi, float) @ self.U)

    def _weight_q(self, q: np.ndarray) -> np.ndarray:
        """:meth:`weight` of states in planning coordinates, (n, 3) -> (n,), the sampler's hot loop.

        Screened in order of cost: the support forces, then pushing forces inside the cone
        (|f x a| <= mu f.a, with a little slack), and only the survivors get atan2 and exp.
        Forces, normals and supports come from the validator's :class:`SegmentModel`
        products, on contiguous rows of the transposed arrays.
        """
        sp_ = self.space
        w = np.zeros(len(q))
        if sp_.mu <= 0:
            return w
        if not hasattr(self, "_segment_model"):
            self._segment_model = SegmentModel.of(sp_)
        m = self._segment_model
        A = m.M @ q.T  # (8, n): f_1, f_2, L_1 Psi, L_2 Psi
        S = m.S @ q.T  # support forces / W, less those at rest
        n = sp_.n
        dot, crs = [], []
        ok = (S[0] >= -m.s0[0]) & (S[1] >= -m.s0[1])
        for i in range(2):
            fx, fy, ax, ay = A[2 * i], A[2 * i + 1], A[4 + 2 * i] + n[i, 0], A[5 + 2 * i] + n[i, 1]
            d, c = fx * ax + fy * ay, fx * ay - fy * ax
            ok &= (d >= 0) & (np.abs(c) <= sp_.mu * d * (1 + 1e-6) + 1e-300)
            dot.append(d)
            crs.append(c)
        rows = np.flatnonzero(ok)
        D = np.abs(np.arctan2(np.stack([c[rows] for c in crs], -1), np.stack([d[rows] for d in dot], -1))) / np.arctan(sp_.mu)
        inside = np.all(D <= 1.0, axis=-1)
        w[rows[inside]] = np.exp(-np.sum((D[inside] - self.mean) ** 2, axis=-1) / (2 * self.sigma**2))
        return w

    def _refill(self, rng: np.random.Generator) -> None:
        """Draw and judge a batch; decide which of the undecided candidates are served.

        From the last served candidate s, the next one served is the first accepted
        candidate within the next ``max_rejections + 1``, else (a full run of rejections)
        candidate s + max_rejections + 1 as is. Candidates after the last decision wait for
        the next batch.
        """
        n = min(self.batch << self.refills, 16 * self.batch)  # every batch twice the last, up to 16 times the first
        q = self.candidates(rng, n)
        u = rng.random(n)
        self._q = np.vstack([self._q, q])
        self._ok = np.concatenate([self._ok, u < self._weight_q(q if self.basis is None else q @ self.basis.T)])
        self.drawn += n
        self.refills += 1
        run = self.max_rejections + 1
        accepted = np.flatnonzero(self._ok)
        prev = np.concatenate([[-1], accepted])  # the last served before each accepted one, and the tail's
        gaps = np.append(accepted, len(self._ok)) - prev - 1  # rejections in a row after each
        count = gaps // run  # fallbacks in each gap: every run-th candidate
        first = np.repeat(np.cumsum(count) - count, count)
        fallbacks = np.repeat(prev, count) + run * (np.arange(count.sum()) - first + 1)
        self.fallbacks += len(fallbacks)
        served = np.sort(np.concatenate([accepted, fallbacks]))
        s = int(served[-1]) if len(served) else -1
        self._served = np.vstack([self._served[self._pos:], self._q[served]])
        self._pos = 0
        self._q, self._ok = self._q[s + 1 :], self._ok[s + 1 :]

    def take(self, rng: np.random.Generator, k: int) -> np.ndarray:
        """The next ``k`` samples, (k, 3): the same as ``k`` calls."""
        while len(self._served) - self._pos < k:
            self._refill(rng)
        out = self._served[self._pos : self._pos + k]
        self._pos += k
        return out

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        return self.take(rng, 1)[0]


@dataclass
class PathResult:
    """A planned path for a hollow object, in Psi coordinates (m).

    Attributes
    ----------
    success : bool
    rrt_path : (k, 4) ndarray
        The planner's states, the start first and the goal last.
    path : (j, 4) ndarray
        After post-processing, a subsequence of ``rrt_path``.
    sequential_path : (i, 4) ndarray
        The paper's sequential drop, for comparison.
    iterations, segment_tests, tree_size : int
    """

    success: bool
    rrt_path: np.ndarray
    path: np.ndarray
    sequential_path: np.ndarray
    iterations: int
    segment_tests: int
    tree_size: int
    tree: np.ndarray = field(repr=False)
    parents: np.ndarray = field(repr=False)


def plan_path(space: HollowCSpace, goal_psi: np.ndarray, options, rng: np.random.Generator,
              progress=None, lookahead: int = RRTOptions.lookahead, validator=None) -> PathResult:
    """Plan from Psi = 0 to ``goal_psi`` with the RRT, then remove turns.

    ``options`` is a :class:`~fingerlift.scenario.PlannerSpec`; ``lookahead`` is
    :attr:`RRTOptions.lookahead` (the path does not depend on it).

    With ``options.coordinates == "force"`` the tree grows in the force coordinates z = A q of
    :func:`force_map`: the sampler draws there (:class:`VulnerabilitySampler`), nearest states
    and the step (``step`` |z*|) are measured there, and every motion is mapped back to q and
    certified by the same exact test (:class:`MappedMotionValidator`). At rest the valid motions
    form a cone that is thin in q and wide in z, so trees that cannot leave rest in q can in z.
    The path, the tree and the post-processing are in q (Psi) as always.

    ``validator``: the motion validator (default :class:`HollowMotionValidator` of ``space``;
    ``[mechanics] table = "nodes"`` passes :class:`~fingerlift.hollow.table.TableMotionValidator`,
    the sampler still weighting by ``space``).
    """
    U = space.U
    q_goal = U.T @ goal_psi
    coordinates = getattr(options, "coordinates", "displacement")
    validator = HollowMotionValidator(space) if validator is None else validator
    sampler = VulnerabilitySampler(space, q_goal, options.sample_scale, options.sigma, options.mean,
                                   options.max_rejections, coordinates=coordinates)
    if coordinates == "force":  # the tree lives in z = A q; every motion is certified in q
        x_goal = force_map(space) @ q_goal
        extender = MappedMotionValidator(validator, sampler.basis, x_goal, q_goal)
        to_q = extender.to_q_many
    else:
        x_goal, extender, to_q = q_goal, validator, None
    ropts = RRTOptions.from_spec(options, float(np.linalg.norm(x_goal)), lookahead=lookahead)
    # the valid motions from rest form a cone that uniform samples rarely hit: aim the first
    # extension along its most interior ray
    first = []
    if validator.extend(None, np.zeros(3), q_goal)[0] < 1.0:  # (else the RRT's first test succeeds)
        q0, margin = space.start_cone()
        if margin > space.rtol and to_q is None:
            first = [q0 * ropts.step]
        elif margin > space.rtol:  # the same target, in force coordinates
            first = [force_map(space) @ (q0 * (options.step * float(np.linalg.norm(q_goal))))]
    res: RRTResult = rrt(np.zeros(3), x_goal, sampler, extender, rng, ropts, progress=progress,
                         first_targets=first)
    tree = res.tree if to_q is None else to_q(res.tree)
    if not res.success:
        empty = np.empty((0, 4))
        return PathResult(False, empty, empty, empty, res.iterations, res.extensions + validator.tests, len(res.tree),
                          tree @ U.T, res.parents)
    qs = res.path if to_q is None else to_q(res.path)
    rrt_path, path, seq = finish_path(qs, goal_psi, U, validator.valid, options.postprocess)
    return PathResult(True, rrt_path, path, seq, res.iterations, res.extensions + validator.tests, len(res.tree),
                      tree @ U.T, res.parents)


def finish_path(qs: np.ndarray, goal_psi: np.ndarray, U: np.ndarray | None, valid: SegmentTest,
                postprocess: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The post-processing tail of every path, the backends' and the certifier's witnesses:
    turn removal (Section III-D) and Psi coordinates.

    Parameters
    ----------
    qs : (k, 3) ndarray
        The path in planning coordinates (or, with ``U`` None, (k, 4) in Psi), rest first and
        the goal last.
    goal_psi : (4,) ndarray
        The goal Psi* (m); the path's end points are set to exactly 0 and Psi* (not their
        round trip through q).
    U : (4, 3) ndarray or None
        Psi = U q; None when ``qs`` is in Psi already.
    valid : SegmentTest
        The exact segment test in the coordinates of ``qs``.
    postprocess : str
        ``"min-turn"`` (:func:`~fingerlift.planning.postprocess.minimum_turns`) or ``"sequential"``
        (the paper's :func:`~fingerlift.planning.postprocess.sequential_drop`).

    Returns
    -------
    rrt_path, path, sequential_path : ndarrays (., 4)
        The planner's states, the post-processed subsequence, and the sequential drop's.
    """
    seq = sequential_drop(qs, valid)
    chosen = minimum_turns(qs, valid) if postprocess == "min-turn" else seq
    rrt_path = qs @ U.T if U is not None else np.array(qs, float)
    rrt_path[0] = 0.0
    rrt_path[-1] = goal_psi
    return rrt_path, rrt_path[chosen], rrt_path[seq]
