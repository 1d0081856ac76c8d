"""The C-space of solids (fingerlift.solid.space) on the example sponge meshed coarsely: the (s, l)
basis (orthonormal; s squeezes along the line of the fingertips, l lifts both), the centres it
gives, the contact regions, the extender's cut-back and its observer, and the vulnerability of
eq. (24) recomputed from the aggregate forces."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.solid.contact import aggregate_forces
from fingerlift.solid.space import SolidExtender, SolidSpace, vulnerability

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"


@pytest.fixture(scope="module")
def space():
    d = tomllib.loads(EXAMPLE.read_text())
    d["object"]["nodes"] = 30
    return SolidSpace.of(fl.Scenario.from_dict(d))


def test_the_basis_squeezes_along_the_fingertips_line_and_lifts_both(space):
    B = space.basis
    np.testing.assert_allclose(B.T @ B, np.eye(2), atol=1e-14)
    q1, q2 = space.start.centres
    c = space.centres([1e-3, 0.0])
    # a squeeze of s moves each fingertip s / sqrt(2) toward the other: their distance shrinks by sqrt(2) s
    assert np.linalg.norm(c[1] - c[0]) == pytest.approx(np.linalg.norm(q2 - q1) - np.sqrt(2) * 1e-3, rel=1e-12)
    lift = space.centres([0.0, 2e-3]) - space.start.centres
    np.testing.assert_allclose(lift, [[0.0, 2e-3 / np.sqrt(2)]] * 2, atol=1e-18)
    np.testing.assert_allclose(space.centres([0.0, 0.0]), space.start.centres, atol=0)
    # at rest each fingertip touches its finger node at the radius
    P = space.model.reference + space.start.u
    for j, i in enumerate(space.finger_nodes):
        assert np.linalg.norm(P[i] - space.start.centres[j]) == pytest.approx(space.model.radius, rel=1e-12)
    assert space.contacts(space.start) == ((space.finger_nodes[0],), (space.finger_nodes[1],))
    assert space.kappa == space.friction.kappa and space.friction.mu == space.model.mu


def test_the_extender_cuts_a_motion_leaving_the_space_back_and_reports_tree_states(space):
    seen = []
    ext = SolidExtender(space, backoff=0.5, observer=lambda phi, st: seen.append((np.asarray(phi), st)))
    lam, st = ext.extend(space.start, np.zeros(2), np.array([5e-4, 0.0]))  # a small squeeze: valid
    assert lam == 1.0 and ext.simulations == 1 and seen and np.allclose(seen[-1][0], [5e-4, 0.0])
    away = np.array([0.0, -0.1])  # both fingertips 7 cm down: through the object and the table
    seg = space.motion(space.start, away)
    assert 0 < seg.t < 1 and seg.violation
    lam, st = ext.extend(space.start, np.zeros(2), away)
    assert lam == pytest.approx(0.5 * seg.t, rel=1e-12) and ext.simulations == 2
    np.testing.assert_allclose(seen[-1][0], lam * away, rtol=1e-12)
    np.testing.assert_allclose(st.centres, space.centres(lam * away), atol=1e-12)  # the state at the cut


def test_the_vulnerability_is_each_aggregate_forces_angle_over_the_friction_angle(space):
    squeezed = space.motion(space.start, [1e-3, 2e-3]).state
    agg = aggregate_forces(space.model, squeezed)
    expect = np.arctan2(np.abs(agg[:, 0]), agg[:, 1]) / np.arctan(space.model.mu)
    np.testing.assert_allclose(vulnerability(space, squeezed), expect, rtol=1e-12)
    assert np.all(vulnerability(space, space.start) == 0.0)  # unloaded fingers
