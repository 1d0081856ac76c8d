"""Tests that pin hollow-object behaviour mutation testing found unpinned; each fails under its
named mutant (tried by hand):

* ``motion.exit_fraction``'s rejection floor (-rtol) multiplied by 1000: a segment that dips
  to -10 rtol is then accepted;
* ``margins.path_min_margin`` without the factor 2 of the interior stationary point
  (q1 = 2 (X2 D0 - X0 D2)): the extreme angle inside a segment is then missed.
"""

import numpy as np
import pytest

from fingerlift.hollow.margins import path_min_margin
from fingerlift.hollow.motion import SegmentModel, check_segment, exit_fraction, exit_fractions


def _dipping_segments(space, plan, depth_rtol=10.0, count=12, seed=5):
    """Segments from a point inside the C-space to one where the first violated constraint is
    about ``-depth_rtol * rtol``: just past the boundary, by far less than 1000 rtol."""
    U, rtol = space.U, space.rtol
    path = plan.path.path
    p = U.T @ (0.5 * (path[0] + path[1]))  # inside: the middle of the planned first segment
    assert space.constraints(U @ p)[:6].min() > 1e3 * rtol
    rng = np.random.default_rng(seed)
    out = []
    for d in rng.normal(size=(count, 3)):
        d *= 0.05 / np.linalg.norm(d)  # 5 cm: far enough to leave the C-space
        far = check_segment(space, U @ p, U @ (p + d))
        if far.valid:
            continue
        t0 = far.t_exit  # the constraint is -rtol there; step on until it is -depth_rtol rtol
        j = far.constraint
        g = lambda t: space.constraints(U @ (p + t * d))[j] + depth_rtol * rtol  # noqa: E731
        lo, hi = t0, min(1.0, t0 + 1e-3)
        if g(hi) > 0:
            continue
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if g(mid) > 0 else (lo, mid)
        b = p + hi * d
        worst = space.constraints(U @ b).min()
        if -50 * rtol < worst < -2 * rtol:
            out.append((p, b))
    assert len(out) >= 5
    return out


def test_exit_fraction_rejects_a_dip_of_ten_rtol(ellipse_space, ellipse_plan):
    model = SegmentModel.of(ellipse_space)
    segments = _dipping_segments(ellipse_space, ellipse_plan)
    a = np.array([s[0] for s in segments])
    b = np.array([s[1] for s in segments])
    scalar = [exit_fraction(model.lists, x, y) for x, y in zip(a, b)]
    assert all(t < 1.0 for t in scalar)  # the dip below -rtol is caught ...
    assert scalar == exit_fractions(model, a, b).tolist()  # ... identically by the batched routine
    U = ellipse_space.U
    for (x, y), t in zip(segments, scalar):
        chk = check_segment(ellipse_space, U @ x, U @ y)  # and by the general exact test
        assert not chk.valid and t == pytest.approx(chk.t_exit, abs=1e-9)


def test_path_min_margin_finds_the_extreme_angle_inside_a_segment(ellipse_space):
    """Random segments away from rest whose forces keep pushing (a.f > 0, as on every valid path:
    the angle stays within +-90 degrees): the closed form equals dense sampling, including the
    many whose least margin lies strictly inside the segment (a stationary point of the angle)."""
    space = ellipse_space
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 1.0, 20001)
    interior = tried = 0
    while tried < 30:
        a, b = rng.uniform(-0.01, 0.015, (2, 4))
        if not (space.constraints(a + t[::20, None] * (b - a))[:, [2, 5]] > 0).all():
            continue
        tried += 1
        dense_all = space.cone_margin(a + t[:, None] * (b - a)).min(axis=1)
        k = int(np.argmin(dense_all))
        dense = float(dense_all[k])
        exact = path_min_margin(space, np.array([a, b]))
        assert exact <= dense + 1e-12 and dense - exact < 1e-6, (exact, dense)
        interior += 0 < k < len(t) - 1 and dense < min(dense_all[0], dense_all[-1]) - 1e-9
    assert interior >= 1  # the case the factor 2 decides (the fixed seed gives one such segment)
