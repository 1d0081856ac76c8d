"""Contact between nodes (fingerlift.solid.contact): a fingertip pressed between two nodes is held
by the segment (node-to-segment contact), a contact point slides along segments and across nodes,
the two fingertips never overlap, and self-contact of the boundary stops a motion."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from contact_reference import as_report
from solid_checker import check_state

import fingerlift as fl
from fingerlift.fem.rest import solid_rest
from fingerlift.fem.solid import SolidObject
from fingerlift.scenario import Friction
from fingerlift.solid.contact import (FREE, SLIP, STICK, TABLE, BoundaryModel, ContactError, ContactState,
                                      boundary_forces, solve_state, state_rates)
from fingerlift.solid.events import segment_clearance, simulate, touching_state
from fingerlift.solid.segments import SELF_RATIO, self_contact

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"
SMALL = 0.5e-3  # a fingertip radius (m) well below the example's 3.6 mm node spacing


@pytest.fixture(scope="module")
def parts():
    sc = fl.load_scenario(EXAMPLE)  # the uniform mesh: 3.6 mm between nodes, R = 1 cm
    obj = sc.build_object()
    model = BoundaryModel.of(obj, sc.grasp.friction, sc.grasp.finger_radius)
    return sc, obj, model, solid_rest(obj)


@pytest.fixture(scope="module")
def small(parts):
    """The example's object with fingertips of radius SMALL and mu = 0.3."""
    sc, obj, _, rest = parts
    return obj, BoundaryModel.of(obj, Friction(0.3), SMALL), rest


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


@pytest.fixture(scope="module")
def one_slide(small):
    return slide(small)


def test_a_contact_point_slides_along_segments_and_across_nodes(small, one_slide):
    obj, model, rest = small
    _, states, _ = one_slide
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


def test_event_driven_matches_small_steps_across_a_node(small, one_slide):
    """The same sliding motion in one event-driven simulation and in 40 short straight pieces
    (each started from the last's state): the same contacts and, to the event location, the
    same state at every piece's end."""
    obj, model, rest = small
    one, _, (seg,) = one_slide
    many, states, pieces = slide(small, 40)
    # compare at the end and on the way, where the one-shot trajectory gives dense output
    scale = np.abs(one.u - rest.displacement[: model.nb]).max()
    for k in (10, 20, 30):
        ref = pieces[k - 1].state
        st = seg.state_at(k / 40)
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
    model = BoundaryModel.of(obj, Friction(0.8), 5e-3)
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


# -- an independent reference with segment contacts: small steps on the full mesh -----------------
class SegmentIncremental:
    """Small-step incremental quasi-static contact on the full mesh with node and segment contacts.

    Each step moves the fingertips by 1/N of the motion and solves [K -D; B 0] with a trial set of
    contacts whose normals are those at the start of the step, then fixes the contacts that break
    a condition at the end of the step (a node inside a fingertip or below the table, a segment
    cut between its nodes, a long segment turned into a fingertip riding on a single node (at a
    corner, the contact moves onto that segment at the node; on a straight stretch, onto every
    segment of the node turned in, at the centre's projections, two of them slipping apart), a
    pulling force, a force outside its cone, a slipping contact point past its segment's end, a
    slip against friction) until none does. A segment contact point is x = (1 - xi) P_i + xi P_i2
    with its force shared (1 - xi) : xi; sticking, xi stays and x - c = R n0; slipping, only
    n0 . (x - c) = R with f = F_n (n0 + mu sigma t0), and xi is the centre's projection after the
    step. It shares no code with fingerlift.solid.contact.
    """

    def __init__(self, obj, rest, mu, radius, state):
        self.K, self.G = obj.stiffness().tocsc(), obj.gravity()
        self.p, self.nb = obj.nodes, len(obj.boundary)
        self.mu, self.R = mu, radius
        self.ftol = 1e-9 * obj.weight
        X = self.p[: self.nb]
        self.length = np.linalg.norm(np.roll(X, -1, axis=0) - X, axis=1)
        e_in, e_out = X - np.roll(X, 1, axis=0), np.roll(X, -1, axis=0) - X
        self.corner = np.arctan2(e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0], np.sum(e_in * e_out, axis=1)) >= 0.02
        self.c = np.array(state.centres, float)
        self.u = rest.displacement.copy()
        self.table = set(int(i) for i in rest.table_nodes)
        P = self.p + self.u
        self.nodes = {int(i): ["stick", j, P[i] - self.c[j], 0] for j, i in enumerate(state.nodes_of(0).tolist() +
                                                                                     state.nodes_of(1).tolist())}
        self.segs = {}  # first node -> [kind, finger, xi, sigma]
        self.F = np.zeros_like(self.u)

    def _frame(self, P, i):
        e = P[(i + 1) % self.nb] - P[i]
        n = np.array([-e[1], e[0]]) / np.linalg.norm(e)  # into the object
        return e, n, np.array([-n[1], n[0]])

    def _solve(self, c, P0, nodes, segs):
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        rows, cols, vals, g, drows, dcols, dvals = [], [], [], [], [], [], []

        def row(entries, value):
            for dof, v in entries:
                rows.append(len(g)); cols.append(dof); vals.append(v)  # noqa: E702
            g.append(value)
            return len(g) - 1

        def force(r, entries):
            for dof, v in entries:
                drows.append(dof); dcols.append(r); dvals.append(v)  # noqa: E702

        for i in sorted(self.table):
            r = row([(2 * i + 1, 1.0)], -self.p[i, 1])
            force(r, [(2 * i + 1, 1.0)])
        for i, (kind, j, anchor, sigma) in sorted(nodes.items()):
            if kind == "stick":
                for d in range(2):
                    r = row([(2 * i + d, 1.0)], c[j, d] + anchor[d] - self.p[i, d])
                    force(r, [(2 * i + d, 1.0)])
            else:
                n = (P0[i] - self.c[j]) / np.linalg.norm(P0[i] - self.c[j])
                w = n + self.mu * sigma * np.array([-n[1], n[0]])
                r = row([(2 * i, n[0]), (2 * i + 1, n[1])], self.R + n @ (c[j] - self.p[i]))
                force(r, [(2 * i, w[0]), (2 * i + 1, w[1])])
        for i, (kind, j, xi, sigma) in sorted(segs.items()):
            i2 = (i + 1) % self.nb
            _, n, t = self._frame(P0, i)
            ref = (1 - xi) * self.p[i] + xi * self.p[i2]
            if kind == "stick":
                for d in range(2):
                    r = row([(2 * i + d, 1 - xi), (2 * i2 + d, xi)], c[j, d] + self.R * n[d] - ref[d])
                    force(r, [(2 * i + d, 1 - xi), (2 * i2 + d, xi)])
            else:
                w = n + self.mu * sigma * t
                r = row([(2 * i, (1 - xi) * n[0]), (2 * i + 1, (1 - xi) * n[1]), (2 * i2, xi * n[0]),
                         (2 * i2 + 1, xi * n[1])], self.R + n @ (c[j] - ref))
                force(r, [(2 * i, (1 - xi) * w[0]), (2 * i + 1, (1 - xi) * w[1]), (2 * i2, xi * w[0]),
                          (2 * i2 + 1, xi * w[1])])
        n2, m = 2 * len(self.p), len(g)
        B = sp.csr_matrix((vals, (rows, cols)), shape=(m, n2))
        D = sp.csr_matrix((dvals, (drows, dcols)), shape=(n2, m))
        x = spla.splu(sp.bmat([[self.K, -D], [B, None]], format="csc")).solve(np.concatenate([self.G, g]))
        lam = x[n2:]
        return x[:n2].reshape(-1, 2), lam, (D @ lam).reshape(-1, 2)

    def _seg_forces(self, lam, segs, P0):
        """Each segment contact's force (2,) from lam, in the order of _solve's rows."""
        k = len(self.table) + sum(2 if v[0] == "stick" else 1 for v in self.nodes.values())
        out = {}
        for i, (kind, j, xi, sigma) in sorted(segs.items()):
            if kind == "stick":
                out[i], k = lam[k:k + 2].copy(), k + 2
            else:
                _, n, t = self._frame(P0, i)
                out[i], k = lam[k] * (n + self.mu * sigma * t), k + 1
        return out

    def step(self, c_new):
        P0 = self.p + self.u
        start_xi = {i: v[2] for i, v in self.segs.items()}
        self.flips = {}
        for _ in range(100):
            u, lam, F = self._solve(c_new, P0, self.nodes, self.segs)
            P = self.p + u
            fseg = self._seg_forces(lam, self.segs, P0)
            change = self._fix(c_new, P0, P, F, fseg, start_xi)
            if not change:
                break
        else:
            raise RuntimeError("incremental active set did not converge")
        for i, v in self.segs.items():  # a slipping point is the centre's projection after the step
            if v[0] == "slip":
                e = P[(i + 1) % self.nb] - P[i]
                v[2] = float((c_new[v[1]] - P[i]) @ e / (e @ e))
        self.u, self.F, self.c, self.fseg = u, F, np.array(c_new, float), fseg

    def _fix(self, c, P0, P, F, fseg, start_xi):
        nb, R, mu, ftol = self.nb, self.R, self.mu, self.ftol
        # forces of the node contacts alone: the segment shares taken off
        Fn = F.copy()
        for i, f in fseg.items():
            xi = self.segs[i][2]
            Fn[i] -= (1 - xi) * f
            Fn[(i + 1) % nb] -= xi * f
        ends = {j: set() for j in range(2)}
        for i, v in self.segs.items():
            ends[v[1]] |= {i, (i + 1) % nb}
        for i in range(nb):  # free nodes reaching a fingertip or the table
            if i in self.nodes or i in self.table:
                continue
            for j in range(2):
                q = P[i] - c[j]
                if i not in ends[j] and np.linalg.norm(q) < R * (1 - 1e-9):
                    self.nodes[i] = ["stick", j, R * q / np.linalg.norm(q), 0]
                    return True
            if P[i, 1] < -1e-9 * R:
                self.table.add(i)
                return True
        for i in sorted(self.table):
            if F[i, 1] < -ftol:
                self.table.discard(i)
                return True
        on = {j: {i for i, v in self.nodes.items() if v[1] == j} for j in range(2)}
        for j in range(2):  # free segments cut between their nodes
            for i in range(nb):
                i2 = (i + 1) % nb
                if i in on[j] or i2 in on[j] or (i in self.segs and self.segs[i][1] == j):
                    continue
                e = P[i2] - P[i]
                xi = (c[j] - P[i]) @ e / (e @ e)
                if 1e-6 < xi < 1 - 1e-6:
                    _, n, _ = self._frame(P, i)
                    depth = R - n @ (P[i] - c[j])  # > 0: the circle crosses the segment's line
                    if 0 < depth < R and i not in self.segs:
                        self.segs[i] = ["stick", j, float(xi), 0]
                        return True
        for i, (kind, j, anchor, sigma) in list(self.nodes.items()):
            q = P[i] - c[j]
            n = q / np.linalg.norm(q)
            t = np.array([-n[1], n[0]])
            fn, ft = Fn[i] @ n, Fn[i] @ t
            if fn < -ftol:
                del self.nodes[i]
                return True
            if kind == "stick" and abs(ft) > mu * fn + ftol:
                self.nodes[i] = ["slip", j, anchor, np.sign(ft)]
                return True
            if kind == "slip" and sigma * (t @ (q - (P0[i] - self.c[j]))) > 1e-12 * R:
                self.nodes[i] = ["stick", j, R * n, 0]
                return True
            # a fingertip riding on a single node: a long neighbouring segment turned into it
            if (i - 1) % nb in on[j] or (i + 1) % nb in on[j]:
                continue
            flanks = [(k, first, xi) for k, first, xi in (((i - 1) % nb, (i - 1) % nb, 1.0), ((i + 1) % nb, i, 0.0))
                      if first not in self.segs and n @ (P[k] - P[i]) < -1e-9 * R]
            if not any(self.length[first] >= R for _, first, _ in flanks):
                continue
            del self.nodes[i]
            if self.corner[i]:  # a corner: onto the long segment turned in, at the node
                k, first, xi = next(f for f in flanks if self.length[f[1]] >= R)
                self.segs[first] = [kind, j, xi, sigma]
                return True
            for k, first, _ in flanks:  # a straight stretch: onto the flanks of the notch, at c's projections
                e = P[k] - P[i]
                proj = float(np.clip((c[j] - P[i]) @ e / (e @ e), 0.0, 1.0))
                xi = proj if first == i else 1.0 - proj
                if len(flanks) == 2:  # sliding apart from the node as the notch deepens
                    self.segs[first] = ["slip", j, xi, -1.0 if first == i else 1.0]
                    start_xi[first] = 0.0 if first == i else 1.0
                else:
                    self.segs[first] = [kind, j, xi, sigma]
            return True
        for i, (kind, j, xi, sigma) in list(self.segs.items()):
            _, n, t = self._frame(P, i)
            fn, ft = fseg[i] @ n, fseg[i] @ t
            if fn < -ftol:
                del self.segs[i]
                return True
            if kind == "stick" and abs(ft) > mu * fn + ftol:
                self.segs[i] = ["slip", j, xi, np.sign(ft)]
                return True
            if kind == "slip":
                e = P[(i + 1) % nb] - P[i]
                new = (c[j] - P[i]) @ e / (e @ e)
                if new < 0 or new > 1:  # past an end: the contact is at that node
                    v = i if new < 0 else (i + 1) % nb
                    del self.segs[i]
                    self.nodes[v] = ["slip", j, None, sigma]
                    return True
                # the slip would reverse (beyond 1e-4 of the step's motion, the linearization's noise);
                # a contact that has flipped between stick and slip twice in this step is on its cone
                # edge with no slip: it stays slipping
                if (sigma * (new - start_xi.get(i, xi)) * np.linalg.norm(e) > 1e-4 * np.linalg.norm(c[j] - self.c[j])
                        and self.flips.get(i, 0) < 2):
                    self.flips[i] = self.flips.get(i, 0) + 1
                    self.segs[i] = ["stick", j, float(start_xi.get(i, xi)), 0]
                    return True
        return False

    def run(self, target, steps):
        c0 = self.c.copy()
        for k in range(1, steps + 1):
            self.step(c0 + k / steps * (target - c0))


def test_event_driven_matches_an_independent_incremental_solve_across_nodes(small):
    obj, model, rest = small
    P = model.reference + np.asarray(rest.displacement)[: model.nb]
    top, right = int(np.argmax(P[:, 1])), int(np.argmax(P[:, 0]))
    st = touching_state(model, rest, (top, right))
    ref = SegmentIncremental(obj, rest, model.mu, model.radius, st)
    scale = 2e-4  # the press (m)
    kinds = set()
    for move, steps in (([[0.0, -2e-4], [0.0, 0.0]], 40), ([[3e-3, 0.0], [0.0, 0.0]], 150)):
        target = st.centres + np.array(move)
        seg = simulate(model, st, target)
        assert seg.t == 1.0, seg.violation
        st = seg.state
        ref.run(target, steps)
        for _, s, _ in seg.steps:
            kinds |= {"segment " + ("slip" if m == SLIP else "stick") for m in s.seg_mode[s.segments_of(0)]}
            kinds |= {"node " + ("slip" if m == SLIP else "stick") for m in s.mode[s.nodes_of(0)]}
        du = np.abs(model.full_displacement(st) - ref.u).max() / scale
        assert du <= 2e-2, f"displacements differ by {du:.2%} of the press"
        f_ref = [sum((ref.F[i] for i, v in ref.nodes.items() if v[1] == j), np.zeros(2)) +
                 sum((ref.fseg[i] for i, v in ref.segs.items() if v[1] == j), np.zeros(2)) for j in range(2)]
        for j in range(2):
            assert np.linalg.norm(st.finger_force(j) - f_ref[j]) <= 2e-2 * max(np.linalg.norm(f_ref[j]), 0.1 * model.weight)
        assert sorted(st.seg_first.tolist()) == sorted(ref.segs), (st.seg_first, ref.segs)
        assert sorted(np.concatenate([st.nodes_of(0), st.nodes_of(1)]).tolist()) == sorted(ref.nodes)
    assert {"segment slip", "node slip"} <= kinds, kinds


# -- a whole plan with segment contacts -----------------------------------------------------------
def test_a_plan_whose_fingertips_touch_segments_passes_the_checker_at_every_state():
    """A coarse mesh (40 boundary nodes, 7.9 mm apart) and 5 mm fingertips: the fingertips' contacts
    move from their nodes onto the segments, and every reported state passes the checker; the
    exact-mechanics report says that it does not model them."""
    from solid_checker import check_plan

    from fingerlift.solid.plan import plan_solid

    sc = fl.load_scenario(EXAMPLE).replace(object={"nodes": 40}, grasp={"finger_radius": 0.005, "mu": 0.45})
    res = plan_solid(sc)
    assert res.feasible, res.reason
    js = res.to_json()
    check_plan(js, sc.build_object())
    with_segments = [st for st in js["states"] if any(st["segment_contacts"])]
    assert with_segments, "no segment contact along the plan"
    assert js["nonlinear"]["states_with_segment_contacts"] == len(with_segments)
    assert not js["nonlinear"]["ok"]


# -- a fingertip riding on a node of a straight stretch ---------------------------------------------
def square_block(side=0.06, per_side=4):
    """A ``side`` square (m) with ``per_side`` boundary segments on each side, meshed (E = 200 kPa)."""
    corners = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    outline = np.array([a + (b - a) * s for a, b in zip(corners, np.roll(corners, -1, axis=0))
                        for s in np.arange(per_side) / per_side])
    return SolidObject.from_outline(outline, 2e5, 0.3, 1000.0, 0.02), outline


def deepest_cut(model, st) -> float:
    """The largest depth (m) by which any boundary segment reaches inside either fingertip."""
    P = model.reference + st.u
    a, e = P, np.roll(P, -1, axis=0) - P
    depth = []
    for c in st.centres:
        t = np.clip(np.einsum("ij,ij->i", c - a, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
        depth.append(model.radius - np.linalg.norm(a + t[:, None] * e - c, axis=1).min())
    return max(depth)


def squeeze_and_lift(mu, reference=False):
    """A 60 mm square, 15 mm between its boundary nodes, squeezed at the mid-side nodes of its flat
    left and right sides by 5 mm fingertips (the spacing is three fingertip radii), then lifted;
    with ``reference``, the same motions by :class:`SegmentIncremental` too."""
    obj, outline = square_block()
    rest = solid_rest(obj)
    model = BoundaryModel.of(obj, Friction(mu), 5e-3)
    nodes = tuple(int(np.argmin(np.linalg.norm(outline - p, axis=1))) for p in ([0.0, 0.03], [0.06, 0.03]))
    start = touching_state(model, rest, nodes)
    ref = SegmentIncremental(obj, rest, model.mu, model.radius, start) if reference else None
    st, runs = start, []
    for move, steps in (([[3e-3, 0.0], [-3e-3, 0.0]], 60), ([[0.0, 5e-3], [0.0, 5e-3]], 100)):  # squeeze, lift
        target = st.centres + np.array(move)
        seg = simulate(model, st, target)
        assert seg.t == 1.0, seg.violation
        st = seg.state
        if ref is None:
            runs.append((seg, None, None, None, None))
            continue
        ref.run(target, steps)
        runs.append((seg, ref.u.copy(), [sum((ref.fseg[i] for i, v in ref.segs.items() if v[1] == j), np.zeros(2)) +
                                          sum((ref.F[i] for i, v in ref.nodes.items() if v[1] == j), np.zeros(2))
                                          for j in range(2)], dict(ref.segs), dict(ref.nodes)))
    return obj, rest, model, nodes, start, runs


@pytest.fixture(scope="module", params=[0.3, 0.8])
def flat_side(request):
    return squeeze_and_lift(request.param)


@pytest.fixture(scope="module")
def flat_side_reference():
    return squeeze_and_lift(0.5, reference=True)


def test_a_fingertip_squeezing_a_flat_side_touches_both_flanks_of_the_notch_it_dents(flat_side):
    """On a straight side both segments next to the squeezed node turn into the fingertip at once:
    the node hands its contact over to both (eq. S3), which slide apart, the node free inside the
    notch; no segment ever cuts into a fingertip (by more than 1e-8 of the size), where node-to-circle
    contact alone let the circle sink between the node and its neighbours."""
    obj, rest, model, nodes, start, runs = flat_side
    assert not model.vertices[list(nodes)].any() and model.long_segments.all()  # straight, 3 R apart
    squeeze, _, _, _, _ = runs[0]
    states = [start] + [s for seg, *_ in runs for _, s, _ in seg.steps] + [seg.state for seg, *_ in runs]
    for s in states:
        check(model, s, obj)
        assert deepest_cut(model, s) <= 1e-8 * model.size
    st = squeeze.state
    nb = model.nb
    for j, i in enumerate(nodes):
        k = st.segments_of(j)
        assert len(st.nodes_of(j)) == 0 and sorted(st.seg_first[k].tolist()) == [(i - 1) % nb, i]
        assert np.all(st.seg_mode[k] == SLIP)
        # the notch: the two contact points on either side of the node, equally far from it (the
        # tangents from a point to a circle are equal), the node off the circle
        P = model.reference + st.u
        x = [P[f] + xi * (P[(f + 1) % nb] - P[f]) for f, xi in zip(st.seg_first[k], st.seg_xi[k])]
        d = [np.linalg.norm(p - P[i]) for p in x]
        assert min(d) > 0.1 * model.radius * model.flat_turn and abs(d[0] - d[1]) <= 1e-6 * max(d)
        assert np.linalg.norm(P[i] - st.centres[j]) > model.radius
        assert np.linalg.norm(st.finger_force(j)) > 5 * model.weight  # a real squeeze
    # node-to-circle contact alone (every node kept as a straight one's used to be) sinks the circle
    # into the segments next to the node by far more than that
    old = replace(model, long_segments=np.zeros(nb, bool))
    sunk = simulate(old, start, squeeze.target)
    assert sunk.t == 1.0 and deepest_cut(old, sunk.state) > 1e-4 * model.size


def test_the_notch_agrees_with_an_independent_incremental_solve(flat_side_reference):
    """The squeeze and the lift (mu = 0.5) against small steps on the full mesh: displacements within
    2 % of the press, finger forces within 2 %, the same segment contacts.

    Only at mu = 0.5: with mu = 0.3 or 0.8 the reference's contact points, flipped to sticking in
    their first step, end up far from the notch (a sticking pair a few micrometres apart is
    ill-conditioned in its lagged-normal constraints too), so it is no reference there."""
    obj, rest, model, nodes, start, runs = flat_side_reference
    press = 3e-3
    for seg, u_ref, f_ref, segs_ref, nodes_ref in runs:
        st = seg.state
        du = np.abs(model.full_displacement(st) - u_ref).max() / press
        assert du <= 2e-2, f"displacements differ by {du:.2%} of the press"
        for j in range(2):
            assert np.linalg.norm(st.finger_force(j) - f_ref[j]) <= 2e-2 * np.linalg.norm(f_ref[j])
        assert sorted(st.seg_first.tolist()) == sorted(segs_ref) and not nodes_ref
    lifted = runs[1][0].state
    assert len(lifted.table_nodes) == 0  # lifted off the table, held by the flanks


SQUARE_TOML = """
name = "square-wide-spacing"
seed = 1
[object]
kind = "solid"
shape = "polygon"
vertices = [[0, 0], [0.06, 0], [0.06, 0.06], [0, 0.06]]
nodes = 16                 # 15 mm between boundary nodes: three fingertip radii
depth = 0.02
[material]
young = 2e5
poisson = 0.3
density = 1000
[grasp]
mu = 0.8
kappa = 0.9
fingers = [[0, 0.03], [0.06, 0.03]]
finger_radius = 0.005
[planner]
solid_iterations = 40
max_rounds = 1
squeeze_samples = 10
"""


def test_a_scenario_spaced_wider_than_the_fingertip_is_accepted_and_planned(tmp_path, capsys):
    """A boundary spacing of three fingertip radii next to the fingers (refused before node-to-segment
    contact held a fingertip out of the segments on straight stretches): the scenario loads, the
    plan ends with exit status 0 or 1 (no plan), never a traceback, and every reported state passes
    the checker, the fingertips on the segments between nodes."""
    from solid_checker import check_plan

    from fingerlift.cli import main

    path = tmp_path / "square.toml"
    path.write_text(SQUARE_TOML)
    sc = fl.load_scenario(path)
    h = np.linalg.norm(np.roll(sc.outline, -1, axis=0) - sc.outline, axis=1)
    assert h.min() >= 3 * sc.spec.grasp.finger_radius - 1e-12
    rc = main(["plan", str(path), "--out", str(tmp_path / "out"), "--no-figures", "-q"])
    assert rc in (0, 1)
    assert "Traceback" not in capsys.readouterr().err
    js = json.loads((tmp_path / "out" / "plan.json").read_text())
    check_plan(js, sc.build_object())
    assert any(any(st["segment_contacts"]) for st in js["states"])


# -- the notch at low friction ---------------------------------------------------------------------
def notch_motions(mu):
    """The flat-side square (:func:`squeeze_and_lift`) at friction ``mu``: squeezed by 3 mm, then from
    the squeezed state both fingertips lifted by 5 mm, and the left one alone by 3 mm while the
    right one holds; returns the model, the object and the three simulated motions."""
    obj, outline = square_block()
    rest = solid_rest(obj)
    model = BoundaryModel.of(obj, Friction(mu), 5e-3)
    nodes = tuple(int(np.argmin(np.linalg.norm(outline - p, axis=1))) for p in ([0.0, 0.03], [0.06, 0.03]))
    start = touching_state(model, rest, nodes)
    squeeze = simulate(model, start, start.centres + np.array([[3e-3, 0.0], [-3e-3, 0.0]]))
    st = squeeze.state
    both = simulate(model, st, st.centres + np.array([[0.0, 5e-3], [0.0, 5e-3]]))
    one = simulate(model, st, st.centres + np.array([[0.0, 3e-3], [0.0, 0.0]]))
    return model, obj, start, (squeeze, both, one)


def test_frictionless_notch_squeezes_and_lifts():
    """Frictionless (mu = 0), the notch's two contact points used to cycle between stick and slip
    (at mu = 0 both slip signs are the same equations and the cone is a line): the squeeze, the lift
    of both fingertips and the lift of one while the other holds now all complete; every state
    passes the checker, no segment cuts into a fingertip by more than 1e-8 of the size, nothing
    sticks, and the squeezed fingertips hold the object by the flanks of their notches alone."""
    model, obj, _, motions = notch_motions(0.0)
    for seg in motions:
        assert seg.t == 1.0 and seg.violation is None, seg.violation
        for s in [s for _, s, _ in seg.steps] + [seg.state]:
            check(model, s, obj)
            assert deepest_cut(model, s) <= 1e-8 * model.size
            assert not np.any(s.mode == STICK) and not np.any(s.seg_mode == STICK)
            if s.n_segments:  # frictionless: every segment point's force along its segment's normal
                i2 = (s.seg_first + 1) % model.nb
                e = (model.reference + s.u)[i2] - (model.reference + s.u)[s.seg_first]
                assert np.all(np.abs(np.sum(s.seg_force * e, axis=1)) <= 1e-9 * model.weight * np.linalg.norm(e, axis=1))
    lifted = motions[1].state
    assert len(lifted.table_nodes) == 0
    for j in range(2):
        assert len(lifted.segments_of(j)) == 2 and len(lifted.nodes_of(j)) == 0
    # lifted off the table, the fingers carry the weight exactly (no friction: only the flanks' slopes)
    total = lifted.finger_force(0) + lifted.finger_force(1)
    assert total[1] == pytest.approx(model.weight, rel=1e-8)


@pytest.mark.parametrize("mu", [0.2, 0.3])
def test_low_friction_notch_squeezes_and_lifts(mu):
    """At mu = 0.2 and 0.3 the squeeze, the lift of both fingertips and the lift of one while the
    other holds complete (the lift of one used to stop at once: its notch's two points cycled between
    stick and slip, then stalled on slip forces off equilibrium by 1e-8 of the weight; later it crept
    at a flank's cone edge, on some CPUs past the step limit, while the rates of the slipping flanks'
    forces missed their turn with the segments); every state passes the checker, no segment cuts
    into a fingertip by more than 1e-8 of the size, the squeeze presses the object down onto the
    table (the notches' flanks push down and in), and lifted by both the object leaves the table,
    the fingers carrying its weight with no net sideways force."""
    model, obj, _, motions = notch_motions(mu)
    for seg in motions:
        assert seg.t == 1.0 and seg.violation is None, seg.violation
        for s in [s for _, s, _ in seg.steps] + [seg.state]:
            check(model, s, obj)
            assert deepest_cut(model, s) <= 1e-8 * model.size
    squeezed, lifted = motions[0].state, motions[1].state
    assert (squeezed.finger_force(0) + squeezed.finger_force(1))[1] < -model.weight
    assert len(lifted.table_nodes) == 0
    total = lifted.finger_force(0) + lifted.finger_force(1)
    assert total[1] == pytest.approx(model.weight, rel=1e-8)
    assert abs(total[0]) <= 1e-8 * model.weight


@pytest.mark.slow  # ~30 s of CPU: the enumeration of the modes
@pytest.mark.xfail(strict=True, reason="known limit: at mu = 0.1 lifting one fingertip stops at 22 % (no consistent modes)")
def test_notch_at_mu_0_1_squeezes_and_lifts_one_fingertip():
    """At mu = 0.1 the lift of one fingertip while the other holds stops at 22 %: no combination of
    the three flank contacts' modes (and the holding fingertip's other flank) has consistent rates
    there. It completed while the rates of slipping segment contacts missed their forces' turn (the
    events then followed rates that the motion did not); kept as a strict expected failure so that a
    fix shows. The squeeze completes (asserted in :func:`test_low_friction_notch_squeezes_and_lifts`'s
    benchmark, benchmarks/notch_low_friction.py)."""
    obj, outline = square_block()
    rest = solid_rest(obj)
    model = BoundaryModel.of(obj, Friction(0.1), 5e-3)
    nodes = tuple(int(np.argmin(np.linalg.norm(outline - p, axis=1))) for p in ([0.0, 0.03], [0.06, 0.03]))
    st = touching_state(model, rest, nodes)
    for move in ([[3e-3, 0.0], [-3e-3, 0.0]], [[0.0, 3e-3], [0.0, 0.0]]):
        seg = simulate(model, st, st.centres + np.array(move))
        assert seg.t == 1.0 and seg.violation is None, seg.violation
        for s in [s for _, s, _ in seg.steps] + [seg.state]:
            check(model, s, obj)
            assert deepest_cut(model, s) <= 1e-8 * model.size
        st = seg.state
    assert sorted(st.seg_first[st.segments_of(1)].tolist()) == [5, 6]  # both flanks under the holding one


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known limit: at mu = 0.1 lifting both stops at 4 % (no consistent modes)")
def test_notch_lift_of_both_at_mu_0_1_completes():
    """At mu = 0.1 lifting both fingertips from the squeezed notch still stops at 4 %: no combination of
    the contacts' modes (enumerated) has consistent rates there, and the independent small-step solve
    (:class:`SegmentIncremental`, 100 steps) finds no consistent contact set at the same point either.
    Kept as a strict expected failure so that a fix shows."""
    obj, outline = square_block()
    rest = solid_rest(obj)
    model = BoundaryModel.of(obj, Friction(0.1), 5e-3)
    nodes = tuple(int(np.argmin(np.linalg.norm(outline - p, axis=1))) for p in ([0.0, 0.03], [0.06, 0.03]))
    st = touching_state(model, rest, nodes)
    squeeze = simulate(model, st, st.centres + np.array([[3e-3, 0.0], [-3e-3, 0.0]]))
    assert squeeze.t == 1.0, squeeze.violation
    st = squeeze.state
    lift = simulate(model, st, st.centres + np.array([[0.0, 5e-3], [0.0, 5e-3]]))
    assert lift.t == 1.0, lift.violation


def test_lifting_one_fingertip_the_reference_releases_a_flank_by_a_slip_against_friction(flat_side_reference):
    """Lifting the left fingertip by 3 mm while the right one holds (mu = 0.5), the event-driven solve
    keeps the right fingertip's lower flank (segment 5) and releases the upper one (6); the small-step
    reference (:class:`SegmentIncremental`, 30 to 300 steps alike) does the opposite, 6 % of the press
    apart. They part in the first step: the reference lets the lower flank slip on (sigma +1) while
    the upper one sticks. With those modes at the squeezed state, the lower flank's point moves along
    its segment against that slip direction by more than the reference's own reversal tolerance
    (1e-4 of the finger's motion): it is a slip against friction, kept only by the reference's rule
    that a contact flipped twice in a step stays slipping. The event-driven pattern (the lower flank
    sticking, the upper slipping apart) is consistent."""
    _, _, model, _, _, runs = flat_side_reference
    sq = runs[0][0].state
    cdot = np.array([[0.0, 3e-3], [0.0, 0.0]])
    k5, k6 = (int(np.flatnonzero((sq.seg_first == f) & (sq.seg_finger == 1))[0]) for f in (5, 6))
    mode, sigma = sq.seg_mode.copy(), sq.seg_sigma.copy()
    mode[k5], sigma[k5], mode[k6], sigma[k6] = SLIP, 1, STICK, 0
    ref_modes = solve_state(model, replace(sq, seg_mode=mode, seg_sigma=sigma), sq.centres)
    rates = state_rates(model, ref_modes, cdot)
    L = np.linalg.norm(model.reference[6] + ref_modes.u[6] - model.reference[5] - ref_modes.u[5])
    # the object slides along +t relative to the fingertip where xi grows: slip with sigma needs sigma xi' < 0
    assert sigma[k5] * rates.dxi[k5] * L > 1e-4 * np.linalg.norm(cdot[0])
    one = simulate(model, sq, sq.centres + cdot)
    assert one.t == 1.0, one.violation
    first = one.steps[0][1]
    got = {int(f): int(m) for f, m, j in zip(first.seg_first, first.seg_mode, first.seg_finger) if j == 1}
    assert got == {5: STICK, 6: SLIP}
    r = state_rates(model, first, cdot)
    k = int(np.flatnonzero((first.seg_first == 6) & (first.seg_finger == 1))[0])
    assert first.seg_sigma[k] * r.dxi[k] <= 0.0
    end = one.state
    assert sorted(end.seg_first[end.segments_of(1)].tolist()) == [5]
