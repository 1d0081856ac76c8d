"""Segment contact geometry and the self-contact check (fingerlift.solid.segments): the distance of
two segments against closed forms and dense sampling, the frames of contact points between nodes
on a simulated state (unit normal into the object, the fingertip tangent there, eq. S1), their
plan.json records, and self-contact found where a node is moved onto a far segment."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from contact_reference import motion, small_ellipse

from fingerlift.solid.events import simulate, touching_state
from fingerlift.solid.segments import (SELF_RATIO, segment_contacts_json, segment_distance, segment_frames,
                                       self_contact, self_contact_reason)


def seg(*pts):
    return [np.array([p], float) for p in pts]


def test_segment_distances_in_closed_form():
    assert segment_distance(*seg((0, 0), (2, 0), (0, 1), (2, 1)))[0] == pytest.approx(1.0)  # parallel
    assert segment_distance(*seg((0, 0), (2, 2), (0, 2), (2, 0)))[0] == 0.0  # crossing
    assert segment_distance(*seg((0, 0), (2, 0), (1, 0.5), (1, 3)))[0] == pytest.approx(0.5)  # end to interior
    assert segment_distance(*seg((0, 0), (1, 0), (4, 4), (5, 4)))[0] == pytest.approx(5.0)  # end to end: 3-4-5


def test_segment_distance_is_the_least_distance_of_their_points():
    rng = np.random.default_rng(20261222)
    p0, p1, q0, q1 = (rng.uniform(-1, 1, (80, 2)) for _ in range(4))
    d = segment_distance(p0, p1, q0, q1)
    n = 200
    s = np.linspace(0, 1, n + 1)
    P = p0[:, None, :] + s[None, :, None] * (p1 - p0)[:, None, :]
    Q = q0[:, None, :] + s[None, :, None] * (q1 - q0)[:, None, :]
    dense = np.linalg.norm(P[:, :, None, :] - Q[:, None, :, :], axis=-1).min(axis=(1, 2))
    assert np.all(d <= dense + 1e-12)  # never more than a sampled pair of points
    # and within half a sampling step on each segment of the true least distance (1-Lipschitz)
    step = (np.linalg.norm(p1 - p0, axis=1) + np.linalg.norm(q1 - q0, axis=1)) / (2 * n)
    assert np.all(dense - d <= step + 1e-12)
    assert np.any(d == 0.0) and np.any(d > 0.1)  # crossing pairs and apart ones both drawn


@pytest.fixture(scope="module")
def sliding():
    """A 3 mm fingertip leaving its corner node for a contact point on the segment behind it
    (the motion of test_events.py's corner test): states with a contact point between nodes."""
    obj, rest, model, fingers = small_ellipse(mu=0.1, radius=0.003)
    st = touching_state(model, rest, fingers)
    seg = simulate(model, st, motion(st, 0.002, 0.002))
    states = [s for _, s, _ in seg.steps if s.n_segments] + [seg.state]
    assert seg.t == 1.0 and all(s.n_segments for s in states)
    return model, states


def test_the_frames_of_contact_points_are_tangent_to_the_fingertip(sliding):
    model, states = sliding
    centroid = model.reference.mean(axis=0)
    for st in states:
        fr = segment_frames(model, st)
        P = model.reference + st.u
        np.testing.assert_allclose(fr.e, P[fr.i2] - P[fr.i], atol=0)
        np.testing.assert_allclose(np.linalg.norm(fr.n, axis=1), 1.0, rtol=1e-14)
        np.testing.assert_allclose(np.einsum("ki,ki->k", fr.n, fr.e), 0.0, atol=1e-15 * fr.L.max())
        np.testing.assert_allclose(fr.t, -fr.e / fr.L[:, None], rtol=1e-12, atol=1e-15)
        assert np.all(np.einsum("ki,ki->k", centroid - fr.x, fr.n) > 0)  # n points into the object
        centre = st.centres[st.seg_finger]
        np.testing.assert_allclose(fr.x - model.radius * fr.n, centre, atol=1e-6 * model.radius)  # eq. S1


def test_contact_points_as_plan_json_records(sliding):
    model, states = sliding
    st = states[-1]
    out = segment_contacts_json(model, st)
    assert len(out) == 2 and sum(len(o) for o in out) == st.n_segments
    for k in range(st.n_segments):
        rec = out[int(st.seg_finger[k])][0]
        i = int(st.seg_first[k])
        assert rec["segment"] == [i, (i + 1) % model.nb] and rec["xi"] == float(st.seg_xi[k])
        P = model.reference + st.u
        np.testing.assert_allclose(rec["point"], P[i] + st.seg_xi[k] * (P[(i + 1) % model.nb] - P[i]), atol=1e-15)
        assert rec["force"] == st.seg_force[k].tolist() and rec["slipping"] is True


def test_self_contact_is_found_where_a_node_is_moved_onto_a_far_segment():
    obj, rest, model, fingers = small_ellipse()
    st = touching_state(model, rest, fingers)
    assert self_contact(model, st) is None  # the object at rest does not touch itself
    nb = model.nb
    a, b = 3, 15  # node 3 (lower right) moved onto the middle of segment (15, 16) (upper left)
    P = model.reference + st.u
    u = st.u.copy()
    u[a] = 0.5 * (P[b] + P[b + 1]) - model.reference[a]
    pair = self_contact(model, replace(st, u=u))
    assert pair is not None and pair[0] < pair[1]
    assert b in pair and pair[0] in (a - 1, a)  # one of node 3's segments against segment (15, 16)
    Q = model.reference + u
    d = segment_distance(*(np.array([Q[k]]) for k in (pair[0], (pair[0] + 1) % nb, pair[1], (pair[1] + 1) % nb)))
    assert d[0] < SELF_RATIO * np.linalg.norm(model.reference[a] - model.reference[b])
    assert self_contact_reason(pair, nb).startswith(f"the object's boundary touches itself (segments {pair[0]}-")
