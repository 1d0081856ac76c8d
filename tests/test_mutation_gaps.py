"""Tests that pin behaviour mutation testing found unpinned (each fails under its named mutant).

* ``motion.exit_fraction``'s rejection floor (-rtol) multiplied by 1000: a segment that dips
  to -10 rtol is then accepted.
* ``rest._pin_rotation`` ignoring on which side of the single lowest node the centre of
  gravity lies: the contact that stops the rotation is then taken on the wrong side.

(The sweep's gaps, trial seeds, resume and ``path_min_margin``, are pinned in test_sweep.py.)
"""

import numpy as np
import pytest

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


def test_the_pivot_contact_is_taken_on_the_side_of_the_centre_of_gravity():
    from fingerlift.fem.rest import _pin_rotation

    # a single lowest node at x = 0; two candidates at the same height, one each side
    xb = np.array([0.0, -0.04, 0.05, -0.02, 0.03])
    yb = np.array([0.0, 0.001, 0.001, 0.01, 0.01])
    active = np.array([True, False, False, False, False])
    for x_load, expected in ((0.01, 2), (-0.01, 1)):
        out, neutral = _pin_rotation(active, xb, yb, x_load, 0.1)
        assert not neutral
        assert sorted(np.flatnonzero(out)) == sorted([0, expected])
    # rotation about the pivot towards the load brings down first the node of least y / |dx|
    yb2 = np.array([0.0, 0.001, 0.002, 0.0004, 0.002])  # right: 0.002/0.05 = 0.04 < 0.002/0.03
    out, _ = _pin_rotation(active, xb, yb2, 0.01, 0.1)
    assert sorted(np.flatnonzero(out)) == [0, 2]
    out, _ = _pin_rotation(active, xb, yb2, -0.01, 0.1)  # left: 0.0004/0.02 = 0.02 < 0.001/0.04
    assert sorted(np.flatnonzero(out)) == [0, 3]
    # the load right above the pivot: neutral, a rotation gauge is asked for
    out, neutral = _pin_rotation(active, xb, yb, 0.0, 0.1)
    assert neutral and sorted(np.flatnonzero(out)) == [0]


def test_a_solid_resting_on_one_corner_tips_towards_its_centre_of_gravity():
    """End to end: a lopsided quadrilateral on a single lowest corner settles on the side of its
    centre of gravity (the table's two contacts straddle it)."""
    from fingerlift import geometry
    from fingerlift.fem.solid import SolidObject

    verts = np.array([[0.0, 0.0], [0.09, 0.012], [0.08, 0.05], [-0.01, 0.04]])  # centroid at x > 0
    outline = geometry.resample_polygon(verts, 40)
    from fingerlift.fem.rest import table_rest

    for flip in (1.0, -1.0):  # the shape and its mirror image
        pts = outline * np.array([flip, 1.0])
        obj = SolidObject.from_outline(geometry.ensure_ccw(pts), 1e6, 0.3, 1000.0, 0.02)
        rest = table_rest(obj.stiffness(), obj.gravity(), obj.nodes, obj.boundary)
        x_cg = float(np.average(obj.nodes[:, 0], weights=-obj.gravity()[1::2]))
        xs = obj.nodes[rest.table_nodes, 0]
        assert len(xs) >= 2 and xs.min() < x_cg < xs.max()
        assert abs(rest.table_forces.sum() + obj.gravity()[1::2].sum()) < 1e-9 * abs(obj.gravity().sum())
