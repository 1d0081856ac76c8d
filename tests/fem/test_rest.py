"""A solid at rest on the frictionless table (fingerlift.fem.rest)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import triangle

import fingerlift as fl
from fingerlift.fem.mechanics import solve_constrained
from fingerlift.fem.rest import SolidRest, TableContactError, solid_rest, table_rest
from fingerlift.fem.solid import SolidObject, area_switch, default_max_area
from fingerlift.geometry import ellipse_outline, resample_polygon

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"


def on_table(vertices, nb: int, young: float = 1e6, density: float = 1000.0) -> SolidObject:
    """A polygon, resampled to nb boundary nodes and put on the table, as a solid."""
    outline = resample_polygon(np.asarray(vertices, float), nb)
    outline[:, 1] -= outline[:, 1].min()
    return SolidObject.from_outline(outline, young, 0.3, density, 0.02)


def check_rest_state(obj: SolidObject, rest: SolidRest, boundary=None) -> None:
    """The KKT conditions of the frictionless unilateral contact, with relative tolerances."""
    K, G = obj.stiffness(), obj.gravity()
    boundary = obj.boundary if boundary is None else boundary
    W = obj.weight
    size = float(np.ptp(obj.nodes, axis=0).max())
    u = rest.displacement
    assert u.shape == obj.nodes.shape
    assert np.array_equal(rest.table_nodes, np.sort(rest.table_nodes))
    assert set(rest.table_nodes) <= set(boundary)
    # no node below the table; the table nodes exactly on it
    y = obj.nodes[:, 1] + u[:, 1]
    assert y.min() >= -1e-12 * size
    assert np.all(np.abs(y[rest.table_nodes]) <= 1e-12 * size)
    # the table only pushes, and carries the weight
    assert np.all(rest.table_forces >= 0)
    assert rest.table_forces.sum() == pytest.approx(W, rel=1e-9)
    # complementarity: the table force times the gap vanishes on every boundary node
    F = rest.forces
    assert np.all(F[:, 0] == 0)
    assert np.all(F[np.setdiff1d(np.arange(obj.n), rest.table_nodes)] == 0)
    assert np.abs(F[boundary, 1] * y[boundary]).max() <= 1e-12 * W * size
    # equilibrium K u = G + F, the gauge reaction-free
    r = K @ u.ravel() - G - F.ravel()
    assert np.abs(r).max() < 1e-9 * W
    assert rest.residual == pytest.approx(np.abs(r).max(), rel=1e-6, abs=1e-14 * W)
    assert abs(rest.gauge_force) < 1e-9 * W
    assert u[rest.gauge_node, 0] == 0


@pytest.fixture(scope="module")
def example():
    obj = fl.load_scenario(EXAMPLE).build_object()
    return obj, solid_rest(obj)


def test_example_rest_state_satisfies_the_contact_conditions(example):
    obj, rest = example
    check_rest_state(obj, rest)
    assert len(rest.table_nodes) >= 4  # a real patch, found by the iteration
    assert rest.iterations >= 2


def test_example_contact_set_is_symmetric_and_moments_balance(example):
    obj, rest = example
    nb = obj.n_boundary
    assert set(rest.table_nodes) == set(nb - 1 - rest.table_nodes)  # ellipse node k mirrors to nb - 1 - k
    # linear statics: the moment of the table forces balances that of gravity
    G = obj.gravity()[1::2]
    assert rest.table_forces @ obj.nodes[rest.table_nodes, 0] == pytest.approx(-G @ obj.nodes[:, 0], abs=1e-9 * obj.weight * 0.1)


def test_agrees_with_a_direct_solve_on_the_final_contact_set(example):
    obj, rest = example
    t = rest.table_nodes
    dofs = np.concatenate([2 * t + 1, [2 * rest.gauge_node]])
    values = np.concatenate([-obj.nodes[t, 1], [0.0]])
    u, F = solve_constrained(obj.stiffness(), obj.gravity(), dofs, values)
    assert np.allclose(rest.displacement.ravel(), u, rtol=0, atol=1e-9 * np.abs(u).max())
    assert np.allclose(rest.table_forces, F[:-1], rtol=0, atol=1e-9 * obj.weight)
    assert abs(F[-1]) < 1e-9 * obj.weight


def mirrored_ellipse(width: float, height: float, nb: int) -> tuple[SolidObject, np.ndarray]:
    """An ellipse solid whose mesh is exactly mirror-symmetric about x = 0.

    The right half (closed by points on the axis) is meshed and mirrored. Returns the object
    and the mirror map: node k mirrors to node ``mirror[k]``.
    """
    outline = ellipse_outline(width, height, nb)
    outline[:, 1] -= outline[:, 1].min()
    right = outline[: nb // 2]  # x > 0, bottom to top
    y_axis = np.linspace(right[-1, 1], 0.0, 9)  # on the top edge, down to the bottom edge
    half = np.vstack([right, np.column_stack([np.zeros_like(y_axis), y_axis])])
    k = np.arange(len(half))
    out = triangle.triangulate({"vertices": half, "segments": np.column_stack([k, (k + 1) % len(half)])}, area_switch(default_max_area(outline)))
    p, t = out["vertices"], out["triangles"]
    off_axis = p[:, 0] != 0  # the axis nodes are their own images
    image = np.arange(len(p))
    image[off_axis] = len(p) + np.arange(off_axis.sum())
    nodes = np.vstack([p, p[off_axis] * [-1.0, 1.0]])
    tris = np.vstack([t, image[t][:, [0, 2, 1]]])  # mirrored, reordered to stay CCW
    mirror = np.concatenate([image, np.flatnonzero(off_axis)])
    # the boundary nodes are not numbered first here (n_boundary = 0): pass them explicitly
    obj = SolidObject(nodes, tris, 0, 1e5, 0.3, 600.0, 0.02)
    return obj, mirror


def test_exactly_symmetric_mesh_gives_mirror_symmetric_forces():
    obj, mirror = mirrored_ellipse(0.1, 0.07, 40)
    assert obj.triangle_areas().min() > 0
    assert np.allclose(obj.nodes[mirror], obj.nodes * [-1, 1], rtol=0, atol=0)
    edges = np.sort(np.vstack([obj.triangles[:, [0, 1]], obj.triangles[:, [1, 2]], obj.triangles[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    boundary = np.unique(unique[count == 1])
    rest = table_rest(obj.stiffness(), obj.gravity(), obj.nodes, boundary)
    check_rest_state(obj, rest, boundary)
    assert set(mirror[rest.table_nodes]) == set(rest.table_nodes)
    F = rest.forces[:, 1]
    assert np.allclose(F[mirror], F, rtol=0, atol=1e-9 * obj.weight)
    u = rest.displacement - [rest.displacement[rest.table_nodes, 0].mean(), 0.0]  # x gauge: mean 0
    assert np.allclose(u[mirror], u * [-1, 1], rtol=0, atol=1e-9 * np.abs(u).max())


def test_dropping_pulling_nodes_portal_frame():
    # a beam on two legs: the beam sags, the feet tilt and their outer parts lift off
    W, H, a, h = 0.2, 0.04, 0.02, 0.02
    obj = on_table([[0, 0], [a, 0], [a, h], [W - a, h], [W - a, 0], [W, 0], [W, H], [0, H]], 160)
    flat = np.flatnonzero(obj.nodes[obj.boundary, 1] == 0)
    rest = solid_rest(obj)
    check_rest_state(obj, rest)
    assert len(flat) > len(rest.table_nodes) and set(rest.table_nodes) < set(flat)
    assert rest.iterations > 2
    assert np.allclose(obj.nodes[rest.table_nodes, 0], [a, W - a])  # the inner corners carry it


def test_balanced_on_one_vertex():
    # a square standing on a corner, centre of gravity right above it: a neutral rotation
    obj = on_table([[0, -0.05], [0.05, 0], [0, 0.05], [-0.05, 0]], 40)
    rest = solid_rest(obj)
    check_rest_state(obj, rest)
    assert len(rest.table_nodes) == 1 and rest.table_forces[0] == pytest.approx(obj.weight, rel=1e-12)
    # the neutral rotation is gauged to zero: the top corner stays right above the bottom one
    bottom, top = np.argmin(obj.nodes[:, 1]), np.argmax(obj.nodes[:, 1])
    u = rest.displacement
    assert abs(u[top, 0] - u[bottom, 0]) <= 1e-9 * np.abs(u).max()


def test_slightly_convex_bottom_flattens_onto_the_table():
    # a block whose bottom bulges by 5 micrometres: gravity flattens it, contacts are added
    x = np.linspace(-0.05, 0.05, 21)
    bottom = np.column_stack([x, 5e-6 * (2 * x / 0.1) ** 2])
    obj = on_table(np.vstack([bottom, [[0.05, 0.03], [-0.05, 0.03]]]), 60, young=1e5)
    lowest = np.flatnonzero(obj.nodes[obj.boundary, 1] == 0)
    rest = solid_rest(obj)
    check_rest_state(obj, rest)
    assert len(lowest) == 1 and len(rest.table_nodes) > 5


def test_tips_over_onto_the_next_node():
    # lowest vertex at the origin, centre of gravity to its right: it rotates onto (0.1, 0.01)
    obj = on_table([[0, 0], [0.1, 0.01], [0.02, 0.05]], 30)
    corner = int(np.flatnonzero(np.all(obj.nodes == [0.1, 0.01], axis=1))[0])
    rest = solid_rest(obj)
    check_rest_state(obj, rest)
    assert {0, corner} <= set(rest.table_nodes)
    # a rigid (linearized) rotation by -0.1 rad about the origin lays the bottom edge flat
    assert rest.displacement[corner, 1] == pytest.approx(-0.01, rel=1e-3)


def test_errors_are_clear(example):
    obj, _ = example
    K, G = obj.stiffness(), obj.gravity()
    with pytest.raises(TableContactError, match="did not settle in 1 active-set iteration"):
        table_rest(K, G, obj.nodes, obj.boundary, max_iterations=1)
    pushed = G.copy()
    pushed[0] += 0.1 * obj.weight
    with pytest.raises(ValueError, match="no net x component"):
        table_rest(K, pushed, obj.nodes, obj.boundary)
    with pytest.raises(ValueError, match="below the table"):
        table_rest(K, G, obj.nodes - [0, 1e-3], obj.boundary)
