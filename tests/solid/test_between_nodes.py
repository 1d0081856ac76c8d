"""Contact between nodes: a fingertip never cuts a boundary segment or passes between two nodes,
and the two fingertips never overlap (fingerlift.solid.contact.segment_clearance)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.fem.rest import solid_rest
from fingerlift.solid.contact import (FREE, TABLE, BoundaryModel, ContactError, ContactState, segment_clearance,
                                      simulate, solve_state, touching_state)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"


@pytest.fixture(scope="module")
def parts():
    sc = fl.load_scenario(EXAMPLE)  # the uniform mesh: 3.6 mm between nodes, R = 1 cm
    obj = sc.build_object()
    model = BoundaryModel.of(obj, sc.spec.grasp.mu, sc.spec.grasp.finger_radius)
    return sc, obj, model, solid_rest(obj)


def free_state(model, rest, centres):
    nb = model.nb
    mode = np.full(nb, FREE, np.int8)
    mode[np.asarray(rest.table_nodes, int)] = TABLE
    st = ContactState(np.asarray(centres, float), np.asarray(rest.displacement, float)[:nb].copy(), mode,
                      np.full(nb, -1, np.int8), np.zeros((nb, 2)), np.zeros(nb, np.int8), np.zeros((nb, 2)))
    return solve_state(model, st, st.centres)


def test_a_fingertip_aimed_between_two_nodes_stops_at_the_segment(parts):
    sc, obj, model, rest = parts
    R = model.radius
    P = model.reference + np.asarray(rest.displacement)[: model.nb]
    i = sc.finger_nodes[0]  # left side, mid-height: the segment (i, i + 1)
    mid = 0.5 * (P[i] + P[i + 1])
    e = P[i + 1] - P[i]
    out = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # outward normal of the segment (CCW outline)
    far = np.array([0.5, 0.5])  # the other fingertip far from the object
    start = free_state(model, rest, [mid + (R + 1e-3) * out, far])
    seg = simulate(model, start, np.array([mid + (R - 1e-3) * out, far]))
    assert seg.t < 1.0 and "cut the boundary between nodes" in seg.violation, seg.violation
    # it stops where the fingertip meets the segment: 1 mm of the 2 mm approach
    assert seg.t == pytest.approx(0.5, abs=1e-6)
    clear, *_ = segment_clearance(model, seg.state, np.zeros_like(seg.state.u), np.zeros((2, 2)))
    assert clear.min() >= -10 * model.tol_x
    # no node was reached: node-to-circle contact alone would have let the fingertip on
    Pend = model.reference + seg.state.u
    assert np.linalg.norm(Pend - seg.state.centres[0], axis=1).min() > R + 1e-5


def test_overlapping_fingertips_are_refused(parts):
    sc, obj, model, rest = parts
    with pytest.raises(ContactError, match="overlap each other"):
        touching_state(model, rest, (sc.finger_nodes[0], sc.finger_nodes[0] + 1))


def test_the_fingertips_never_pass_through_each_other(parts):
    sc, obj, model, rest = parts
    R = model.radius
    start = free_state(model, rest, [[0.2, 0.5], [0.2 + 3 * R, 0.5]])  # both off the object
    seg = simulate(model, start, np.array([[0.2 + 2 * R, 0.5], [0.2 + 3 * R, 0.5]]))
    assert seg.violation == "the fingertips touch each other"
    assert seg.t == pytest.approx(0.5, abs=1e-6)
