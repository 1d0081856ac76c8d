"""Audit: the ring FEM on non-uniform node spacing (bending lengths s_i, lumped gravity)."""

import numpy as np
import pytest

from fingerlift.fem.ring import RingObject


def uneven_circle(n=160, R=0.05, offset=0.4):
    """A circle whose segments alternate between (1 + offset) and (1 - offset) times the mean."""
    th = 2 * np.pi * (np.arange(n) + offset * (np.arange(n) % 2)) / n
    return RingObject(np.column_stack([R * np.cos(th), R + R * np.sin(th)]), 1e9, 1000.0, 5e-4, 0.01), th


def test_bending_energy_of_ovalization_is_mesh_independent_on_uneven_spacing():
    # u_r = a cos 2th, u_t = -a/2 sin 2th: zeta = -3 a cos(2th) / R^2, bending energy 9 pi EI a^2 / (2 R^3).
    # The curvature at a node lives on s_i = (l_{i-1} + l_i) / 2; using one neighbour's length
    # is off by ~19 % on this mesh. The (small) stretching energy is subtracted explicitly.
    R, a = 0.05, 1e-5
    obj, th = uneven_circle(R=R)
    er = np.column_stack([np.cos(th), np.sin(th)])
    et = np.column_stack([-np.sin(th), np.cos(th)])
    u = a * (np.cos(2 * th)[:, None] * er - 0.5 * np.sin(2 * th)[:, None] * et)
    total = 0.5 * u.ravel() @ obj.stiffness() @ u.ravel()
    length, t, _ = obj.segments()
    elong = np.einsum("ij,ij->i", t, np.roll(u, -1, axis=0) - u)
    stretch = 0.5 * obj.axial_stiffness * np.sum(elong**2 / length)
    assert total - stretch == pytest.approx(9 * np.pi * obj.bending_stiffness * a**2 / (2 * R**3), rel=0.01)


def test_lumped_gravity_acts_at_the_centre_line_centroid():
    # half of each segment's weight to each end node: the load's moment equals that of the
    # uniform line mass exactly, for any spacing
    obj, _ = uneven_circle(n=40, offset=0.45)
    nodes = obj.nodes + np.array([[0.01 * np.sin(3 * k), 0.0] for k in range(40)])  # break the symmetry
    obj = RingObject(nodes, obj.young, obj.density, obj.wall, obj.depth)
    G = obj.gravity()
    length = obj.segments()[0]
    mid = 0.5 * (nodes + np.roll(nodes, -1, axis=0))
    centroid_x = float(length @ mid[:, 0] / length.sum())
    assert -G.sum() == pytest.approx(obj.weight, rel=1e-12)
    assert float(G[1::2] @ nodes[:, 0] / G[1::2].sum()) == pytest.approx(centroid_x, rel=0, abs=1e-12)
