"""An independent checker of 3-D contact states.

It shares no code with the contact solver (numpy and scipy only): it reads a reported state
(the dictionary of :meth:`fingerlift.solid3d.contact.State3D.to_json`: node displacements,
contact points with their nodes, weights, forces and modes, fingertip centres) and the object
(nodes, surface triangles, K, G), and verifies

* equilibrium K u = G + F, F the contact forces spread onto the nodes by their weights (eq. 1);
* non-penetration: no surface node inside a fingertip or below the table, and no surface
  point inside a fingertip away from the nodes (edges and triangles, sampled at the points
  nearest each fingertip) beyond the discretization's sag next to a contact node;
* each contact point on its fingertip's surface (or on the table), pushing (complementarity:
  a force only where the gap is closed);
* the circular Coulomb cones |f_t| <= mu f_n, slipping points on the cone's edge; the table
  frictionless (vertical forces);
* stick/slip consistency against the previous state: a sticking point's material point has
  not moved relative to its fingertip in the tangent plane, a slipping point's friction force
  opposes that motion;
* optionally, each finger's aggregate force inside the cone narrowed by kappa (eq. 14).

Failures raise ``AssertionError`` with what is wrong.
"""

from __future__ import annotations

import numpy as np

EQUILIBRIUM_TOL = 1e-8  # of the weight
FORCE_TOL = 1e-8  # of the weight
GEOMETRY_TOL = 1e-9  # of the size
STICK_TOL = 1e-8  # of the size: a sticking point's tangential slip over a step
EDGE_TOL = 1e-6  # relative: |f_t| = mu f_n on slipping points


def _core_offset(x, c, axis):
    q = np.asarray(x, float) - np.asarray(c, float)
    if axis is not None:
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        q = q - np.outer(q @ a, a) if q.ndim == 2 else q - (q @ a) * a
    return q


def _point(P, contact):
    return sum(w * P[i] for i, w in zip(contact["nodes"], contact["weights"]))


def _triangle_distance(c, A, B, C, axis):
    """Smallest distance (k,) from the fingertip core to triangles ABC, by sampling each
    triangle on a fine barycentric grid (a slow but plain re-computation)."""
    s = np.linspace(0.0, 1.0, 13)
    u, v = np.meshgrid(s, s)
    keep = u + v <= 1.0 + 1e-12
    u, v = u[keep], v[keep]
    X = A[:, None, :] + u[None, :, None] * (B - A)[:, None, :] + v[None, :, None] * (C - A)[:, None, :]
    q = X - c
    if axis is not None:
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        q = q - (q @ a)[..., None] * a
    return np.linalg.norm(q, axis=2), u, v


def check_state(state: dict, obj, mu: float, radii, axes=None, previous: dict | None = None,
                kappa: float | None = None, K=None, G=None, sag: float = 0.05) -> None:
    """Assert that ``state`` is a valid quasi-static contact state of ``obj``.

    Parameters
    ----------
    state, previous : dict
        Reported states (``centres``, ``displacement``, ``contacts``); ``previous`` the state the
        step started from, for stick/slip consistency.
    obj
        nodes (n, 3), surface (k, 3), weight, size, stiffness(), gravity().
    mu : float
        Friction coefficient of the fingertips.
    radii : sequence of float
        Fingertip radii (m); ``axes`` the cylinder axes (None for spheres).
    kappa : float, optional
        Check each finger's aggregate force in the cone narrowed by kappa.
    sag : float
        Surface points between the nodes may lie inside a fingertip by at most (sag h)^2 / 2R
        (h the triangle's longest edge), and within the barycentric fraction ``sag`` of a
        corner by at most sag h: the discretization's sag next to edge and node contacts.
    """
    K = obj.stiffness() if K is None else K
    G = np.asarray(obj.gravity() if G is None else G, float)
    W, L = float(obj.weight), float(obj.size)
    X = np.asarray(obj.nodes, float)
    u = np.asarray(state["displacement"], float)
    P = X + u
    c = np.asarray(state["centres"], float)
    nf = len(c)
    axes = [None] * nf if axes is None else list(axes)
    contacts = state["contacts"]
    ftol, xtol = FORCE_TOL * W, GEOMETRY_TOL * L

    # equilibrium
    F = np.zeros_like(X)
    for ct in contacts:
        w = np.asarray(ct["weights"], float)
        assert abs(w.sum() - 1.0) <= 1e-12 and np.all(w >= -1e-12), "contact weights are not a partition of one"
        for i, wi in zip(ct["nodes"], w):
            F[i] += wi * np.asarray(ct["force"], float)
    assert np.allclose(F, np.asarray(state["forces"], float), rtol=0, atol=ftol), "nodal forces misreported"
    res = K @ u.ravel() - G - F.ravel()
    assert np.abs(res).max() <= EQUILIBRIUM_TOL * W, f"equilibrium residual {np.abs(res).max():.3g} N"

    # non-penetration of every surface node
    T = np.asarray(obj.surface, int)
    sn = np.unique(T)
    assert P[sn, 1].min() >= -xtol, f"a surface node below the table by {-P[sn, 1].min():.3g} m"
    for j in range(nf):
        d = np.linalg.norm(_core_offset(P[sn], c[j], axes[j]), axis=1)
        assert d.min() >= radii[j] - xtol, f"surface node {sn[np.argmin(d)]} inside fingertip {j + 1} by {radii[j] - d.min():.3g} m"
        # the surface between the nodes: triangles near the fingertip, sampled
        A, B, C = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
        mid = (A + B + C) / 3
        span = np.max(np.linalg.norm(np.stack([A, B, C]) - mid, axis=2), axis=0)
        near = np.flatnonzero(np.linalg.norm(_core_offset(mid, c[j], axes[j]), axis=1) - span < radii[j])
        if len(near):
            dist, bu, bv = _triangle_distance(c[j], A[near], B[near], C[near], axes[j])
            weights = np.stack([1 - bu - bv, bu, bv], axis=1)  # (samples, 3)
            corner = weights.max(axis=1) > 1 - sag  # samples next to the triangle's corners
            for k, t in enumerate(near):
                depth = radii[j] - dist[k]
                if depth.max() <= xtol:
                    continue
                # between the nodes the surface keeps out of the fingertip up to the second-order
                # sag (sag h)^2 / 2R of a contact point held a fraction sag of an edge away; next to
                # a corner (a node contact) it may dip in by at most sag h
                h = max(np.linalg.norm(B[t] - A[t]), np.linalg.norm(C[t] - B[t]), np.linalg.norm(A[t] - C[t]))
                flat = max(xtol, (sag * h) ** 2 / (2 * radii[j]))
                assert np.all(depth[~corner] <= flat), \
                    f"fingertip {j + 1} cuts into surface triangle {t} between its nodes by {depth[~corner].max():.3g} m"
                assert depth.max() <= sag * h, f"fingertip {j + 1} cuts into surface triangle {t} by {depth.max():.3g} m"
    if nf == 2 and axes[0] is None and axes[1] is None:
        assert np.linalg.norm(c[0] - c[1]) >= radii[0] + radii[1] - xtol, "the fingertips overlap"

    # each contact: on its surface, pushing, in its cone; stick/slip against the previous state
    prev_u = None if previous is None else np.asarray(previous["displacement"], float)
    prev_c = None if previous is None else np.asarray(previous["centres"], float)
    for ct in contacts:
        f = np.asarray(ct["force"], float)
        x = _point(P, ct)
        j = ct["finger"]
        if j < 0:  # the table
            assert abs(x[1]) <= xtol, "table contact off the table"
            assert abs(f[0]) <= ftol and abs(f[2]) <= ftol, "table force not vertical (the table is frictionless)"
            assert f[1] >= -ftol, "the table pulls"
            continue
        q = _core_offset(x, c[j], axes[j])
        dq = np.linalg.norm(q)
        assert abs(dq - radii[j]) <= xtol, f"finger {j + 1} contact point off the fingertip surface by {dq - radii[j]:.3g} m"
        n = q / dq
        fn = float(f @ n)
        ft = f - fn * n
        assert fn >= -ftol, "a fingertip pulls"
        # relative slack EDGE_TOL: the solver's normals are those of its last geometry iterate, which
        # differ from the final geometry's by the settling tolerance over the fingertip radius
        assert np.linalg.norm(ft) <= mu * fn * (1 + EDGE_TOL) + ftol, \
            f"finger force outside its Coulomb cone (|f_t| - mu f_n = {np.linalg.norm(ft) - mu * fn:.3g} N)"
        if ct["mode"] == "slip":
            assert abs(np.linalg.norm(ft) - mu * fn) <= EDGE_TOL * abs(fn) + ftol, "slipping point inside the cone"
        if previous is not None:
            xp = _point(X + prev_u, ct)
            rel = (x - xp) - (c[j] - prev_c[j])
            s = rel - (rel @ n) * n
            if ct["mode"] == "stick" and mu > 0:
                assert np.linalg.norm(s) <= STICK_TOL * L, f"a sticking point slipped by {np.linalg.norm(s):.3g} m"
            elif np.linalg.norm(s) > STICK_TOL * L and np.linalg.norm(ft) > ftol:
                cos = float(ft @ s) / (np.linalg.norm(ft) * np.linalg.norm(s))
                assert cos <= -1 + 1e-6, "a slipping point's friction does not oppose its slip"

    if kappa is not None:
        for j in range(nf):
            pts = [ct for ct in contacts if ct["finger"] == j]
            if not pts:
                continue
            fs = np.array([ct["force"] for ct in pts], float)
            ns = np.array([_core_offset(_point(P, ct), c[j], axes[j]) for ct in pts])
            ns /= np.linalg.norm(ns, axis=1, keepdims=True)
            N = (np.einsum("ki,ki->k", fs, ns)[:, None] * ns).sum(axis=0)
            N /= np.linalg.norm(N)
            Ft = fs.sum(axis=0)
            Fn = float(Ft @ N)
            assert np.linalg.norm(Ft - Fn * N) <= kappa * mu * Fn + ftol, f"finger {j + 1} outside the cone narrowed by kappa"


def check_states(states: list, obj, mu: float, radii, axes=None, kappa=None) -> None:
    """:func:`check_state` on every state of a motion, each against the one before."""
    K, G = obj.stiffness(), obj.gravity()
    for i, st in enumerate(states):
        check_state(st, obj, mu, radii, axes, states[i - 1] if i else None, kappa, K, G)
