"""Tracking along finger motions: the adaptive steps with error control against a much finer
fixed-step reference, with patch growth, slip onset, a turning slip direction and release; the
checker passes on every state."""

from __future__ import annotations

import numpy as np
import pytest

from blocks3d import small_box  # noqa: F401  (a fixture)

from fingerlift.scenario import Friction
from fingerlift.solid3d import checker
from fingerlift.solid3d.contact import SLIP, TABLE, ContactModel
from fingerlift.solid3d.model import Fingertip
from fingerlift.solid3d.tracking import rest_state, touching_start, track

MU, R = 0.3, 0.01


def _relative(a, b, W):
    """Largest difference of the two finger forces relative to the force scale max(W, |F_j|)."""
    scale = max(W, max(np.linalg.norm(b.finger_force(j)) for j in range(2)))
    return max(np.linalg.norm(a.finger_force(j) - b.finger_force(j)) for j in range(2)) / scale


def _slip_direction(model, s, j):
    """Unit direction (3,) of the tangential force of fingertip j's slipping points, or None."""
    k = np.flatnonzero((s.finger == j) & (s.mode == SLIP))
    if not len(k):
        return None
    x = s.points(model)[k]
    q = model.tips[j].offset(x, s.centres[j])
    n = q / np.linalg.norm(q, axis=1, keepdims=True)
    f = s.force[k]
    ft = (f - np.einsum("ki,ki->k", f, n)[:, None] * n).sum(axis=0)
    return ft / np.linalg.norm(ft) if np.linalg.norm(ft) > 0 else None


@pytest.mark.slow
def test_adaptive_tracking_matches_a_fine_reference(small_box):
    model = ContactModel.of(small_box, [Fingertip(R), Fingertip(R)], Friction(MU))
    X = small_box.nodes
    ends = [int(np.argmin(np.linalg.norm(X - p, axis=1))) for p in ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0])]
    start = touching_start(model, rest_state(model), ends)
    c0 = start.centres
    # the patches grow (squeeze); finger 1 drags sideways (z) while finger 2 holds: the box turns
    # about the vertical until finger 1's patch slips; finger 1 then drags down, the table holding
    # the box, so its slip direction turns from z toward -y; then the fingers open (release)
    legs = [np.zeros(6), np.array([0.002, 0, 0, -0.002, 0, 0]), np.array([0.002, 0, 0.003, -0.002, 0, 0]),
            np.array([0.002, -0.002, 0.003, -0.002, 0, 0]), np.array([-0.0005, -0.002, 0.003, 0.0005, 0, 0])]
    W = small_box.weight
    coarse, fine = [start], [start]
    for a, b in zip(legs[:-1], legs[1:]):
        ca = track(model, coarse[-1], c0, a, b, tol=2e-3)
        fa = track(model, fine[-1], c0, a, b, fixed=4 * (len(ca) - 1))
        checker.check_states([s.to_json() for s in ca], small_box, MU, [R, R])
        checker.check_states([s.to_json() for s in fa], small_box, MU, [R, R])
        diff = _relative(ca[-1], fa[-1], W)
        print(f"leg to {b * 1e3} mm: {len(ca) - 1} adaptive states, {len(fa) - 1} fine, finger forces differ by {diff:.2%}")
        assert diff <= 0.02, f"leg to {b}: adaptive and fine differ by {diff:.2%}"
        coarse += ca[1:]
        fine += fa[1:]
    # patch growth: the squeeze presses each patch harder all along the first leg
    squeeze = [s for s in coarse if np.allclose(s.centres[:, 1:], c0[:, 1:]) and s.centres[0, 0] - c0[0, 0] <= 0.002]
    fx = [s.finger_force(0)[0] for s in squeeze]
    assert fx[-1] > 5 * W and np.all(np.diff(fx) >= -1e-6 * W)
    # slip onset, and finger 1's slip direction turning as the drag turns from z to -y
    assert not np.any(coarse[1].mode == SLIP) and any(np.any(s.mode == SLIP) for s in coarse), "no slip onset"
    dirs = [d for s in coarse if (d := _slip_direction(model, s, 0)) is not None]
    turn = max(np.degrees(np.arccos(np.clip(dirs[0] @ d, -1, 1))) for d in dirs)
    assert turn >= 30.0, f"the slip direction turns by {turn:.1f} degrees only"
    # release: no finger touches at the end, the table carries the weight
    end = coarse[-1]
    assert np.all(end.finger == TABLE) and abs(end.table_force - W) <= 1e-8 * W
    assert not np.any(fine[-1].finger >= 0)
