"""The solid plane-stress model: mesh, stiffness and gravity (fingerlift.fem.solid)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity

import fingerlift as fl
from fingerlift.constants import GRAVITY
from fingerlift.fem.mechanics import rigid_modes, solve_constrained
from fingerlift.fem.solid import (
    SolidObject,
    area_switch,
    boundary_edges,
    default_max_area,
    element_stiffness,
    plane_stress_lame,
)
from fingerlift.geometry import ellipse_outline, resample_polygon, signed_area

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"
E, NU, RHO, DEPTH = 2.0e5, 0.35, 800.0, 0.015


@pytest.fixture(scope="module")
def scenario():
    return fl.load_scenario(EXAMPLE)


@pytest.fixture(scope="module")
def small():
    """A small unstructured mesh: an ellipse with 14 boundary nodes."""
    return SolidObject.from_outline(ellipse_outline(0.08, 0.05, 14), E, NU, RHO, DEPTH)


def rectangle(width: float, height: float, nb: int, max_area: float | None = None) -> SolidObject:
    corners = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
    return SolidObject.from_outline(resample_polygon(corners, nb), E, NU, RHO, DEPTH, max_area)


def edge_loads(obj: SolidObject, traction) -> np.ndarray:
    """Consistent nodal loads (2n,) of a boundary traction t(midpoint, outward normal), N/m^2."""
    i = obj.boundary
    j = np.roll(i, -1)
    d = obj.nodes[j] - obj.nodes[i]
    normal = np.column_stack([d[:, 1], -d[:, 0]])  # outward (CCW boundary), length l
    t = np.array([traction(0.5 * (obj.nodes[a] + obj.nodes[b]), nrm / np.linalg.norm(nrm)) for a, b, nrm in zip(i, j, normal)])
    f = 0.5 * obj.depth * np.hypot(d[:, 0], d[:, 1])[:, None] * t  # half an edge to each end
    F = np.zeros((obj.n, 2))
    np.add.at(F, i, f)
    np.add.at(F, j, f)
    return F.ravel()


def node_at(obj: SolidObject, p) -> int:
    k = int(np.argmin(np.hypot(*(obj.nodes - np.asarray(p)).T)))
    assert np.allclose(obj.nodes[k], p)
    return k


def element_strains(obj: SolidObject, u: np.ndarray) -> np.ndarray:
    """Strain tensors (m, 2, 2) of a displacement field (n, 2), from each triangle's gradient."""
    x = obj.nodes[obj.triangles]
    du = u[obj.triangles]
    J = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]], axis=1)  # rows: edge vectors
    dU = np.stack([du[:, 1] - du[:, 0], du[:, 2] - du[:, 0]], axis=1)
    grad = np.linalg.solve(J, dU).transpose(0, 2, 1)  # grad[i, j] = d u_i / d x_j
    return 0.5 * (grad + grad.transpose(0, 2, 1))


# -- exactness -------------------------------------------------------------------------
@pytest.mark.parametrize("nb, max_area", [(16, None), (40, 1.5e-5)])
def test_uniform_tension_is_exact_with_plane_stress_contraction(nb, max_area):
    width, height, sigma = 0.1, 0.04, 1.0e3  # m, m, Pa
    obj = rectangle(width, height, nb, max_area)
    assert obj.n > nb  # there are interior nodes
    F = edge_loads(obj, lambda p, n: sigma * n[0] * np.array([1.0, 0.0]))
    a, b = node_at(obj, (0, 0)), node_at(obj, (0, height))
    u, R = solve_constrained(obj.stiffness(), F, [2 * a, 2 * a + 1, 2 * b], [0.0, 0.0, 0.0])
    u = u.reshape(-1, 2)
    eps = sigma / E  # eps_x; plane stress: eps_y = -nu sigma / E
    scale = eps * width
    assert np.allclose(u[:, 0], eps * obj.nodes[:, 0], rtol=0, atol=1e-10 * scale)
    assert np.allclose(u[:, 1], -NU * eps * obj.nodes[:, 1], rtol=0, atol=1e-10 * scale)
    assert np.abs(R).max() < 1e-9 * sigma * height * DEPTH  # the supports only fix rigid modes
    # plane strain would contract by nu (1 + nu) sigma / E instead: far from what we get
    top = node_at(obj, (width, height))
    assert abs(u[top, 1] + NU * (1 + NU) * eps * height) > 0.3 * NU * eps * height


def test_patch_test_linear_field_and_constant_stress():
    rng = np.random.default_rng(7)
    obj = SolidObject.from_outline(ellipse_outline(0.09, 0.06, 20), E, NU, RHO, DEPTH)
    A = 1e-3 * rng.standard_normal((2, 2))  # displacement gradient
    c = 1e-4 * rng.standard_normal(2)
    exact = c + obj.nodes @ A.T  # (n, 2)
    b = obj.boundary
    dofs = np.column_stack([2 * b, 2 * b + 1]).ravel()
    u, R = solve_constrained(obj.stiffness(), np.zeros(2 * obj.n), dofs, exact[b].ravel())
    u = u.reshape(-1, 2)
    assert obj.n > len(b) + 5
    assert np.allclose(u, exact, rtol=0, atol=1e-12 * np.abs(exact).max())
    eps = element_strains(obj, u)
    assert np.allclose(eps, 0.5 * (A + A.T), rtol=0, atol=1e-9 * np.abs(A).max())
    # the boundary reactions are the nodal loads of the constant plane-stress tension sigma . n
    ex, ey, gxy = eps[0, 0, 0], eps[0, 1, 1], 2 * eps[0, 0, 1]
    k = E / (1 - NU**2)
    sigma = np.array([[k * (ex + NU * ey), E / (2 * (1 + NU)) * gxy], [E / (2 * (1 + NU)) * gxy, k * (ey + NU * ex)]])
    loads = edge_loads(obj, lambda p, n: sigma @ n).reshape(-1, 2)[b].ravel()
    assert np.allclose(R, loads, rtol=0, atol=1e-9 * np.abs(loads).max())


# -- the stiffness ---------------------------------------------------------------------
def test_stiffness_symmetric_with_the_three_rigid_modes_as_null_space(small):
    K = small.stiffness()
    assert K.shape == (2 * small.n, 2 * small.n)
    assert abs(K - K.T).max() <= 1e-14 * abs(K).max()
    lam, vec = np.linalg.eigh(K.toarray())
    assert np.all(np.abs(lam[:3]) < 1e-12 * lam[-1])
    assert lam[3] > 1e-6 * lam[-1]
    modes = rigid_modes(small.nodes)
    assert np.abs(K @ modes).max() < 1e-12 * abs(K).max()
    null = vec[:, :3]
    assert np.linalg.norm(null - modes @ (modes.T @ null)) < 1e-8


def test_depth_multiplies_stiffness_and_gravity(small):
    thick = dataclasses.replace(small, depth=2.5 * small.depth)
    K, K2 = small.stiffness(), thick.stiffness()
    assert abs(K2 - 2.5 * K).max() <= 1e-13 * abs(K).max()
    assert np.allclose(thick.gravity(), 2.5 * small.gravity(), rtol=1e-14, atol=0)


def hand_cst(corners: np.ndarray, D: np.ndarray, depth: float) -> np.ndarray:
    """Single-triangle stiffness from the shape functions N_i = a_i + b_i x + c_i y."""
    coef = np.linalg.inv(np.column_stack([np.ones(3), corners]))  # column i: (a_i, b_i, c_i)
    bx, cy = coef[1], coef[2]
    B = np.zeros((3, 6))
    B[0, 0::2], B[1, 1::2], B[2, 0::2], B[2, 1::2] = bx, cy, cy, bx
    area = 0.5 * abs(np.linalg.det(np.column_stack([np.ones(3), corners])))
    return depth * area * B.T @ D @ B


def test_single_triangle_matches_hand_computed_plane_stress():
    corners = np.array([[0.0, 0.0], [0.03, 0.01], [0.01, 0.025]])
    obj = SolidObject(corners, np.array([[0, 1, 2]]), 3, E, NU, RHO, DEPTH)
    K = obj.stiffness().toarray()
    D_stress = E / (1 - NU**2) * np.array([[1, NU, 0], [NU, 1, 0], [0, 0, (1 - NU) / 2]])
    assert np.allclose(K, hand_cst(corners, D_stress, DEPTH), rtol=1e-13, atol=1e-13 * np.abs(K).max())
    # plane strain (skfem's lame_parameters) is stiffer and differs ...
    strain = element_stiffness(corners[None], *lame_parameters(E, NU), DEPTH)[0]
    assert np.abs(strain - K).max() > 0.1 * np.abs(K).max()
    # ... but plane stress (E, nu) is plane strain with E' = E (1 + 2 nu) / (1 + nu)^2, nu' = nu / (1 + nu)
    equiv = element_stiffness(corners[None], *lame_parameters(E * (1 + 2 * NU) / (1 + NU) ** 2, NU / (1 + NU)), DEPTH)[0]
    assert np.allclose(K, equiv, rtol=1e-12, atol=1e-12 * np.abs(K).max())
    assert plane_stress_lame(E, NU)[0] == pytest.approx(E * NU / (1 - NU**2), rel=1e-15)


def test_matches_scikit_fem_with_mapped_dof_order(scenario):
    obj = scenario.build_object()
    mesh = skfem.MeshTri(np.ascontiguousarray(obj.nodes.T), np.ascontiguousarray(obj.triangles.T))
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTriP1()))
    # our dof 2 i + c is skfem's nodal_dofs[c, i]
    perm = basis.nodal_dofs.T.ravel()
    assert np.allclose(basis.doflocs[:, perm].T, np.repeat(obj.nodes, 2, axis=0), rtol=0, atol=1e-12 * scenario.size)
    K_sk = skfem.asm(linear_elasticity(*obj.lame), basis)[perm][:, perm] * obj.depth
    K = obj.stiffness()
    assert abs(K - K_sk).max() <= 1e-11 * abs(K).max()
    # and the mapped skfem matrix sees our interleaved x-stretch: u = (x, 0) loads only x dofs on the boundary
    stretch = np.column_stack([obj.nodes[:, 0], np.zeros(obj.n)]).ravel()
    assert np.allclose(K_sk @ stretch, K @ stretch, rtol=0, atol=1e-9 * abs(K).max() * obj.nodes[:, 0].max())


# -- gravity and area ------------------------------------------------------------------
def test_gravity_totals_centre_and_area(scenario):
    obj = scenario.build_object()
    o = scenario.spec.object
    G = obj.gravity().reshape(-1, 2)
    assert np.all(G[:, 0] == 0) and np.all(G[:, 1] < 0)
    W = scenario.spec.material.density * GRAVITY * o.depth * obj.area
    assert -G[:, 1].sum() == pytest.approx(W, rel=1e-12)
    assert obj.weight == pytest.approx(W, rel=1e-15)
    poly = obj.nodes[obj.boundary]
    assert obj.area == pytest.approx(signed_area(poly), rel=1e-12)
    exact = np.pi * o.width * o.height / 4
    assert 0 < 1 - obj.area / exact < 3e-3  # the inscribed polygon, (2 pi / n)^2 / 6 short
    # lumping a third of each triangle to its vertices keeps the centre of gravity
    x, y = poly.T
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    centroid = np.array([(x + np.roll(x, -1)) @ cross, (y + np.roll(y, -1)) @ cross]) / (6 * signed_area(poly))
    assert np.allclose(G[:, 1] @ obj.nodes / G[:, 1].sum(), centroid, rtol=0, atol=1e-12 * scenario.size)


def test_gravity_lumps_a_third_of_each_triangle():
    corners = np.array([[0.0, 0.0], [0.02, 0.0], [0.0, 0.01], [0.02, 0.01]])
    obj = SolidObject(corners, np.array([[0, 1, 2], [1, 3, 2]]), 4, E, NU, RHO, DEPTH)
    third = RHO * GRAVITY * DEPTH * 1e-4 / 3  # each triangle has area 1e-4 m^2
    assert np.allclose(obj.gravity()[1::2], -third * np.array([1, 2, 2, 1]), rtol=1e-14)


# -- the mesh --------------------------------------------------------------------------
def test_boundary_is_the_outline_in_order_and_triangles_ccw(scenario):
    obj = scenario.build_object()
    nb = scenario.spec.object.nodes
    assert obj.kind == "solid" and obj.n_boundary == nb
    assert np.array_equal(obj.boundary, np.arange(nb))
    assert np.array_equal(obj.nodes[:nb], scenario.outline)
    i = np.arange(nb)
    expected = np.unique(np.sort(np.column_stack([i, (i + 1) % nb]), axis=1), axis=0)
    assert np.array_equal(boundary_edges(obj.triangles), expected)
    areas = obj.triangle_areas()
    assert np.all(areas > 0)
    assert areas.max() <= default_max_area(scenario.outline) * (1 + 1e-12)
    assert len(np.unique(obj.triangles)) == obj.n  # every node is used


def test_default_max_area_is_an_equilateral_triangle_of_the_spacing():
    square = resample_polygon(np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]]), 40)  # spacing 0.01 m
    assert default_max_area(square) == pytest.approx(np.sqrt(3) / 4 * 1e-4, rel=1e-12)


def test_max_area_from_the_scenario_is_respected(scenario):
    fine = scenario.replace(object={"max_area": 2e-6}).build_object()
    coarse = scenario.build_object()
    areas = fine.triangle_areas()
    # the boundary is never split, so next to it the spacing, not max_area, bounds the triangles
    assert areas.max() <= default_max_area(scenario.outline)
    assert np.median(areas) <= 2e-6
    assert len(fine.triangles) > 2 * len(coarse.triangles)
    assert np.array_equal(fine.nodes[: fine.n_boundary], coarse.nodes[: coarse.n_boundary])


def test_area_switch_writes_plain_digits_even_for_tiny_areas():
    for a in (2.0, 1e-5, 3.3e-13, 1.234567e-15):
        switch = area_switch(a)
        assert switch.startswith("pqYa") and "e" not in switch.lower()[4:]
        assert float(switch[4:]) == pytest.approx(a, rel=1e-5)
    with pytest.raises(ValueError):
        area_switch(0.0)


def test_tiny_object_meshes_with_tiny_max_area():
    outline = ellipse_outline(1e-5, 7e-6, 24)  # a 10 micrometre ellipse, area 5.5e-11 m^2
    max_area = 2.5e-13  # "%.12f" would write a0.000000000000
    obj = SolidObject.from_outline(outline, E, NU, RHO, DEPTH, max_area)
    assert np.median(obj.triangle_areas()) <= max_area
    assert len(obj.triangles) >= obj.area / max_area  # without the bound: about 30 triangles
    assert np.array_equal(obj.nodes[:24], outline)
