"""The table contact of a solid resting on a single lowest node: the contact that stops its
rotation lies on the side of the centre of gravity. (Pins a mutation gap: ``rest._pin_rotation``
ignoring that side fails these tests; tried by hand.)"""

import numpy as np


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
