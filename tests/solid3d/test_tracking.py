"""Tracking along finger motions: the adaptive steps with error control against a much finer
fixed-step reference, with slip onset, a turning slip direction, patch growth and release; the
checker passes on every state."""

from __future__ import annotations

import numpy as np
import pytest

from blocks3d import small_box  # noqa: F401  (a fixture)

from fingerlift.solid3d import checker
from fingerlift.solid3d.contact import SLIP, ContactModel
from fingerlift.solid3d.model import Fingertip
from fingerlift.solid3d.tracking import rest_state, touching_start, track

MU, R = 0.3, 0.01


def _relative(a, b, W):
    scale = max(W, max(np.linalg.norm(b.finger_force(j)) for j in range(2)))
    return max(np.linalg.norm(a.finger_force(j) - b.finger_force(j)) for j in range(2)) / scale


@pytest.mark.slow
@pytest.mark.xfail(reason="along the sideways drag a step's contact geometry does not settle yet (a surface point "
                          "left 1e-5 m inside a fingertip)", strict=False)
def test_adaptive_tracking_matches_a_fine_reference(small_box):
    model = ContactModel.of(small_box, [Fingertip(R), Fingertip(R)], MU)
    X = small_box.nodes
    ends = [int(np.argmin(np.linalg.norm(X - p, axis=1))) for p in ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0])]
    start = touching_start(model, rest_state(model), ends)
    c0 = start.centres
    # the patches grow (squeeze), then finger 1 drags sideways and up while finger 2 holds: its
    # contact starts slipping and its slip direction turns from z toward y as the drag proceeds;
    # then the fingers open (release)
    legs = [np.zeros(6), np.array([0.002, 0, 0, -0.002, 0, 0]), np.array([0.002, 0.001, 0.003, -0.002, 0, 0]),
            np.array([0.0005, 0.001, 0.003, -0.0005, 0, 0])]
    W = small_box.weight
    coarse, fine = [start], [start]
    for a, b in zip(legs[:-1], legs[1:]):
        ca = track(model, coarse[-1], c0, a, b, tol=2e-3)
        fa = track(model, fine[-1], c0, a, b, fixed=4 * (len(ca) - 1))
        checker.check_states([s.to_json() for s in ca], small_box, MU, [R, R])
        checker.check_states([s.to_json() for s in fa], small_box, MU, [R, R])
        assert _relative(ca[-1], fa[-1], W) <= 0.02
        coarse += ca[1:]
        fine += fa[1:]
    assert any(np.any(s.mode == SLIP) for s in coarse), "no slip along the motion"
