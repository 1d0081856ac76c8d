"""The generic RRT, on toy problems with known answers (its paths' post-processing: test_postprocess.py)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerlift.planning.rrt import RRTOptions, rrt


class WallWithGap:
    """The unit square with a wall at x = 0.5 except for a gap 0.45 < y < 0.55."""

    def __init__(self):
        self.calls = 0

    def blocked(self, a, b):
        if (a[0] - 0.5) * (b[0] - 0.5) > 0:
            return False
        if a[0] == b[0]:
            return abs(a[0] - 0.5) < 1e-15 and not (0.45 < a[1] < 0.55)
        t = (0.5 - a[0]) / (b[0] - a[0])
        y = a[1] + t * (b[1] - a[1])
        return not (0.45 < y < 0.55)

    def extend(self, payload, a, b):
        self.calls += 1
        if not self.blocked(a, b):
            return 1.0, (payload or 0) + 1
        t = (0.5 - a[0]) / (b[0] - a[0])
        return 0.9 * t, (payload or 0) + 1


def test_rrt_finds_the_gap_and_every_tree_edge_is_valid():
    world = WallWithGap()
    sampler = lambda rng: rng.uniform(0, 1, 2)  # noqa: E731
    res = rrt(np.array([0.1, 0.9]), np.array([0.9, 0.8]), sampler, world, np.random.default_rng(0),
              RRTOptions(max_iterations=5000, goal_bias=0.05, step=0.1), start_payload=0)
    assert res.success
    assert np.allclose(res.path[0], [0.1, 0.9]) and np.allclose(res.path[-1], [0.9, 0.8])
    for i in range(1, len(res.tree)):
        assert not world.blocked(res.tree[res.parents[i]], res.tree[i])
    for a, b in zip(res.path[:-1], res.path[1:]):
        assert not world.blocked(a, b)
    # payloads travel along edges: each path state's payload counts the extensions to it
    assert res.payloads[0] == 0 and all(p > 0 for p in res.payloads[1:])


def test_rrt_is_reproducible_and_seed_dependent():
    def run(seed):
        return rrt(np.array([0.1, 0.9]), np.array([0.9, 0.8]), lambda r: r.uniform(0, 1, 2), WallWithGap(),
                   np.random.default_rng(seed), RRTOptions(max_iterations=5000, step=0.1))

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a.path, b.path) and a.iterations == b.iterations
    assert not (len(a.path) == len(c.path) and np.array_equal(a.path, c.path))


def test_rrt_reports_failure_within_budget():
    class Nothing:
        def extend(self, payload, a, b):
            return 0.0, None

    res = rrt(np.zeros(2), np.ones(2), lambda r: r.uniform(0, 1, 2), Nothing(), np.random.default_rng(0),
              RRTOptions(max_iterations=50))
    assert not res.success and res.iterations == 50 and len(res.path) == 0


class Corridor:
    """Payload-free extender in a thin L-shaped corridor of the unit square (along y = 0.5,
    then up x = 0.7), with the batched query ``extend_many`` computed by the same code as
    ``extend``."""

    def fraction(self, a, b):
        for t in np.linspace(0.0, 1.0, 33):
            p = a + t * (b - a)
            if not ((abs(p[1] - 0.5) < 0.03 and p[0] < 0.73) or (abs(p[0] - 0.7) < 0.03 and p[1] > 0.47)):
                return 0.9 * max(t - 1 / 32, 0.0)
        return 1.0

    def extend(self, payload, a, b):
        return self.fraction(a, b), None

    def extend_many(self, a, b):
        return np.array([self.fraction(x, y) for x, y in zip(a, b)])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from([2, 7, 64, 256]))
def test_batched_speculation_grows_the_very_tree_of_the_sequential_loop(seed, batch):
    """Judging targets ahead of time against a tree that then grows must not change anything."""
    def run(b):
        sampler = lambda r: r.uniform(0, 1, 2)  # noqa: E731
        opts = RRTOptions(max_iterations=400, goal_bias=0.05, step=0.05, lookahead=b)
        progress = []
        res = rrt(np.array([0.05, 0.5]), np.array([0.7, 0.9]), sampler, Corridor(),
                  np.random.default_rng(seed), opts, progress=progress.append, first_targets=[np.array([0.1, 0.5])])
        return res, progress

    (a, pa), (b, pb) = run(1), run(batch)
    assert (a.success, a.iterations, a.extensions) == (b.success, b.iterations, b.extensions)
    assert np.array_equal(a.tree, b.tree) and np.array_equal(a.parents, b.parents)
    assert np.array_equal(a.path, b.path) and pa == pb
    assert len(a.tree) > 5  # the tree really grew (so speculation was cut short and redone)


def test_rrt_with_every_target_the_goal():
    """goal_bias = 1 (allowed by [planner]): blocks of targets without a single sample."""
    class Half:
        def extend(self, payload, a, b):
            return 0.5, None

        def extend_many(self, a, b):
            return np.full(len(a), 0.5)

    for ext in (Half(), WallWithGap()):
        res = rrt(np.zeros(2), np.ones(2), lambda r: r.uniform(0, 1, 2), ext, np.random.default_rng(0),
                  RRTOptions(max_iterations=40, goal_bias=1.0, step=0.1))
        assert res.iterations <= 40 and len(res.tree) > 1


class Lattice:
    """Targets on a coarse lattice reached exactly (so distances tie), a wall with a gap."""

    def __init__(self):
        self.wall = WallWithGap()

    def extend(self, payload, a, b):
        return (0.0 if self.wall.blocked(a, b) else 1.0), None

    def extend_many(self, a, b):
        return np.array([self.extend(None, x, y)[0] for x, y in zip(a, b)])


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from([2, 3, 16, 256]), st.sampled_from([7, 300]),
       st.sampled_from([0.0, 0.3]))
def test_speculation_on_ties_budgets_mid_batch_and_late_successes(seed, lookahead, budget, bias):
    """The speculating loop against the plain one where nearest states tie (lattice targets), the
    budget ends inside a batch, and (corridor, small steps) the goal is reached after 256 iterations."""
    lattice = lambda r: np.round(r.uniform(0, 1, 2) * 8) / 8  # noqa: E731
    for sampler, ext, goal, step in ((lattice, Lattice(), np.array([0.875, 0.875]), 2.0),
                                     (lambda r: r.uniform(0, 1, 2), Corridor(), np.array([0.7, 0.9]), 0.012)):
        runs = []
        for b in (1, lookahead):
            marks = []
            runs.append((rrt(np.array([0.125, 0.5]) if step > 1 else np.array([0.05, 0.5]), goal, sampler, ext,
                             np.random.default_rng(seed), RRTOptions(max_iterations=budget if step > 1 else 1500,
                                                                     goal_bias=bias, step=step, lookahead=b),
                             progress=marks.append), marks))
        (a, ma), (c, mc) = runs
        assert (a.success, a.iterations, a.extensions) == (c.success, c.iterations, c.extensions)
        assert np.array_equal(a.tree, c.tree) and np.array_equal(a.parents, c.parents) and ma == mc
