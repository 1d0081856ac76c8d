"""The exact segment test against dense sampling, and at the goal on the C-space's boundary."""

import numpy as np
import pytest
from hollow_checker import DirectModel
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerlift.hollow.goal import least_work_goal
from fingerlift.hollow.motion import check_segment, first_root_01, quadratic_min_01, segments_valid

state = st.lists(st.floats(-0.015, 0.02), min_size=4, max_size=4).map(np.array)


def dense_first_invalid(space, a, b, samples=4001):
    ts = np.linspace(0, 1, samples)
    ok = space.is_valid(a + ts[:, None] * (b - a))
    return None if ok.all() else ts[np.argmin(ok)]


@settings(max_examples=300, deadline=None)
@given(state, state)
def test_exact_verdict_matches_dense_sampling(ellipse_space, a, b):
    sp_ = ellipse_space
    chk = check_segment(sp_, a, b)
    t_dense = dense_first_invalid(sp_, a, b)
    if t_dense is None:
        # sampling can miss a short dip but never sees one the exact test missed
        assert chk.valid or chk.t_exit > 0
    else:
        assert not chk.valid
        assert chk.t_exit <= t_dense + 1e-12
    if not chk.valid:
        # the first violation is real: valid just before (or at the start), invalid just after
        eps = 1e-6
        assert sp_.is_valid(a + max(chk.t_exit - eps, 0) * (b - a)) or chk.t_exit == 0
        ts = np.linspace(chk.t_exit, min(chk.t_exit + eps, 1.0), 201)  # violations can be short
        assert not np.all(sp_.is_valid(a + ts[:, None] * (b - a)))


def test_batched_segments_agree_with_single(ellipse_space):
    rng = np.random.default_rng(4)
    a, b = rng.uniform(-0.01, 0.015, (2, 300, 4))
    batch = segments_valid(ellipse_space, a, b)
    assert list(batch) == [check_segment(ellipse_space, x, y).valid for x, y in zip(a, b)]
    assert 0 < batch.sum() < 300


def test_quadratic_minimum_on_unit_interval():
    c = np.array([[1.0, -4.0, 4.0], [0.0, 1.0, -2.0], [2.0, 0.0, 0.0], [0.0, -1.0, 3.0]])
    # vertex at 1/2; concave: min at an end; constant; vertex at 1/6
    assert np.allclose(quadratic_min_01(c), [0.0, -1.0, 2.0, -1 / 12])
    assert first_root_01(-0.25, 0.0, 1.0) == pytest.approx(0.5)
    assert np.isnan(first_root_01(1.0, 0.0, 1.0))


def test_segments_into_the_goal_are_certified(ellipse, ellipse_space, ellipse_plan):
    sp_ = ellipse_space
    goal = least_work_goal(sp_)
    assert goal.active, "the ellipse's goal lies on a cone edge"
    path = ellipse_plan.path.path
    last = check_segment(sp_, path[-2], path[-1])
    assert last.valid
    # independently: direct solves along the last segment, up to and including the goal
    direct = DirectModel(ellipse.build_object(), sp_)
    assert direct.first_violation(path[-2], path[-1], samples=300) is None
    # going on past the goal in the same direction leaves the C-space at once
    beyond = path[-1] + 0.2 * (path[-1] - path[-2])
    chk = check_segment(sp_, path[-1], beyond)
    assert not chk.valid and chk.t_exit < 1e-3


def test_straight_squeeze_of_the_ellipse_fails_near_rest(ellipse, ellipse_space):
    sp_ = ellipse_space
    goal = least_work_goal(sp_)
    chk = check_segment(sp_, np.zeros(4), goal.psi)
    assert not chk.valid
    direct = DirectModel(ellipse.build_object(), sp_)
    t = direct.first_violation(np.zeros(4), goal.psi, samples=50)
    assert t is not None and t <= 0.05  # the goal's force direction is outside the resting cone
