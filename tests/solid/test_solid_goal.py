"""The goal estimate of solids (fingerlift.solid.goal, Section IV-B) on the example sponge meshed
coarsely (30 boundary nodes): the goal recomputed independently from a contact solve at it (the
lowest node at the lift-off clearance, eq. 25; the aggregate forces inside the narrowed cones,
eqs. 29, 30; the energy of eq. 31 from K and G), least energy along the lift-off line (eq. 27),
and the refusals (a finger touching nothing, a squeeze beyond the limit)."""

from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.solid.contact import FREE, STICK, aggregate_forces, solve_state
from fingerlift.solid.goal import GOAL_CONE_MARGIN, LIFT_CLEARANCE, estimate_goal, squeeze_estimate, squeeze_range
from fingerlift.solid.space import SolidSpace

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"


@pytest.fixture(scope="module")
def coarse():
    d = tomllib.loads(EXAMPLE.read_text())
    d["object"]["nodes"] = 30  # about 250 triangles
    space = SolidSpace.of(fl.Scenario.from_dict(d))
    est, info = squeeze_estimate(space)
    assert est is not None and est.feasible, info
    return space, est, info


def energy(space, st):
    """Total potential energy (J) of a state, eq. (31): 1/2 d^T K d - G^T d on the whole mesh."""
    d = space.model.condensation.displacement(st.u.ravel())
    return 0.5 * d @ (space.obj.stiffness() @ d) - space.obj.gravity() @ d


def test_the_goal_is_a_lift_off_state_inside_the_narrowed_cones(coarse):
    space, est, _ = coarse
    model = space.model
    phi0, v0 = est.line
    np.testing.assert_allclose(est.phi, phi0 + est.t * v0, rtol=1e-12)
    lo, hi = est.interval
    assert lo <= est.t <= hi and np.linalg.norm(v0) == pytest.approx(1.0)
    at = solve_state(model, est.glued, space.centres(est.phi))  # recomputed, not the estimate's linearization
    y = model.reference[:, 1] + at.u[:, 1]
    assert y.min() == pytest.approx(LIFT_CLEARANCE * model.size, rel=1e-6)  # eq. (25): just off the table
    assert int(np.argmin(y)) == est.lowest
    agg = aggregate_forces(model, at)
    k = (1 - GOAL_CONE_MARGIN) * space.kappa * model.mu
    assert np.all(agg[:, 1] > 0) and np.all(np.abs(agg[:, 0]) <= k * agg[:, 1] + 1e-9 * model.weight)
    assert agg[:, 1].sum() > 0 and est.energy == pytest.approx(energy(space, at), rel=1e-6, abs=1e-12)
    assert est.contacts == space.contacts(est.glued) and all(est.contacts)


def test_the_goal_has_the_least_energy_on_the_feasible_part_of_the_line(coarse):
    space, est, _ = coarse
    phi0, v0 = est.line
    lo, hi = est.interval
    dt = 0.05 * np.linalg.norm(est.phi)
    here = energy(space, solve_state(space.model, est.glued, space.centres(est.phi)))
    for t in (est.t - dt, est.t + dt):
        if lo <= t <= hi:
            there = solve_state(space.model, est.glued, space.centres(phi0 + t * v0))
            assert energy(space, there) >= here - 1e-12 * abs(here)


def test_a_squeeze_beyond_the_limit_and_a_finger_touching_nothing_are_refused(coarse):
    space, est, info = coarse
    reached = solve_state(space.model, space.start, space.centres(np.array([info["s"], 0.0])))
    again = estimate_goal(space, reached, [info["s"], 0.0])
    np.testing.assert_allclose(again.phi, est.phi, rtol=1e-9)  # the same region: the same goal
    short = estimate_goal(space, reached, [info["s"], 0.0], max_squeeze=0.5 * est.phi[0])
    assert not short.feasible and short.phi is None and "beyond the squeeze limit" in short.reason
    assert 0 < squeeze_range(space) and est.phi[0] <= squeeze_range(space)
    start = space.start
    untouched = replace(start, mode=np.where(start.mode >= STICK, FREE, start.mode).astype(np.int8),
                        finger=np.full_like(start.finger, -1))
    free = estimate_goal(space, untouched, [0.0, 0.0])
    assert not free.feasible and "touches nothing" in free.reason
