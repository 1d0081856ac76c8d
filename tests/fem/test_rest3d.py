"""A 3-D solid at rest on the frictionless table (fingerlift.fem.rest3d): force balance, no
surface node below the table, complementarity, pins that carry nothing, patches and points."""

from __future__ import annotations

import numpy as np
import pytest

from fingerlift.fem.rest3d import TableContactError3D, pin_dofs, rest_state
from fingerlift.fem.solid3d import Solid3D

gmsh = pytest.importorskip("gmsh")

from fingerlift.fem.mesh3d import Shape3D, SizeField, tetrahedralize  # noqa: E402


def meshed(shape, edge_fraction, order=1, young=1e5, poisson=0.3, density=500.0):
    v, t = tetrahedralize(SizeField(shape.extents.max() * edge_fraction), shape=shape)
    return Solid3D.from_tets(v, t, young, poisson, density, order=order)


def check_rest(obj, rest):
    """The invariants of every resting state, each recomputed here from K, G and the mesh."""
    W, L = obj.weight, obj.size
    F = rest.forces
    assert np.isclose(F[:, 1].sum(), W, rtol=1e-9)  # the table carries the weight
    assert np.abs(F[:, [0, 2]]).max() == 0  # frictionless
    r = obj.stiffness() @ rest.displacement.ravel() - obj.gravity() - F.ravel()
    assert np.abs(r).max() <= 1e-9 * W  # equilibrium at every dof, the pinned ones included
    surf = obj.surface_nodes()
    gap = obj.nodes[:, 1] + rest.displacement[:, 1]
    assert gap[surf].min() >= -1e-9 * L  # every surface node at or above the table
    assert np.abs(gap[rest.table_contacts]).max() <= 1e-9 * L  # contacts touch it ...
    assert rest.table_forces.min() >= -1e-9 * W  # ... and only push
    assert np.abs(rest.pin_forces).max() <= 1e-9 * W  # the pins change no force
    u = rest.displacement
    assert np.abs(u[:, [0, 2]].mean(axis=0)).max() <= 1e-9 * np.abs(u).max()  # no drift (the gauge)
    # the moment of the table forces balances gravity's about the x and z axes
    G = obj.gravity().reshape(-1, 3)
    x, z = obj.nodes[:, 0], obj.nodes[:, 2]
    for arm in (x, z):
        assert abs(arm @ (F[:, 1] + G[:, 1])) <= 1e-9 * W * L


def test_a_flat_bottom_rests_on_a_patch():
    obj = meshed(Shape3D("box", (0.06, 0.03, 0.04)), 1 / 6)
    rest = rest_state(obj)
    check_rest(obj, rest)
    bottom = obj.surface_nodes()[obj.nodes[obj.surface_nodes(), 1] == 0]
    assert set(rest.table_contacts) == set(bottom)  # the whole face touches
    assert len(rest.table_contacts) > 20


def test_a_round_bottom_rests_on_a_few_nodes_below_its_centre_of_mass():
    obj = meshed(Shape3D("ellipsoid", (0.05, 0.04, 0.045)), 1 / 8)
    rest = rest_state(obj)
    check_rest(obj, rest)
    assert 3 <= len(rest.table_contacts) <= 30
    xz = obj.nodes[rest.table_contacts][:, [0, 2]]
    assert np.ptp(xz, axis=0).max() < 0.3 * obj.size  # near the bottom


@pytest.mark.parametrize("shape", [Shape3D("cylinder", radius=0.015, length=0.05, axis="z"),
                                   Shape3D("capsule", radius=0.012, length=0.05, axis="x")])
def test_lying_cylinders_and_capsules_rest_on_their_side(shape):
    obj = meshed(shape, 1 / 8)
    rest = rest_state(obj)
    check_rest(obj, rest)


def test_p2_cup_rests_on_its_bottom_ring_and_disk():
    obj = meshed(Shape3D("cylinder", radius=0.03, length=0.04, axis="y", wall=0.003), 1 / 4, order=2)
    rest = rest_state(obj)
    check_rest(obj, rest)
    assert obj.order == 2 and obj.elements.shape[1] == 10


def test_pins_are_three_dofs_that_hold_the_horizontal_translations_and_the_turn():
    rng = np.random.default_rng(np.random.SeedSequence(5))
    for _ in range(20):
        pts = rng.uniform(-0.02, 0.02, (6, 3))
        pins = pin_dofs(pts, np.arange(6))
        r = pts - pts.mean(axis=0)
        modes = np.stack([np.tile([1.0, 0, 0], (6, 1)), np.tile([0, 0, 1.0], (6, 1)),
                          np.cross([0, 1.0, 0], r)], axis=-1).reshape(18, 3)
        s = np.linalg.svd(modes[pins], compute_uv=False)
        assert s.min() > 1e-3 * s.max()  # regular: the pins hold the three modes, statically determinate


def test_a_box_on_its_corner_tips_over():
    obj = meshed(Shape3D("box", (0.04, 0.03, 0.02)), 1 / 4)
    a = 0.3
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    b = 0.2
    R = R @ np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    nodes = obj.nodes @ R.T
    tilted = Solid3D.from_tets(nodes, obj.elements, obj.young, obj.poisson, obj.density, lift=False)
    tilted = Solid3D(tilted.nodes - [0, tilted.nodes[:, 1].min(), 0], tilted.elements, tilted.surface,
                     tilted.young, tilted.poisson, tilted.density, 1)
    with pytest.raises(TableContactError3D, match="tip over"):
        rest_state(tilted)
    settled = Solid3D.from_tets(nodes, obj.elements, obj.young, obj.poisson, obj.density)  # turned onto a face
    check_rest(settled, rest_state(settled))
