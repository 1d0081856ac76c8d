"""[mechanics] table = "nodes": every node a unilateral table contact (fingerlift.hollow.table).

The rest state and held states of a soft box are re-computed by a small solver of this file
that shares no code with the planner: its own ring stiffness and gravity (the energy of
fingerlift.fem.ring's docstring, assembled element by element into a dense matrix), the
equilibrium with unilateral contacts by an active-set iteration on the dense KKT system of the
whole ring (the planner condenses onto the fingers and uses the nodes' flexibility instead).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.hollow.replay import replay_table
from fingerlift.fem.rest import ring_table_rest
from fingerlift.hollow.table import TableSpace

G_ACC = 9.81


def _soft_box(young=3e6, nodes=40, mechanics=None):
    sc = fl.load_scenario("examples/box_hollow_soft.toml")
    return sc.replace(material={"young": young}, object={"nodes": nodes}, **({"mechanics": mechanics}
                                                                             if mechanics else {}))


# -- the independent solver -------------------------------------------------------------
def ring_energy_matrices(nodes, E, h, w, rho):
    """Dense K (2n x 2n) and G (2n,) of the ring, element by element."""
    n = len(nodes)
    K = np.zeros((2 * n, 2 * n))
    G = np.zeros(2 * n)
    seg_len, seg_t = [], []
    for i in range(n):
        d = nodes[(i + 1) % n] - nodes[i]
        seg_len.append(math.hypot(*d))
        seg_t.append(d / seg_len[-1])
    for i in range(n):  # stretching of segment i -> i+1
        j = (i + 1) % n
        b = np.zeros(2 * n)
        b[2 * i:2 * i + 2] = -seg_t[i]
        b[2 * j:2 * j + 2] = seg_t[i]
        K += E * w * h / seg_len[i] * np.outer(b, b)
    for i in range(n):  # bending at node i: change of the turning angle
        p, q = (i - 1) % n, (i + 1) % n
        n1 = np.array([-seg_t[p][1], seg_t[p][0]])
        n2 = np.array([-seg_t[i][1], seg_t[i][0]])
        l1, l2 = seg_len[p], seg_len[i]
        b = np.zeros(2 * n)
        b[2 * p:2 * p + 2] += n1 / l1
        b[2 * i:2 * i + 2] += -n2 / l2 - n1 / l1
        b[2 * q:2 * q + 2] += n2 / l2
        K += E * w * h**3 / 12 / (0.5 * (l1 + l2)) * np.outer(b, b)
        G[2 * i + 1] = -rho * G_ACC * w * h * 0.5 * (l1 + l2)
    return K, G


def unilateral_equilibrium(K, G, nodes, fixed: dict, table_nodes):
    """K u = G + F with u[dof] = value for ``fixed`` and the table under ``table_nodes``: y + u_y >= 0,
    F_y >= 0, complementarity; by a plain active-set iteration on the dense KKT system of the whole
    ring (add the penetrating nodes, drop the pulling ones).

    Returns u, the contact set (sorted), its upward forces (N) and the reactions at ``fixed``."""
    N = len(G)
    fix_dofs = np.array(sorted(fixed))
    fix_vals = np.array([fixed[k] for k in fix_dofs])

    def full(z):
        u = np.zeros(N)
        u[free] = scale * z
        u[fix_dofs] = fix_vals
        return u

    def energy(z):
        u = full(z)
        return (0.5 * u @ K @ u - G @ u) / (scale * scale * np.abs(np.diag(K)).mean())

    def grad(z):
        u = full(z)
        return (K @ u - G)[free] * scale / (scale * scale * np.abs(np.diag(K)).mean())

    u = np.zeros(N)
    u[fix_dofs] = fix_vals
    size = np.ptp(nodes, axis=0).max()
    # start from the nodes within 1e-3 of the size of the lowest one
    y = nodes[table_nodes, 1]
    on = [i for i, yi in zip(table_nodes, y) if yi <= y.min() + 1e-3 * size]
    weight = -G.sum()
    for _ in range(200):
        dofs = list(fix_dofs) + [2 * i + 1 for i in on]
        vals = list(fix_vals) + [-nodes[i, 1] for i in on]
        m = len(dofs)
        B = np.zeros((m, N))
        B[np.arange(m), dofs] = 1.0
        kkt = np.block([[K, B.T], [B, np.zeros((m, m))]])
        sol = np.linalg.solve(kkt, np.concatenate([G, vals]))
        u, reactions = sol[:N], -sol[N:]
        lam = reactions[len(fix_dofs):]
        gaps = nodes[table_nodes, 1] + u[2 * np.asarray(table_nodes) + 1]
        pull = [i for i, f in zip(on, lam) if f < -1e-12 * weight]
        pen = [i for i, g in zip(table_nodes, gaps) if g < -1e-12 * size and i not in on]
        if not pull and not pen:
            break
        on = sorted((set(on) - set(pull)) | set(pen))
    else:
        raise AssertionError("the reference active-set iteration did not settle")
    by_dof = dict(zip(fix_dofs.tolist(), reactions[:len(fix_dofs)]))
    return u, np.array(sorted(on)), dict(zip(on, lam)), np.array([by_dof[d] for d in fixed])


def _soft_ellipse(young=2e7):
    """The example ellipse at E = 20 MPa: a soft ring whose rounded bottom sags onto more than two nodes."""
    return fl.load_scenario("examples/ellipse_hollow.toml").replace(material={"young": young},
                                                                    mechanics={"table": "nodes"})


def _with_matrices(sc):
    obj = sc.build_object()
    K, G = ring_energy_matrices(obj.nodes, obj.young, obj.wall, obj.depth, obj.density)
    return sc, obj, K, G


@pytest.fixture(scope="module")
def box():
    return _with_matrices(_soft_box())


@pytest.fixture(scope="module", params=["soft box", "soft ellipse"])
def soft(request, box):
    """The soft box and a soft ring (both rest on a patch of more than two nodes)."""
    return box if request.param == "soft box" else _with_matrices(_soft_ellipse())


def test_soft_rest_independent(soft):
    sc, obj, K, G = soft
    n = len(obj.nodes)
    low = int(np.argmin(obj.nodes[:, 1]))
    u, on, lam, _ = unilateral_equilibrium(K, G, obj.nodes, {2 * low: 0.0}, list(range(n)))
    rest = ring_table_rest(obj)
    W = -G.sum()
    assert len(on) > 2  # a soft flat bottom rests on a patch
    assert rest.table_nodes.tolist() == on.tolist()
    assert np.allclose(rest.table_forces, [lam[i] for i in on], atol=1e-6 * W, rtol=0)
    assert abs(rest.table_forces.sum() - W) <= 1e-9 * W


def _angles(u, nodes, fingers, forces):
    shape = nodes + u.reshape(-1, 2)
    n = len(nodes)
    out = []
    for k, f in enumerate(fingers):
        d = shape[(f + 1) % n] - shape[(f - 1) % n]
        a = np.array([-d[1], d[0]])
        F = forces[2 * k:2 * k + 2]
        out.append(math.degrees(math.atan2(F[0] * a[1] - F[1] * a[0], F @ a)))
    return np.array(out)


@pytest.mark.parametrize("fraction", [0.4, 0.8])
def test_soft_held_state_independent(soft, fraction):
    """A state on the way to the goal: contact set, table forces and finger angles."""
    sc, obj, K, G = soft
    g = sc.grasp
    ts = TableSpace.build(obj, sc.finger_nodes, g.friction)
    goal = ts.goal()
    assert goal.feasible
    psi = fraction * goal.psi
    f1, f2 = sc.finger_nodes
    fdofs = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1]
    u_r = ts.rest.displacement.ravel()
    fixed = {d: u_r[d] + p for d, p in zip(fdofs, psi)}
    others = [i for i in range(len(obj.nodes)) if i not in (f1, f2)]
    u, on, lam, fingers = unilateral_equilibrium(K, G, obj.nodes, fixed, others)
    st_ = ts.state(psi)
    W = ts.weight
    assert st_.contacts.tolist() == on.tolist()
    expect = np.zeros(len(obj.nodes))
    expect[on] = [lam[i] for i in on]
    assert np.allclose(st_.table_forces, expect, atol=1e-6 * W, rtol=0)
    assert np.allclose(st_.finger_forces.ravel(), fingers, atol=1e-6 * W, rtol=0)
    ours = np.degrees(np.arctan2(st_.finger_forces[:, 0] * st_.normals[:, 1] - st_.finger_forces[:, 1]
                                 * st_.normals[:, 0], (st_.finger_forces * st_.normals).sum(axis=1)))
    assert np.allclose(ours, _angles(u, obj.nodes, (f1, f2), fingers), atol=0.01)


def test_soft_box_plan_independent(box):
    """One plan of the soft box (every node on the table), re-computed state by state by the
    independent solver from its own rest state: at every path vertex and at the quarter points
    of every segment the contact set, the table and finger forces (1e-6 of the weight) and the
    finger angles (0.01 degrees) agree, and the independent state is what the plan claims: every
    node at or above the table, every table force pushing, both finger forces inside the
    narrowed cones; the least narrowed-cone margin over these states agrees too."""
    sc, obj, K, G = box
    plan = fl.plan(sc, seed=1, do_replay=False)
    assert plan.feasible
    ts = plan.table
    n = len(obj.nodes)
    W, size = ts.weight, ts.size
    low = int(np.argmin(obj.nodes[:, 1]))
    u_rest, _, _, _ = unilateral_equilibrium(K, G, obj.nodes, {2 * low: 0.0}, list(range(n)))
    f1, f2 = sc.finger_nodes
    fdofs = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1]
    others = [i for i in range(n) if i not in (f1, f2)]
    k_angle = math.degrees(math.atan(sc.spec.grasp.kappa * sc.spec.grasp.mu))
    path = np.asarray(plan.waypoints, float)
    states = [a + t * (b - a) for a, b in zip(path[:-1], path[1:]) for t in (0.25, 0.5, 0.75, 1.0)]
    ours_min = theirs_min = math.inf
    for psi in states:
        fixed = {d: u_rest[d] + p for d, p in zip(fdofs, psi)}
        u, on, lam, fingers = unilateral_equilibrium(K, G, obj.nodes, fixed, others)
        st_ = ts.state(psi)
        assert st_.contacts.tolist() == on.tolist(), psi
        expect = np.zeros(n)
        expect[on] = [lam[i] for i in on]
        assert np.allclose(st_.table_forces, expect, atol=1e-6 * W, rtol=0)
        assert np.allclose(st_.finger_forces.ravel(), fingers, atol=1e-6 * W, rtol=0)
        theirs = _angles(u, obj.nodes, (f1, f2), fingers)
        ours = np.degrees(np.arctan2(st_.finger_forces[:, 0] * st_.normals[:, 1] - st_.finger_forces[:, 1]
                                     * st_.normals[:, 0], (st_.finger_forces * st_.normals).sum(axis=1)))
        assert np.allclose(ours, theirs, atol=0.01)
        # what the plan claims, in the independent solution
        assert (obj.nodes[:, 1] + u[1::2]).min() >= -1e-9 * size
        assert min(lam.values(), default=0.0) >= -1e-9 * W
        assert (k_angle - np.abs(theirs)).min() >= -1e-6
        ours_min, theirs_min = min(ours_min, (k_angle - np.abs(ours)).min()), min(theirs_min, (k_angle - np.abs(theirs)).min())
    assert abs(ours_min - theirs_min) <= 0.01
    assert sum(lam.values()) <= 1e-6 * W  # the goal (the last state): nothing left on the table


def test_goal_is_lift_off(box):
    sc, obj, _, _ = box
    g = sc.grasp
    ts = TableSpace.build(obj, sc.finger_nodes, g.friction)
    goal = ts.goal()
    st_ = ts.state(goal.psi)
    assert ts.is_valid(goal.psi)
    assert st_.table_forces.max() <= 1e-9 * ts.weight  # nothing left on the table
    assert st_.gaps.min() >= -1e-9 * ts.size
    assert np.abs(st_.gaps[goal.active]).max() <= 1e-9 * ts.size  # the touching nodes just touch


def test_segment_check_is_sound(box):
    """A segment certified valid has every one of 201 states valid; a failing one fails at t_exit."""
    sc, obj, _, _ = box
    g = sc.grasp
    ts = TableSpace.build(obj, sc.finger_nodes, g.friction)
    plan = fl.plan(sc.replace(mechanics={"table": "nodes"}), seed=3, do_replay=False)
    assert plan.feasible
    path = plan.waypoints
    rng = np.random.default_rng(7)
    valid = 0

    def on_path(x):
        k = min(int(x), len(path) - 2)
        return path[k] + (x - k) * (path[k + 1] - path[k])

    for _ in range(30):
        x = np.sort(rng.uniform(0, len(path) - 1, 2))
        a, b = on_path(x[0]), on_path(x[1]) + rng.normal(0, 2e-4, 4) * rng.integers(0, 2)
        r = ts.check_segment(a, b)
        if r.valid:
            valid += 1
            assert all(ts.is_valid(a + t * (b - a)) for t in np.linspace(0, 1, 201))
        elif r.constraint != 7:
            assert all(ts.is_valid(a + t * (b - a)) for t in np.linspace(0, r.t_exit, 20)[:-1])
            assert not ts.is_valid(a + min(1.0, r.t_exit + 1e-6) * (b - a))
    assert valid > 0


def test_nodes_mode_on_the_paper_ellipse_agrees():
    """A stiff ring resting on its two supports, no third node touching: the same goal and path."""
    sc = fl.load_scenario("examples/paper_fig3.toml")
    a = fl.plan(sc, seed=1).to_json()
    b = fl.plan(sc.replace(mechanics={"table": "nodes"}), seed=1).to_json()
    assert b["table"]["rest_contacts"] == sorted(a["supports"])
    scale = np.abs(a["goal"]).max()  # the goal sits on cone edges: round-off grows to ~1e-10 of it
    assert np.allclose(a["goal"], b["goal"], rtol=0, atol=1e-8 * scale)
    assert abs(a["work"] - b["work"]) <= 1e-8 * a["work"]
    assert np.allclose(a["path"], b["path"], rtol=0, atol=1e-8 * scale)


def test_exact_planning_with_every_node_on_the_table_from_the_cli(tmp_path, capsys):
    """[mechanics] model = "nonlinear" with table = "nodes" plans (exit 0) with every node a
    unilateral contact: plan.json names the path's source and the touching nodes at the goal (the
    paper's ellipse: its two supports) and its trust report has every node on the table; a soft
    box whose exact rest state on its contact patch is unstable is no plan (exit 1) and the
    reason names that cause (tests/hollow/test_exact_table_plan.py checks the plans themselves)."""
    import json

    from fingerlift.cli import main

    path = tmp_path / "s.toml"
    text = open("examples/paper_fig3.toml").read()
    assert "[mechanics]" not in text
    path.write_text(text + '\n[mechanics]\nmodel = "nonlinear"\ntable = "nodes"\n')
    assert main(["plan", str(path), "--out", str(tmp_path / "out"), "--no-figures", "-q"]) == 0
    data = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert data["feasible"] and data["found_by"] in ("straight", "retargeted", "tree")
    assert data["table"]["goal_contacts"] == sorted(data["supports"])
    assert data["nonlinear"]["model"] == "nonlinear" and data["nonlinear"]["table"] == "nodes"
    assert data["nonlinear"]["ok"] is True
    soft = tmp_path / "soft.toml"
    box = open("examples/box_hollow_soft.toml").read()
    assert '\ntable = "nodes"' in box and "\nyoung = 1e7" in box
    soft.write_text(box.replace('\ntable = "nodes"', '\ntable = "nodes"\nmodel = "nonlinear"')
                    .replace("\nyoung = 1e7", "\nyoung = 3e6"))
    capsys.readouterr()
    assert main(["plan", str(soft), "--out", str(tmp_path / "soft"), "--no-figures", "-q"]) == 1
    printed = capsys.readouterr()
    assert "not stable on its table contacts" in printed.out + printed.err


def test_collapsing_ring_has_no_rest_state():
    plan = fl.plan(_soft_box(young=3e5, mechanics={"table": "nodes"}), seed=1)
    assert not plan.feasible
    assert "collapses under its own weight" in plan.reason


def test_a_ring_that_tips_over_has_no_rest_state():
    """A leaning parallelogram whose centre of gravity lies beside its bottom edge: no rest state
    on the table, and the reason names the cause (it tips over), not a collapse; a stiffer
    material does not change that."""
    from conftest import hollow_dict

    pts = [[0.0, 0.0], [0.03, 0.0], [0.13, 0.06], [0.10, 0.06]]  # bottom x in [0, 30] mm, centre of gravity ~65 mm
    for young in (5e7, 5e9):
        d = hollow_dict(object={"shape": "polygon", "vertices": pts, "nodes": 40},
                        grasp={"fingers": [[0.015, 0.0], [0.115, 0.06]]}, mechanics={"table": "nodes"},
                        material={"young": young})
        del d["object"]["width"], d["object"]["height"]
        plan = fl.plan(fl.Scenario.from_dict(d), seed=1, do_replay=False)
        assert not plan.feasible
        assert "the object tips over: its centre of gravity" in plan.reason and "collapses" not in plan.reason


@pytest.mark.slow  # (the CLI's exact-mechanics report of the collapsing ring takes ~15 s)
def test_collapsing_ring_is_refused_with_exit_1(tmp_path):
    from fingerlift.cli import main

    path = tmp_path / "s.toml"
    text = open("examples/box_hollow_soft.toml").read().replace("young = 1e7", "young = 3e5")
    path.write_text(text)
    code = main(["plan", str(path), "--out", str(tmp_path / "out"), "--no-figures", "-q"])
    assert code == 1


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(aspect=st.floats(0.5, 1.6), log_young=st.floats(6.5, 9.0), seed=st.integers(0, 2**31 - 1))
def test_property_no_ok_plan_goes_through_the_table(aspect, log_young, seed):
    """Random rings, soft and stiff: a feasible plan's replay (direct solves with the model's
    contact set, every node's height checked) has no node below the table by more than 1e-9 of
    the size and no table force pulling."""
    sc = fl.load_scenario("examples/ellipse_hollow.toml")
    width = 0.1
    sc = sc.replace(object={"width": width, "height": width * aspect, "nodes": 48},
                    material={"young": 10.0**log_young}, mechanics={"table": "nodes"},
                    grasp={"fingers": [[-0.05, 0.05 * aspect], [0.05, 0.05 * aspect]]},
                    planner={"max_iterations": 300}, replay={"states_per_segment": 40})
    plan = fl.plan(sc, seed=seed)
    if not plan.feasible:
        return
    assert plan.replay.max_penetration <= 1e-9 * plan.table.size
    assert plan.replay.min_support_force >= -1e-9
    assert plan.replay.force_mismatch <= 1e-6


#: the paper-mode plans (seed 1) of revision fe9e799, the last before [mechanics] table existed:
#: goal, path vertices (m) and work (J) as float.hex (``fl.plan(sc, seed=1)``)
BEFORE_TABLE = {
    'ellipse_hollow': {'goal': ['0x1.e01041cf8c2dep-8', '0x1.8ca45f9823aaap-7', '-0x1.e01041cf8c2dep-8', '0x1.8ca45f96b8646p-7'],
        'path': [['0x0.0p+0', '0x0.0p+0', '0x0.0p+0', '0x0.0p+0'], ['0x1.13649429105edp-8', '-0x1.39a8e0a4d59b7p-11', '-0x1.13649429105edp-8', '-0x1.39a8e0af87e87p-11'], ['0x1.e01041cf8c2dep-8', '0x1.8ca45f9823aaap-7', '-0x1.e01041cf8c2dep-8', '0x1.8ca45f96b8646p-7']],
        'work': '0x1.07762d6d6b226p-10'},
    'paper_fig3': {'goal': ['0x1.f43cd9a359e3bp-7', '0x1.7c1594341e224p-7', '-0x1.f43cd9a359e3bp-7', '0x1.7c159433e60d9p-7'],
        'path': [['0x0.0p+0', '0x0.0p+0', '0x0.0p+0', '0x0.0p+0'], ['0x1.76b42f1dc28edp-8', '0x1.48d8a3ab86983p-11', '-0x1.76b42f1dc28edp-8', '0x1.48d8a3b20e5abp-11'], ['0x1.f43cd9a359e3bp-7', '0x1.7c1594341e224p-7', '-0x1.f43cd9a359e3bp-7', '0x1.7c159433e60d9p-7']],
        'work': '0x1.5671372ac8ce7p-9'},
}


@pytest.mark.parametrize("name", sorted(BEFORE_TABLE))
def test_paper_mode_gives_the_results_from_before_the_table_model(name):
    """The default table = "supports" reproduces the plans of the revision before the table model:
    on this machine bit for bit (benchmarks/bench_table.py compares both trees' plans and prints
    whether they are identical), here within 1e-8 of each quantity's scale, so that another
    machine's round-off does not fail it: the goal lies on the cones' edges, where NumPy without
    its AVX2 kernels and OpenBLAS's Sandybridge kernel move it by 1.2e-10 of its size."""
    sc = fl.load_scenario(f"examples/{name}.toml")
    assert sc.spec.mechanics.table == "supports"
    plan = fl.plan(sc, seed=1, do_replay=False)
    ref = BEFORE_TABLE[name]
    goal = np.array([float.fromhex(x) for x in ref["goal"]])
    path = np.array([[float.fromhex(x) for x in v] for v in ref["path"]])
    scale = np.abs(goal).max()
    assert np.abs(plan.goal.psi - goal).max() <= 1e-8 * scale
    assert plan.path.path.shape == path.shape and np.abs(plan.path.path - path).max() <= 1e-8 * scale
    assert abs(plan.goal.work - float.fromhex(ref["work"])) <= 1e-8 * float.fromhex(ref["work"])
