"""Segment contact of a solid with the fingertips (node-to-segment): the contact points between
nodes, their rows in the equilibrium for fixed modes of :mod:`fingerlift.solid.contact`, their
forces and rates, and the boundary's self-contact check. ``model`` and ``state`` below are a
:class:`~fingerlift.solid.contact.BoundaryModel` and a :class:`~fingerlift.solid.contact.ContactState`.

Contact between nodes (node-to-segment). Besides its nodes, the boundary's segments touch
the fingertips: a segment contact is a point x = (1 - xi) P_i + xi P_{i+1} of the segment
(i, i + 1), where the fingertip circle is tangent to the segment (x - R n = c_j, eq. S1 of
:func:`segment_rows`, n the segment's normal), with a force f shared by the two nodes as the
linear shape functions share it, (1 - xi) f and xi f (eq. S2). It is STICK (xi fixed, f inside
the cone |f . t| <= mu f . n) or SLIP (xi moves, f = F_n (n + mu sigma t)), with the events of
the nodes (release, slip onset, slip reversal) and its own; the events are in :mod:`fingerlift.solid.events`.

So a patch is the arc of the fingertip between its first and last contact points, nodes and
segment points alike, and no fingertip passes between two nodes. Patch chords (segments between
two contact nodes, or from a contact node to its neighbour when the segment is shorter than
``VERTEX_RATIO`` R) may lie inside the circle by their sag h^2 / (8 R), the discretization's. A
longer segment next to a fingertip riding on a single node cuts into the circle by at most
``FLAT_SAG`` length tolerances: at a corner of the outline the contact moves onto it where it turns tangent; on a straight stretch
(or at a concave corner), where a squeeze turns both neighbouring segments into the circle at
once, the node hands its contact over to both segments (a fingertip in a notch touches its two
flanks, eq. S3 of :func:`fingerlift.solid.events.vertex_clearance`) once they have turned in by
``BoundaryModel.flat_turn``, the angle at which they would sag into the circle by ``FLAT_SAG``
length tolerances (see ``VERTEX_ANGLE`` for why not at once). The fingertips are checked against
each other (a motion stops where they touch; :func:`fingerlift.solid.events.touching_state`
refuses overlapping ones) and the boundary against itself (:func:`self_contact`: a motion stops
where two segments that are not neighbours would touch; self-contact is detected, not modelled).
No fingertip centre moves by more than ``MAX_STEP_RADIUS`` R in a step, so that no segment is
passed over between two checks.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .modes import SLIP, STICK, rot90

#: Segments shorter than this many fingertip radii (undeformed) next to a single contact node may
#: become chords of the circle as the patch grows (node-to-circle: the chord lies inside the circle
#: by its sag h^2 / (8 R) < R / 8, the discretization's); longer ones take the contact over from the
#: node where they turn tangent (node-to-segment, :func:`fingerlift.solid.events.vertex_clearance`).
VERTEX_RATIO = 1.0
#: Nodes where the undeformed outline turns by at least this (rad) are convex corners: a fingertip
#: riding on one alone hands its contact over to a neighbouring segment where that segment turns
#: tangent to it. Elsewhere (a straight stretch, a concave corner) a squeeze turns both neighbouring
#: segments into the circle at once, and handing the contact to one of them let the other cut in
#: next to it: two sticking contact points at the node, whose (S1) gap rows n . du_i coincide and
#: whose (S2) force columns both load node i alone, a singular system (the split of the force
#: between them is not determined). So the node keeps the contact until the segments have turned
#: in by ``BoundaryModel.flat_turn`` and then hands it over to both at once, at the centre's
#: projections on them (apart by about 2 R s*, so their gap rows differ), slipping apart as the notch
#: deepens: their forces F_n (n +- mu t) have independent directions.
VERTEX_ANGLE = 0.02
#: The sag (in length tolerances) a segment next to a single contact node of a straight stretch
#: reaches inside the fingertip before the node hands its contact over to the segments.
FLAT_SAG = 10.0

#: Self-contact: two boundary segments that are not neighbours touch when their distance falls
#: below this fraction of their distance in the undeformed object.
SELF_RATIO = 0.05


class SegmentFrames(NamedTuple):
    """The geometry of a state's segment contacts (:func:`segment_frames`), per contact k."""

    i: np.ndarray  # (k,) first node of the segment
    i2: np.ndarray  # (k,) its second node, i + 1 mod nb
    e: np.ndarray  # (k, 2) P_i2 - P_i (m)
    L: np.ndarray  # (k,) |e| (m)
    n: np.ndarray  # (k, 2) unit normal into the object
    t: np.ndarray  # (k, 2) rot90(n)
    x: np.ndarray  # (k, 2) the contact point (m)


def segment_frames(model, state, u: np.ndarray | None = None) -> SegmentFrames:
    """The geometry of the segment contacts (node-to-segment contact).

    For segment contact k on the boundary segment (i, i2 = i + 1 mod nb) with the deformed
    ends P_i, P_i2 (m): e = P_i2 - P_i, L = |e|, the unit normal n = rot90(e) / L (into the
    object: the outline is counter-clockwise), t = rot90(n) = -e / L (the tangent of the node
    convention: a node's t is rot90 of its n), and the contact point x = P_i + xi e.

    Returns
    -------
    SegmentFrames
        (i, i2, e, L, n, t, x): i, i2 (k,) ints, e (k, 2), L (k,), n, t, x (k, 2).
    """
    u = state.u if u is None else u
    i = np.asarray(state.seg_first, np.int64)
    i2 = (i + 1) % model.nb
    P = model.reference + u
    e = P[i2] - P[i]
    L = np.linalg.norm(e, axis=1)
    n = rot90(e) / np.maximum(L, 1e-300)[:, None]
    t = rot90(n)
    x = P[i] + state.seg_xi[:, None] * e
    return SegmentFrames(i, i2, e, L, n, t, x)


def segment_contacts_json(model, state) -> list:
    """The segment contacts of a state for ``plan.json``: per fingertip a list of
    ``{"segment": [i, i + 1], "xi": xi, "point": [x, y] (m), "force": [fx, fy] (N), "slipping": bool}``.
    The force is the contact point's (on the object); ``forces`` holds its shares on the two nodes."""
    out = [[], []]
    if state.n_segments:
        fr = segment_frames(model, state)
        i, i2, x = fr.i, fr.i2, fr.x
        for k in range(state.n_segments):
            out[int(state.seg_finger[k])].append({
                "segment": [int(i[k]), int(i2[k])], "xi": float(state.seg_xi[k]), "point": x[k].tolist(),
                "force": state.seg_force[k].tolist(), "slipping": bool(state.seg_mode[k] == SLIP)})
    return out


def segment_rows(model, state, loc, m_node, B, D, E, g0, Gc, dxi, ell) -> None:
    """The node-to-segment rows: the fingertip circle tangent to the segment at the contact point.

    Segment contact k of fingertip j on (i, i2), contact point x(xi) = (1 - xi) P_i + xi P_i2
    (the linear shape functions N_1 = 1 - xi, N_2 = xi of the segment). The fingertip touches
    the segment where its centre projects onto it:

        h(u, xi) = x(xi) - R n(u) = c_j,                                          (S1)

    n the segment's unit normal into the object, so the circle is tangent to the segment at
    x (its normal component is the gap g_N = (P_i - c_j) . n - R = 0, its tangential one says
    that x is the centre's projection). The contact force f (N) on the object is shared by
    the same shape functions (the consistent load of eq. 2):

        F_i += (1 - xi) f,    F_i2 += xi f.                                         (S2)

    STICK keeps the material point xi (the classical node-to-segment stick g_T = 0, the
    fingertip's centre as the slave point), f free inside the cone |f . t| <= mu f . n;
    SLIP lets xi move, f = F_n (n + mu sigma t). With delta n = (n . delta e / L) t,
    (S1) linearized at (u*, xi*) reads

        [N_1 I + (R/L) t n^T] du_i + [N_2 I - (R/L) t n^T] du_i2 + e dxi = c - h(u*, xi*).

    (S1) is solved by Newton in :func:`solve_state` (the slip force's direction lagged one
    iteration).
    """
    R, mu = model.radius, model.mu
    i, i2, e, L, n, t, x = segment_frames(model, state)
    u = state.u
    for k in range(len(i)):
        r = m_node + 2 * k
        ai, ai2 = 2 * loc[i[k]], 2 * loc[i2[k]]
        xi = float(state.seg_xi[k])
        tn = (R / L[k]) * np.outer(t[k], n[k])
        Ji, Ji2 = (1 - xi) * np.eye(2) + tn, xi * np.eye(2) - tn
        B[r:r + 2, ai:ai + 2] += Ji
        B[r:r + 2, ai2:ai2 + 2] += Ji2
        g0[r:r + 2] = Ji @ u[i[k]] + Ji2 @ u[i2[k]] - (x[k] - R * n[k])
        j = int(state.seg_finger[k])
        Gc[r, 2 * j] = Gc[r + 1, 2 * j + 1] = 1.0
        if state.seg_mode[k] == STICK:
            D[ai:ai + 2, r:r + 2] += (1 - xi) * np.eye(2)
            D[ai2:ai2 + 2, r:r + 2] += xi * np.eye(2)
        else:
            w = n[k] + mu * float(state.seg_sigma[k]) * t[k]
            fn0 = float(state.seg_force[k] @ n[k])
            D[ai:ai + 2, r] += (1 - xi) * w
            D[ai2:ai2 + 2, r] += xi * w
            D[ai:ai + 2, r + 1] += -fn0 * w
            D[ai2:ai2 + 2, r + 1] += fn0 * w
            E[r:r + 2, r + 1] = e[k]
            dxi[r + 1] = True
            ell[r + 1] = L[k]


def segment_forces(model, state, sys, lam: np.ndarray,
                    u: np.ndarray | None = None) -> np.ndarray:
    """The segment contacts' forces (k, 2) from lam: STICK (f_x, f_y), SLIP F_n (n + mu sigma t)
    at the normals of displacement ``u`` (default the state's)."""
    k = state.n_segments
    if not k:
        return np.zeros((0, 2))
    lam_s = lam[sys.m_node:].reshape(k, 2)
    fr = segment_frames(model, state, u)
    n, t = fr.n, fr.t
    slip = state.seg_mode == SLIP
    w = n + model.mu * state.seg_sigma[:, None] * t
    return np.where(slip[:, None], lam_s[:, :1] * w, lam_s)


def segment_residual(model, state) -> float:
    """Largest |h(u, xi) - c_j| (m) of eq. (S1) over the segment contacts."""
    if not state.n_segments:
        return 0.0
    fr = segment_frames(model, state)
    n, x = fr.n, fr.x
    h = x - model.radius * n - state.centres[state.seg_finger.astype(np.int64)]
    return float(np.abs(h).max())


def segment_turn(model, state, du: np.ndarray) -> np.ndarray:
    """Rate (k,) at which each contact segment turns (rad per unit lam): n . (du_i2 - du_i) / L,
    so that dn = turn t and dt = -turn n."""
    if not state.n_segments:
        return np.zeros(0)
    fr = segment_frames(model, state)
    i, i2, L, n = fr.i, fr.i2, fr.L, fr.n
    return np.sum(n * (du[i2] - du[i]), axis=1) / L


def slip_turn_forces(model, state, du: np.ndarray, loc: dict, size: int) -> np.ndarray:
    """The slipping segment contacts' force turn F_n0 turn (t - mu sigma n) (N per unit lam),
    shared by the nodes as in eq. (S2), on the contact dofs (``loc`` maps a node to its place)."""
    fr = segment_frames(model, state)
    i, i2, n, t = fr.i, fr.i2, fr.n, fr.t
    turn = segment_turn(model, state, du)
    out = np.zeros(size)
    for k in np.flatnonzero(state.seg_mode == SLIP):
        fn0 = float(state.seg_force[k] @ n[k])
        f = fn0 * turn[k] * (t[k] - model.mu * float(state.seg_sigma[k]) * n[k])
        xi = float(state.seg_xi[k])
        a, b = 2 * loc[int(i[k])], 2 * loc[int(i2[k])]
        out[a:a + 2] += (1 - xi) * f
        out[b:b + 2] += xi * f
    return out


def self_contact(model, state) -> tuple[int, int] | None:
    """Two boundary segments that touch each other (self-contact), or None.

    Self-contact is not modelled: it is detected. Segments (a, a + 1) and (b, b + 1) that
    share no node touch when their distance (m, zero if they cross) falls below
    ``SELF_RATIO`` times their distance d0 in the undeformed object. A distance d0 changes
    by at most delta + theta^2 / 2 d0, with delta = 2 max_i |u_i - V V^T u| (the deformation:
    the rigid motion V V^T u taken off) and theta its (linearized) rotation, which stretches
    distances by sqrt(1 + theta^2). So only the pairs with (1 - SELF_RATIO - theta^2 / 2) d0
    <= delta (``model.pairs``, sorted by d0) can touch and are measured.

    Returns
    -------
    (a, b) : the first nodes of the two segments, a < b; None if no segments touch.
    """
    u = state.u.ravel()
    rigid = model.V.T @ u
    delta = 2.0 * float(np.linalg.norm((u - model.V @ rigid).reshape(-1, 2), axis=1).max())
    arm = np.sqrt(np.sum((model.reference - model.reference.mean(axis=0)) ** 2))  # |rotation field| per radian
    room = 1.0 - SELF_RATIO - 0.5 * (rigid[2] / arm) ** 2
    a, b, d0 = model.pairs
    k = len(d0) if room <= 0 else int(np.searchsorted(d0, delta / room, side="right"))
    if k == 0:
        return None
    a, b, d0 = a[:k], b[:k], d0[:k]
    P = model.reference + state.u
    Q = np.roll(P, -1, axis=0)
    d = segment_distance(P[a], Q[a], P[b], Q[b])
    bad = np.flatnonzero(d < SELF_RATIO * d0)
    if not len(bad):
        return None
    j = bad[np.argmin(d[bad] / d0[bad])]
    return int(a[j]), int(b[j])


def segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Distance (k,) between the segments p0-p1 and q0-q1 (each (k, 2)); zero where they cross."""
    def point_seg(x, a, b):
        e = b - a
        t = np.clip(np.einsum("ij,ij->i", x - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0, 1)
        return np.linalg.norm(a + t[:, None] * e - x, axis=1)

    d = np.minimum.reduce([point_seg(p0, q0, q1), point_seg(p1, q0, q1), point_seg(q0, p0, p1), point_seg(q1, p0, p1)])
    cross = lambda o, a, b: (a[:, 0] - o[:, 0]) * (b[:, 1] - o[:, 1]) - (a[:, 1] - o[:, 1]) * (b[:, 0] - o[:, 0])  # noqa: E731
    d1, d2, d3, d4 = cross(q0, q1, p0), cross(q0, q1, p1), cross(p0, p1, q0), cross(p0, p1, q1)
    return np.where((d1 * d2 < 0) & (d3 * d4 < 0), 0.0, d)


def self_contact_reason(pair: tuple[int, int], nb: int) -> str:
    a, b = pair
    return (f"the object's boundary touches itself (segments {a}-{(a + 1) % nb} and {b}-{(b + 1) % nb}): "
            "self-contact is not modelled")
