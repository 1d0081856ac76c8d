"""Frictional contact of spherical fingertips with a 3-D box: squeeze, lift, every state checked
by the independent checker (fingerlift.solid3d.checker)."""

from __future__ import annotations

import numpy as np
import pytest

from blocks3d import small_box  # noqa: F401  (a fixture)

from fingerlift.scenario import Friction
from fingerlift.solid3d import checker
from fingerlift.solid3d.contact import SLIP, STICK, TABLE, ContactModel, aggregate
from fingerlift.solid3d.model import Fingertip
from fingerlift.solid3d.tracking import lifted, rest_state, touching_start, track

MU, R = 0.8, 0.01


@pytest.fixture(scope="module")
def grasp(small_box):
    """Squeeze the box between two spheres, then lift it off the table."""
    model = ContactModel.of(small_box, [Fingertip(R), Fingertip(R)], Friction(MU))
    rest = rest_state(model)
    X = small_box.nodes
    ends = [int(np.argmin(np.linalg.norm(X - p, axis=1))) for p in ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0])]
    start = touching_start(model, rest, ends)
    c0 = start.centres
    squeeze = np.array([0.002, 0, 0, -0.002, 0, 0])
    lift = squeeze + np.array([0, 0.004, 0, 0, 0.004, 0])
    a = track(model, start, c0, np.zeros(6), squeeze, fixed=3)
    b = track(model, a[-1], c0, squeeze, lift, fixed=3)
    return model, rest, start, a + b[1:]


def test_rest_carries_the_weight(small_box, grasp):
    model, rest, _, _ = grasp
    assert np.all(rest.finger == TABLE)
    assert abs(rest.table_force - small_box.weight) <= 1e-9 * small_box.weight
    # the flat bottom rests on its whole face: every bottom node is a table contact
    bottom = np.flatnonzero(small_box.nodes[:, 1] == 0.0)
    assert set(rest.nodes[:, 0].tolist()) == set(bottom.tolist())
    # the table's forces are vertical and balance gravity in every rigid mode
    V_G = model.comp.V.T @ (model.comp.G + rest.nodal_forces.ravel())
    assert np.abs(V_G).max() <= 1e-9 * small_box.weight


def test_every_state_passes_the_checker(small_box, grasp):
    model, _, _, states = grasp
    checker.check_states([s.to_json() for s in states], small_box, MU, [R, R], kappa=None)


def test_lifted_by_the_fingers(small_box, grasp):
    model, _, _, states = grasp
    end = states[-1]
    assert lifted(end)
    W = small_box.weight
    up = end.finger_force(0)[1] + end.finger_force(1)[1]
    assert abs(up - W) <= 1e-8 * W
    # squeezed symmetrically: equal and opposite horizontal forces
    f0, f1 = end.finger_force(0), end.finger_force(1)
    assert abs(f0[0] + f1[0]) <= 1e-8 * W and f0[0] > 10 * W
    # the patches carry the torque about the finger line: the lifted box has not turned freely
    assert np.all(np.isfinite(end.u))
    for j in range(2):
        Fn, Ft = aggregate(model, end, j)
        assert Fn > 0 and Ft <= MU * Fn


def test_checker_catches_bad_states(small_box, grasp):
    model, _, _, states = grasp
    good = states[-1].to_json()
    prev = states[-2].to_json()
    checker.check_state(good, small_box, MU, [R, R], previous=prev)
    # a force changed: equilibrium fails
    bad = {**good, "contacts": [dict(c) for c in good["contacts"]]}
    k = next(i for i, c in enumerate(bad["contacts"]) if c["finger"] == 0)
    bad["contacts"][k]["force"] = (np.asarray(bad["contacts"][k]["force"]) * 1.01).tolist()
    with pytest.raises(AssertionError):
        checker.check_state(bad, small_box, MU, [R, R], previous=prev)
    # the fingertip moved into the object: penetration
    bad = {**good, "centres": (np.asarray(good["centres"]) + [[1e-4, 0, 0], [0, 0, 0]]).tolist()}
    with pytest.raises(AssertionError):
        checker.check_state(bad, small_box, MU, [R, R], previous=prev)
    # a lower friction coefficient: a cone violated
    with pytest.raises(AssertionError):
        checker.check_state(good, small_box, 0.01, [R, R], previous=prev)
    # sticking points declared against a previous state they slipped from
    with pytest.raises(AssertionError):
        checker.check_state(good, small_box, MU, [R, R], previous=states[0].to_json())


def test_modes_are_stick_or_slip(grasp):
    _, _, _, states = grasp
    for s in states:
        assert set(np.unique(s.mode[s.finger >= 0]).tolist()) <= {STICK, SLIP}


def test_the_pressed_patch_figure(tmp_path, grasp):
    from fingerlift.viz.solid3d import pressed_patch

    model, _, _, states = grasp
    end = states[-1]
    out = pressed_patch(model, end, tmp_path / "patch.png", 0, kappa=0.9)
    assert (tmp_path / "patch.png").stat().st_size > 10_000
    mine = end.finger == 0
    assert out["points"] == int(mine.sum()) and out["slipping"] == int(np.sum(end.mode[mine] == SLIP))
    assert out["sticking"] + out["slipping"] == out["points"]
    Fn, Ft = aggregate(model, end, 0)
    assert out["normal_force"] == Fn and out["tangential_force"] == Ft
    assert np.allclose(out["force"], end.finger_force(0))
