"""Hollow-object planning with OMPL (``[planner] backend = "ompl"``), for comparison.

The problem handed to OMPL is exactly the one our own RRT solves (:func:`fingerlift.hollow.planner.plan_path`):

* the state space is ``RealVectorStateSpace(3)`` over q, the coordinates of the planning space
  orthogonal to V1 (Psi = U q), bounded by our sampler's box: centre q*/2, half-width
  ``sample_scale * |q*|`` on every axis;
* states are checked by :meth:`HollowCSpace.is_valid` and motions by the exact segment test
  (:func:`fingerlift.hollow.motion.check_segment`, through :class:`~fingerlift.hollow.planner.HollowMotionValidator`),
  so OMPL never discretizes a motion;
* the start is Psi = 0 and the goal the least-work lift-off state Psi*;
* the largest edge is ``step * |q*|`` (RRT, RRTConnect, RRT*) and the goal bias ``goal_bias``
  (RRT, RRT*);
* the found path is post-processed with our :func:`~fingerlift.planning.postprocess.minimum_turns` or
  :func:`~fingerlift.planning.postprocess.sequential_drop`, so the outputs compare.

OMPL samples uniformly in the box (it has no equivalent of the paper's vulnerability sampler,
eq. 24). Termination is by iteration count: a termination condition counts its own evaluations
(one per planner iteration) and stops after ``max_iterations`` of them, or as soon as an exact
solution exists (so RRT* and BIT* return their first solution instead of refining it; the
post-processing minimizes turns anyway). No wall-clock limit is involved, so runs are
reproducible.

Randomness: OMPL draws from one process-global seed generator. Before building anything,
:func:`plan_path_ompl` calls ``ompl.util.RNG.setSeed`` with an integer derived deterministically
from the seed (:func:`ompl_seed`); every OMPL random generator created afterwards (the planner's,
the state sampler's) is seeded from that sequence in creation order, so the same seed gives the
same path, also for repeated plans inside one process. (OMPL logs "Random number generation already
started" when the seed is set again; that message is silenced here, as OMPL's progress messages
are while planning.)

OMPL is optional: ``pip install 'fingerlift[ompl]'`` (ompl 2.0.x).
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from ..errors import ScenarioError
from ..planning.protocols import sampling_box
from .cspace import HollowCSpace
from .planner import HollowMotionValidator, PathResult, finish_path

#: The ``[planner] algorithm`` values and the OMPL planners they select.
ALGORITHMS = ("RRT", "RRTConnect", "RRTstar", "BITstar")

MISSING = "OMPL is not installed: pip install 'fingerlift[ompl]'"


def _import_ompl():
    """``(ompl.base, ompl.geometric, ompl.util)``, or a ScenarioError naming the extra to install."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:
        raise ScenarioError(MISSING, key="planner.backend") from None
    return ob, og, ou


def ompl_available() -> bool:
    """Whether the OMPL Python bindings can be imported."""
    try:
        _import_ompl()
    except ScenarioError:
        return False
    return True


def ompl_seed(seed) -> int:
    """OMPL's global seed (an int in [1, 2**31 - 1]; OMPL ignores 0) derived from ``seed``.

    ``seed`` is an int, a :class:`numpy.random.SeedSequence` or a :class:`numpy.random.Generator`.
    Ints and seed sequences map deterministically (the sequence is not advanced); a generator
    is advanced by one draw.
    """
    if isinstance(seed, np.random.Generator):
        word = int(seed.integers(0, 2**32, dtype=np.uint64))
    else:
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
        word = int(ss.generate_state(1, dtype=np.uint32)[0])
    return word % (2**31 - 1) + 1


@contextmanager
def _quiet(ou, level):
    """OMPL's log level set to ``level`` for the duration (its default prints every plan's progress)."""
    previous = ou.getLogLevel()
    ou.setLogLevel(level)
    try:
        yield
    finally:
        ou.setLogLevel(previous)


def _allocate_planner(og, si, algorithm: str, step: float, goal_bias: float):
    if algorithm == "RRT":
        planner = og.RRT(si)
        planner.setRange(step)
        planner.setGoalBias(goal_bias)
    elif algorithm == "RRTConnect":
        planner = og.RRTConnect(si)
        planner.setRange(step)
    elif algorithm == "RRTstar":
        planner = og.RRTstar(si)
        planner.setRange(step)
        planner.setGoalBias(goal_bias)
    elif algorithm == "BITstar":
        planner = og.BITstar(si)
    else:
        raise ScenarioError(f"unknown OMPL algorithm {algorithm!r} (one of {', '.join(ALGORITHMS)})",
                            key="planner.algorithm")
    return planner


def _coords(state) -> list[float]:
    return [state[0], state[1], state[2]]


def _tree(pd) -> tuple[np.ndarray, np.ndarray]:
    """The planner's graph as a tree: states (N, 3) in breadth-first order from the start, and parents.

    RRTConnect's two trees are joined by their connection edge, so a breadth-first search over
    the undirected graph from the start reaches both; vertices it cannot reach are left out.
    """
    n = pd.numVertices()
    neighbours = [[] for _ in range(n)]
    for i in range(n):
        for j in pd.getEdges(i):
            neighbours[i].append(int(j))
            neighbours[int(j)].append(i)
    root = pd.getStartIndex(0) if pd.numStartVertices() else 0
    order, parent_of = [root], {root: -1}
    for i in order:
        for j in neighbours[i]:
            if j not in parent_of:
                parent_of[j] = i
                order.append(j)
    rank = {v: k for k, v in enumerate(order)}
    states = np.array([_coords(pd.getVertex(v).getState()) for v in order]).reshape(len(order), 3)
    parents = np.array([rank[parent_of[v]] if parent_of[v] >= 0 else -1 for v in order], dtype=int)
    return states, parents


def plan_path_ompl(space: HollowCSpace, goal_psi: np.ndarray, options, seed, *, keep_tree: bool = True) -> PathResult:
    """Plan from Psi = 0 to ``goal_psi`` with an OMPL planner, then remove turns as :func:`plan_path` does.

    Parameters
    ----------
    space : HollowCSpace
    goal_psi : (4,) ndarray
        The goal state Psi* (m).
    options : PlannerSpec
        ``algorithm``, ``max_iterations``, ``goal_bias``, ``step``, ``sample_scale`` and
        ``postprocess`` are used (the vulnerability-sampling keys are not: OMPL samples uniformly).
    seed : numpy Generator (or an int or SeedSequence)
        Source of OMPL's process-global seed (:func:`ompl_seed`), drawn from the plan's own
        Generator as every other backend's randomness is.
    keep_tree : bool
        Return the planner's graph in ``tree``/``parents`` (as Psi); otherwise empty arrays
        (``tree_size`` is filled either way).

    Returns
    -------
    PathResult
        ``iterations`` counts the planner's iterations (evaluations of the termination
        condition, at most ``max_iterations``); ``segment_tests`` counts every exact segment
        test, the post-processing's included, as for :func:`plan_path`.

    Raises
    ------
    ScenarioError
        OMPL is not installed (key ``planner.backend``).
    """
    ob, og, ou = _import_ompl()
    algorithm = getattr(options, "algorithm", "RRT")
    if algorithm not in ALGORITHMS:
        raise ScenarioError(f"unknown OMPL algorithm {algorithm!r} (one of {', '.join(ALGORITHMS)})",
                            key="planner.algorithm")
    U = space.U
    goal_psi = np.asarray(goal_psi, float)
    q_goal = U.T @ goal_psi
    scale = float(np.linalg.norm(q_goal))
    lo, hi = sampling_box(q_goal, options.sample_scale)
    validator = HollowMotionValidator(space)
    max_iterations = int(options.max_iterations)

    with _quiet(ou, ou.LOG_NONE):
        ou.RNG.setSeed(ompl_seed(seed))  # before any OMPL object (and its RNG) is created

    with _quiet(ou, ou.LOG_WARN):
        state_space = ob.RealVectorStateSpace(3)
        bounds = ob.RealVectorBounds(3)
        for k in range(3):
            bounds.setLow(k, float(lo[k]))
            bounds.setHigh(k, float(hi[k]))
        state_space.setBounds(bounds)
        si = ob.SpaceInformation(state_space)

        is_valid = space.is_valid

        def state_valid(state) -> bool:
            return bool(is_valid(U @ np.array(_coords(state))))

        class ExactMotionValidator(ob.MotionValidator):
            """OMPL's motion check as our exact segment test (no discretization)."""

            def checkMotion(self, s1, s2) -> bool:  # the planners used here need no lastValid overload
                return validator.valid(np.array(_coords(s1)), np.array(_coords(s2)))

        si.setStateValidityChecker(state_valid)
        motion_validator = ExactMotionValidator(si)
        si.setMotionValidator(motion_validator)
        si.setup()

        start, goal = si.allocState(), si.allocState()
        for k in range(3):
            start[k] = 0.0
            goal[k] = float(q_goal[k])
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(start, goal, 1e-12 * scale)
        if algorithm in ("RRTstar", "BITstar"):
            objective = ob.PathLengthOptimizationObjective(si)
            objective.setCostThreshold(ob.Cost(float("inf")))  # any solution satisfies: stop at the first
            pdef.setOptimizationObjective(objective)

        planner = _allocate_planner(og, si, algorithm, options.step * scale, options.goal_bias)
        planner.setProblemDefinition(pdef)
        planner.setup()

        evaluations = 0
        stop_at_solution = algorithm in ("RRTstar", "BITstar")

        def done() -> bool:
            nonlocal evaluations
            evaluations += 1
            return evaluations > max_iterations or (stop_at_solution and pdef.hasExactSolution())

        planner.solve(ob.PlannerTerminationCondition(done))
        success = bool(pdef.hasExactSolution())
        iterations = min(evaluations, max_iterations)

        tree_q, parents, tree_size = np.empty((0, 3)), np.empty(0, dtype=int), 0
        if algorithm != "BITstar":  # BIT*'s getPlannerData leaks the SpaceInformation (ompl 2.0.1)
            pd = ob.PlannerData(si)
            planner.getPlannerData(pd)
            if keep_tree:
                tree_q, parents = _tree(pd)
                tree_size = len(tree_q)
            else:
                tree_size = int(pd.numVertices())
            del pd
        qs = np.array([_coords(s) for s in pdef.getSolutionPath().getStates()]) if success else None
        del planner, pdef, motion_validator, si, start, goal  # the bindings own and free the states

    tree = tree_q @ U.T
    if not success or qs is None or len(qs) < 2:
        empty = np.empty((0, 4))
        return PathResult(False, empty, empty, empty, iterations, validator.tests, tree_size, tree, parents)
    qs[0], qs[-1] = 0.0, q_goal
    rrt_path, path, seq = finish_path(qs, goal_psi, U, validator.valid, options.postprocess)
    return PathResult(True, rrt_path, path, seq, iterations, validator.tests, tree_size, tree, parents)
