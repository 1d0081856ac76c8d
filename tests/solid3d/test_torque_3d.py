"""A lifted object held by two patches has no free rotation: the torque about the line through
the two fingertips is carried by the patches.

The box is gripped off its centre of mass (the finger line 1 cm beside it), so its weight has
a moment W d about the finger line; two point contacts on that line could not resist it (the
object would turn freely about the line), the two patches do, by their tangential forces'
moment about the line."""

from __future__ import annotations

import numpy as np
import pytest

from blocks3d import small_box  # noqa: F401  (a fixture)

from fingerlift.scenario import Friction
from fingerlift.solid3d import checker
from fingerlift.solid3d.contact import ContactModel
from fingerlift.solid3d.model import Fingertip
from fingerlift.solid3d.tracking import lifted, rest_state, touching_start, track

MU, R, D = 0.8, 0.01, 0.01


@pytest.fixture(scope="module")
def held(small_box):
    """Squeeze by 2 mm each, lift by 1 cm (adaptive steps: about a minute and a half)."""
    model = ContactModel.of(small_box, [Fingertip(R), Fingertip(R)], Friction(MU))
    rest = rest_state(model)
    X = small_box.nodes
    ends = [int(np.argmin(np.linalg.norm(X - p, axis=1))) for p in ([-0.03, 0.02, D], [0.03, 0.02, D])]
    start = touching_start(model, rest, ends)
    c0 = start.centres
    squeeze = np.array([0.002, 0, 0, -0.002, 0, 0])
    lift = squeeze + np.array([0, 0.01, 0, 0, 0.01, 0])
    a = track(model, start, c0, np.zeros(6), squeeze, fixed=3)
    b = track(model, a[-1], c0, squeeze, lift)  # adaptive: the steps shrink where the box leaves the table
    return model, a + b[1:]


@pytest.mark.slow
def test_the_patches_carry_the_torque_about_the_finger_line(small_box, held):
    model, states = held
    end = states[-1]
    assert lifted(end)
    checker.check_states([s.to_json() for s in states], small_box, MU, [R, R])
    W = small_box.weight
    c = end.centres
    axis = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
    # linear elasticity balances the loads on the reference nodes (eq. 2): the moment of gravity
    # and of the contact forces about the finger line cancel there
    X = small_box.nodes
    G = small_box.gravity().reshape(-1, 3)
    m_gravity = float(np.sum(np.cross(X - c[0], G) @ axis))
    m_contacts = float(np.sum(np.cross(X - c[0], end.nodal_forces) @ axis))
    assert abs(m_gravity) >= 0.5 * W * D  # the grip is off the centre of mass
    assert abs(m_contacts + m_gravity) <= 1e-8 * W * small_box.size
    # at the deformed contact points the normal forces pass through the fingertips' centres, on
    # the line: no moment about it; the patches' friction carries gravity's moment (to the small
    # rotations of linear theory: the points have moved by u, a few per cent of the lever arm)
    x = end.points(model)
    q = np.stack([model.tips[j].offset(xi, c[j]) for xi, j in zip(x, end.finger)])
    n = q / np.linalg.norm(q, axis=1, keepdims=True)
    fn = np.einsum("ki,ki->k", end.force, n)[:, None] * n
    m_normal = float(np.sum(np.cross(x - c[0], fn) @ axis))
    m_friction = float(np.sum(np.cross(x - c[0], end.force - fn) @ axis))
    assert abs(m_normal) <= 1e-6 * abs(m_gravity)
    assert abs(m_friction + m_gravity) <= 0.05 * abs(m_gravity)


@pytest.mark.slow
def test_no_free_rotation_the_contacts_fix_all_six_rigid_modes(small_box, held):
    """The rigid motions seen by the contact points (their displacement along the normal and
    both tangents: all three rows of a sticking point) have rank 6, in particular the turn
    about the finger line moves some contact point; and the state's rotation about the line is
    bounded (the box has not turned over)."""
    model, states = held
    end = states[-1]
    c = end.centres
    axis = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
    x = end.points(model)
    # the rigid modes, built here: translations and rotations about the finger line's point c0
    rows = []
    for xi in x:
        r = (xi - c[0]) / R  # rotations in units of 1 / R
        rows.append(np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])]))
    A = np.vstack(rows)  # (3k, 6): point displacement from (translation, rotation)
    s = np.linalg.svd(A, compute_uv=False)
    assert s[-1] >= 1e-3 * s[0]
    # the turn about the finger line moves some contact point (by at least 1e-3 R per radian)
    turn = np.hstack([np.zeros(3), axis])
    moved = np.linalg.norm((A @ turn).reshape(-1, 3), axis=1).max()
    assert moved >= 1e-3
    # the state's rotation about the line: the displacement's best-fit rigid rotation is small
    P0, U = small_box.nodes, end.u
    cen = P0.mean(axis=0)
    B = np.vstack([np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])])
                   for r in P0 - cen])
    fit, *_ = np.linalg.lstsq(B, U.ravel(), rcond=None)
    angle = abs(float(fit[3:] @ axis))
    # held, not turned over: on this coarse mesh (two or three points per patch) the box turns by
    # about 0.24 rad as it is lifted, its patches partly slipping, until their friction carries W D
    assert np.isfinite(angle) and angle <= 0.5
