"""The slab limit (3-D objects, parts 1 and 2): a thin slab pressed by two cylinders spanning its
depth is the 2-D plane-stress solid on the same outline under the same load.

* The load scaling (default): the 3-D slab and the 2-D solid weigh the same, and under the same
  line loads (a squeeze's resultant spread over the depth) the 3-D slab deforms as the 2-D
  plane-stress solid within 1 % (0.13 % and 0.44 % measured), and not as plane strain (off by more
  than 5 %): with the 3-D E and nu as they are, no conversion enters.
* The contact slab limit (slow, expected to fail): the same finger displacement in both models,
  finger forces and patches within 3 %. The 3-D solver follows the squeeze of 1 mm (four steps)
  and the lift of 0.5 mm, but the cylinder meets the faceted face at chord points beside the node
  line: the 3-D normal force is 10 % above the 2-D one and its patch half as wide
  (docs/contact3d.md, "The slab limit").
"""

from __future__ import annotations

import numpy as np
import pytest

from slabs import line_load, patch_2d, patch_3d, plane_strain_solid, press_2d, press_3d, slab_pair

from fingerlift.scenario import Friction
from fingerlift.solid.contact import BoundaryModel
from fingerlift.solid3d.model import ContactError, SurfaceCompliance

WIDTH, HEIGHT, DEPTH = 0.06, 0.04, 0.002
FINGER_Y = 0.02
R, MU = 0.01, 0.8


def _node(points, p) -> int:
    return int(np.argmin(np.linalg.norm(np.asarray(points) - np.asarray(p), axis=1)))


def squeeze_response_3d(obj3, P: float) -> np.ndarray:
    """(height change at x = 0, width change at y = 3 h / 4) (m) of the slab squeezed by +-P (N)
    along x on its side node lines at FINGER_Y."""
    F = line_load(obj3, -WIDTH / 2, FINGER_Y, [P, 0, 0]) + line_load(obj3, WIDTH / 2, FINGER_Y, [-P, 0, 0])
    u = SurfaceCompliance.of(obj3).solve(F.ravel()).reshape(-1, 3)
    X = obj3.nodes

    def mean(p, d):
        on = np.flatnonzero(np.linalg.norm(X[:, :2] - np.asarray(p), axis=1) <= 1e-9 * obj3.size)
        return u[on, d].mean()

    y = 0.75 * HEIGHT
    return np.array([mean([0, HEIGHT], 1) - mean([0, 0], 1), mean([WIDTH / 2, y], 0) - mean([-WIDTH / 2, y], 0)])


def squeeze_response_2d(obj2, P: float) -> np.ndarray:
    """The same for the 2-D solid, +-P at its side nodes at FINGER_Y."""
    model = BoundaryModel.of(obj2, Friction(MU), R)
    B = model.reference
    f = np.zeros(B.shape)
    f[_node(B, [-WIDTH / 2, FINGER_Y]), 0] = P
    f[_node(B, [WIDTH / 2, FINGER_Y]), 0] = -P
    u = (model.S_plus @ f.ravel()).reshape(-1, 2)  # minimum-norm: rigid modes do not change the measures
    y = 0.75 * HEIGHT
    return np.array([u[_node(B, [0, HEIGHT]), 1] - u[_node(B, [0, 0]), 1],
                     u[_node(B, [WIDTH / 2, y]), 0] - u[_node(B, [-WIDTH / 2, y]), 0]])


@pytest.fixture(scope="module")
def fine_slab():
    return slab_pair(WIDTH, HEIGHT, DEPTH, spacing=0.001, layers=2, poisson=0.3)


def test_same_outline_same_weight(fine_slab):
    obj3, obj2 = fine_slab
    assert abs(obj3.weight - obj2.weight) <= 1e-12 * obj2.weight
    assert abs(-obj3.gravity()[1::3].sum() - obj3.weight) <= 1e-12 * obj3.weight
    # the 2-D outline is the 3-D mid-section's boundary
    B = obj2.nodes[: obj2.n_boundary]
    X = obj3.nodes[np.abs(obj3.nodes[:, 2]) <= 1e-12]
    assert max(np.linalg.norm(X[:, :2] - b, axis=1).min() for b in B) <= 1e-12


def test_thin_slab_deforms_in_plane_stress(fine_slab):
    """Equal and opposite line loads of 10 W: the height and width changes of the 3-D slab are the
    2-D plane-stress solid's within 1 % and not plane strain's."""
    obj3, obj2 = fine_slab
    P = 10 * obj2.weight
    r3, r2 = squeeze_response_3d(obj3, P), squeeze_response_2d(obj2, P)
    strain = squeeze_response_2d(plane_strain_solid(obj2), P)
    assert r2[0] > 0 > r2[1]  # squeezed: taller, narrower
    assert np.all(np.abs(r3 / r2 - 1) <= 0.01), r3 / r2
    # the test can tell the two: plane strain is stiffer across and bulges more (nu / (1 - nu))
    assert np.max(np.abs(r3 / strain - 1)) > 0.05, r3 / strain


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=(ContactError, AssertionError),
                   reason="3-D cylinder contact on a faceted face: the squeeze and lift are followed, but at 2 mm "
                          "spacing the 3-D normal force is 10 % above the 2-D solid's, its patch half as wide "
                          "(docs/contact3d.md, 'The slab limit')")
def test_pressed_slab_matches_the_plane_stress_solid():
    """Squeeze 1 mm per finger, then lift 0.5 mm (the table still carries part of the weight): the
    finger forces (normal and tangential, relative to the normal force) and the patch half-width
    of the 3-D slab within 3 % of the 2-D solid's, at the same finger displacement."""
    obj3, obj2 = slab_pair(WIDTH, HEIGHT, DEPTH, spacing=0.002, layers=2, poisson=0.3)
    s, lift = 0.001, 0.0005
    m2, (_, st2) = press_2d(obj2, [[-WIDTH / 2, FINGER_Y], [WIDTH / 2, FINGER_Y]], R, MU,
                            [[[s, 0], [-s, 0]], [[0, lift], [0, lift]]])
    m3, (_, st3) = press_3d(obj3, [[-WIDTH / 2, FINGER_Y, 0], [WIDTH / 2, FINGER_Y, 0]], R, MU,
                            [[[s, 0, 0], [-s, 0, 0]], [[0, lift, 0], [0, lift, 0]]], fixed=4)
    for j in range(2):
        f2, f3 = st2.finger_force(j), st3.finger_force(j)
        scale = abs(f2[0])
        assert abs(f3[0] - f2[0]) <= 0.03 * scale
        assert abs(f3[1] - f2[1]) <= 0.03 * scale
        (a2, n2), (a3, n3) = patch_2d(m2, st2, j), patch_3d(m3, st3, j)
        assert n2 >= 3 and n3 >= 3
        assert abs(a3 - a2) <= 0.03 * a2


# -- whole plans -----------------------------------------------------------------------------------
def plan_pair():
    """The 2-D solid planner and the 3-D planner on the slab of tests/solid3d/slab_2d.toml and
    slab_3d.toml (the same outline, material and grasp; both on slab_pair's meshes, 2 mm spacing)."""
    from pathlib import Path

    from fingerlift.fem.rest import solid_rest
    from fingerlift.scenario import load_scenario
    from fingerlift.solid.plan import plan_solid
    from fingerlift.solid.space import SolidSpace
    from fingerlift.solid3d.model import Fingertip
    from fingerlift.solid3d.plan import plan_solid3d
    from fingerlift.solid3d.space import Space3D

    here = Path(__file__).parent
    sc2, sc3 = load_scenario(here / "slab_2d.toml"), load_scenario(here / "slab_3d.toml")
    obj3, obj2 = slab_pair(WIDTH, HEIGHT, DEPTH, spacing=0.002, layers=2, poisson=0.3)
    g = sc2.grasp
    space2 = SolidSpace.of(sc2, (obj2, BoundaryModel.of(obj2, g.friction, g.finger_radius), solid_rest(obj2)))
    X = obj3.nodes
    ends = [_node(X, [-WIDTH / 2, FINGER_Y, 0]), _node(X, [WIDTH / 2, FINGER_Y, 0])]
    space3 = Space3D.build(obj3, [Fingertip(g.finger_radius, (0.0, 0.0, 1.0))] * 2, g.friction, ends)
    return plan_solid(sc2, space=space2), plan_solid3d(sc3, space=space3)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the 3-D squeeze of the slab does not get through the contact solver "
                                       "(docs/contact3d.md, 'The slab limit')")
def test_slab_plans_agree():
    """The goal in (squeeze, lift) and the work of the 3-D plan within 3 % of the 2-D plan's; the
    3-D goal has no tilt."""
    p2, p3 = plan_pair()
    assert p2.feasible, p2.reason
    assert p3.feasible, p3.reason
    g2, g3 = np.asarray(p2.goal.phi, float), np.asarray(p3.goal.phi, float)
    assert np.all(np.abs(g3[:2] - g2) <= 0.03 * np.abs(g2)), (g2, g3)
    assert abs(g3[2]) <= 0.03 * np.linalg.norm(g2)
    assert abs(p3.work - p2.work) <= 0.03 * p2.work
