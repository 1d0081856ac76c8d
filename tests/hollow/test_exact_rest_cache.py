"""The exact rest state found once per object (fingerlift.hollow.exact.cached_rest): a hit is the
state a fresh computation gives, and what the grasps compute does not depend on which placement
came first."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import fingerlift as fl
from fingerlift.fem.exact_rest import exact_rest
from fingerlift.fem.exact_ring import ExactRing
from fingerlift.hollow import exact
from fingerlift.hollow.cspace import HollowCSpace
from fingerlift.scenario import Friction

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"


def grasp_states(obj, supports, fingers):
    """A held and a hanging state of the exact grasp at ``fingers`` (their floats)."""
    space = HollowCSpace.build(obj, fingers, supports, Friction(0.5, 0.8))
    grasp = exact.exact_grasp(obj, space)
    held = grasp.solve(np.array([0.002, 0.006, -0.002, 0.006]))
    hang = grasp.hang(np.array([0.004, 0.02, -0.004, 0.02]))
    return np.concatenate([held.displacement.ravel(), held.finger_forces.ravel(), hang.displacement.ravel(),
                           hang.finger_forces.ravel()])


def test_cached_rest_is_the_computed_one_and_order_does_not_matter():
    sc = fl.load_scenario(EXAMPLE)
    obj = sc.build_object()
    sup = sc.support_nodes
    exact.clear_rest_cache()
    fresh = exact_rest(ExactRing.from_object(obj), sup)
    hit = exact.cached_rest(ExactRing.from_object(obj), sup)
    assert np.array_equal(hit.displacement, fresh.displacement)
    assert np.array_equal(hit.support_forces, fresh.support_forces)
    assert hit.stability == fresh.stability
    assert exact.cached_rest(ExactRing.from_object(obj), sup) is hit
    assert not hit.displacement.flags.writeable
    # one placement planned first (cache cold) and after another one (cache warm): the same floats
    exact.clear_rest_cache()
    a_cold = grasp_states(obj, sup, (30, 90))
    b = grasp_states(obj, sup, (40, 80))
    a_warm = grasp_states(obj, sup, (30, 90))
    assert np.array_equal(a_cold, a_warm)
    exact.clear_rest_cache()
    assert np.array_equal(grasp_states(obj, sup, (40, 80)), b)
