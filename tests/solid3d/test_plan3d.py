"""Planning lifts of 3-D objects (fingerlift.solid3d.space, goal, plan): the reduced coordinates,
the force-free directions, the cone interval, the goal's symmetries, and a whole small plan whose
every tracked state passes the independent checker, through ``fingerlift plan``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import skfem

from blocks3d import Block

from fingerlift.scenario import Friction
from fingerlift.solid3d import checker
from fingerlift.solid3d.contact import ContactModel, solve_step
from fingerlift.solid3d.goal import cone_interval, estimate_goal, free_turn, squeeze_estimate, squeeze_range
from fingerlift.solid3d.model import Fingertip
from fingerlift.solid3d.space import Space3D, VulnerabilitySampler3D, reduced_basis, removed_basis, vulnerability
from fingerlift.solid3d.tracking import track

MU, KAPPA, R = 0.8, 0.9, 0.01
HERE = Path(__file__).parent
TINY = HERE / "tiny_box.toml"


def _nodes_at(obj, points):
    X = obj.nodes
    return [int(np.argmin(np.linalg.norm(X - np.asarray(p), axis=1))) for p in points]


def mirrored_box(a=0.03, h=0.04, w=0.02, cells=(3, 4, 4)) -> Block:
    """A box [-a, a] x [0, h] x [-w, w] whose tetrahedral mesh is exactly mirror-symmetric about
    x = 0: the half x >= 0 meshed, then reflected."""
    half = skfem.MeshTet.init_tensor(np.linspace(0, a, cells[0] + 1), np.linspace(0, h, cells[1] + 1),
                                     np.linspace(-w, w, cells[2] + 1))
    p, t = half.p, half.t
    on = np.flatnonzero(p[0] == 0.0)
    off = np.flatnonzero(p[0] != 0.0)
    image = np.empty(p.shape[1], np.int64)
    image[on] = on
    image[off] = p.shape[1] + np.arange(len(off))
    q = p[:, off] * np.array([[-1.0], [1.0], [1.0]])
    tm = image[t][[1, 0, 2, 3]]  # reflected: two vertices swapped keeps the orientation positive
    return Block.from_mesh(skfem.MeshTet(np.hstack([p, q]), np.hstack([t, tm])))


def turned(obj: Block, angle: float) -> Block:
    """The object turned about the vertical (y) axis by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    Rm = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    mesh = skfem.MeshTet((obj.nodes @ Rm.T).T.copy(), obj.elements.T.copy())
    out = Block.from_mesh(mesh)
    out.size = obj.size  # the size scale (lift clearance, tolerances) is the body's, not its turned bounding box's
    return out, Rm


# -- the reduction ---------------------------------------------------------------------------------
def test_reduced_and_removed_directions_are_an_orthonormal_frame():
    rng = np.random.default_rng(np.random.SeedSequence().entropy)
    for _ in range(20):
        c0 = rng.normal(size=(2, 3)) * 0.05
        B, T = reduced_basis(c0), removed_basis(c0)
        F = np.hstack([B, T])
        assert np.allclose(F.T @ F, np.eye(6), atol=1e-12)
        d = c0[1] - c0[0]
        # squeeze: the fingers along the line between them, toward each other
        assert np.allclose(B[:3, 0], -B[3:, 0]) and B[:3, 0] @ d > 0
        # lift: both fingers straight up
        assert np.allclose(B[:, 1], np.array([0, 1, 0, 0, 1, 0]) / math.sqrt(2))
        # the removed turn: horizontal motions, each across the finger line
        assert abs(T[1, 2]) < 1e-12 and abs(T[4, 2]) < 1e-12 and abs(T[:3, 2] @ d) < 1e-12


@pytest.fixture(scope="module")
def squeeze_track():
    """A small box squeezed from the touching start: every tracked state of the motion."""
    box = Block(np.linspace(-0.03, 0.03, 6), np.linspace(0, 0.04, 5), np.linspace(-0.02, 0.02, 5))
    ends = _nodes_at(box, ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0]))
    space = Space3D.build(box, [Fingertip(R), Fingertip(R)], Friction(MU, KAPPA), ends)
    states = track(space.model, space.start, space.c0, np.zeros(6), space.psi([0.0015, 0.0, 0.0]), fixed=2)
    return box, space, states


@pytest.fixture(scope="module")
def squeezed(squeeze_track):
    """A small box squeezed from the touching start (one tracked motion)."""
    box, space, states = squeeze_track
    return box, space, states[-1]


def test_the_friction_is_one_value_held_by_the_contact_model(squeezed):
    """mu and kappa enter as one Friction, held whole by the contact model: the space's mu, kappa
    and friction are the model's; a bare mu is refused, and so is a prebuilt model of another
    friction (the space could not hold two)."""
    box, space, _ = squeezed
    assert space.friction == Friction(MU, KAPPA) and space.friction is space.model.friction
    assert (space.model.mu, space.kappa) == (MU, KAPPA)
    with pytest.raises(TypeError, match="Friction"):
        ContactModel.of(box, [Fingertip(R), Fingertip(R)], MU)
    with pytest.raises(ValueError, match="friction"):
        Space3D.build(box, space.model.tips, Friction(MU, 1.0), space.finger_nodes, model=space.model, rest=space.rest)
    shared = Space3D.build(box, space.model.tips, Friction(MU, KAPPA), space.finger_nodes, model=space.model,
                           rest=space.rest)
    assert shared.model is space.model and shared.kappa == KAPPA


def test_the_trust_report_rechecks_every_tracked_state(squeeze_track):
    """The trust report hands every tracked state to the independent checker, each against the one
    before: a tracked squeeze passes; its worst cone margin is the solver's own aggregate forces'
    (contact.aggregate, re-computed here), its table force the states' own; a state whose
    displacement is altered by 1 % fails (equilibrium) and is named."""
    from dataclasses import replace
    from types import SimpleNamespace

    from fingerlift.solid3d.contact import aggregate
    from fingerlift.solid3d.trust import trust_report

    box, space, states = squeeze_track
    report = trust_report(SimpleNamespace(space=space, traces=[states]))
    assert report["ok"] and report["states"] == report["passed"] == len(states) and report["failures"] == 0
    kmu = KAPPA * MU
    margins = [(math.atan(kmu) - math.atan2(Ft, Fn), k, j) for k, st in enumerate(states) for j in range(2)
               for Fn, Ft in [aggregate(space.model, st, j)] if math.hypot(Fn, Ft) > space.model.tol_f]
    worst, k, j = min(margins)
    assert abs(math.radians(report["worst_margin_deg"]) - worst) <= 1e-9
    assert report["worst_margin_at"]["state"] == k and report["worst_margin_at"]["finger"] == j + 1
    assert abs(report["table_force_max"] - max(st.table_force for st in states)) <= 1e-12 * box.weight
    assert abs(report["table_force_goal"] - states[-1].table_force) <= 1e-12 * box.weight
    bad = list(states)
    bad[-1] = replace(states[-1], u=1.01 * states[-1].u)
    broken = trust_report(SimpleNamespace(space=space, traces=[bad]))
    assert not broken["ok"] and broken["failures"] >= 1 and broken["failed"][0]["state"] == len(states) - 1
    assert "equilibrium" in broken["failed"][0]["error"]


def test_removed_directions_change_no_force(squeezed):
    """Moving the squeezing fingertips together along T_x, T_z (exactly) or R_y (to first order)
    changes no finger force: the object slides and turns with them on the frictionless table."""
    box, space, state = squeezed
    T = removed_basis(space.c0)
    scale = max(np.linalg.norm(state.finger_force(j)) for j in range(2))
    for k, eps in ((0, 2e-4), (1, 2e-4), (2, 2e-4)):
        moved = solve_step(space.model, state, state.centres + (eps * T[:, k]).reshape(2, 3))
        change = max(np.linalg.norm(moved.finger_force(j) - state.finger_force(j)) for j in range(2)) / scale
        # the straight line along R_y is the exact turn to first order: its fingertips part by
        # (eps / |d|)^2 |d| / 2 of squeeze
        bound = 1e-6 if k < 2 else 0.05
        assert change <= bound, (k, change)
        assert abs(moved.table_force - state.table_force) <= bound * scale + 1e-9 * box.weight


def test_vulnerability_is_the_cone_angle_over_the_friction_angle(squeezed):
    """Eq. (24) in 3-D, re-computed here from the contact points' forces and the fingertip normals."""
    box, space, state = squeezed
    D = vulnerability(space, state)
    P = box.nodes + state.u
    for j in range(2):
        k = np.flatnonzero(state.finger == j)
        x = np.einsum("ka,kai->ki", state.weights[k], P[np.where(state.nodes[k] >= 0, state.nodes[k], 0)])
        n = (x - state.centres[j]) / np.linalg.norm(x - state.centres[j], axis=1, keepdims=True)
        N = (np.einsum("ki,ki->k", state.force[k], n)[:, None] * n).sum(axis=0)
        N /= np.linalg.norm(N)
        F = state.force[k].sum(axis=0)
        theta = math.atan2(np.linalg.norm(F - (F @ N) * N), F @ N)
        assert abs(D[j] - theta / math.atan(MU)) <= 1e-9
    assert np.all(vulnerability(space, space.start) == 0)
    sampler = VulnerabilitySampler3D(space, np.array([1e-3, 1e-3, 0.0]), 1.5)
    assert sampler.acceptance(np.zeros(2)) == 1.0 and sampler.acceptance(np.array([1.1, 0.0])) == 0.0
    x = sampler(np.random.default_rng(1))
    assert np.all(x >= sampler.lo) and np.all(x <= sampler.hi) and len(x) == 3


# -- the goal ----------------------------------------------------------------------------------------
def test_cone_interval_against_sampling():
    rng = np.random.default_rng(np.random.SeedSequence().entropy)
    t = np.linspace(-10, 10, 20001)
    for _ in range(200):
        A, B = rng.normal(size=3), rng.normal(size=3)
        a, b, k = rng.normal(), rng.normal(), rng.uniform(0.1, 2)
        ok = k * (a + t * b) - np.linalg.norm(A[None] + t[:, None] * B[None], axis=1) >= 0
        lo, hi = cone_interval(A, B, a, b, k)
        inside = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        edge = (np.abs(t - lo) < 2e-3) | (np.abs(t - hi) < 2e-3)
        assert np.all((ok == inside) | edge)


def one_point_per_finger(space, state):
    """``state`` with each finger's contact points cut to the one carrying most of its normal force
    (the table's kept): the patches of a coarse convex mesh touched at a vertex."""
    from dataclasses import replace

    keep = list(np.flatnonzero(state.finger < 0))
    for j in range(2):
        k = np.flatnonzero(state.finger == j)
        keep.append(k[np.argmax(np.linalg.norm(state.force[k], axis=1))])
    keep = np.sort(np.array(keep))
    keys = tuple(state.keys[i] for i in keep) if state.keys else ()
    return replace(state, finger=state.finger[keep], nodes=state.nodes[keep], weights=state.weights[keep],
                   force=state.force[keep], mode=state.mode[keep], keys=keys)


def test_two_one_point_patches_leave_the_turn_about_their_line_free(squeezed):
    """Two glued points fix five rigid modes, not six: the turn about the line through them is free
    and gravity's moment about it has nowhere to go but the table. free_turn finds that line and
    the moment (re-computed here from the centre of mass), and the goal estimate refuses such a
    region naming it; the squeezed box's own patches (several points each) leave nothing free."""
    box, space, state = squeezed
    assert sum(state.finger == 0) > 1 and sum(state.finger == 1) > 1
    assert free_turn(space, state) is None
    one = one_point_per_finger(space, state)
    turn = free_turn(space, one)
    assert turn is not None
    x = one.points(space.model)[one.finger >= 0]
    line = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
    assert abs(abs(turn.axis @ line) - 1.0) <= 1e-9
    assert np.linalg.norm(np.cross(turn.point - x[0], line)) <= 1e-9 * box.size  # the axis passes through the points
    # gravity's moment about the line, from the deformed centre of mass
    P = box.nodes + one.u
    Gy = box.gravity()[1::3]
    com = (Gy[:, None] * P).sum(axis=0) / Gy.sum()
    expected = float(np.cross(com - x[0], [0.0, -box.weight, 0.0]) @ turn.axis)
    assert abs(turn.moment - expected) <= 1e-9 * box.weight * box.size
    est = estimate_goal(space, one, [0.0015, 0.0, 0.0])
    assert not est.feasible and "turn about the line through them free" in est.reason
    assert est.phi is None


@pytest.mark.slow
def test_mirror_symmetric_placement_gives_a_mirror_symmetric_goal():
    box = mirrored_box()
    ends = _nodes_at(box, ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0]))
    X = box.nodes
    assert np.allclose(X[ends[0]] * [-1, 1, 1], X[ends[1]], atol=1e-15)
    space = Space3D.build(box, [Fingertip(R), Fingertip(R)], Friction(MU, KAPPA), ends)
    est, node, _ = squeeze_estimate(space, 0.1, 4)
    assert est.feasible, est.reason
    size = np.linalg.norm(est.phi)
    assert abs(est.phi[2]) <= 1e-9 * size  # no tilt
    psi = est.psi.reshape(2, 3)
    M = np.diag([-1.0, 1.0, 1.0])
    assert np.allclose(psi[0] @ M, psi[1], atol=1e-9 * size)
    F = est.forces
    assert np.allclose(F[0] @ M, F[1], atol=1e-8 * np.abs(F).max())


def turned_pair(angle=0.7, squeeze=0.002, steps=4):
    """The tests' box pressed at two points at different heights, and the same scenario turned by
    ``angle`` (rad) about the vertical: each squeezed by ``squeeze`` (m) in ``steps`` equal tracked
    steps (no adaptive step control), with its goal estimate."""
    from fingerlift.solid3d.goal import squeeze_range

    box = Block(np.linspace(-0.03, 0.03, 5), np.linspace(0, 0.04, 4), np.linspace(-0.02, 0.02, 5))
    ends = _nodes_at(box, ([-0.03, 0.0267, 0.0], [0.03, 0.0133, 0.0]))
    out = []
    for a in (0.0, angle):
        obj, Rm = turned(box, a) if a else (box, np.eye(3))
        space = Space3D.build(obj, [Fingertip(R), Fingertip(R)], Friction(MU, KAPPA), ends)
        phi = np.array([squeeze, 0.0, 0.0])
        states = track(space.model, space.start, space.c0, np.zeros(6), space.psi(phi), fixed=steps)
        est = estimate_goal(space, states[-1], phi, squeeze_range(space))
        out.append((space, states[-1], est, Rm))
    return out


def test_turning_the_scenario_about_the_vertical_turns_the_goal():
    """Turning the whole scenario about the vertical turns the squeezed state and the goal with it and
    changes no force: the same contact sets and modes, the finger and table forces turned to 1e-5 of
    their scale, (s*, l*, r*) and the estimate's work unchanged to 1e-4 and psi* turned.

    The tolerances are the contact solver's: the two frames pin other dofs of the compliance and
    hold other rigid modes, so the iterative contact solve (its geometry settled to 1e-9 of the
    size) ends at states whose forces agree to about 4e-7 of their scale; the goal lies at an end of
    its cone interval, which moves with the aggregate forces' ratio, and differs by about 1e-5 of
    |Phi*| (30 times the forces' difference). The squeeze is tracked in equal steps: the adaptive
    tracking of ``Space3D.motion`` chooses its steps by step doubling against a 2e-3 force
    tolerance, so the two frames can accept a step in one and halve it in the other; the squeezed
    states then agree only to that error control and the goal by more (6 % was seen: why the test
    with the adaptive squeeze was an expected failure before)."""
    (sa, a_state, a, _), (sb, b_state, b, Rm) = turned_pair()
    assert a.feasible and b.feasible, (a.reason, b.reason)
    for j in range(2):
        assert sa.contacts(a_state)[j] == sb.contacts(b_state)[j]
    order = lambda st: np.lexsort(np.vstack([st.nodes.T, st.finger]))  # noqa: E731
    ia, ib = order(a_state), order(b_state)
    assert np.array_equal(a_state.mode[ia], b_state.mode[ib])
    fscale = max(np.linalg.norm(a_state.finger_force(j)) for j in range(2))
    for j in range(2):
        assert np.allclose(a_state.finger_force(j) @ Rm.T, b_state.finger_force(j), atol=1e-5 * fscale)
    assert abs(a_state.table_force - b_state.table_force) <= 1e-5 * fscale
    scale = np.linalg.norm(a.phi)
    assert np.allclose(a.phi, b.phi, atol=1e-4 * scale)  # (s, l, r) are invariant
    assert np.allclose(a.psi.reshape(2, 3) @ Rm.T, b.psi.reshape(2, 3), atol=1e-4 * scale)
    assert np.allclose(a.forces @ Rm.T, b.forces, atol=1e-4 * np.abs(a.forces).max())
    assert abs(a.work - b.work) <= 1e-4 * abs(a.work)


# -- a whole plan ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def block_plan():
    """A whole plan (squeeze, goal rounds, path, replay) of the tests' structured box with the tiny
    scenario's grasp and planner settings."""
    from fingerlift.scenario import load_scenario
    from fingerlift.solid3d.plan import plan_solid3d

    sc = load_scenario(TINY)
    box = Block(np.linspace(-0.03, 0.03, 6), np.linspace(0, 0.04, 5), np.linspace(-0.02, 0.02, 5))
    ends = _nodes_at(box, ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0]))
    space = Space3D.build(box, [Fingertip(R), Fingertip(R)], Friction(MU, KAPPA), ends)
    return sc, box, plan_solid3d(sc, space=space)


@pytest.mark.slow
def test_every_tracked_state_of_a_plan_passes_the_checker(block_plan, tmp_path):
    from fingerlift.viz.plan3d import write_figures

    sc, box, result = block_plan
    assert result.feasible, result.reason
    for trace in result.traces:
        checker.check_states([s.to_json() for s in trace], box, MU, [R, R], kappa=KAPPA)
    # the plan's own trust report checked the same states and found them all valid, lifted at the goal
    trust = result.trust
    assert trust["ok"] and trust["states"] == sum(len(t) for t in result.traces) and trust["table_force_goal"] == 0
    assert 0 < trust["worst_margin_deg"] < math.degrees(math.atan(KAPPA * MU))
    data = result.to_json()
    K, G = box.stiffness(), box.gravity()
    for st in data["states"]:  # the reported states are tracked ones: each passes on its own too
        checker.check_state(st, box, MU, [R, R], kappa=KAPPA, K=K, G=G)
    assert data["kind"] == "solid3d" and len(data["goal"]) == 6
    assert all(len(row) == 6 for row in data["path"] + data["rrt_path"])
    assert np.allclose(data["path"][-1], data["goal"]) and np.asarray(data["finger_centres"]).shape == (2, 3)
    n = len(box.nodes)
    for st in data["states"]:
        assert len(st["psi"]) == 6
        assert np.asarray(st["displacement"]).shape == (n, 3) and np.asarray(st["forces"]).shape == (n, 3)
    last = data["states"][-1]
    assert last["table_contacts"] == [] and data["work"] > 0
    up = sum(f[1] for f in last["finger_forces"])
    assert abs(up - data["weight"]) <= 1e-6 * data["weight"]  # the fingers carry the weight
    files = write_figures(result, tmp_path)
    assert {p.name for p in files} == {"shapes3d.png", "patches3d.png", "paths3d.png", "margins3d.png",
                                       "replay3d.gif", "orbit3d.png", "orbit3d.gif"}


@pytest.mark.slow
def test_plan_json_keys_match_docs_outputs(block_plan):
    """docs/outputs.md's table of the 3-D plan.json against what the plan writes."""
    from test_outputs_doc import check, doc_table

    check(block_plan[2].to_json(), doc_table("keys: solid3d"), "solid3d plan.json")


@pytest.mark.slow
def test_the_cli_plans_a_3d_scenario(tmp_path):
    """``fingerlift plan`` on a meshed 3-D scenario: exit 0 with a plan or 1 without, plan.json in
    the spec's shapes either way."""
    from fingerlift.cli import main

    out = tmp_path / "out"
    code = main(["plan", str(TINY), "--out", str(out), "-q"])
    assert code in (0, 1)
    data = json.loads((out / "plan.json").read_text())
    assert data["kind"] == "solid3d" and data["feasible"] == (code == 0)
    assert np.asarray(data["finger_centres"]).shape == (2, 3)
    assert data["goal"] is None or len(data["goal"]) == 6
    for st in data["states"]:
        assert len(st["psi"]) == 6 and np.asarray(st["displacement"]).shape[1] == 3


def test_a_finger_point_on_a_thin_wall_snaps_to_its_own_face():
    """A point on the outer face of a wall 2 mm thick whose nearest node lies on the inner face
    (its nodes 3.6 mm away on the outer one) snaps to the outer face: the inner node's outward
    normal faces away from the point. A point with no node facing it takes the nearest."""
    from types import SimpleNamespace

    from fingerlift.solid3d.space import nearest_surface_nodes

    # outer face x = 0.04 (normal +x): nodes 0-2; inner face x = 0.038 (normal -x): nodes 3-5
    nodes = np.array([[0.04, 0.0, -0.004], [0.04, 0.0, 0.004], [0.04, 0.007, 0.0],
                      [0.038, 0.001, -0.001], [0.038, 0.001, 0.001], [0.038, -0.006, 0.0]])
    surface = np.array([[0, 2, 1], [3, 5, 4]])  # counter-clockwise seen from outside the wall
    obj = SimpleNamespace(nodes=nodes, surface=surface)
    p = np.array([0.04, 0.0015, 0.0])
    assert np.argmin(np.linalg.norm(nodes - p, axis=1)) in (3, 4)  # the plain nearest: the inner face
    assert nearest_surface_nodes(obj, [p])[0] in (0, 1, 2)
    assert nearest_surface_nodes(obj, [[0.039, 0.0015, 0.0]])[0] in range(6)  # inside: the nearest


def test_the_squeeze_is_verified_only_where_a_fingertip_holds_too_few_points(monkeypatch):
    """The verified squeeze tracks the extra motion to an estimate's goal only where a fingertip
    of the squeezed state holds fewer than SPAN_POINTS contact points (the extra motion on every
    squeeze made a small box's plan with two five-point patches ten times slower): the mirrored
    box, two points per fingertip, is tracked to its goal once more; with the threshold below
    its points it is not, and the estimate is the same."""
    import fingerlift.solid3d.goal as goal_mod

    box = mirrored_box()
    ends = _nodes_at(box, ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0]))

    def run(span):
        monkeypatch.setattr(goal_mod, "SPAN_POINTS", span)
        space = Space3D.build(box, [Fingertip(R), Fingertip(R)], Friction(MU, KAPPA), ends)
        calls = []
        motion = space.motion
        monkeypatch.setattr(space, "motion", lambda *a, **k: calls.append(a) or motion(*a, **k))
        est, node, report = squeeze_estimate(space, 0.1, 4)
        points = min(int(np.sum(node.state.finger == j)) for j in range(2))
        squeezes = round(report["s"] / (squeeze_range(space, 0.1) / 4))
        return est, points, len(calls), squeezes

    est, points, calls, squeezes = run(goal_mod.SPAN_POINTS)
    assert est.feasible and points < goal_mod.SPAN_POINTS
    assert calls == squeezes + 1  # one motion per squeeze, and the one to the goal
    plain, _, calls_plain, squeezes_plain = run(points)  # its points now count as a patch
    assert calls_plain == squeezes_plain == squeezes
    assert np.allclose(plain.phi, est.phi, rtol=0, atol=1e-12 * np.linalg.norm(est.phi))
