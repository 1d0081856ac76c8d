"""The event-driven algorithm: contact modes along a linear motion of the fingertips.

Section IV-A of the paper computes "the contact configuration at both fingers using the
event driven algorithm" for any finger motion; the equilibrium for fixed modes is in
:mod:`fingerlift.solid.contact`.

As the fingertip centres move linearly, c(lam) = c_a + lam (c_b - c_a), the solution is
linear in lam between events, up to the curvature of the circles under slipping nodes.
:func:`simulate` steps from event to event: it solves the rates at the current state,
predicts the first event (a free node reaches a fingertip or the table, a force stops
pushing, a sticking force reaches the cone edge, the aggregate finger force reaches the
cone narrowed by kappa, a fingertip reaches the table), steps there, re-solves the state
exactly (Newton on the circle constraints of slipping nodes), and switches modes until
the rates are consistent (a slipping node whose slip would reverse sticks again; with mu = 0
it slips the other way). Where switching cycles, the modes of the contacts involved are
enumerated (:func:`_enumerate`). Slipping
nodes re-linearize the circle geometry at least every ``SLIP_ANGLE`` radians of slip.

Mode decisions do not follow round-off: a force counts as at its bound (pushing, inside its cone)
within ``DECISION_MARGIN`` force tolerances, wider than the round-off of a switched state's forces
(which differs from one CPU or BLAS kernel to another), and a motion that creeps (``STALL_STEPS``
steps advancing it by under ``STALL_PROGRESS`` in all) stops as stalled instead of counting
events to ``MAX_STEPS``.

Every state is also tested against both fingertips at every boundary node, not only at the
nodes the events follow (:func:`node_inside_fingertip`): where a step or the modes an event
settles on would put a node inside a fingertip it does not touch (an event the location
missed), the motion stops at the last state without one, saying so. The segments behind a
node contact are not yet tested this way (a coarse outline under a small fingertip can turn
one into the circle: a known limit, tests/solid/test_events.py).

Contact between nodes has the events of the nodes (release, slip onset, slip reversal) and its own:

* a fingertip reaching a segment between its nodes (:func:`segment_clearance`) makes a
  sticking contact point there;
* a slipping contact point reaching an end of its segment hands over to that node (slipping);
* a fingertip riding on a single node at a corner of the outline whose next segment (at
  least ``VERTEX_RATIO`` R long) turns tangent to it hands its contact over to a point at
  that end of the segment (:func:`vertex_clearance`), so that it slides on along the boundary;
* a fingertip riding on a single node of a straight stretch whose neighbouring segments turn
  into it (eq. S3 of :func:`vertex_clearance`) hands its contact over to both (the fingertip
  in the notch it dents touches the two flanks), slipping apart;
* two contact points of one fingertip reaching their shared node together become that node's
  contact, with their forces summed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from .contact import (MAX_STEP_RADIUS, MAX_STEPS, SLIP_ANGLE, STICK_SNAP, BoundaryModel, ContactError, ContactState,
                      Rates, contact_normals, outward_normals, solve_state, state_rates)
from .modes import FREE, SLIP, STICK, TABLE, rot90
from .segments import segment_frames, segment_turn, self_contact, self_contact_reason



# -- mode changes -----------------------------------------------------------------------
class NodeChange(NamedTuple):
    """A boundary node switched to ``mode`` (on fingertip ``finger``, -1 for FREE and TABLE; ``sigma``
    the slip sign for SLIP, else 0); ``urgency`` ranks the change (its rate in tolerances)."""

    node: int
    mode: int
    finger: int
    sigma: int
    urgency: float


class SegmentRemove(NamedTuple):
    """Segment contact ``k`` released, or handed over to node ``handover`` (-1: released)."""

    k: int
    handover: int


class SegmentMode(NamedTuple):
    """Segment contact ``k`` switched to ``mode`` with slip sign ``sigma`` (0 unless SLIP)."""

    k: int
    mode: int
    sigma: int


class SegmentAdd(NamedTuple):
    """A new segment contact on (``first``, ``first`` + 1) of fingertip ``finger`` at ``xi``, in ``mode``
    with slip sign ``sigma``; it takes ``share`` of node ``source``'s force (-1: none, no force)."""

    first: int
    finger: int
    xi: float
    mode: int
    sigma: int
    source: int
    share: float = 1.0


class Changes(NamedTuple):
    """The mode changes of one switch: of the nodes, and of the segment contacts."""

    nodes: list
    segments: list


# -- the start: fingertips touching the resting object ------------------------------------
def touching_state(model: BoundaryModel, rest, finger_nodes) -> ContactState:
    """The start: the object at rest on the table, both fingertips tangent to it, no force.

    Each fingertip centre sits at distance R from its finger node along the deformed
    outward normal; the finger node sticks to it with zero force, which pins the
    x-translation once the fingers move.

    Parameters
    ----------
    rest : SolidRest
        The resting state (:func:`fingerlift.fem.rest.solid_rest`).
    finger_nodes : (2,) ints
        Boundary node of each finger contact.

    Raises
    ------
    ContactError
        A fingertip would overlap the object or the table.
    """
    nb, R = model.nb, model.radius
    u = np.asarray(rest.displacement, float)[:nb].copy()
    P = model.reference + u
    n_out = outward_normals(P)
    mode = np.full(nb, FREE, np.int8)
    mode[np.asarray(rest.table_nodes, int)] = TABLE
    finger = np.full(nb, -1, np.int8)
    offset = np.zeros((nb, 2))
    centres = np.zeros((2, 2))
    for j, i in enumerate(finger_nodes):
        if mode[i] != FREE:
            raise ContactError(f"finger {j + 1} is placed on a node that touches the table or the other finger")
        centres[j] = P[i] + R * n_out[i]
        offset[i] = -R * n_out[i]
        mode[i], finger[i] = STICK, j
    st = ContactState(centres, u, mode, finger, offset, np.zeros(nb, np.int8), np.zeros((nb, 2)))
    st = solve_state(model, st, centres)
    P = model.reference + st.u
    for j in range(2):
        gap = np.linalg.norm(P - centres[j], axis=1) - R
        gap[st.nodes_of(j)] = 0.0
        if gap.min() < -1e-6 * model.size:
            raise ContactError(f"fingertip {j + 1} (radius {R:g} m) overlaps the object at node {int(np.argmin(gap))}")
        if centres[j, 1] < R:
            raise ContactError(f"fingertip {j + 1} (radius {R:g} m) would cut into the table")
    if np.linalg.norm(centres[0] - centres[1]) < 2 * R:
        raise ContactError(f"the two fingertips (radius {R:g} m) overlap each other")
    pair = self_contact(model, st)
    if pair is not None:
        raise ContactError(self_contact_reason(pair, nb))
    clear, _, first, which = segment_clearance(model, st, np.zeros_like(st.u), np.zeros((2, 2)))
    if len(clear) and clear.min() < -1e-6 * model.size:
        k = int(np.argmin(clear))
        raise ContactError(f"fingertip {int(which[k]) + 1} (radius {R:g} m) cuts the boundary between nodes "
                           f"{int(first[k])} and {(int(first[k]) + 1) % nb}")
    return st


# -- events -------------------------------------------------------------------------------
(Q_HEIGHT, Q_TABLE, Q_NORMAL, Q_CONE_POS, Q_CONE_NEG, Q_GRASP_POS, Q_GRASP_NEG, Q_FINGER_TABLE, Q_GAP,
 Q_SEGMENT, Q_FINGERS, Q_SEG_NORMAL, Q_SEG_CONE_POS, Q_SEG_CONE_NEG, Q_SEG_END0, Q_SEG_END1, Q_VERTEX) = range(17)
_VALIDITY = (Q_GRASP_POS, Q_GRASP_NEG, Q_FINGER_TABLE, Q_FINGERS)
#: Quantities checked after each step only (never shorten a step by a prediction): the step's
#: crossing test locates where they cross (a fingertip reaching a segment between its nodes, an
#: event; the fingertips reaching each other, which stops the motion).
_CHECKED = (Q_SEGMENT, Q_FINGERS)
#: A segment contact is made only where the centre projects inside the segment by this fraction of
#: it; nearer an end, the end node's own gap makes the contact (node-to-circle).
END_FRACTION = 1e-6


def _clearance(model: BoundaryModel, st: ContactState, du: np.ndarray, cdot: np.ndarray):
    """:func:`segment_clearance` with the projection coordinate of each centre on its segment."""
    P = model.reference + st.u
    nb = model.nb
    nxt = (np.arange(nb) + 1) % nb
    vals, rates, firsts, fingers, projs = [], [], [], [], []
    for j in range(2):
        on = (st.finger == j) & (st.mode >= STICK)
        if st.n_segments:
            on = on.copy()
            busy = np.zeros(nb, bool)
            busy[st.seg_first[st.seg_finger == j]] = True
            seg = np.flatnonzero(~on & ~on[nxt] & ~busy)
        else:
            seg = np.flatnonzero(~on & ~on[nxt])
        a, b = P[seg], P[nxt[seg]]
        e = b - a
        raw = np.einsum("ij,ij->i", st.centres[j] - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300)
        t = np.clip(raw, 0, 1)
        x = a + t[:, None] * e
        q = st.centres[j] - x
        d = np.linalg.norm(q, axis=1)
        xd = du[seg] + t[:, None] * (du[nxt[seg]] - du[seg])
        # inside the segment the distance is signed (negative once the centre has crossed the
        # fingertip's offset of the segment's line); segments the centre is more than R behind
        # (the far side of the object) are out of reach
        inside = (raw > 0) & (raw < 1)
        n_out = -rot90(e) / np.maximum(np.linalg.norm(e, axis=1), 1e-300)[:, None]
        sd = np.einsum("ij,ij->i", q, n_out)
        reach = sd > -model.radius
        val = np.where(inside, np.where(reach, sd - model.radius, model.size), d - model.radius)
        rate = np.where(inside, np.where(reach, np.einsum("ij,ij->i", n_out, cdot[j] - xd), 0.0),
                        np.einsum("ij,ij->i", q, cdot[j] - xd) / np.maximum(d, 1e-300))
        vals.append(val)
        rates.append(rate)
        firsts.append(seg)
        fingers.append(np.full(len(seg), j))
        projs.append(raw)
    return tuple(np.concatenate(v) for v in (vals, rates, firsts, fingers, projs))


def segment_clearance(model: BoundaryModel, st: ContactState, du: np.ndarray, cdot: np.ndarray):
    """Distance (m) from each fingertip circle to the boundary segments it does not touch, with
    its rate: where a segment contact (eq. S1 of :mod:`fingerlift.solid.contact`) is made.

    Node-to-circle contact keeps every node out of the fingertips; node-to-segment contact keeps
    the segments out: for fingertip j and every segment (i, i + 1) with neither end touching
    fingertip j and no segment contact of fingertip j, the clearance is |c_j - x| - R with x
    the segment's point nearest the centre (clamped to the segment); its rate along the
    motion is q^ . (cdot_j - xdot) (the nearest point's own motion along the segment does not
    change the distance to first order). Where it reaches zero with the centre projecting
    inside the segment, the segment gets a contact point there. Segments of a node patch (an
    end touching fingertip j) are left out: between two contact nodes on the circle a segment
    lies inside it by the sag h^2 / (8 R), the discretization's.

    Returns
    -------
    value, rate : (k,) ndarrays
    first : (k,) ints, the segment's first node i
    finger : (k,) ints
    """
    return _clearance(model, st, du, cdot)[:4]


def vertex_clearance(model: BoundaryModel, st: ContactState, du: np.ndarray, cdot: np.ndarray):
    """How far the segments next to a single contact node stay out of its fingertip.

    A node i touching fingertip j alone (neither neighbour touching it) is a vertex the circle
    rides on, with normal n_i = (P_i - c_j) / R. A segment to a neighbour k that is free of
    fingertip j (and carries no contact point of it) and at least ``VERTEX_RATIO`` R long
    (undeformed) turns into the circle by the angle s_k with

        w_k = n_i . (P_k - P_i) = -|P_k - P_i| sin s_k    (m),

    a chord of the circle from P_i lying inside it by up to R (1 - cos s_k). At a convex corner
    of the outline (turning by at least ``VERTEX_ANGLE``) the segment must stay out, w_k >= 0;
    at w_k = 0 it is tangent at P_i, and the contact moves from the node onto the segment, at
    P_i (:func:`_switches`). On a straight stretch or at a concave corner both neighbouring
    segments turn in as a squeeze dents the boundary, s_k the same on both up to the motion's
    asymmetry; there the node keeps the contact while

        w_k + |P_k - P_i| sin s* >= 0,    s* = ``model.flat_turn``                    (S3)

    and where (S3) reaches zero it hands the contact over to every neighbouring segment turned
    in (s_k > 0), each at the projection of c_j on it (the fingertip in a notch touching both
    flanks, the node free). The projections are R sin s_k from P_i, so the two contact points
    are apart by about 2 R s* and their gap rows (S1) differ; they slip apart as the notch
    deepens, so their forces F_n (n + mu sigma t), sigma = -1 and +1, differ in direction too
    (two sticking points at the node made the system singular: :data:`fingerlift.solid.segments.VERTEX_ANGLE`).
    The rate is n_i . (du_k - du_i) + dn_i . (P_k - P_i) (+ sin s* q^ . (du_k - du_i) for S3),
    with dn_i = 0 for a sticking node and theta' t_i, theta' = t_i . (du_i - dc_j) / R, for a
    slipping one.

    Returns
    -------
    value, rate : (k,) ndarrays
    node : (k,) ints, the contact node i
    neighbour : (k,) ints, k
    """
    nb = model.nb
    touch = np.flatnonzero(st.mode >= STICK)
    long_ = model.long_segments
    if len(touch):
        touch = touch[long_[touch] | long_[(touch - 1) % nb]]
    if not len(touch):
        z = np.zeros(0)
        return z, z, z.astype(int), z.astype(int)
    P = model.reference + st.u
    n = contact_normals(model, st)
    t = rot90(n)
    allow = np.sin(model.flat_turn)
    vals, rates, nodes, nbrs = [], [], [], []
    for i in touch:
        j = st.finger[i]
        prev, nxt = (i - 1) % nb, (i + 1) % nb
        if (st.finger[prev] == j and st.mode[prev] >= STICK) or (st.finger[nxt] == j and st.mode[nxt] >= STICK):
            continue
        busy = st.seg_first[st.seg_finger == j]
        flat = not model.vertices[i]
        for k, first in ((prev, prev), (nxt, i)):
            if first in busy or not long_[first]:
                continue
            q = P[k] - P[i]
            dq = du[k] - du[i]
            turn = 0.0 if st.mode[i] == STICK else float(t[i] @ (du[i] - cdot[j])) / model.radius
            v, r = float(n[i] @ q), float(n[i] @ dq) + turn * float(t[i] @ q)
            if flat:  # (S3)
                d = float(np.linalg.norm(q))
                v, r = v + allow * d, r + allow * float(q @ dq) / max(d, 1e-300)
            vals.append(v)
            rates.append(r)
            nodes.append(int(i))
            nbrs.append(int(k))
    return np.array(vals), np.array(rates), np.array(nodes, int), np.array(nbrs, int)


@dataclass
class _Monitor:
    """Every quantity that must stay >= 0 while the modes are fixed, with its rate."""

    value: np.ndarray
    rate: np.ndarray
    tol: np.ndarray
    kind: np.ndarray
    node: np.ndarray  # boundary node, segment contact index (Q_SEG_*), or finger for the grasp quantities
    finger: np.ndarray  # gaps and clearances: the fingertip; -1 otherwise
    aux: np.ndarray  # Q_SEGMENT: the centre's projection coordinate on the segment; nan otherwise
    gap_q: np.ndarray  # gaps: relative position and velocity (k, 2) for the exact event time
    gap_qd: np.ndarray


def _monitor(model: BoundaryModel, st: ContactState, rt: Rates, cdot: np.ndarray, kappa: float | None) -> _Monitor:
    mu, R = model.mu, model.radius
    tf, tx = model.tol_f, model.tol_x
    du, dF = rt.du, rt.dF
    vals, rates, tols, kinds, nodes, fingers, auxs = [], [], [], [], [], [], []

    def add(v, r, tol, kind, node, finger=None, aux=None):
        v = np.atleast_1d(np.asarray(v, float))
        vals.append(v)
        rates.append(np.atleast_1d(np.asarray(r, float)))
        tols.append(np.full(len(v), tol))
        kinds.append(np.full(len(v), kind))
        nodes.append(np.atleast_1d(np.asarray(node, int)))
        fingers.append(np.full(len(v), -1) if finger is None else np.atleast_1d(np.asarray(finger, int)))
        auxs.append(np.full(len(v), np.nan) if aux is None else np.atleast_1d(np.asarray(aux, float)))

    P = model.reference + st.u
    free = np.flatnonzero(st.mode == FREE)
    add(P[free, 1], du[free, 1], tx, Q_HEIGHT, free)
    tab = st.table_nodes
    add(st.force[tab, 1], dF[tab, 1], tf, Q_TABLE, tab)
    n = contact_normals(model, st)
    t = rot90(n)
    # local components and their rates; a slipping node's frame turns at dtheta = t . (du - dc) / R
    turn = np.zeros(model.nb)
    slip = st.slipping
    turn[slip] = np.sum(t[slip] * (du[slip] - cdot[st.finger[slip]]), axis=1) / R
    f_n, f_t = np.sum(st.force * n, 1), np.sum(st.force * t, 1)
    df_n, df_t = np.sum(dF * n, 1) + turn * f_t, np.sum(dF * t, 1) - turn * f_n
    touch = np.flatnonzero(st.mode >= STICK)
    add(f_n[touch], df_n[touch], tf, Q_NORMAL, touch)
    stick = np.flatnonzero(st.mode == STICK)
    fn_s, dfn_s, ft_s, dft_s = f_n[stick], df_n[stick], f_t[stick], df_t[stick]
    add(mu * fn_s - ft_s, mu * dfn_s - dft_s, tf, Q_CONE_POS, stick)
    add(mu * fn_s + ft_s, mu * dfn_s + dft_s, tf, Q_CONE_NEG, stick)
    # segment contacts: pushing, inside the cone (STICK), inside the segment (SLIP)
    ks = np.arange(st.n_segments)
    if st.n_segments:
        fr = segment_frames(model, st)
        L, ns, ts = fr.L, fr.n, fr.t
        sturn = segment_turn(model, st, du)
        S, dS = st.seg_force, rt.dS
        s_n, s_t = np.sum(S * ns, 1), np.sum(S * ts, 1)
        ds_n, ds_t = np.sum(dS * ns, 1) + sturn * s_t, np.sum(dS * ts, 1) - sturn * s_n
        add(s_n, ds_n, tf, Q_SEG_NORMAL, ks)
        sk = ks[st.seg_mode == STICK]
        add(mu * s_n[sk] - s_t[sk], mu * ds_n[sk] - ds_t[sk], tf, Q_SEG_CONE_POS, sk)
        add(mu * s_n[sk] + s_t[sk], mu * ds_n[sk] + ds_t[sk], tf, Q_SEG_CONE_NEG, sk)
        sl = ks[st.seg_mode == SLIP]
        add(st.seg_xi[sl] * L[sl], rt.dxi[sl] * L[sl], tx, Q_SEG_END0, sl)
        add((1 - st.seg_xi[sl]) * L[sl], -rt.dxi[sl] * L[sl], tx, Q_SEG_END1, sl)
    else:
        s_n = s_t = ds_n = ds_t = np.zeros(0)
    for j in range(2):
        idx = st.nodes_of(j)
        kj = st.segments_of(j)
        if kappa is not None and len(idx) + len(kj):
            an = f_n[idx].sum() + s_n[kj].sum()
            dan = df_n[idx].sum() + ds_n[kj].sum()
            at = f_t[idx].sum() + s_t[kj].sum()
            dat = df_t[idx].sum() + ds_t[kj].sum()
            k = kappa * mu
            add(k * an - at, k * dan - dat, tf, Q_GRASP_POS, j)
            add(k * an + at, k * dan + dat, tf, Q_GRASP_NEG, j)
        add(st.centres[j, 1] - R, cdot[j, 1], tx, Q_FINGER_TABLE, j)
    # a fingertip riding on a single node: the segments to its free neighbours must not turn into
    # the circle (a patch's own chords are the discretization's sag)
    vv, vr, vn, vk = vertex_clearance(model, st, du, cdot)
    if len(vv):
        add(vv, vr, tx, Q_VERTEX, vn, aux=vk)
    # free nodes against both fingertips (not the ends of a segment that fingertip touches: the
    # segment contact keeps them on its tangent, outside the circle)
    q = P[free][None, :, :] - st.centres[:, None, :]  # (2, k, 2)
    qd = du[free][None, :, :] - cdot[:, None, :]
    if st.n_segments:
        for j in range(2):
            kj = st.segments_of(j)
            ends = np.isin(free, np.concatenate([st.seg_first[kj], (st.seg_first[kj] + 1) % model.nb]))
            q[j, ends], qd[j, ends] = (10 * model.size + R, 0.0), 0.0
    dist = np.linalg.norm(q, axis=2)
    gap_rate = np.einsum("fki,fki->fk", q, qd) / np.maximum(dist, 1e-300)
    for j in range(2):
        add(dist[j] - R, gap_rate[j], tx, Q_GAP, free, np.full(len(free), j))
    # contact between nodes: the fingertips against the segments they do not touch, and against
    # each other
    sv, sr, sn, sf, sp = _clearance(model, st, du, cdot)
    add(sv, sr, tx, Q_SEGMENT, sn, sf, sp)
    dc = st.centres[0] - st.centres[1]
    dist_c = float(np.linalg.norm(dc))
    add(dist_c - 2 * R, dc @ (cdot[0] - cdot[1]) / max(dist_c, 1e-300), tx, Q_FINGERS, 0)
    mon = _Monitor(*(np.concatenate(a) for a in (vals, rates, tols, kinds, nodes, fingers, auxs)),
                   q.reshape(-1, 2), qd.reshape(-1, 2))
    return mon


def _event_step(model: BoundaryModel, mon: _Monitor, st: ContactState, du: np.ndarray, cdot: np.ndarray) -> float:
    """Largest lam-step (<= inf) before the first predicted event, with the rates fixed."""
    h = np.inf
    lin = (mon.kind != Q_GAP) & ~np.isin(mon.kind, _CHECKED) & (mon.value > mon.tol) & (mon.rate < 0)
    if np.any(lin):
        h = float(np.min(mon.value[lin] / -mon.rate[lin]))
    gaps = np.flatnonzero(mon.kind == Q_GAP)
    if len(gaps):
        q, qd = mon.gap_q, mon.gap_qd  # same order as the gap entries
        c = np.einsum("ki,ki->k", q, q) - model.radius**2
        b = 2 * np.einsum("ki,ki->k", q, qd)
        a = np.einsum("ki,ki->k", qd, qd)
        disc = b * b - 4 * a * c
        hit = (mon.value[gaps] > mon.tol[gaps]) & (b < 0) & (disc >= 0)
        if np.any(hit):
            h = min(h, float(np.min(2 * c[hit] / (-b[hit] + np.sqrt(disc[hit])))))
    slip = st.slipping
    if len(slip):  # re-linearize the circles every SLIP_ANGLE of slip
        t = rot90(contact_normals(model, st)[slip])
        v = np.abs(np.sum(t * (du[slip] - cdot[st.finger[slip]]), axis=1)).max()
        if v > 0:
            h = min(h, SLIP_ANGLE * model.radius / v)
    # no fingertip moves by more than MAX_STEP_RADIUS R in a step: the crossing test then sees
    # every segment it reaches (none is passed over between two checks)
    speed = float(np.linalg.norm(cdot, axis=1).max())
    if speed > 0:
        h = min(h, MAX_STEP_RADIUS * model.radius / speed)
    return h


def _switches(model: BoundaryModel, st: ContactState, mon: _Monitor, rt: Rates, cdot: np.ndarray):
    """Mode changes demanded by inconsistent rates at a state.

    Returns :class:`Changes`: :class:`NodeChange` per node; :class:`SegmentRemove`,
    :class:`SegmentMode` and :class:`SegmentAdd` per segment contact. A slipping segment contact that reaches an end of its
    segment hands over to that node (SLIP, the same sigma: the node's n and t are the
    segment's there); one whose normal force stops pushing is released; a sticking one whose
    force reaches its cone edge slips; a slipping one whose slip would reverse sticks; a
    segment a fingertip reaches between its nodes gets a sticking contact point there; a
    single contact node at a convex corner whose neighbouring segment turns tangent to the
    fingertip (:func:`vertex_clearance`) hands its contact (mode, sigma and force) over to a
    contact point at that end of the segment; one on a straight stretch (eq. S3) hands it over
    to each neighbouring segment turned into the circle, at the centre's projection on it: to
    both, slipping apart (sigma -1 on (i, i + 1), +1 on (i - 1, i)), each with half the node's
    force; to one, with the node's mode, sigma and force.
    """
    du = rt.du
    out, segs = {}, {}
    at = (mon.value <= _edge(mon)) & (mon.rate < -1e-2 * mon.tol)
    # a segment contact point pulling by more than DECISION_MARGIN force tolerances (beyond the
    # round-off of a switched state's forces) lets go whatever its rate
    at |= (mon.kind == Q_SEG_NORMAL) & (mon.value < -_edge(mon))
    # and one outside its cone by as much slips (a contact taking over from another may start there)
    at |= np.isin(mon.kind, (Q_SEG_CONE_POS, Q_SEG_CONE_NEG)) & (mon.value < -_edge(mon))
    nb = model.nb
    for k in np.flatnonzero(at):
        kind, i = mon.kind[k], int(mon.node[k])
        urgency = float(-mon.rate[k] / mon.tol[k])
        if kind == Q_HEIGHT:
            out.setdefault(i, NodeChange(i, TABLE, -1, 0, urgency))
        elif kind in (Q_TABLE, Q_NORMAL):
            out[i] = NodeChange(i, FREE, -1, 0, urgency)  # separation overrides slip
        elif kind in (Q_CONE_POS, Q_CONE_NEG):
            out.setdefault(i, NodeChange(i, SLIP, int(st.finger[i]), 1 if kind == Q_CONE_POS else -1, urgency))
        elif kind == Q_GAP:
            out.setdefault(i, NodeChange(i, STICK, int(mon.finger[k]), 0, urgency))
        elif kind == Q_SEG_NORMAL:
            segs[i] = SegmentRemove(i, -1)
        elif kind in (Q_SEG_CONE_POS, Q_SEG_CONE_NEG):
            segs.setdefault(i, SegmentMode(i, SLIP, 1 if kind == Q_SEG_CONE_POS else -1))
        elif kind in (Q_SEG_END0, Q_SEG_END1):
            v = int(st.seg_first[i]) if kind == Q_SEG_END0 else (int(st.seg_first[i]) + 1) % nb
            if not isinstance(segs.get(i), SegmentRemove):
                segs[i] = SegmentRemove(i, v)
                if st.mode[v] != FREE:
                    raise ContactError(f"a segment contact reaches node {v}, which touches the table or the other fingertip")
                out[v] = NodeChange(v, SLIP, int(st.seg_finger[i]), int(st.seg_sigma[i]), urgency)
    slip = st.slipping
    if len(slip):
        t = rot90(contact_normals(model, st)[slip])
        v = np.sum(t * (du[slip] - cdot[st.finger[slip]]), axis=1)
        scale = 1e-2 * model.tol_x
        for i, vi in zip(slip, v):
            if st.sigma[i] * vi > scale and int(i) not in out:  # the slip would reverse: stick
                # (frictionless, both signs are the same equations: the sign just follows the slip)
                new = (SLIP, -int(st.sigma[i])) if model.mu == 0.0 else (STICK, 0)
                out[int(i)] = NodeChange(int(i), new[0], int(st.finger[i]), new[1], float(st.sigma[i] * vi / scale))
    if st.n_segments:
        L = segment_frames(model, st).L
        scale = 1e-2 * model.tol_x
        for k in np.flatnonzero(st.seg_mode == SLIP):
            # the object slides along +t relative to the fingertip where xi grows: sigma xi' < 0
            if st.seg_sigma[k] * rt.dxi[k] * L[k] > scale and int(k) not in segs:
                segs[int(k)] = (SegmentMode(int(k), SLIP, -int(st.seg_sigma[k])) if model.mu == 0.0
                                else SegmentMode(int(k), STICK, 0))
    # a fingertip riding on a node reaching the next segment's tangent: the contact moves onto it
    adds = {}
    for k in np.flatnonzero(at & (mon.kind == Q_VERTEX)):
        i, nbr = int(mon.node[k]), int(mon.aux[k])
        if i in out:
            continue
        j = int(st.finger[i])
        out[i] = NodeChange(i, FREE, -1, 0, float(-mon.rate[k] / mon.tol[k]))
        if model.vertices[i]:  # a convex corner: onto the segment turning tangent, at the node
            first, xi = (i, 0.0) if nbr == (i + 1) % nb else (nbr, 1.0)
            adds[(first, j)] = SegmentAdd(first, j, xi, int(st.mode[i]), int(st.sigma[i]), i)
            continue
        # a straight stretch (eq. S3): onto every neighbouring segment turned into the circle, at
        # the centre's projection on it, the node's force shared between them
        P = model.reference + st.u
        busy = set(st.seg_first[st.seg_finger == j].tolist())
        flanks = []
        for first, far in (((i - 1) % nb, (i - 1) % nb), (i, (i + 1) % nb)):
            q = P[far] - P[i]
            proj = float((st.centres[j] - P[i]) @ q / (q @ q))  # > 0: turned in
            if first not in busy and (far == nbr or proj > 0.0):
                flanks.append((first, min(max(proj, 0.0), 1.0) if first == i else 1.0 - min(max(proj, 0.0), 1.0)))
        for first, xi in flanks:
            # two flanks: they slide apart as the notch deepens (xi grows on (i, i + 1): sigma -1)
            mode, sig = (SLIP, -1 if first == i else 1) if len(flanks) == 2 else (int(st.mode[i]), int(st.sigma[i]))
            adds[(first, j)] = SegmentAdd(first, j, xi, mode, sig, i, 1.0 / len(flanks))
    # a fingertip reaching a segment between its nodes
    # (or already cutting into it by more than the tolerance, whatever its rate: next to a contact
    # point at a node, the clearance of the node's other segment is stationary to first order and
    # its rate says nothing about the step)
    for k in np.flatnonzero((at | (mon.value < -mon.tol)) & (mon.kind == Q_SEGMENT)):
        xi, i, j = float(mon.aux[k]), int(mon.node[k]), int(mon.finger[k])
        if END_FRACTION < xi < 1 - END_FRACTION and i not in out and (i + 1) % nb not in out:
            adds.setdefault((i, j), SegmentAdd(i, j, xi, STICK, 0, -1))
    return Changes(list(out.values()), list(segs.values()) + list(adds.values()))


def _frictionless(ch):
    """A segment change with STICK made SLIP (sigma +1 where it had none)."""
    if isinstance(ch, SegmentMode) and ch.mode == STICK:
        return SegmentMode(ch.k, SLIP, 1)
    if isinstance(ch, SegmentAdd) and ch.mode == STICK:
        return ch._replace(mode=SLIP, sigma=ch.sigma or 1)
    return ch


def _apply(model: BoundaryModel, st: ContactState, changes: Changes) -> ContactState:
    node_changes, seg_changes = changes
    if model.mu == 0.0:  # frictionless: no sticking (its cone is a line), a new contact slips
        node_changes = [c._replace(mode=SLIP, sigma=c.sigma or 1) if c.mode == STICK else c for c in node_changes]
        seg_changes = [_frictionless(ch) for ch in seg_changes]
    mode, finger, sigma, offset = st.mode.copy(), st.finger.copy(), st.sigma.copy(), st.offset.copy()
    force = st.force
    P = model.reference + st.u
    for i, new, j, s, _ in node_changes:
        mode[i], finger[i], sigma[i] = new, j, s
        if new == STICK:  # glued where it is: snapping a node that the event located within
            q = P[i] - st.centres[j]  # tolerance of the circle onto it would jump its force by
            r = np.linalg.norm(q)  # stiffness x gap, far above the force tolerance
            offset[i] = q if abs(r - model.radius) <= STICK_SNAP * model.tol_x else model.radius * q / r
    out = replace(st, mode=mode, finger=finger, sigma=sigma, offset=offset)
    if not seg_changes:
        return out
    first, fing, smode = list(st.seg_first), list(st.seg_finger), list(st.seg_mode)
    ssig, sxi, sforce = list(st.seg_sigma), list(st.seg_xi), [f for f in st.seg_force]
    keep = np.ones(st.n_segments, bool)
    force = force.copy()
    for ch in seg_changes:
        if isinstance(ch, SegmentRemove):
            keep[ch.k] = False
            if ch.handover >= 0:  # handed over to the end node: it takes the force (continuity; the
                force[ch.handover] += st.seg_force[ch.k]  # sum when two contact points meet there)
        elif isinstance(ch, SegmentMode):
            smode[ch.k], ssig[ch.k] = ch.mode, ch.sigma
    idx = np.flatnonzero(keep)
    first = [first[k] for k in idx]
    fing, smode, ssig, sxi, sforce = ([a[k] for k in idx] for a in (fing, smode, ssig, sxi, sforce))
    for ch in seg_changes:
        if isinstance(ch, SegmentAdd):
            first.append(ch.first)
            fing.append(ch.finger)
            smode.append(ch.mode)
            ssig.append(ch.sigma)
            sxi.append(ch.xi)
            # a node's force moves with it (shared when it goes to two segments)
            sforce.append(st.force[ch.source] * ch.share if ch.source >= 0 else np.zeros(2))
            if ch.source >= 0:
                force[ch.source] = 0.0
    return replace(out, force=force, seg_first=np.asarray(first, np.int64), seg_finger=np.asarray(fing, np.int8),
                   seg_mode=np.asarray(smode, np.int8), seg_sigma=np.asarray(ssig, np.int8),
                   seg_xi=np.asarray(sxi, float), seg_force=np.asarray(sforce, float).reshape(-1, 2))


def _key(st: ContactState) -> bytes:
    return b"|".join(a.tobytes() for a in (st.mode, st.finger, st.sigma, st.seg_first, st.seg_finger,
                                             st.seg_mode, st.seg_sigma))


def _settle(model: BoundaryModel, st: ContactState, cdot: np.ndarray, kappa: float | None):
    """Switch modes at a state until the rates are consistent; returns (state, rates, monitor, switches).

    Inconsistent modes are switched all at once. If that cycles (a contact touching a fingertip
    may neither stick nor separate consistently, but slip), the modes of the contacts that took
    part, nodes and segment contact points alike, are enumerated (free, stick, slip either way)
    for a consistent combination (:func:`_enumerate`).
    """
    seen, count, touched, seg_touched = set(), 0, {}, {}
    for _ in range(8 * model.nb + 16):
        st, rt, mon, changes = _consistency(model, st, cdot, kappa)
        if not (changes.nodes or changes.segments):
            return st, rt, mon, count
        key = _key(st)
        if key in seen:
            return (*_enumerate(model, st, touched, seg_touched, cdot, kappa), count + 1)
        seen.add(key)
        touched.update({c.node: c.finger if c.finger >= 0 else int(st.finger[c.node]) for c in changes.nodes})
        for ch in changes.segments:
            if isinstance(ch, SegmentAdd):
                seg_touched.setdefault((int(ch.first), int(ch.finger)), float(ch.xi))
            else:
                k = ch.k
                seg_touched.setdefault((int(st.seg_first[k]), int(st.seg_finger[k])), float(st.seg_xi[k]))
        st = _apply(model, st, changes)
        count += len(changes.nodes) + len(changes.segments)
    raise ContactError("the contact modes did not settle")


def _consistency(model: BoundaryModel, st: ContactState, cdot: np.ndarray, kappa: float | None):
    st = solve_state(model, st, st.centres)
    rt = state_rates(model, st, cdot)
    mon = _monitor(model, st, rt, cdot, kappa)
    return st, rt, mon, _switches(model, st, mon, rt, cdot)


#: Most contacts (nodes and segment contact points) whose modes :func:`_enumerate` combines.
ENUMERATE_MAX = 5


def _with_segments(model: BoundaryModel, st: ContactState, seg_modes: dict) -> ContactState:
    """``st`` with the segment contacts ``seg_modes`` {(first, finger): (mode or FREE, sigma, xi)}:
    FREE removes the contact, otherwise it is set (kept where it is, or added with no force at the
    fingertip centre's projection on the segment)."""
    keys = list(zip(st.seg_first.tolist(), st.seg_finger.tolist()))
    keep = [k for k, key in enumerate(keys) if key not in seg_modes]
    first, fing = [keys[k][0] for k in keep], [keys[k][1] for k in keep]
    smode, ssig = [int(st.seg_mode[k]) for k in keep], [int(st.seg_sigma[k]) for k in keep]
    sxi, sforce = [float(st.seg_xi[k]) for k in keep], [st.seg_force[k] for k in keep]
    P = model.reference + st.u
    for key, (mode, sig, xi) in seg_modes.items():
        if mode == FREE:
            continue
        old = keys.index(key) if key in keys else -1
        if old < 0:  # a new contact point: at the centre's projection on the segment now
            a, e = P[key[0]], P[(key[0] + 1) % model.nb] - P[key[0]]
            xi = float(np.clip((st.centres[key[1]] - a) @ e / (e @ e), END_FRACTION, 1.0 - END_FRACTION))
        first.append(key[0])
        fing.append(key[1])
        smode.append(mode)
        ssig.append(sig)
        sxi.append(float(st.seg_xi[old]) if old >= 0 else xi)
        sforce.append(st.seg_force[old] if old >= 0 else np.zeros(2))
    return replace(st, seg_first=np.asarray(first, np.int64), seg_finger=np.asarray(fing, np.int8),
                   seg_mode=np.asarray(smode, np.int8), seg_sigma=np.asarray(ssig, np.int8),
                   seg_xi=np.asarray(sxi, float), seg_force=np.asarray(sforce, float).reshape(-1, 2))


_FORCES = (Q_TABLE, Q_NORMAL, Q_CONE_POS, Q_CONE_NEG, Q_SEG_NORMAL, Q_SEG_CONE_POS, Q_SEG_CONE_NEG)


def _admissible(mon: _Monitor) -> bool:
    """Every contact force pushing and inside its cone now (to ten force tolerances), not only
    by its rate: a combination of modes may put a force outside at once."""
    f = np.isin(mon.kind, _FORCES)
    return bool(np.all(mon.value[f] >= -10 * mon.tol[f]))


def _enumerate(model: BoundaryModel, st: ContactState, touched: dict, seg_touched: dict, cdot: np.ndarray,
               kappa: float | None, retry: bool = True):
    """A consistent combination of modes for the contacts that cycled.

    The nodes ``touched`` {node: finger} and the segment contact points ``seg_touched``
    {(first node, finger): xi} each take every mode (free, stick, slip with sigma +1, -1; with
    mu = 0 no stick, and one slip: both signs are the same equations); the first combination
    whose rates are consistent is returned. Without segment contact points the combinations
    are tried in product order; with them, fewest changes from ``st`` first (the nearest
    consistent pattern), product order among equals.
    """
    seg_touched = dict(seg_touched)
    if seg_touched:  # with the other finger contacts: a point may take over from another
        touched = dict(touched)
        for j in range(2):
            touched.update({int(i): j for i in st.nodes_of(j)})
            for k in st.segments_of(j):
                seg_touched.setdefault((int(st.seg_first[k]), j), float(st.seg_xi[k]))
        # and the segments a fingertip touches between their nodes without a contact point there
        val, _, first, which, proj = _clearance(model, st, np.zeros_like(st.u), np.zeros((2, 2)))
        for k in np.flatnonzero((val <= 10 * model.tol_x) & (proj > END_FRACTION) & (proj < 1 - END_FRACTION)):
            seg_touched.setdefault((int(first[k]), int(which[k])), float(proj[k]))
    nodes = [i for i, j in sorted(touched.items()) if j >= 0]
    segs = sorted(seg_touched)
    if not 0 < len(nodes) + len(segs) <= ENUMERATE_MAX:
        raise ContactError("the contact modes cycle: no consistent stick/slip pattern")
    options = [(FREE, -1, 0)] + [(STICK, 0, 0), (SLIP, 0, 1), (SLIP, 0, -1)]
    if segs and model.mu == 0.0:
        options = [(FREE, -1, 0), (SLIP, 0, 1)]
    combos = list(itertools.product(options, repeat=len(nodes) + len(segs)))
    if segs:
        keys = list(zip(st.seg_first.tolist(), st.seg_finger.tolist()))
        now = [(int(st.mode[i]), int(st.sigma[i]) if st.mode[i] == SLIP else 0) for i in nodes]
        for key in segs:
            k = keys.index(key) if key in keys else -1
            now.append((FREE, 0) if k < 0 else (int(st.seg_mode[k]), int(st.seg_sigma[k]) if st.seg_mode[k] == SLIP else 0))
        combos.sort(key=lambda c: sum((m, s) != o for (m, _, s), o in zip(c, now)))
    more = {}
    for combo in combos:
        changes = [NodeChange(i, mode, touched[i] if mode != FREE else -1, s, 0.0) for i, (mode, _, s) in zip(nodes, combo)]
        cand = _apply(model, st, Changes(changes, []))
        if segs:
            cand = _with_segments(model, cand, {key: (mode, s, seg_touched[key]) for key, (mode, _, s) in zip(segs, combo[len(nodes):])})
        try:
            cand, rt, mon, left = _consistency(model, cand, cdot, kappa)
        except ContactError:
            continue
        if not (left.nodes or left.segments) and (not segs or _admissible(mon)):
            return cand, rt, mon
        if segs and not left.nodes and all(isinstance(ch, SegmentAdd) for ch in left.segments):
            for ch in left.segments:  # consistent but for new contact points: enumerate them too
                more.setdefault((int(ch.first), int(ch.finger)), float(ch.xi))
    more = {key: xi for key, xi in more.items() if key not in seg_touched}
    if more and retry:
        return _enumerate(model, st, touched, {**seg_touched, **more}, cdot, kappa, retry=False)
    raise ContactError("the contact modes cycle: no consistent stick/slip pattern")


@dataclass
class Segment:
    """The simulated motion of the fingertip centres from ``start`` toward ``target``.

    Attributes
    ----------
    t : float
        Fraction of the motion that was simulated and stayed valid, in [0, 1].
    state : ContactState
        The state at ``t``.
    violation : str or None
        Why the motion stopped before ``t = 1``.
    events : int
        Mode switches along the motion.
    steps : list of (lam0, ContactState, lam1)
        The accepted steps, each with its (settled) start state, for :meth:`state_at`.
    """

    model: BoundaryModel = field(repr=False)
    start: np.ndarray
    target: np.ndarray
    t: float
    state: ContactState
    violation: str | None
    events: int
    steps: list = field(repr=False)

    def centres(self, lam: float) -> np.ndarray:
        return self.start + lam * (self.target - self.start)

    def state_at(self, lam: float) -> ContactState:
        """The state at fraction ``lam`` <= ``t`` of the motion (dense output, same trajectory)."""
        if lam >= self.t or not self.steps:
            return self.state
        for l0, s0, l1 in self.steps:
            if l0 <= lam <= l1:
                return _advance(self.model, s0, self.centres(lam), s0.u)
        raise ValueError(f"lam = {lam} outside the simulated motion")


def _advance(model: BoundaryModel, st: ContactState, centres: np.ndarray, guess: np.ndarray,
             xi_guess: np.ndarray | None = None) -> ContactState:
    start = st if xi_guess is None or not st.n_segments else replace(st, seg_xi=np.clip(xi_guess, 0.0, 1.0))
    new = solve_state(model, start, centres, guess)
    dc = centres - st.centres
    work = sum(0.5 * (st.finger_force(j) + new.finger_force(j)) @ dc[j] for j in range(2))
    return replace(new, work=st.work + float(work))


#: A force quantity (a contact force pushing, inside its cone, the aggregate inside the narrowed
#: cone) counts as at its bound within this many force tolerances: the forces of a state just
#: switched (a sticking force put on its cone edge, a contact point taking over) sit on the bound up
#: to the round-off of the solve, several force tolerances that differ from one CPU (and BLAS
#: kernel) to another, so a bound of one tolerance decided the modes on round-off.
DECISION_MARGIN = 100.0
_FORCE_BOUNDS = (Q_TABLE, Q_NORMAL, Q_CONE_POS, Q_CONE_NEG, Q_GRASP_POS, Q_GRASP_NEG, Q_SEG_NORMAL, Q_SEG_CONE_POS,
                 Q_SEG_CONE_NEG)


def _edge(mon: _Monitor) -> np.ndarray:
    """The value at or below which each quantity is at its bound: its tolerance, times
    ``DECISION_MARGIN`` for the forces."""
    return mon.tol * np.where(np.isin(mon.kind, _FORCE_BOUNDS), DECISION_MARGIN, 1.0)


def _violation(mon: _Monitor, nb: int) -> str | None:
    bad = np.isin(mon.kind, _VALIDITY) & (mon.value <= _edge(mon)) & (mon.rate < -1e-2 * mon.tol)
    if not np.any(bad):
        return None
    k = int(np.flatnonzero(bad)[0])
    j = int(mon.node[k]) + 1
    if mon.kind[k] == Q_FINGER_TABLE:
        return f"fingertip {j} reaches the table"
    if mon.kind[k] == Q_FINGERS:
        return "the fingertips touch each other"
    return f"finger {j}'s force leaves the friction cone narrowed by kappa"



#: A boundary node closer to a fingertip's centre than R less this many length tolerances
#: (:attr:`BoundaryModel.tol_x`) without being that fingertip's contact is inside it: a contact the
#: event location missed (:func:`node_inside_fingertip`).
INSIDE_TOLS = 100


def node_inside_fingertip(model: BoundaryModel, st: ContactState) -> tuple[int, int, float] | None:
    """The deepest boundary node inside a fingertip it is not in contact with, as (node, fingertip,
    depth in m), or None: every node of the boundary is tested against both fingertips, not only
    the nodes the events follow (a state with a node inside a fingertip is not a valid state)."""
    P = model.reference + st.u
    worst = None
    for k in range(2):
        depth = model.radius - np.linalg.norm(P - st.centres[k], axis=1)
        depth[st.finger == k] = -np.inf  # its own contacts lie on its circle
        i = int(np.argmax(depth))
        if depth[i] > INSIDE_TOLS * model.tol_x and (worst is None or depth[i] > worst[2]):
            worst = (i, k, float(depth[i]))
    return worst


def inside_fingertip_reason(found: tuple[int, int, float]) -> str:
    """The stop reason of a motion whose next state has ``found`` = (node, fingertip, depth) inside."""
    i, k, depth = found
    return (f"node {i} would enter fingertip {k + 1} (by {depth * 1e3:.3g} mm) without a contact event: "
            "the motion stops before it")


#: A motion whose last ``STALL_STEPS`` steps together advance it by less than ``STALL_PROGRESS``
#: (a fraction of the motion) stops as stalled, rather than creeping on to ``MAX_STEPS``.
STALL_STEPS = 50
STALL_PROGRESS = 1e-6


def simulate(model: BoundaryModel, state: ContactState, target: np.ndarray, kappa: float | None = None) -> Segment:
    """Move the fingertip centres straight from ``state.centres`` to ``target`` (2, 2), in m.

    Event-driven quasi-static stepping (module docstring). With ``kappa``, the motion also
    stops where an aggregate finger force would leave the friction cone narrowed by kappa
    (eqs. 29, 30: |F_ax| <= kappa mu F_ay), as it does where a fingertip would reach the
    table or the other fingertip, where the object's boundary would touch itself
    (:func:`fingerlift.solid.segments.self_contact`) or the contact problem has no consistent solution;
    :attr:`Segment.t` is then the valid fraction.
    """
    start = np.asarray(state.centres, float)
    target = np.asarray(target, float)
    cdot = target - start
    steps, events, lam, stalled = [], 0, 0.0, 0

    def stop(st, why):
        return Segment(model, start, target, lam, st, why, events, steps)

    pair = self_contact(model, state)
    if pair is not None:
        return stop(state, self_contact_reason(pair, model.nb))
    try:
        st, rt, mon, events = _settle(model, state, cdot, kappa)
    except ContactError as exc:
        return stop(state, str(exc))
    while True:
        why = _violation(mon, model.nb)
        if why is not None:
            return stop(st, why)
        if lam >= 1.0:
            return stop(st, None)
        if len(steps) >= MAX_STEPS:
            return stop(st, "too many events along the motion")
        du = rt.du
        h = min(_event_step(model, mon, st, du, cdot), 1.0 - lam)
        if not (np.isfinite(h) and h > 0.0):  # never step by NaN or backwards
            return stop(st, "the contact rates are degenerate (no finite event step)")
        zero = Rates.zero(model, st)
        for _ in range(30):
            lam1 = 1.0 if lam + h >= 1.0 - 1e-12 else lam + h
            try:
                new = _advance(model, st, start + lam1 * cdot, st.u + h * du, st.seg_xi + h * rt.dxi)
            except ContactError:  # no equilibrium with these modes this far: shorter
                h *= 0.5
                continue
            after = _monitor(model, new, zero, cdot, kappa)
            if len(after.value) != len(mon.value):
                break
            # A quantity crosses when it ends below -10 tol, or, if it started already below zero
            # (a settled state may start slightly outside, e.g. the force jump of a node snapped
            # onto the fingertip when it sticks), when it gets worse by more than that: a
            # recovering quantity never blocks the step. Every crossing has v0 > v1 + 10 tol.
            over = after.value < np.minimum(mon.value, 0.0) - 10 * after.tol
            if not np.any(over):
                break
            k = np.flatnonzero(over)
            v0, v1 = mon.value[k], after.value[k]
            ratio = np.maximum(v0, 0.0) / (v0 - v1)  # secant to the first crossing
            h *= float(np.clip(np.min(ratio), 0.05, 0.95))
        else:
            return stop(st, "cannot locate an event along the motion")
        pair, inside = self_contact(model, new), node_inside_fingertip(model, new)
        if pair is not None or inside is not None:
            # bisect for the last state with neither self-contact nor a node inside a fingertip,
            # and stop there
            def bad(cand):
                return self_contact(model, cand) is not None or node_inside_fingertip(model, cand) is not None

            lo, hi, good = lam, lam1, st
            for _ in range(20):
                mid = 0.5 * (lo + hi)
                try:
                    cand = _advance(model, st, start + mid * cdot, st.u + (mid - lam) * du)
                except ContactError:
                    hi = mid
                    continue
                if not bad(cand):
                    lo, good = mid, cand
                else:
                    hi = mid
            if lo > lam:
                steps.append((lam, st, lo))
            lam = lo
            return stop(good, self_contact_reason(pair, model.nb) if pair is not None else inside_fingertip_reason(inside))
        steps.append((lam, st, lam1))
        stalled = stalled + 1 if lam1 - lam <= 1e-9 else 0
        # creeping: STALL_STEPS steps in a row that together advance the motion by less than
        # STALL_PROGRESS of it (an event the rates keep predicting that the step keeps missing)
        creep = len(steps) >= STALL_STEPS and lam1 - steps[-STALL_STEPS][0] < STALL_PROGRESS
        if stalled > 20 or creep:
            return stop(new, "the motion stalls at an event (no consistent progress)")
        lam = lam1
        try:
            settled, rt, mon, n = _settle(model, new, cdot, kappa)
        except ContactError as exc:
            return stop(new, str(exc))
        inside = node_inside_fingertip(model, settled)
        if inside is not None:  # the modes the event settled on put a node inside a fingertip
            return stop(new, inside_fingertip_reason(inside))
        st = settled
        events += n
