"""What the solid contact tests share: a small ellipse solid, finger motions, a contact state in the
plan.json form for the independent checker (solid_checker.py), and an independent reference, the
small-step incremental solver on the full mesh (:class:`Incremental`).

A plain module (no conftest.py in test subfolders), imported by name from the tests beside it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fingerlift.fem.rest import solid_rest
from fingerlift.fem.solid import SolidObject
from fingerlift.geometry import ellipse_outline
from fingerlift.scenario import Friction
from fingerlift.solid.contact import BoundaryModel
from fingerlift.solid.segments import segment_contacts_json


def small_ellipse(nb=24, young=2e5, mu=0.3, radius=0.03):
    outline = ellipse_outline(0.164, 0.118, nb)
    outline[:, 1] -= outline[:, 1].min()
    obj = SolidObject.from_outline(outline, young, 0.3, 1000.0, 0.012)
    rest = solid_rest(obj)
    model = BoundaryModel.of(obj, Friction(mu), radius)
    right, left = int(np.argmax(outline[:, 0] - 1e-3 * outline[:, 1])), int(np.argmin(outline[:, 0] - 1e-3 * outline[:, 1]))
    return obj, rest, model, (left, right)


def as_report(model, st, kappa=None):
    """A contact state in the plan.json form, with a plan stub, for the checker."""
    plan = {"mu": model.mu, "kappa": kappa or 1.0, "finger_radius": model.radius, "feasible": kappa is not None,
            "basis": {"s": [1.0, 0, 0, 0], "l": [0, 1.0, 0, 0]}, "finger_centres": st.centres.tolist()}
    state = {"phi": [0.0, 0.0], "displacement": model.full_displacement(st), "forces": model.full_forces(st),
             "finger_contacts": [st.nodes_of(0), st.nodes_of(1)], "table_contacts": st.table_nodes,
             "slipping": st.slipping, "segment_contacts": segment_contacts_json(model, st)}
    return plan, state


def motion(st, squeeze, lift):
    """Fingertip centres after squeezing by ``squeeze`` (m, both fingers toward each other)
    and lifting by ``lift`` (m)."""
    d = st.centres[1] - st.centres[0]
    d /= np.linalg.norm(d)
    return st.centres + squeeze / 2 * np.array([d, -d]) + lift * np.array([[0, 1.0], [0, 1.0]])


# -- an independent reference: fixed small steps, trial-and-error active set, full mesh ---------
class Incremental:
    """Small-step incremental quasi-static contact on the full mesh (dense KKT per step).

    Each step moves the fingertips by 1/N of the motion and solves K u = G + F with a trial
    set of contact modes, then fixes the modes that break a complementarity condition at the
    end of the step (penetration, pulling, force outside the cone, slip against friction)
    until none does. Slip normals are taken at the start of the step; the slip direction is
    that of the relative tangential motion over the step.
    """

    def __init__(self, obj, rest, mu, radius, fingers, centres):
        self.K = obj.stiffness()
        self.G = obj.gravity()
        self.p = obj.nodes
        self.nb = len(obj.boundary)
        self.mu, self.R = mu, radius
        self.ftol = 1e-9 * obj.weight
        self.c = np.array(centres, float)
        self.u = rest.displacement.copy()
        self.mode = {int(i): ("table", -1) for i in rest.table_nodes}
        P = self.p + self.u
        self.anchor, self.sigma = {}, {}
        for j, i in enumerate(fingers):
            self.mode[int(i)] = ("stick", j)
            self.anchor[int(i)] = P[i] - self.c[j]
        self.F = np.zeros_like(self.u)

    def _solve(self, c, normals):
        rows, cols, vals, g = [], [], [], []  # B (m x 2n); D = B^T except for slipping nodes
        dcols, dvals = [], []

        def add(entries, force, value):
            r = len(g)
            for dof, v in entries:
                rows.append(r); cols.append(dof); vals.append(v)
            for dof, v in force:
                dcols.append((dof, r)); dvals.append(v)
            g.append(value)

        for i, (kind, j) in sorted(self.mode.items()):
            x, y = 2 * i, 2 * i + 1
            if kind == "table":
                add([(y, 1.0)], [(y, 1.0)], -self.p[i, 1])
            elif kind == "stick":
                add([(x, 1.0)], [(x, 1.0)], c[j, 0] + self.anchor[i][0] - self.p[i, 0])
                add([(y, 1.0)], [(y, 1.0)], c[j, 1] + self.anchor[i][1] - self.p[i, 1])
            else:
                n = normals[i]
                d = n + self.mu * self.sigma[i] * np.array([-n[1], n[0]])
                add([(x, n[0]), (y, n[1])], [(x, d[0]), (y, d[1])], self.R + n @ (c[j] - self.p[i]))
        n2, m = 2 * len(self.p), len(g)
        B = sp.csr_matrix((vals, (rows, cols)), shape=(m, n2))
        D = sp.csr_matrix((dvals, ([a for a, _ in dcols], [b for _, b in dcols])), shape=(n2, m))
        A = sp.bmat([[self.K, -D], [B, None]], format="csc")
        x = spla.splu(A).solve(np.concatenate([self.G, g]))
        return x[:n2].reshape(-1, 2), (D @ x[n2:]).reshape(-1, 2)

    def step(self, c_new):
        P0 = self.p + self.u
        normals = {i: (P0[i] - self.c[j]) / np.linalg.norm(P0[i] - self.c[j]) for i, (k, j) in self.mode.items() if k == "slip"}
        for _ in range(100):
            u, F = self._solve(c_new, normals)
            P = self.p + u
            change = False
            for i in range(self.nb):
                kind, j = self.mode.get(i, ("free", -1))
                if kind == "free":
                    for jj in range(2):
                        q = P[i] - c_new[jj]
                        if np.linalg.norm(q) < self.R * (1 - 1e-9):
                            self.mode[i] = ("stick", jj)
                            self.anchor[i] = self.R * q / np.linalg.norm(q)
                            change = True
                            break
                    else:
                        if P[i, 1] < -1e-9 * self.R:
                            self.mode[i] = ("table", -1)
                            change = True
                elif kind == "table":
                    if F[i, 1] < -self.ftol:
                        del self.mode[i]
                        change = True
                else:
                    q = P[i] - c_new[j]
                    n = q / np.linalg.norm(q)
                    t = np.array([-n[1], n[0]])
                    fn, ft = F[i] @ n, F[i] @ t
                    if fn < -self.ftol:
                        del self.mode[i]
                        change = True
                    elif kind == "stick" and abs(ft) > self.mu * fn + self.ftol:
                        self.mode[i] = ("slip", j)
                        self.sigma[i] = np.sign(ft)
                        normals[i] = self.anchor[i] / self.R
                        change = True
                    elif kind == "slip":
                        q0 = P0[i] - self.c[j]
                        if self.sigma[i] * (t @ (q - q0)) > 1e-12 * self.R:
                            self.mode[i] = ("stick", j)
                            self.anchor[i] = self.R * n
                            change = True
            if not change:
                break
        else:
            raise RuntimeError("incremental active set did not converge")
        self.u, self.F, self.c = u, F, np.array(c_new, float)

    def run(self, target, steps):
        c0 = self.c.copy()
        for k in range(1, steps + 1):
            self.step(c0 + k / steps * (target - c0))

    def sets(self):
        fingers = [sorted(i for i, (k, j) in self.mode.items() if j == f) for f in range(2)]
        table = sorted(i for i, (k, j) in self.mode.items() if k == "table")
        slip = sorted(i for i, (k, j) in self.mode.items() if k == "slip")
        return fingers, table, slip
