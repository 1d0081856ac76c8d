"""A rapidly-exploring random tree (Section III-D), generic over the state space.

The planner knows nothing of mechanics. It talks to two objects, in the manner of OMPL:

* a *sampler*, ``sampler(rng) -> state``, that proposes targets (for hollow objects the
  vulnerability-weighted rejection sampler of eq. (24));
* an *extender* (OMPL's motion validator), ``extender.extend(payload, a, b) -> (t, payload_t)``,
  that certifies the straight motion from state ``a`` towards ``b`` and returns the largest
  fraction ``t`` in [0, 1] it certifies together with whatever the edge carries to its end
  (nothing for rings; the frictional contact state for solids, whose edges depend on the
  path taken).

Randomness comes only from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np


@dataclass(frozen=True)
class RRTOptions:
    """Options of :func:`rrt`.

    Attributes
    ----------
    max_iterations : int
        Samples drawn before giving up.
    goal_bias : float
        Probability that a sample is the goal itself.
    step : float
        Longest edge, in the units of the state space.
    min_progress : float
        Shortest edge worth adding, in the units of the state space.
    """

    max_iterations: int = 20000
    goal_bias: float = 0.1
    step: float = 1.0
    min_progress: float = 1e-6


@dataclass
class RRTResult:
    """Outcome of :func:`rrt`.

    Attributes
    ----------
    success : bool
        Whether the goal was reached.
    path : (k, d) ndarray
        States from the start to the goal (empty when unsuccessful).
    payloads : list
        The extender's payload at every path state.
    iterations : int
        Samples drawn.
    extensions : int
        Calls of the extender (segment tests).
    tree : (N, d) ndarray
        Every state of the tree, the start first.
    parents : (N,) int ndarray
        Parent of each tree state (-1 for the start).
    """

    success: bool
    path: np.ndarray
    payloads: list
    iterations: int
    extensions: int
    tree: np.ndarray
    parents: np.ndarray
    extra: dict = field(default_factory=dict)


def rrt(
    start: np.ndarray,
    goal: np.ndarray,
    sampler: Callable[[np.random.Generator], np.ndarray],
    extender: Any,
    rng: np.random.Generator,
    options: RRTOptions = RRTOptions(),
    start_payload: Any = None,
    progress: Callable[[int], None] | None = None,
    first_targets: list | None = None,
) -> RRTResult:
    """Grow a tree from ``start`` until an edge reaches ``goal`` or the budget runs out.

    Each iteration draws a target (the goal with probability ``goal_bias``), steers from
    the nearest tree state towards it by at most ``step``, and adds the part of that
    motion the extender certifies. Every new state then tries a direct edge to the goal.
    ``first_targets`` are used, in order, as the targets of the first iterations.
    """
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    d = len(start)
    cap = 1024
    tree = np.empty((cap, d))
    tree[0] = start
    parents = [-1]
    payloads = [start_payload]
    size = 1
    extensions = 0

    def path_to(i: int) -> tuple[np.ndarray, list]:
        chain = []
        while i >= 0:
            chain.append(i)
            i = parents[i]
        chain.reverse()
        return tree[chain].copy(), [payloads[j] for j in chain]

    def add(state, parent, payload) -> int:
        nonlocal tree, size
        if size == len(tree):
            tree = np.vstack([tree, np.empty_like(tree)])
        tree[size] = state
        parents.append(parent)
        payloads.append(payload)
        size += 1
        return size - 1

    # the start itself may see the goal
    t, pay = extender.extend(start_payload, start, goal)
    extensions += 1
    if t >= 1.0:
        g = add(goal, 0, pay)
        p, pl = path_to(g)
        return RRTResult(True, p, pl, 0, extensions, tree[:size].copy(), np.array(parents))

    for it in range(1, options.max_iterations + 1):
        if progress is not None and it % 256 == 0:
            progress(it)
        if first_targets and it <= len(first_targets):
            target = np.asarray(first_targets[it - 1], float)
        else:
            target = goal if rng.random() < options.goal_bias else np.asarray(sampler(rng), float)
        diff = tree[:size] - target
        near = int(np.argmin(np.einsum("ij,ij->i", diff, diff)))
        q = tree[near]
        delta = target - q
        dist = float(np.linalg.norm(delta))
        if dist <= options.min_progress:
            continue
        if dist > options.step:
            delta *= options.step / dist
            dist = options.step
        t, pay = extender.extend(payloads[near], q, q + delta)
        extensions += 1
        if t * dist < options.min_progress:
            continue
        new = add(q + t * delta, near, pay)
        tg, pg = extender.extend(pay, tree[new], goal)
        extensions += 1
        if tg >= 1.0:
            g = add(goal, new, pg)
            p, pl = path_to(g)
            return RRTResult(True, p, pl, it, extensions, tree[:size].copy(), np.array(parents))
    return RRTResult(False, np.empty((0, d)), [], options.max_iterations, extensions, tree[:size].copy(), np.array(parents))
