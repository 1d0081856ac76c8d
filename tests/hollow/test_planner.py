"""Planning hollow objects end to end: valid paths, reproducibility, reliability."""

import numpy as np
import pytest
from hollow_checker import DirectModel

from fingerlift.hollow.motion import check_segment
from fingerlift.output import dumps
from fingerlift.plan import plan


def is_subsequence(sub, full):
    it = iter(map(tuple, full))
    return all(any(np.allclose(s, f, rtol=0, atol=0) for f in it) for s in map(tuple, sub))


def test_ellipse_plan_is_valid_by_independent_dense_resimulation(ellipse, ellipse_plan):
    p = ellipse_plan
    assert p.feasible
    path = p.path.path
    assert np.array_equal(path[0], np.zeros(4)) and np.array_equal(path[-1], p.goal.psi)
    for a, b in zip(path[:-1], path[1:]):
        assert check_segment(p.space, a, b).valid
    direct = DirectModel(ellipse.build_object(), p.space)
    assert direct.check_path(path, samples=150) == []
    assert direct.check_path(p.path.rrt_path, samples=60) == []


def test_post_processed_paths_are_subsequences_with_fewest_turns(ellipse_plan):
    pr = ellipse_plan.path
    assert is_subsequence(pr.path, pr.rrt_path)
    assert is_subsequence(pr.sequential_path, pr.rrt_path)
    assert len(pr.path) <= len(pr.sequential_path) <= len(pr.rrt_path)


def test_same_seed_gives_byte_identical_plan_json(ellipse):
    a = dumps(plan(ellipse, seed=11, do_replay=False).to_json())
    b = dumps(plan(ellipse, seed=11, do_replay=False).to_json())
    assert a == b


def test_ellipse_plans_reliably_over_100_seeds(ellipse, ellipse_space):
    results = [plan(ellipse, seed=s, do_replay=False, space=ellipse_space) for s in range(100)]
    assert sum(r.feasible for r in results) == 100
    for r in results[:10]:
        for a, b in zip(r.path.path[:-1], r.path.path[1:]):
            assert check_segment(ellipse_space, a, b).valid


def test_fingers_on_the_shoulders_plan_validly(ellipse):
    # fingers high on the shoulders: the straight squeeze fails there too
    sc = ellipse.replace(grasp={"fingers": [[-0.07, 0.09], [0.07, 0.09]]})
    r = plan(sc, seed=5, do_replay=False)
    if not r.goal.feasible:
        pytest.skip("no lift-off state for this placement")
    assert r.feasible
    direct = DirectModel(sc.build_object(), r.space)
    assert direct.check_path(r.path.path, samples=100) == []


def test_infeasible_goal_reports_a_reason(ellipse):
    r = plan(ellipse.replace(grasp={"mu": 0.05}), do_replay=False)
    assert not r.feasible and r.path is None and "friction" in r.reason
    data = r.to_json()
    assert data["feasible"] is False and data["reason"] and data["path"] == [] and data["goal"] is None
    assert data["straight"]["feasible"] is False and data["straight"]["first_violation"] is None


# -- the planner's fast paths against straightforward references -----------------------

class ReferenceSampler:
    """The vulnerability sampler's serving rule as first written: one candidate window at a time."""

    def __init__(self, fast):
        self.f, self._q, self._ok, self._pos, self.n = fast, np.empty((0, 3)), np.empty(0, bool), 0, 0

    def __call__(self, rng):
        f = self.f
        while True:
            window = self._ok[self._pos : self._pos + f.max_rejections + 1]
            hits = np.flatnonzero(window)
            if len(hits):
                i = self._pos + hits[0]
                break
            if len(window) == f.max_rejections + 1:
                i = self._pos + f.max_rejections
                break
            size = min(f.batch << self.n, 16 * f.batch)
            q = f.candidates(rng, size)
            u = rng.random(size)
            w = f._weight_q(q)
            self._q = np.vstack([self._q[self._pos:], q])
            self._ok = np.concatenate([self._ok[self._pos:], u < w])
            self._pos, self.n = 0, self.n + 1
        self._pos = i + 1
        return self._q[i]


@pytest.mark.parametrize("max_rejections", [200, 5, 0])
def test_sampler_serves_the_reference_stream_in_chunks_of_any_size(ellipse_space, max_rejections):
    from fingerlift.hollow.goal import least_work_goal
    from fingerlift.hollow.planner import VulnerabilitySampler

    q_goal = ellipse_space.U.T @ least_work_goal(ellipse_space).psi
    fast = VulnerabilitySampler(ellipse_space, q_goal, 1.5, 0.5, 0.0, max_rejections=max_rejections, batch=64)
    ref = ReferenceSampler(VulnerabilitySampler(ellipse_space, q_goal, 1.5, 0.5, 0.0, max_rejections=max_rejections,
                                                batch=64))
    r1, r2, sizes = np.random.default_rng(3), np.random.default_rng(3), np.random.default_rng(4)
    expected = np.array([ref(r1) for _ in range(1500)])
    got, n = [], 0
    while n < 1500:
        k = int(min(1500 - n, sizes.integers(1, 80)))
        got.append(fast.take(r2, k))
        n += k
    assert np.array_equal(np.vstack(got), expected)
    assert (fast.fallbacks > 0) == (max_rejections < 10)  # both branches of the serving rule ran


def test_validator_batched_and_single_fractions_are_identical_and_exact(ellipse_space):
    from fingerlift.hollow.planner import HollowMotionValidator

    v = HollowMotionValidator(ellipse_space)
    rng = np.random.default_rng(0)
    qa = rng.normal(0, 0.004, (400, 3))
    qa[:100] = 0.0  # segments leaving the resting state, where every cone constraint starts at zero
    qb = qa + rng.normal(0, 0.004, (400, 3))
    many = v.extend_many(qa, qb)
    one = np.array([v.extend(None, a, b)[0] for a, b in zip(qa, qb)])
    assert np.array_equal(many, one)
    for a, b, t in zip(qa, qb, many):
        chk = check_segment(ellipse_space, ellipse_space.U @ a, ellipse_space.U @ b)
        assert (t == 1.0) == chk.valid
        assert t == 1.0 or abs(t - 0.9 * chk.t_exit) <= 1e-9
    assert 0.05 < np.mean(many == 1.0) < 0.95  # both verdicts occur


@pytest.mark.parametrize("fingers", [None, (60, 75), (33, 66)])
def test_batched_rrt_plans_exactly_as_the_sequential_loop(ellipse, fingers):
    """Speculative lookahead changes the time, never the tree (nor the outcome)."""
    from fingerlift.hollow.cspace import HollowCSpace
    from fingerlift.hollow.goal import least_work_goal
    from fingerlift.hollow.planner import plan_path

    g = ellipse.grasp
    space = HollowCSpace.build(ellipse.build_object(), fingers or ellipse.finger_nodes, ellipse.support_nodes,
                               g.friction)
    goal = least_work_goal(space)
    opts = ellipse.spec.planner.model_copy(update={"max_iterations": 1500})
    runs = [plan_path(space, goal.psi, opts, np.random.default_rng(5), lookahead=b) for b in (1, 256)]
    a, b = runs
    assert (a.success, a.iterations, a.segment_tests, a.tree_size) == (b.success, b.iterations, b.segment_tests,
                                                                       b.tree_size)
    assert np.array_equal(a.tree, b.tree) and np.array_equal(a.path, b.path)


def test_sampler_candidates_are_uniform_where_both_supports_push(ellipse_space):
    """The polytope proposal against rejection from the whole box: same region, volume, moments."""
    from fingerlift.hollow.goal import least_work_goal
    from fingerlift.hollow.planner import VulnerabilitySampler

    sp_ = ellipse_space
    q_goal = sp_.U.T @ least_work_goal(sp_).psi
    f = VulnerabilitySampler(sp_, q_goal, 1.5, 0.5, 0.0)
    assert f.tetrahedra is not None
    rng = np.random.default_rng(0)
    q = f.candidates(rng, 200_000)
    span = f.hi - f.lo
    assert np.all(q >= f.lo - 1e-12 * span) and np.all(q <= f.hi + 1e-12 * span)
    assert np.all(sp_.support_forces(q @ sp_.U.T) >= -1e-9 * sp_.weight)
    box = rng.uniform(f.lo, f.hi, (2_000_000, 3))
    box = box[np.all(sp_.support_forces(box @ sp_.U.T) >= 0, axis=1)]
    frac = len(box) / 2_000_000
    assert f.volumes.sum() == pytest.approx(frac * np.prod(span), rel=5 * np.sqrt((1 - frac) / (frac * 2e6)))
    np.testing.assert_allclose(q.mean(axis=0), box.mean(axis=0), atol=0.01 * box.std(axis=0).max())
    np.testing.assert_allclose(np.cov(q.T), np.cov(box.T), atol=0.02 * box.var(axis=0).max())


def plain_weight(f, psi):
    """Eq. (24)'s acceptance probability straight from the C-space's forces and normals."""
    sp_ = f.space
    dot, crs = sp_.dot_cross(psi)
    D = np.abs(np.arctan2(crs, dot)) / np.arctan(sp_.mu)
    inside = np.all((D <= 1.0) & (dot >= 0), axis=-1) & np.all(sp_.support_forces(psi) >= 0, axis=-1)
    return np.where(inside, np.exp(-np.sum((D - f.mean) ** 2, axis=-1) / (2 * f.sigma**2)), 0.0)


@pytest.mark.parametrize("fingers", [None, (52, 91), (33, 66)])
def test_sampler_hot_weight_agrees_with_the_plain_one(ellipse, fingers):
    """The sampler's weight in planning coordinates against :meth:`weight` on Psi = U q."""
    from fingerlift.hollow.cspace import HollowCSpace
    from fingerlift.hollow.goal import least_work_goal
    from fingerlift.hollow.planner import VulnerabilitySampler

    g = ellipse.grasp
    sp_ = HollowCSpace.build(ellipse.build_object(), fingers or ellipse.finger_nodes, ellipse.support_nodes,
                             g.friction)
    f = VulnerabilitySampler(sp_, sp_.U.T @ least_work_goal(sp_).psi, 1.5, 0.5, 0.0)
    q = f.candidates(np.random.default_rng(1), 100_000)
    hot, plain = f._weight_q(q), plain_weight(f, q @ sp_.U.T)
    assert np.count_nonzero((hot > 0) != (plain > 0)) <= 2  # only states on a cone's edge may differ
    np.testing.assert_allclose(hot[(hot > 0) & (plain > 0)], plain[(hot > 0) & (plain > 0)], rtol=1e-9)
    assert 0 < np.count_nonzero(plain) < len(q)


def test_non_finite_motions_are_never_certified(ellipse_space):
    from fingerlift.hollow.planner import HollowMotionValidator

    v = HollowMotionValidator(ellipse_space)
    a = np.zeros((40, 3))
    b = np.full((40, 3), 1e-4)
    a[0, 1] = np.nan  # a nan start
    b[1, 2] = np.nan  # a nan direction
    b[2, 0] = np.inf
    many = v.extend_many(a, b)
    one = np.array([v.extend(None, x, y)[0] for x, y in zip(a, b)])
    assert np.array_equal(many, one) and np.all(many[:3] == 0.0) and np.all(many[3:] == many[3])
    assert not v.valid(a[0], b[0]) and not v.valid(a[1], b[1])


# -- [planner] coordinates = "force": the RRT in force coordinates --------------------------
from functools import cache  # noqa: E402

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

#: placements of the ellipse: its own, and two the displacement RRT misses at budget 200 (5 sweep trials)
FORCE_PLACEMENTS = [None, (56, 85), (33, 64)]


@cache
def force_case(fingers):
    import fingerlift as fl
    from conftest import EXAMPLES
    from fingerlift.hollow.cspace import HollowCSpace
    from fingerlift.hollow.goal import least_work_goal

    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    g = sc.grasp
    space = HollowCSpace.build(sc.build_object(), fingers or sc.finger_nodes, sc.support_nodes, g.friction)
    return sc, space, least_work_goal(space)


def force_options(sc, budget=2000, **over):
    return sc.spec.planner.model_copy(update={"max_iterations": budget, "coordinates": "force", **over})


def assert_force_plan_invariants(space, goal, res, opts):
    """Rest and the exact goal at the ends, every edge (tree path and post-processed) exactly valid,
    every tree state inside the box |q_i| <= 2 sample_scale |q*| (the certifier's, by default)."""
    assert res.success
    for path in (res.rrt_path, res.path, res.sequential_path):
        assert np.array_equal(path[0], np.zeros(4)) and np.array_equal(path[-1], goal.psi)
        for a, b in zip(path[:-1], path[1:]):
            assert check_segment(space, a, b).valid
    q = res.tree @ space.U
    half = 2 * opts.sample_scale * np.linalg.norm(space.U.T @ goal.psi)
    assert np.all(np.abs(q) <= half * (1 + 1e-9))


@pytest.mark.parametrize("fingers", FORCE_PLACEMENTS)
def test_force_coordinates_plan_exactly_valid_reproducible_paths(fingers):
    from fingerlift.hollow.planner import plan_path

    sc, space, goal = force_case(fingers)
    opts = force_options(sc)
    a = plan_path(space, goal.psi, opts, np.random.default_rng(2))
    b = plan_path(space, goal.psi, opts, np.random.default_rng(2))
    assert_force_plan_invariants(space, goal, a, opts)
    assert np.array_equal(a.rrt_path, b.rrt_path) and np.array_equal(a.tree, b.tree)
    assert (a.iterations, a.segment_tests) == (b.iterations, b.segment_tests)


def test_force_coordinates_plan_where_displacement_coordinates_fail():
    """The placement (56, 85): no sweep trial of the default RRT plans at budget 200; in force
    coordinates most do (the benchmark's false negatives, benchmarks/bench_force_rrt.py)."""
    from fingerlift.hollow.planner import plan_path
    from fingerlift.sweep import trial_seed

    sc, space, goal = force_case((56, 85))
    rng = lambda t: np.random.default_rng(trial_seed(sc, (56, 85), t))  # noqa: E731
    default = sc.spec.planner.model_copy(update={"max_iterations": 200})
    assert not any(plan_path(space, goal.psi, default, rng(t)).success for t in range(5))
    assert any(plan_path(space, goal.psi, force_options(sc, 200), rng(t)).success for t in range(5))


@pytest.mark.parametrize("fingers", [None, (56, 85), (51, 62)])
def test_force_coordinates_batched_rrt_plans_as_the_sequential_loop(fingers):
    """(51, 62) is proven unreachable: the whole budget runs and the tree grows."""
    from fingerlift.hollow.planner import plan_path

    sc, space, goal = force_case(fingers)
    opts = force_options(sc, 800)
    a, b = (plan_path(space, goal.psi, opts, np.random.default_rng(9), lookahead=k) for k in (1, 256))
    assert fingers != (51, 62) or (not a.success and a.tree_size > 50)
    assert (a.success, a.iterations, a.segment_tests, a.tree_size) == (b.success, b.iterations, b.segment_tests,
                                                                       b.tree_size)
    assert np.array_equal(a.tree, b.tree) and np.array_equal(a.path, b.path)


def test_mapped_validator_certifies_the_mapped_segments_exactly():
    """Its fractions are the displacement validator's on q = A^-1 z, batched or one at a time, the
    goal mapped to q* exactly; they agree with check_segment."""
    from fingerlift.hollow.planner import HollowMotionValidator, MappedMotionValidator, force_map, plan_path

    sc, space, goal = force_case((56, 85))
    A = force_map(space)
    q_goal = space.U.T @ goal.psi
    base = HollowMotionValidator(space)
    m = MappedMotionValidator(base, np.linalg.inv(A), A @ q_goal, q_goal)
    rng = np.random.default_rng(4)
    s = np.linalg.norm(A @ q_goal)
    tree = plan_path(space, goal.psi, force_options(sc), np.random.default_rng(2)).tree @ space.U @ A.T  # valid
    za = tree[rng.integers(len(tree), size=300)]
    za[:60] = 0.0  # from rest
    zb = za + rng.normal(0, 0.02 * s, (300, 3))
    zb[60:90] = A @ q_goal  # to the goal
    many = m.extend_many(za, zb)
    one = np.array([m.extend(None, a, b)[0] for a, b in zip(za, zb)])
    assert np.array_equal(many, one)
    qa, qb = m.to_q_many(za), m.to_q_many(zb)
    assert np.array_equal(qb[60:90], np.broadcast_to(q_goal, (30, 3))) and np.array_equal(qa[:60], np.zeros((60, 3)))
    assert np.array_equal(many, base.extend_many(qa, qb))
    for a, b, t in zip(qa, qb, many):
        assert (t == 1.0) == check_segment(space, space.U @ a, space.U @ b).valid
    assert 0.05 < np.mean(many == 1.0) < 0.95


def test_force_map_is_the_finger_forces():
    """f = C1 U q = U (A q): A holds the whole force state; symmetric positive definite."""
    from fingerlift.hollow.planner import force_map

    _, space, _ = force_case(None)
    A = force_map(space)
    q = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_allclose((q @ space.U.T) @ space.C1.T, (q @ A.T) @ space.U.T,
                               atol=1e-12 * np.abs(space.C1).max())
    assert np.array_equal(A, A.T) and np.all(np.linalg.eigvalsh(A) > 0)


def test_force_sampler_draws_inside_its_region():
    """Candidates lie in the force box, in |q_i| <= 2 scale |q*| and where both supports push; the
    served samples too; the region holds rest and the goal."""
    from fingerlift.hollow.planner import VulnerabilitySampler, force_map

    _, space, goal = force_case((33, 64))
    q_goal = space.U.T @ goal.psi
    f = VulnerabilitySampler(space, q_goal, 1.5, 0.5, 0.0, coordinates="force")
    assert f.tetrahedra is not None
    z = np.vstack([f.candidates(np.random.default_rng(0), 50_000), f.take(np.random.default_rng(1), 2000)])
    span = f.hi - f.lo
    assert np.all(z >= f.lo - 1e-12 * span) and np.all(z <= f.hi + 1e-12 * span)
    q = z @ f.basis.T
    half = 3.0 * np.linalg.norm(q_goal)
    assert np.all(np.abs(q) <= half * (1 + 1e-9))
    assert np.all(space.support_forces(q @ space.U.T) >= -1e-9 * space.weight)
    zg = force_map(space) @ q_goal
    assert np.all((f.lo < 0) & (f.hi > 0) & (f.lo < zg) & (zg < f.hi))
    with pytest.raises(ValueError, match="coordinates"):
        VulnerabilitySampler(space, q_goal, 1.5, 0.5, 0.0, coordinates="polar")


def test_force_coordinates_through_the_scenario(ellipse):
    """The key reaches the planner through plan(); the default stays the displacement planner."""
    assert ellipse.spec.planner.coordinates == "displacement"
    sc = ellipse.replace(planner={"coordinates": "force"})
    a, b = plan(sc, seed=4, do_replay=False), plan(ellipse, seed=4, do_replay=False)
    assert a.feasible and b.feasible
    assert not np.array_equal(a.path.tree, b.path.tree)  # another tree: the option took effect
    for p, q in zip(a.path.path[:-1], a.path.path[1:]):
        assert check_segment(a.space, p, q).valid


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.sampled_from(FORCE_PLACEMENTS))
def test_property_force_plans_are_exactly_valid(seed, fingers):
    """Whatever the seed: a success has rest and the goal at its ends and exactly valid edges, the
    tree stays in the certifier's box, and the same seed plans the same."""
    from fingerlift.hollow.planner import plan_path

    sc, space, goal = force_case(fingers)
    opts = force_options(sc, 400)
    a = plan_path(space, goal.psi, opts, np.random.default_rng(seed))
    if a.success:
        assert_force_plan_invariants(space, goal, a, opts)
    else:
        q = a.tree @ space.U
        assert np.all(np.abs(q) <= 3 * np.linalg.norm(space.U.T @ goal.psi) * (1 + 1e-9))
    b = plan_path(space, goal.psi, opts, np.random.default_rng(seed))
    assert a.success == b.success and np.array_equal(a.tree, b.tree)
