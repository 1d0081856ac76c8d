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
  t``, the same fractions for many motions (k, d) -> (k,), computed row by row exactly as
  ``extend`` does.

Batched speculation (``lookahead``). With ``extend_many`` the tree judges the next several targets against
the tree as it stands, in one call. Until the first of them adds a state the tree does not
change, so those iterations are exactly what the one-at-a-time loop would have done; the
targets after the first addition are judged again against the grown tree. The result is
identical to the sequential RRT (same tree, same path, same counts) whatever the batch size;
only the time differs. When a tree is stuck (most extensions cut back to nothing, as at
placements whose goal the start cannot reach) nearly every iteration is a no-op, and a
batch of hundreds costs about as much as one.

Rounds (``batch``) are the other use of ``extend_many``, and they do change the
planner: a round's targets all steer from the tree as it stood when the round began.

Randomness comes only from the ``numpy.random.Generator`` passed in: the goal-bias coins and
the sampler draw from two generators spawned from it, so either stream can be drawn ahead
in blocks without changing the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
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
        Most targets judged ahead by an extender with ``extend_many`` (exact speculation:
        the result does not depend on it; 1 is the plain one-at-a-time loop).
    batch : int
        Targets per *round*: 1 (the default) is the paper's RRT, each target steering from
        the tree grown by all earlier ones. With k > 1 (an extender with ``extend_many``
        needed) k targets steer from the tree as it stood at the round's start and every
        certified motion is added: a batch RRT, a different random tree that spends about
        a tenth of the time per sample.
    """

    max_iterations: int = 20000
    goal_bias: float = 0.1
    step: float = 1.0
    min_progress: float = 1e-6
    lookahead: int = 256
    batch: int = 1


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
    extra: dict = field(default_factory=dict)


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
        if self._take is not None:
            return np.asarray(self._take(self.sample_rng, k), float).reshape(k, -1)
        return np.array([np.asarray(self.sampler(self.sample_rng), float) for _ in range(k)]).reshape(k, -1)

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


def _nearest(tree: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index of the nearest tree state of every target: (N, d), (b, d) -> (b,).

    Squared distances summed coordinate by coordinate, so a target's distances are the same
    floats whatever the batch it comes in.
    """
    diff = targets[:, None, 0] - tree[None, :, 0]
    d2 = diff * diff
    for k in range(1, tree.shape[1]):
        diff = targets[:, None, k] - tree[None, :, k]
        d2 = d2 + diff * diff
    return np.argmin(d2, axis=1)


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
    tree = np.empty((1024, d))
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

    def done(success: bool, it: int, end: int | None = None) -> RRTResult:
        p, pl = path_to(end) if success else (np.empty((0, d)), [])
        return RRTResult(success, p, pl, it, extensions, tree[:size].copy(), np.array(parents))

    # the start itself may see the goal
    t, pay = extender.extend(start_payload, start, goal)
    extensions += 1
    if t >= 1.0:
        return done(True, 0, add(goal, 0, pay))

    many = getattr(extender, "extend_many", None)
    stream = TargetStream(goal, sampler, rng, options.goal_bias, first_targets)
    if options.batch > 1 and many is None:
        raise ValueError("rounds of targets need an extender with extend_many")
    if options.batch > 1:
        it = 0
        while it < options.max_iterations:
            b = min(options.batch, options.max_iterations - it)
            targets = stream.peek(b)
            stream.consume(b)
            near = _nearest(tree[:size], targets)
            q = tree[near]
            delta, dist = _steer(q, targets, options.step)
            moving = np.flatnonzero(dist > options.min_progress)
            t = many(q[moving], q[moving] + delta[moving]) if len(moving) else np.zeros(0)
            extensions += len(moving)
            keep = t * dist[moving] >= options.min_progress
            grow = moving[keep]  # rows of the round that add a state
            new = q[grow] + t[keep, None] * delta[grow]
            reach = many(new, np.broadcast_to(goal, new.shape)) >= 1.0 if len(new) else np.zeros(0, bool)
            last = int(np.argmax(reach)) if reach.any() else len(new) - 1  # the round ends at a success
            for row in range(last + 1):
                add(new[row], int(near[grow[row]]), None)
            extensions += last + 1
            if progress is not None:
                for mark in range((it // 256 + 1) * 256, it + b + 1, 256):
                    progress(mark)
            if reach.any():
                return done(True, it + int(grow[last]) + 1, add(goal, size - 1, None))
            it += b
        return done(False, options.max_iterations)

    cap = max(1, options.lookahead) if many is not None else 1
    it, b = 0, 1  # iterations used; targets judged in the next batch
    while it < options.max_iterations:
        b = min(b, cap, options.max_iterations - it, max(1, MAX_DISTANCES // size))
        targets = stream.peek(b)
        near = _nearest(tree[:size], targets)
        q = tree[near]
        delta, dist = _steer(q, targets, options.step)
        moving = dist > options.min_progress
        if many is not None:
            t = np.zeros(b)
            if moving.any():
                t[moving] = many(q[moving], q[moving] + delta[moving])
            pays = [None] * b
        else:  # b == 1
            t, pays = np.zeros(1), [None]
            if moving[0]:
                t[0], pays[0] = extender.extend(payloads[near[0]], q[0], q[0] + delta[0])
        grows = np.flatnonzero(moving & (t * dist >= options.min_progress))
        used = b if len(grows) == 0 else int(grows[0]) + 1  # iterations settled by this batch
        extensions += int(moving[:used].sum())
        if progress is not None:
            for mark in range((it // 256 + 1) * 256, it + used + 1, 256):
                progress(mark)
        stream.consume(used)
        it += used
        if len(grows) == 0:
            b = 2 * b  # nothing grew: look further ahead next time
            continue
        i = int(grows[0])
        new = add(q[i] + t[i] * delta[i], int(near[i]), pays[i])
        tg, pg = extender.extend(pays[i], tree[new], goal)
        extensions += 1
        if tg >= 1.0:
            return done(True, it, add(goal, new, pg))
        b = max(1, 2 * used)  # about twice the run of no-ops just seen
    return done(False, options.max_iterations)
