"""The extruded tetrahedral mesh: volume, orientation, conformity."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES

import fingerlift as fl
from fingerlift.engines.mesh import TetMesh, extrude


@pytest.mark.parametrize("layers", [1, 3])
def test_extruded_solid_is_a_conforming_positive_mesh(layers):
    obj = fl.load_scenario(EXAMPLES / "ellipse_solid.toml").build_object()
    mesh = extrude(obj.nodes, obj.triangles, obj.depth, layers)
    vol = mesh.volumes()
    assert (vol > 0).all()
    assert vol.sum() == pytest.approx(obj.area * obj.depth, rel=1e-12)
    assert len(mesh.nodes) == (layers + 1) * len(obj.nodes) and len(mesh.elements) == 3 * layers * len(obj.triangles)
    # conforming: every face is shared by at most two tetrahedra, and the boundary is closed
    # with the area of the prism's surface: two caps plus the side walls
    surf = mesh.surface()
    p = mesh.nodes[surf]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    perimeter = np.linalg.norm(np.diff(np.vstack([obj.nodes[:obj.n_boundary], obj.nodes[:1]]), axis=0), axis=1).sum()
    assert area == pytest.approx(2 * obj.area + perimeter * obj.depth, rel=1e-9)
    # outward: the divergence theorem, V = 1/3 sum (x . n) dA over the surface
    normal = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (p.mean(axis=1) * normal).sum() / 3 == pytest.approx(vol.sum(), rel=1e-9)
    assert np.allclose(np.sort(np.unique(mesh.nodes[:, 2])), np.linspace(-obj.depth / 2, obj.depth / 2, layers + 1))


def test_quadratic_elements_keep_their_corners():
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    mesh = TetMesh(nodes, np.array([[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]]))
    assert mesh.tets.tolist() == [[0, 1, 2, 3]] and mesh.volumes()[0] == pytest.approx(1 / 6)

