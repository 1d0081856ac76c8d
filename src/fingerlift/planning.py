"""Planning for hollow objects: the sampler and motion validator that drive :func:`~fingerlift.rrt.rrt`.

The tree lives in the 3-D space orthogonal to V1 (translating both fingers along x changes
nothing), with coordinates q and Psi = U q. Samples follow the paper's vulnerability
weighting (eq. 24); edges are certified by the exact segment test.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cspace import HollowCSpace
from .motion import check_segment
from .postprocess import minimum_turns, sequential_drop
from .rrt import RRTOptions, RRTResult, rrt


def start_cone(space: HollowCSpace) -> tuple[np.ndarray, float]:
    """The most interior direction of the C-space's tangent cone at rest.

    At Psi = 0 every finger force vanishes, so along Psi = t U q each cone constraint starts as
    t (A_j . q): valid motions from rest form the polyhedral cone {q : A q >= 0}, often thin.
    Its most interior unit direction maximizes s(q) = min_j A_j . q / |A_j| over |q| = 1. The
    maximizer of this max-min on the sphere has one, two or three constraints equal and
    active, so it is among the rows a_j, the bisectors a_j + a_k and the directions +-(a_j -
    a_k) x (a_j - a_l); all are evaluated at once. s <= 0 means the start is isolated: no
    path, straight or curved, leaves it.

    Returns
    -------
    q : (3,) ndarray
        Unit direction in planning coordinates (Psi = U q).
    margin : float
        s at that direction (the cosine margin of the least-satisfied constraint).
    """
    A = space.constraint_polynomials(np.zeros((3, 4)), space.U.T)[:, :6, 1].T  # (6, 3) linear terms
    norms = np.linalg.norm(A, axis=1)
    A = A[norms > 1e-12 * norms.max()] / norms[norms > 1e-12 * norms.max(), None]
    m = len(A)
    j, k = np.triu_indices(m, 1)
    cands = [A, A[j] + A[k]]
    trip = np.array([(a, b, c) for a in range(m) for b in range(a + 1, m) for c in range(b + 1, m)]).reshape(-1, 3)
    if len(trip):
        ray = np.cross(A[trip[:, 0]] - A[trip[:, 1]], A[trip[:, 0]] - A[trip[:, 2]])
        cands += [ray, -ray]
    q = np.vstack(cands)
    size = np.linalg.norm(q, axis=1)
    q = q[size > 1e-12] / size[size > 1e-12, None]
    scores = (q @ A.T).min(axis=1)
    best = int(np.argmax(scores))
    return q[best], float(scores[best])


class HollowMotionValidator:
    """Certifies straight motions exactly; a failing motion is cut back before its first violation.

    Parameters
    ----------
    space : HollowCSpace
    backoff : float
        Fraction of the certified part of a failing motion that is kept, so that new
        states keep a margin from the boundary of the C-space.
    """

    def __init__(self, space: HollowCSpace, backoff: float = 0.9):
        self.space = space
        self.U = space.U
        self.backoff = backoff
        self.tests = 0

    def valid(self, qa: np.ndarray, qb: np.ndarray) -> bool:
        self.tests += 1
        return check_segment(self.space, self.U @ qa, self.U @ qb).valid

    def extend(self, payload, qa: np.ndarray, qb: np.ndarray):
        self.tests += 1
        chk = check_segment(self.space, self.U @ qa, self.U @ qb)
        return (1.0, None) if chk.valid else (self.backoff * chk.t_exit, None)


class VulnerabilitySampler:
    """Rejection sampler whose vulnerability D = (|theta_3|, |theta_4|) / atan(mu) follows a
    normal of mean ``mean`` and deviation ``sigma`` truncated to [0, 1]^2 (eq. 24).

    Candidates are uniform in a box around the segment from the start to the goal (centre
    q*/2, half-width ``scale`` |q*| per axis). A candidate is kept with probability
    exp(-|D - e|^2 / (2 sigma^2)) when both forces push and lie in the (un-narrowed) friction
    cone and the supports push, i.e. D in [0, 1]^2; otherwise it is rejected. After
    ``max_rejections`` rejected candidates in a row the next candidate is returned as is.

    Candidates are drawn and judged ``batch`` at a time and served in order, so one call of
    :meth:`weight` serves many samples; the stream depends only on the generator.
    """

    def __init__(self, space: HollowCSpace, q_goal: np.ndarray, scale: float, sigma: float, mean: float,
                 max_rejections: int = 200, batch: int = 1024):
        self.space = space
        self.U = space.U
        r = scale * float(np.linalg.norm(q_goal))
        self.lo = q_goal / 2 - r
        self.hi = q_goal / 2 + r
        self.sigma, self.mean = sigma, mean
        self.max_rejections, self.batch = max_rejections, batch
        self.drawn = self.fallbacks = 0
        self._q = np.empty((0, len(self.lo)))
        self._ok = np.empty(0, bool)
        self._pos = 0

    def weight(self, psi: np.ndarray) -> np.ndarray:
        """Acceptance probability of states (..., 4), zero outside D in [0, 1]^2."""
        sp_ = self.space
        dot, crs = sp_.dot_cross(psi)
        D = np.abs(np.arctan2(crs, dot)) / np.arctan(sp_.mu) if sp_.mu > 0 else np.full(dot.shape, np.inf)
        inside = np.all((D <= 1.0) & (dot >= 0), axis=-1) & np.all(sp_.support_forces(psi) >= 0, axis=-1)
        return np.where(inside, np.exp(-np.sum((D - self.mean) ** 2, axis=-1) / (2 * self.sigma**2)), 0.0)

    def _refill(self, rng: np.random.Generator) -> None:
        q = rng.uniform(self.lo, self.hi, size=(self.batch, len(self.lo)))
        u = rng.random(self.batch)
        self._q = np.vstack([self._q[self._pos:], q])
        self._ok = np.concatenate([self._ok[self._pos:], u < self.weight(q @ self.U.T)])
        self._pos = 0
        self.drawn += self.batch

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        while True:
            window = self._ok[self._pos : self._pos + self.max_rejections + 1]
            hits = np.flatnonzero(window)
            if len(hits):
                i = self._pos + hits[0]
                break
            if len(window) == self.max_rejections + 1:  # a full run of rejections: take the next as is
                i = self._pos + self.max_rejections
                self.fallbacks += 1
                break
            self._refill(rng)
        self._pos = i + 1
        return self._q[i]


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
              progress=None) -> PathResult:
    """Plan from Psi = 0 to ``goal_psi`` with the RRT, then remove turns.

    ``options`` is a :class:`~fingerlift.scenario.PlannerSpec`.
    """
    U = space.U
    q_goal = U.T @ goal_psi
    scale = float(np.linalg.norm(q_goal))
    validator = HollowMotionValidator(space)
    sampler = VulnerabilitySampler(space, q_goal, options.sample_scale, options.sigma, options.mean,
                                   options.max_rejections)
    ropts = RRTOptions(max_iterations=options.max_iterations, goal_bias=options.goal_bias,
                       step=options.step * scale, min_progress=1e-6 * scale)
    # the valid motions from rest form a cone that uniform samples rarely hit: aim the first
    # extension along its most interior ray
    q0, margin = start_cone(space)
    first = [q0 * ropts.step] if margin > space.rtol else []
    res: RRTResult = rrt(np.zeros(3), q_goal, sampler, validator, rng, ropts, progress=progress,
                         first_targets=first)
    if not res.success:
        empty = np.empty((0, 4))
        return PathResult(False, empty, empty, empty, res.iterations, validator.tests, len(res.tree),
                          res.tree @ U.T, res.parents)
    qs = res.path
    seq = sequential_drop(qs, validator.valid)
    chosen = minimum_turns(qs, validator.valid) if options.postprocess == "min-turn" else seq
    to_psi = lambda q: q @ U.T  # noqa: E731
    rrt_path = to_psi(qs)
    rrt_path[0] = 0.0
    rrt_path[-1] = goal_psi  # exact end points, not their round trip through q
    return PathResult(True, rrt_path, rrt_path[chosen], rrt_path[seq], res.iterations, validator.tests,
                      len(res.tree), to_psi(res.tree), res.parents)
