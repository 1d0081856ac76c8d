"""Contact between nodes (fingerlift.solid.contact): a fingertip pressed between two nodes is held
by the segment (node-to-segment contact), a contact point slides along segments and across nodes,
the two fingertips never overlap, and self-contact of the boundary stops a motion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from solid_checker import check_state
from test_solid_contact import as_report

import fingerlift as fl
from fingerlift.fem.rest import solid_rest
from fingerlift.fem.solid import SolidObject
from fingerlift.solid.contact import (FREE, SLIP, STICK, TABLE, BoundaryModel, ContactError, ContactState,
                                      SELF_RATIO, boundary_forces, segment_clearance, self_contact, simulate,
                                      solve_state, touching_state)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"
SMALL = 0.5e-3  # a fingertip radius (m) well below the example's 3.6 mm node spacing


@pytest.fixture(scope="module")
def parts():
    sc = fl.load_scenario(EXAMPLE)  # the uniform mesh: 3.6 mm between nodes, R = 1 cm
    obj = sc.build_object()
    model = BoundaryModel.of(obj, sc.spec.grasp.mu, sc.spec.grasp.finger_radius)
    return sc, obj, model, solid_rest(obj)


@pytest.fixture(scope="module")
def small(parts):
    """The example's object with fingertips of radius SMALL and mu = 0.3."""
    sc, obj, _, rest = parts
    return obj, BoundaryModel.of(obj, 0.3, SMALL), rest


def free_state(model, rest, centres):
    nb = model.nb
    mode = np.full(nb, FREE, np.int8)
    mode[np.asarray(rest.table_nodes, int)] = TABLE
    st = ContactState(np.asarray(centres, float), np.asarray(rest.displacement, float)[:nb].copy(), mode,
                      np.full(nb, -1, np.int8), np.zeros((nb, 2)), np.zeros(nb, np.int8), np.zeros((nb, 2)))
    return solve_state(model, st, st.centres)


def top_segment(model, rest):
    """The segment (i, i + 1) at the top of the resting object, its ends and outward normal."""
    P = model.reference + np.asarray(rest.displacement)[: model.nb]
    i = int(np.argmax(P[:, 1]))
    e = P[i + 1] - P[i]
    return i, P, np.array([e[1], -e[0]]) / np.linalg.norm(e)


def check(model, st, obj):
    check_state(*as_report(model, st), obj)


@pytest.mark.parametrize("xi0", [0.3, 0.75])
def test_a_small_fingertip_pressed_between_two_nodes_is_held_by_the_segment(small, xi0):
    """A rigid circle pressed onto a straight segment between its nodes: it stops on the segment
    (tangent there, nothing passes), and the two nodes share its force as the linear shape
    functions do: (1 - xi) to node i, xi to node i + 1, xi the centre's projection."""
    obj, model, rest = small
    R = model.radius
    i, P, out = top_segment(model, rest)
    x0 = P[i] + xi0 * (P[i + 1] - P[i])
    far = np.array([0.5, 0.5])  # the other fingertip far from the object
    start = free_state(model, rest, [x0 + (R + 1e-3) * out, far])
    seg = simulate(model, start, np.array([x0 + (R - 1e-3) * out, far]))  # the centre aimed 0.5 mm inside
    assert seg.t == 1.0 and seg.violation is None, seg.violation
    st = seg.state
    assert len(st.nodes_of(0)) == 0 and st.n_segments == 1 and st.seg_first[0] == i and st.seg_mode[0] == STICK
    # the contact was made where the fingertip reached the segment: half way
    made = min(l0 for l0, s, _ in seg.steps if s.n_segments)
    assert made == pytest.approx(0.5, abs=1e-6)
    # closed form, recomputed from the displacements: tangent at the centre's projection
    Pd = model.reference + st.u
    e = Pd[i + 1] - Pd[i]
    c = st.centres[0]
    xi = float((c - Pd[i]) @ e / (e @ e))
    assert st.seg_xi[0] == pytest.approx(xi, abs=1e-9)
    assert xi == pytest.approx(xi0, abs=1e-3)  # pressed along the normal, the point hardly moves
    foot = Pd[i] + xi * e
    assert np.linalg.norm(c - foot) == pytest.approx(R, abs=1e-9 * model.size)
    F = boundary_forces(model, st)
    f = st.finger_force(0)
    assert f[1] < -0.5 * model.weight  # it really presses
    assert np.allclose(F[i], (1 - xi) * f, rtol=0, atol=1e-12 * model.weight)
    assert np.allclose(F[i + 1], xi * f, rtol=0, atol=1e-12 * model.weight)
    # nothing else touches the fingertip: no node reached it (node-to-circle alone would let it in)
    assert np.linalg.norm(Pd - c, axis=1).min() > R + 1e-5
    # the table carries the weight and the push
    assert st.force[st.table_nodes, 1].sum() == pytest.approx(model.weight - f[1], rel=1e-9)
    clear, *_ = segment_clearance(model, st, np.zeros_like(st.u), np.zeros((2, 2)))
    assert clear.min() >= -10 * model.tol_x
    for _, s, _ in seg.steps:
        check(model, s, obj)
    check(model, st, obj)
    # released again, the contact point lets go
    back = simulate(model, st, start.centres)
    assert back.t == 1.0 and back.state.n_segments == 0
    check(model, back.state, obj)


def slide(small, n_pieces=1):
    """Press a small fingertip on the top node, the other on the right-hand node, then move the
    first along the boundary toward the other: its contact rides over the node onto a segment,
    slides along it, across the next node onto the next segment, until the curving top leaves it.
    ``n_pieces`` > 1 moves in that many equal straight pieces (small steps)."""
    obj, model, rest = small
    P = model.reference + np.asarray(rest.displacement)[: model.nb]
    top, right = int(np.argmax(P[:, 1])), int(np.argmax(P[:, 0]))
    st = touching_state(model, rest, (top, right))
    st = simulate(model, st, st.centres + np.array([[0.0, -2e-4], [-1e-4, 0.0]])).state
    c0 = st.centres
    c1 = c0 + np.array([[4e-3, 0.0], [0.0, 0.0]])
    states, segs = [st], []
    for k in range(1, n_pieces + 1):
        seg = simulate(model, st, c0 + k / n_pieces * (c1 - c0))
        assert seg.t == 1.0, seg.violation
        segs.append(seg)
        st = seg.state
        states += [s for _, s, _ in seg.steps] + [st]
    return st, states, segs


def test_a_contact_point_slides_along_segments_and_across_nodes(small):
    obj, model, rest = small
    end, states, _ = slide(small)
    seen = {"segment slip": False, "node slip": False, "segments": set()}
    for s in states:
        for k in s.segments_of(0):
            seen["segments"].add(int(s.seg_first[k]))
            seen["segment slip"] |= bool(s.seg_mode[k] == SLIP)
        seen["node slip"] |= bool(np.any(s.mode[s.nodes_of(0)] == SLIP))
        check(model, s, obj)
    # it left the top node for the segment toward the right, slid across the next node and on
    top = int(np.argmax((model.reference + rest.displacement[: model.nb])[:, 1]))
    assert {top - 1, top - 2} <= seen["segments"], seen
    assert seen["segment slip"] and seen["node slip"], seen


def test_event_driven_matches_small_steps_across_a_node(small):
    """The same sliding motion in one event-driven simulation and in 80 short straight pieces
    (each started from the last's state): the same contacts and, to the event location, the
    same state at every piece's end."""
    obj, model, rest = small
    one, _, (seg,) = slide(small, 1)
    many, states, pieces = slide(small, 80)
    # compare at the end and on the way, where the one-shot trajectory gives dense output
    scale = np.abs(one.u - rest.displacement[: model.nb]).max()
    for k in (20, 40, 60):
        ref = pieces[k - 1].state
        st = seg.state_at(k / 80)
        assert np.abs(st.u - ref.u).max() <= 1e-3 * scale
        assert set(st.nodes_of(0)) == set(ref.nodes_of(0)) and list(st.seg_first) == list(ref.seg_first)
        assert np.linalg.norm(st.finger_force(0) - ref.finger_force(0)) <= 1e-3 * model.weight
    assert np.abs(one.u - many.u).max() <= 1e-3 * scale
    assert np.linalg.norm(one.finger_force(1) - many.finger_force(1)) <= 1e-3 * model.weight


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


# -- self-contact --------------------------------------------------------------------------------
def slotted_block(gap=2e-3):
    """A 60 x 40 mm block with a slot ``gap`` wide cut from the top down to 10 mm, meshed."""
    corners = np.array([[0, 0], [60, 0], [60, 40], [30 + gap * 500, 40], [30 + gap * 500, 10],
                        [30 - gap * 500, 10], [30 - gap * 500, 40], [0, 40]]) * 1e-3
    pts = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0)):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / 2.5e-3)))
        pts += [a + (b - a) * s for s in np.arange(k) / k]
    outline = np.array(pts)
    return SolidObject.from_outline(outline, 2e5, 0.3, 1000.0, 0.02), outline


def test_a_squeeze_that_closes_a_slot_stops_at_the_self_contact():
    obj, outline = slotted_block()
    rest = solid_rest(obj)
    model = BoundaryModel.of(obj, 0.8, 5e-3)
    # the nodes at 35 mm height on the outer sides
    left = int(np.argmin(np.linalg.norm(outline - [0.0, 0.035], axis=1)))
    right = int(np.argmin(np.linalg.norm(outline - [0.06, 0.035], axis=1)))
    st = touching_state(model, rest, (left, right))
    assert self_contact(model, st) is None
    seg = simulate(model, st, st.centres + np.array([[5e-3, 0.0], [-5e-3, 0.0]]))
    assert seg.t < 1.0 and "touches itself" in seg.violation, seg.violation
    assert "self-contact is not modelled" in seg.violation
    # it stopped just before: the slot's mouth nearly closed, still open
    P = model.reference + seg.state.u
    assert self_contact(model, seg.state) is None
    check(model, seg.state, obj)
    mouth = np.flatnonzero(np.isclose(outline[:, 1], 0.04) & (np.abs(outline[:, 0] - 0.03) < 2e-3))
    assert len(mouth) == 2
    width = abs(P[mouth[0], 0] - P[mouth[1], 0])
    assert width < SELF_RATIO * 2e-3 * 1.5
    # a state already in self-contact is refused before any motion: a node of one wall moved onto the other
    walls = [np.flatnonzero(np.isclose(outline[:, 0], x) & np.isclose(outline[:, 1], 0.025)) for x in (0.029, 0.031)]
    a, b = int(walls[0][0]), int(walls[1][0])
    u = seg.state.u.copy()
    u[a] = P[b] - model.reference[a]
    folded = ContactState(st.centres, u, seg.state.mode, seg.state.finger, seg.state.offset, seg.state.sigma,
                          seg.state.force)
    assert self_contact(model, folded) is not None
    again = simulate(model, folded, st.centres)
    assert again.t == 0.0 and "touches itself" in again.violation
