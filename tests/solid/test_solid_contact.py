"""The event-driven frictional contact of solids (Section IV-A), against an independent
small-step incremental solver on the full mesh."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from solid_checker import check_state

from fingerlift.fem.rest import solid_rest
from fingerlift.fem.solid import SolidObject
from fingerlift.geometry import ellipse_outline
from fingerlift.scenario import Friction
from fingerlift.solid.contact import FREE, SLIP, STICK, TABLE, BoundaryModel, aggregate_forces
from fingerlift.solid.segments import segment_contacts_json
from fingerlift.solid.events import simulate, touching_state


def small_ellipse(nb=24, young=2e5, mu=0.3, radius=0.03):
    outline = ellipse_outline(0.164, 0.118, nb)
    outline[:, 1] -= outline[:, 1].min()
    obj = SolidObject.from_outline(outline, young, 0.3, 1000.0, 0.012)
    rest = solid_rest(obj)
    model = BoundaryModel.of(obj, Friction(mu), radius)
    right, left = int(np.argmax(outline[:, 0] - 1e-3 * outline[:, 1])), int(np.argmin(outline[:, 0] - 1e-3 * outline[:, 1]))
    return obj, rest, model, (left, right)


@pytest.fixture(scope="module")
def ellipse():
    return small_ellipse()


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


def test_touching_start_carries_no_finger_force(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    W = obj.weight
    assert np.abs(st.force[list(fingers)]).max() <= 1e-9 * W
    assert np.allclose(st.force[rest.table_nodes, 1], rest.table_forces, rtol=0, atol=1e-9 * W)
    P = model.reference + st.u
    for j, i in enumerate(fingers):
        assert np.linalg.norm(P[i] - st.centres[j]) == pytest.approx(model.radius, rel=1e-12)
    check_state(*as_report(model, st), obj)


@pytest.mark.parametrize("moves", [
    [(0.012, 0.0), (0.0, 0.02)],          # squeeze, then lift: sticking, the table released
    [(0.006, 0.0), (0.0, 0.007)],         # a lighter squeeze: the lift slips, a node joins slipping
    [(0.008, 0.0), (0.0, -0.004), (0.003, 0.01)],  # push down (slip), then squeeze while lifting
])
def test_event_driven_matches_incremental(ellipse, moves):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    ref = Incremental(obj, rest, model.mu, model.radius, fingers, st.centres)
    scale = np.abs(rest.displacement).max()
    for squeeze, lift in moves:
        target = motion(st, squeeze, lift)
        seg = simulate(model, st, target)
        assert seg.t == 1.0, seg.violation
        st = seg.state
        check_state(*as_report(model, st), obj)
        ref.run(target, 400)
        u = model.full_displacement(st)
        du = np.abs(u - ref.u).max() / max(np.abs(u).max(), scale)
        assert du <= 1e-2, f"displacements differ by {du:.2%}"
        for j in range(2):
            f, fr = st.finger_force(j), ref.F[ref.sets()[0][j]].sum(axis=0)
            assert np.linalg.norm(f - fr) <= 1e-2 * max(np.linalg.norm(f), obj.weight)
        fingers_ref, table_ref, slip_ref = ref.sets()
        for j in range(2):
            assert len(set(st.nodes_of(j)) ^ set(fingers_ref[j])) <= 1
        assert len(set(st.table_nodes) ^ set(table_ref)) <= 1
        assert len(set(st.slipping) ^ set(slip_ref)) <= 1


def test_slip_occurs_and_is_on_the_cone_edge(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    st = simulate(model, st, motion(st, 0.006, 0.0)).state
    seg = simulate(model, st, motion(st, 0.0, 0.007))
    assert seg.t == 1.0 and seg.events > 0
    slipped = [s for l0, s, l1 in seg.steps if len(s.slipping)]
    assert slipped, "the light squeeze should slip when lifting"
    for s in slipped + [seg.state]:
        check_state(*as_report(model, s), obj)


def test_kappa_stops_at_the_narrowed_cone(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    st = simulate(model, st, motion(st, 0.006, 0.0), kappa=0.9).state
    seg = simulate(model, st, motion(st, 0.0, 0.007), kappa=0.9)
    assert seg.t < 1.0 and "kappa" in seg.violation
    agg = aggregate_forces(model, seg.state)
    k = 0.9 * model.mu
    margins = k * agg[:, 1] - np.abs(agg[:, 0])
    assert margins.min() == pytest.approx(0.0, abs=1e-8 * obj.weight)
    check_state(*as_report(model, seg.state, kappa=0.9), obj)


def test_releasing_the_fingers_leaves_the_object_at_rest(ellipse):
    """With no finger contact and a frictionless table the x-translation is free: it is held."""
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    seg = simulate(model, st, motion(st, -0.01, 0.005))
    assert seg.t == 1.0
    end = seg.state
    assert len(end.nodes_of(0)) == len(end.nodes_of(1)) == 0
    assert np.array_equal(end.mode == TABLE, st.mode == TABLE)
    assert np.allclose(end.u, st.u, rtol=0, atol=1e-9 * model.size)


def test_dense_output_lies_on_the_trajectory(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    target = motion(st, 0.004, 0.01)
    seg = simulate(model, st, target)
    for lam in (0.25, 0.5, 0.75):
        mid = seg.state_at(lam)
        direct = simulate(model, st, st.centres + lam * (target - st.centres)).state
        assert np.allclose(mid.u, direct.u, rtol=0, atol=1e-9 * np.abs(st.u).max())
        assert np.array_equal(mid.mode, direct.mode)
        assert mid.work == pytest.approx(direct.work, rel=1e-6, abs=1e-12)
        check_state(*as_report(model, mid), obj)


def test_modes_are_consistent(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    seg = simulate(model, st, motion(st, 0.004, 0.015))
    s = seg.state
    assert set(np.unique(s.mode)) <= {FREE, TABLE, STICK, SLIP}
    assert np.all((s.finger >= 0) == (s.mode >= STICK))
    assert np.all(s.force[s.mode == FREE] == 0)


def test_rates_with_slipping_segment_contacts_match_finite_differences():
    """The rates of a state with slipping segment contacts (the notch's flanks at mu = 0.3, lifting
    one fingertip while the other holds) against central differences of the equilibrium itself
    (:func:`solve_state` at the centres moved by +-1e-6 of the motion): du, the segment forces'
    rates and dxi agree to 1e-4 of their scale. Without the turn of the slipping forces with their
    segments the forces' rates were wrong by their own size, and the motion crept at an event whose
    cone edge the rates said receded (on some CPUs past 1000 steps)."""
    from test_between_nodes import notch_motions

    from fingerlift.solid.contact import solve_state, state_rates

    model, obj, _, (squeeze, _, one) = notch_motions(0.3)
    cdot = one.target - one.start
    picked = [s for _, s, _ in one.steps if np.any(s.seg_mode == SLIP)]
    assert len(picked) >= 3
    h = 1e-6
    for st in picked[:4]:
        rt = state_rates(model, st, cdot)
        plus, minus = (solve_state(model, st, st.centres + s * h * cdot) for s in (1, -1))
        du = (plus.u - minus.u) / (2 * h)
        dS = (plus.seg_force - minus.seg_force) / (2 * h)
        dxi = (plus.seg_xi - minus.seg_xi) / (2 * h)
        assert np.abs(rt.du - du).max() <= 1e-4 * np.abs(du).max()
        assert np.abs(rt.dS - dS).max() <= 1e-4 * max(np.abs(dS).max(), model.weight)
        assert np.abs(rt.dxi - dxi).max() <= 1e-4 * max(np.abs(dxi).max(), 1e-3)
