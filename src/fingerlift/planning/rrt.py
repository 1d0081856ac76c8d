"""A rapidly-exploring random tree (Section III-D), generic over the state space.

The planner knows nothing of mechanics. It talks to two objects, in the manner of OMPL:

* a *sampler*, ``sampler(rng) -> state``, that proposes targets (for hollow objects the
  vulnerability-weighted rejection sampler of eq. (24)); a sampler may also offer
  ``sampler.take(rng, k) -> (k, d)``, the next ``k`` states of the same stream at once;
* an *extender* (OMPL's motion validator), ``extender.extend(payload, a, b) -> (t, payload_t)``,
  that certifies the straight motion from state ``a`` towards ``b`` and returns the largest
  fraction ``t`` in [0, 1] it certifies together with whatever the edge carries to its end
  (nothing for rings; the frictional contact state for solids, whose edges depend on the
  path taken). An extender without payloads may also offer ``extender.extend_many(a, b) ->
  t``, the same fractions for many motions (k, d) -> (k,), equal to ``extend``'s bit for bit.

Speculation. With ``extend_many`` the tree judges the next ``lookahead`` targets at once
against the tree as it stands, then walks through them in order. A target whose motion adds
no state changes nothing, so its verdict stands. When one adds a state, the later targets
that now lie strictly nearer to the new state than to their nearest one take it as their
nearest and are steered and judged again when their turn comes; the others keep their
verdicts, which are what the one-at-a-time loop would compute. The new states' direct tries at the goal are made together at the end of
the batch, and the tree is cut back to the first success. The result is identical to the
one-at-a-time RRT (same tree, same path, same counts, tested) whatever ``lookahead`` is;
only the time differs.

Randomness comes only from the ``numpy.random.Generator`` passed in: the goal-bias coins and
the sampler draw from two generators spawned from it, so either stream can be drawn ahead
in blocks without changing the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

#: Most goal-bias coins (and samples) drawn per block.
COIN_BLOCK = 1024
#: Largest number of (target, tree state) distances computed at once.
MAX_DISTANCES = 1 << 20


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
    lookahead : int
        Most targets judged at once by an extender with ``extend_many`` (the result does
        not depend on it; 1 is the plain one-at-a-time loop).
    """

    max_iterations: int = 20000
    goal_bias: float = 0.1
    step: float = 1.0
    min_progress: float = 1e-6
    lookahead: int = 256

    @classmethod
    def from_spec(cls, spec, scale: float, max_iterations: int | None = None, **over) -> "RRTOptions":
        """The options of a scenario's ``[planner]`` section (a PlannerSpec) for a problem of size
        ``scale`` (|goal| in the state space's units): ``step`` is relative to it there, and the
        shortest edge worth adding is 1e-6 of it. ``max_iterations`` overrides the spec's budget."""
        budget = spec.max_iterations if max_iterations is None else max_iterations
        return cls(max_iterations=int(budget), goal_bias=spec.goal_bias, step=spec.step * scale,
                   min_progress=1e-6 * scale, **over)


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
        Calls of the extender (segment tests), as the one-at-a-time loop makes them.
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


class TargetStream:
    """The RRT's targets, iteration by iteration: ``first`` ones, then the goal with
    probability ``goal_bias`` and otherwise a sample. Targets can be looked at ahead
    (:meth:`peek`) and are used up with :meth:`consume`."""

    def __init__(self, goal, sampler, rng: np.random.Generator, goal_bias: float, first=None):
        self.goal = goal
        self.sampler = sampler
        self.coin_rng, self.sample_rng = rng.spawn(2)
        self.goal_bias = goal_bias
        self._take = getattr(sampler, "take", None)
        self._ahead = [np.asarray(t, float) for t in (first or [])]
        self._buf = np.empty((0, len(goal)))
        self._made = 0

    def _sample(self, k: int) -> np.ndarray:
        d = len(self.goal)
        if k == 0:  # a block of goal coins only
            return np.empty((0, d))
        if self._take is not None:
            return np.asarray(self._take(self.sample_rng, k), float).reshape(k, d)
        return np.array([np.asarray(self.sampler(self.sample_rng), float) for _ in range(k)]).reshape(k, d)

    def peek(self, k: int) -> np.ndarray:
        """The next ``k`` targets, shape (k, d), without using them up."""
        while len(self._ahead) + len(self._buf) < k:
            # blocks grow (16, 32, ... COIN_BLOCK): a quick success draws few samples. The
            # targets do not depend on the block sizes: neither generator's stream does.
            size = max(k - len(self._ahead) - len(self._buf), min(COIN_BLOCK, max(16, self._made)))
            self._made += size
            coins = self.coin_rng.random(size) < self.goal_bias
            block = np.empty((size, len(self.goal)))
            block[coins] = self.goal
            block[~coins] = self._sample(int((~coins).sum()))
            self._buf = np.vstack([self._buf, block])
        if not self._ahead:
            return self._buf[:k]
        return np.vstack([np.array(self._ahead), self._buf[: max(0, k - len(self._ahead))]])[:k]

    def consume(self, k: int) -> None:
        n = min(k, len(self._ahead))
        del self._ahead[:n]
        self._buf = self._buf[k - n :]


def _squared_distances(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """|target - point|^2 for every pair, (b, N), summed coordinate by coordinate, so each
    distance is the same float whatever the batch it comes in."""
    diff = targets[:, None, 0] - points[None, :, 0]
    d2 = diff * diff
    for k in range(1, points.shape[1]):
        diff = targets[:, None, k] - points[None, :, k]
        d2 = d2 + diff * diff
    return d2


def _steer(q: np.ndarray, targets: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Motions from ``q`` towards ``targets`` cut to length ``step``: (delta, length)."""
    delta = targets - q
    d2 = delta[:, 0] * delta[:, 0]
    for k in range(1, delta.shape[1]):
        d2 = d2 + delta[:, k] * delta[:, k]
    dist = np.sqrt(d2)
    long = dist > step
    delta[long] *= (step / dist[long])[:, None]
    return delta, np.where(long, step, dist)


def _steer_one(q: list, target: list, step: float) -> tuple[list, float]:
    """:func:`_steer` for one motion in plain floats (the same operations, the same numbers)."""
    delta = [a - b for a, b in zip(target, q)]
    d2 = delta[0] * delta[0]
    for x in delta[1:]:
        d2 = d2 + x * x
    dist = math.sqrt(d2)
    if dist > step:
        f = step / dist
        return [x * f for x in delta], step
    return delta, dist


class _Tree:
    """States, parents and payloads, growing by doubling."""

    def __init__(self, start: np.ndarray, payload: Any):
        self.states = np.empty((1024, len(start)))
        self.states[0] = start
        self.parents, self.payloads, self.size = [-1], [payload], 1

    def add(self, state, parent: int, payload) -> int:
        if self.size == len(self.states):
            self.states = np.vstack([self.states, np.empty_like(self.states)])
        self.states[self.size] = state
        self.parents.append(parent)
        self.payloads.append(payload)
        self.size += 1
        return self.size - 1

    def cut(self, size: int) -> None:
        """Forget every state from index ``size`` on."""
        self.size = size
        del self.parents[size:], self.payloads[size:]

    def path_to(self, i: int) -> tuple[np.ndarray, list]:
        chain = []
        while i >= 0:
            chain.append(i)
            i = self.parents[i]
        chain.reverse()
        return self.states[chain].copy(), [self.payloads[j] for j in chain]

    def result(self, success: bool, iterations: int, extensions: int, end: int | None = None) -> RRTResult:
        path, pays = self.path_to(end) if success else (np.empty((0, self.states.shape[1])), [])
        return RRTResult(success, path, pays, iterations, extensions, self.states[: self.size].copy(),
                         np.array(self.parents))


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
    tree = _Tree(start, start_payload)
    t, pay = extender.extend(start_payload, start, goal)  # the start itself may see the goal
    if t >= 1.0:
        return tree.result(True, 0, 1, tree.add(goal, 0, pay))
    stream = TargetStream(goal, sampler, rng, options.goal_bias, first_targets)
    speculate = hasattr(extender, "extend_many") and options.lookahead > 1 and start_payload is None
    grow = _grow_speculating if speculate else _grow_one_at_a_time
    return grow(tree, goal, stream, extender, options, progress)


def _marks(progress, before: int, after: int) -> None:
    """Report every 256th iteration passed between ``before`` and ``after``."""
    if progress is not None:
        for mark in range((before // 256 + 1) * 256, after + 1, 256):
            progress(mark)


def _grow_one_at_a_time(tree: _Tree, goal, stream: TargetStream, extender, options: RRTOptions, progress) -> RRTResult:
    extensions = 1
    for it in range(1, options.max_iterations + 1):
        _marks(progress, it - 1, it)
        target = stream.peek(1)
        stream.consume(1)
        near = int(np.argmin(_squared_distances(tree.states[: tree.size], target)[0]))
        q = tree.states[near]
        delta, dist = _steer(q, target, options.step)
        if dist[0] <= options.min_progress:
            continue
        t, pay = extender.extend(tree.payloads[near], q, q + delta[0])
        extensions += 1
        if t * dist[0] < options.min_progress:
            continue
        new = tree.add(q + t * delta[0], near, pay)
        tg, pg = extender.extend(pay, tree.states[new], goal)
        extensions += 1
        if tg >= 1.0:
            return tree.result(True, it, extensions, tree.add(goal, new, pg))
    return tree.result(False, options.max_iterations, extensions)


def _grow_speculating(tree: _Tree, goal, stream: TargetStream, extender, options: RRTOptions, progress) -> RRTResult:
    many, step, least = extender.extend_many, options.step, options.min_progress
    extensions, it, size = 1, 0, 1
    while it < options.max_iterations:
        # batches double from 1: a search that succeeds at once draws few targets
        b = max(1, min(size, options.lookahead, options.max_iterations - it, MAX_DISTANCES // tree.size))
        size = 2 * b
        targets = stream.peek(b)
        d2 = _squared_distances(tree.states[: tree.size], targets)
        near = np.argmin(d2, axis=1)
        best = d2[np.arange(b), near]  # each target's distance to its nearest state (squared)
        q = tree.states[near]
        delta, dist = _steer(q, targets, step)
        t = np.zeros(b)
        moving = dist > least
        if moving.any():
            t[moving] = many(q[moving], q[moving] + delta[moving])
        stale = np.zeros(b, bool)
        added = []  # (row, new state), in order
        row = 0
        while True:  # only rows that add a state or must be judged again need a look
            live = np.flatnonzero(stale[row:] | (moving[row:] & (t[row:] * dist[row:] >= least)))
            if len(live) == 0:
                break
            row += int(live[0])
            if stale[row]:  # a state added in this batch is now its nearest: steer and judge again
                stale[row] = False
                q[row] = tree.states[near[row]]
                delta[row], dist[row] = _steer_one(q[row].tolist(), targets[row].tolist(), step)
                moving[row] = dist[row] > least
                t[row] = extender.extend(None, q[row], q[row] + delta[row])[0] if moving[row] else 0.0
            if moving[row] and t[row] * dist[row] >= least:
                new = tree.add(q[row] + t[row] * delta[row], int(near[row]), None)
                added.append((row, new))
                later = slice(row + 1, b)
                d2 = _squared_distances(tree.states[new : new + 1], targets[later])[:, 0]
                closer = d2 < best[later]  # strictly: on a tie the older state stays nearest (argmin's first)
                near[later] = np.where(closer, new, near[later])
                best[later] = np.where(closer, d2, best[later])
                stale[later] |= closer
            row += 1
        counted = extensions + np.cumsum(moving)  # extensions after each row
        extensions = int(counted[-1])
        if added:  # the new states' direct tries at the goal, in order: the first success ends the search
            states = tree.states[[new for _, new in added]]
            reach = many(states, np.broadcast_to(goal, states.shape)) >= 1.0
            if reach.any():
                k = int(np.argmax(reach))
                row, new = added[k]
                tree.cut(new + 1)
                _marks(progress, it, it + row + 1)
                stream.consume(row + 1)
                return tree.result(True, it + row + 1, int(counted[row]) + k + 1, tree.add(goal, new, None))
            extensions += len(added)
        _marks(progress, it, it + b)
        stream.consume(b)
        it += b
    return tree.result(False, options.max_iterations, extensions)
