"""The values a scenario hands down (fingerlift.scenario.Grasp, Placement): mu, kappa, the fingertip
radius, the finger and support nodes enter the mechanics and the planners by this one door."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES, hollow_dict

import fingerlift as fl
from fingerlift.hollow.cspace import HollowCSpace
from fingerlift.scenario import Friction, Grasp, Placement
from fingerlift.solid.contact import BoundaryModel
from fingerlift.solid.space import SolidSpace


def test_grasp_and_placement_carry_the_scenario_values():
    sc = fl.Scenario.from_dict(hollow_dict(grasp={"mu": 0.6, "kappa": 0.7}))
    assert sc.grasp == Grasp(Friction(0.6, 0.7), None)
    assert (sc.grasp.mu, sc.grasp.kappa) == (0.6, 0.7)
    assert sc.placement == Placement(tuple(sc.finger_nodes), tuple(sc.support_nodes))
    assert len(set(sc.placement.fingers) | set(sc.placement.supports)) == 4


def test_the_space_takes_mu_and_kappa_from_the_grasp_value():
    """A changed mu reaches the C-space through Scenario.grasp, and a space built from the values
    (HollowCSpace.placed) is the scenario's (HollowCSpace.of) to the bit."""
    sc = fl.Scenario.from_dict(hollow_dict())
    low = sc.replace(grasp={"mu": 0.3})
    a, b = HollowCSpace.of(sc), HollowCSpace.of(low)
    assert (a.mu, a.kappa) == (0.8, 0.9) and (b.mu, b.kappa) == (0.3, 0.9)
    c = HollowCSpace.placed(sc.build_object(), sc.placement, Grasp(Friction(0.3, 0.9)))
    assert np.array_equal(c.C, b.C) and np.array_equal(c.quadratic_forms[0], b.quadratic_forms[0])
    assert not np.array_equal(a.quadratic_forms[0], b.quadratic_forms[0])  # mu enters the cone constraints


def test_a_solid_holds_mu_and_kappa_as_one_value():
    """The solid's contact model holds the grasp's Friction (mu and kappa together); the space's
    kappa and the contact law's mu are that value's, and a changed kappa reaches both through it."""
    sc = fl.load_scenario(EXAMPLES / "ellipse_solid.toml").replace(object={"nodes": 24}, grasp={"mu": 0.6, "kappa": 0.7})
    space = SolidSpace.of(sc)
    assert space.friction == sc.grasp.friction == Friction(0.6, 0.7)
    assert space.friction is space.model.friction
    assert (space.model.mu, space.kappa) == (0.6, 0.7)
    other = SolidSpace.of(sc.replace(grasp={"kappa": 0.5}))
    assert (other.model.friction.mu, other.kappa) == (0.6, 0.5)
    assert Friction(0.6, 0.5).narrowed == 0.5 * 0.6
    with pytest.raises(TypeError, match="Friction"):  # a bare mu is refused at the door, not far inside
        BoundaryModel.of(space.obj, 0.6, sc.grasp.finger_radius)
