"""Shapes, sizes and meshes of 3-D objects (fingerlift.fem.mesh3d): signed distances, the
Hertz radius, the size field and its estimate, graded meshes, surface distance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fingerlift.fem.mesh3d import Shape3D, SizeField, check_surface, hertz_radius, surface_distance

SHAPES = [Shape3D("box", (0.04, 0.03, 0.02)), Shape3D("ellipsoid", (0.05, 0.03, 0.04)),
          Shape3D("cylinder", radius=0.01, length=0.05, axis="x"), Shape3D("capsule", radius=0.01, length=0.05, axis="z"),
          Shape3D("cylinder", radius=0.02, length=0.03, axis="y", wall=0.003)]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind + ("-cup" if s.wall else ""))
def test_distance_is_zero_on_the_mesh_surface_and_the_mesh_has_the_shapes_volume(shape):
    pytest.importorskip("gmsh")
    from fingerlift.fem.mesh3d import tetrahedralize
    from fingerlift.fem.solid3d import Solid3D

    v, t = tetrahedralize(SizeField(shape.extents.min() / 4), shape=shape)
    obj = Solid3D.from_tets(v, t, 1e5, 0.3, 100.0, lift=False)
    d = shape.distance(obj.nodes[obj.surface_nodes()])
    assert np.abs(d).max() <= 1e-6 * obj.size  # surface nodes lie on the true surface
    inner = np.setdiff1d(np.arange(obj.n), obj.surface_nodes())
    assert (shape.distance(obj.nodes[inner]) < 0).all()
    assert np.allclose(np.ptp(obj.nodes, axis=0), shape.extents, rtol=0.03)
    assert obj.volume == pytest.approx(shape.volume, rel=0.05)  # inscribed polyhedron of a curved shape
    assert -1e-6 * obj.size <= obj.nodes[:, 1].min() <= 0.01 * obj.size  # on the table (a lying cylinder: near)


def test_distance_of_points_off_the_surface():
    box = SHAPES[0]
    assert box.distance(np.array([[0.02 + 0.005, 0.015, 0.0]]))[0] == pytest.approx(0.005)
    assert box.distance(np.array([[0.0, 0.015, 0.0]]))[0] == pytest.approx(-0.01)
    cup = SHAPES[4]
    assert cup.distance(np.array([[0.0, 0.02, 0.0]]))[0] == pytest.approx(0.017)  # in the cup's hollow
    assert cup.distance(np.array([[0.0185, 0.02, 0.0]]))[0] < 0  # in its wall
    ell = SHAPES[1]
    assert ell.distance(np.array([[0.0, 0.03 + 0.002, 0.0]]))[0] == pytest.approx(0.002, rel=1e-9)  # exact on an axis


def test_hertz_radius_and_the_graded_size_field():
    P, R, E, nu = 1.0, 0.01, 1e6, 0.3
    a = hertz_radius(P, R, E, nu)
    assert a == pytest.approx((3 * P * R * (1 - nu**2) / (4 * E)) ** (1 / 3))
    f = SizeField(0.01, np.array([[0.0, 0, 0]]), np.array([0.001]), np.array([0.002]), 0.5)
    assert f(np.array([[0.001, 0, 0]]))[0] == pytest.approx(0.001)  # inside the fine zone
    assert f(np.array([[0.004, 0, 0]]))[0] == pytest.approx(0.001 + 0.5 * 0.002)  # growing
    assert f(np.array([[0.5, 0, 0]]))[0] == pytest.approx(0.01)  # max_edge far away
    assert f.estimated_tets(1e-4) > SizeField(0.01).estimated_tets(1e-4)


def test_a_graded_mesh_is_finer_at_the_fingertips_and_the_estimate_is_close():
    pytest.importorskip("gmsh")
    from fingerlift.fem.mesh3d import tetrahedralize

    shape = Shape3D("ellipsoid", (0.05, 0.04, 0.045))
    tips = np.array([[-0.025, 0.02, 0.0], [0.025, 0.02, 0.0]])
    field = SizeField(0.008, tips, np.array([0.0015, 0.0015]), np.array([0.003, 0.003]), 0.3)
    v, t = tetrahedralize(field, shape=shape)
    edges = np.concatenate([t[:, [a, b]] for a, b in [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]])
    mid = v[edges].mean(axis=1)
    length = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    near = np.linalg.norm(mid[:, None] - tips[None], axis=2).min(axis=1) < 0.003
    far = np.linalg.norm(mid[:, None] - tips[None], axis=2).min(axis=1) > 0.02
    assert np.median(length[near]) < 0.4 * np.median(length[far])
    estimate = field.estimated_tets(math.pi / 6 * 0.05 * 0.04 * 0.045)
    assert 0.5 < estimate / len(t) < 2.0


def test_surface_distance_of_a_closed_mesh_is_signed():
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    pts, faces, _ = check_surface(pts, faces, "tet")
    d = surface_distance(pts, faces, np.array([[0.1, 0.1, 0.1], [-1.0, 0.2, 0.2], [0.2, 0.2, -0.5]]))
    assert d[0] == pytest.approx(-0.1)
    assert d[1] == pytest.approx(1.0)
    assert d[2] == pytest.approx(0.5)
