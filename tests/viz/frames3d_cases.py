"""A hand-made 3-D plan for the figure and viewer tests (a module, not a conftest.py): a box of 27
nodes in three states, at rest on the table, squeezed with sticking and slipping points, lifted."""

from __future__ import annotations

import numpy as np
import skfem

from fingerlift.viz.frames3d import TABLE, Frame3D, Frames3D

MU, KAPPA, R = 0.8, 0.9, 0.01


# -- a hand-made plan ---------------------------------------------------------------------------------
def box_mesh(a=0.03, h=0.04, w=0.02):
    """Nodes (n, 3) and outward surface triangles of a 2 x 2 x 2-cell box, x in [-a, a], y in [0, h], z in [-w, w]."""
    m = skfem.MeshTet.init_tensor(np.linspace(-a, a, 3), np.linspace(0, h, 3), np.linspace(-w, w, 3))
    X = m.p.T.copy()
    bf = m.boundary_facets()
    tri = m.facets[:, bf].T.copy()
    opp = np.array([np.setdiff1d(m.t[:, e], t)[0] for e, t in zip(m.f2t[0, bf], tri)])
    nrm = np.cross(X[tri[:, 1]] - X[tri[:, 0]], X[tri[:, 2]] - X[tri[:, 0]])
    inward = np.einsum("ki,ki->k", nrm, X[opp] - X[tri[:, 0]]) > 0
    tri[inward] = tri[inward][:, [0, 2, 1]]
    return X, tri


def contact_rows(P, centres, finger_nodes, ratios, slip, table_nodes, weight, lift):
    """Contact points at nodes (positions ``P``): finger j's at ``finger_nodes[j]`` with forces along the fingertip's
    normal plus a tangential part ``ratio`` times the normal one (upward where possible), the
    table's at ``table_nodes`` carrying what the fingers do not."""
    finger, nodes, force, slips = [], [], [], []
    up = lift * weight / 2
    for j in range(2):
        for i, ratio, s in zip(finger_nodes[j], ratios[j], slip[j]):
            n = P[i] - centres[j]
            n /= np.linalg.norm(n)
            t = np.array([0.0, 1.0, 0.0]) - n[1] * n
            t /= np.linalg.norm(t)
            f = n + ratio * t
            finger.append(j), nodes.append(i), force.append(f), slips.append(s)
    if force:
        f = np.array(force)
        f *= max(up, 0.02 * weight) / max(f[np.array(finger) == 0, 1].sum(), 1e-12)
        force = list(f)
    held = float(sum(f[1] for f in force))
    for i in table_nodes:
        finger.append(TABLE), nodes.append(i), force.append(np.array([0.0, (weight - held) / len(table_nodes), 0.0]))
        slips.append(False)
    k = len(finger)
    nd = np.full((k, 3), -1)
    nd[:, 0] = nodes
    wt = np.zeros((k, 3))
    wt[:, 0] = 1.0
    return np.array(finger), nd, wt, np.array(force).reshape(k, 3), np.array(slips, bool)


def hand_made(slipping=True) -> Frames3D:
    """Three states of a squeeze and lift of the box (module docstring); with ``slipping``, two
    points of each patch slip (on their cone mu), else every point sticks."""
    X, tri = box_mesh()
    weight = 0.2
    left = [i for i in range(len(X)) if X[i, 0] < -0.029]
    right = [i for i in range(len(X)) if X[i, 0] > 0.029]
    pick = lambda ids: sorted(ids, key=lambda i: np.linalg.norm(X[i] - [X[i, 0], 0.02, 0.0]))[:3]  # noqa: E731
    fn = [pick(left), pick(right)]
    bottom = [i for i in range(len(X)) if X[i, 1] < 1e-9]
    c0 = np.array([[-0.03 - R, 0.02, 0.0], [0.03 + R, 0.02, 0.0]])
    basis = np.zeros((6, 3))
    basis[[0, 3], 0] = 1 / np.sqrt(2), -1 / np.sqrt(2)
    basis[[1, 4], 1] = 1 / np.sqrt(2)
    basis[[1, 4], 2] = -1 / np.sqrt(2), 1 / np.sqrt(2)
    squeeze, lift = 0.4e-3, 1e-3
    ratios = [[0.2, MU, MU] if slipping else [0.2, 0.3, 0.4]] * 2
    slips = [[False, True, True] if slipping else [False] * 3] * 2
    states = []
    rng = np.random.default_rng(7)
    for k, (phi, up, table, label) in enumerate((([0, 0, 0], 0.0, bottom, "at rest, fingertips touching"),
                                                ([squeeze, 0, 0], 0.3, bottom, "on the path, a vertex"),
                                                ([squeeze, lift, 0], 1.0, [], "at the goal"))):
        phi = np.array(phi, float)
        centres = c0 + (basis @ phi).reshape(2, 3)
        u = 1e-5 * k * rng.standard_normal(X.shape) + np.array([0.0, phi[1] / np.sqrt(2), 0.0])
        if k == 0:
            finger, nd, wt, force, slip = contact_rows(X + u, centres, [[], []], [[], []], [[], []], table, weight, 0.0)
        else:
            finger, nd, wt, force, slip = contact_rows(X + u, centres, fn, ratios, slips, table, weight, up)
        states.append(Frame3D(phi, u, centres, finger, nd, wt, force, slip, 1e-5 * k, True, label))
    return Frames3D("hand-made box", X, tri, R, (None, None), MU, KAPPA, weight, c0, states,
                    rrt_path=np.array([[0, 0, 0], [squeeze / 2, 0.3e-3, 1e-4], [squeeze, 0, 0], [squeeze, lift, 0]]),
                    path=np.array([[0, 0, 0], [squeeze, 0, 0], [squeeze, lift, 0]]), basis=basis, feasible=True)
