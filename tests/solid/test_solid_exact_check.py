"""The exact-mechanics check of solid plans (fingerlift.solid.exact) on the shipped example:
the small-load limit, the equilibria and modes of every state, and the report's numbers
re-computed independently; and with segment contacts (contact between nodes), on a plan that
makes them and on the sliding motions of tests/solid/test_between_nodes.py."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_between_nodes import EXAMPLE as SEGMENT_EXAMPLE
from test_between_nodes import parts, slide, small  # noqa: F401  (parts, small: fixtures reused)

import fingerlift as fl
from fingerlift.fem.solid_exact import Constraints, ExactSolid, solve_equilibrium
from fingerlift.planning.trust import SAG_RATIO_LIMIT, trust_warning
from fingerlift.scenario import Friction
from fingerlift.solid.contact import FREE, SLIP, STICK, TABLE
from fingerlift.solid.exact import (
    Checker,
    check_solid_plan,
    exact_check,
    mode_constraints,
    scaled_state,
)
from fingerlift.solid.plan import plan_solid

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

SPEC_KEYS = {"model", "lifts_at_goal", "table_force_at_goal", "extra_lift", "min_cone_margin_deg",
             "min_true_cone_margin_deg", "sag", "sag_ratio", "rest_stable", "self_intersecting", "ok",
             "modes_consistent", "first_inconsistent_state"}


@pytest.fixture(scope="module")
def example():
    scenario = fl.load_scenario(EXAMPLES / "ellipse_solid.toml")
    plan = plan_solid(scenario)
    assert plan.feasible
    return plan, exact_check(plan)


@pytest.fixture(scope="module")
def checker(example):
    plan, _ = example
    g = plan.scenario.spec.grasp
    return Checker(plan.space.obj, g.finger_radius, Friction(g.mu, g.kappa))


@pytest.mark.parametrize("k", [0, 20, -1])
def test_small_loads_reproduce_the_linear_states_with_an_error_proportional_to_the_load(example, checker, k):
    """Gravity, displacements and offsets scaled by eps: the exact solution -> eps (u_lin, F_lin),
    relative error O(eps) (ten times smaller for a ten times smaller load)."""
    plan, _ = example
    st = plan.states[k].state
    model = plan.space.model
    u_lin, F_lin = model.full_displacement(st).ravel(), model.full_forces(st).ravel()
    errors = []
    for eps in (1e-2, 1e-3):
        eq = scaled_state(checker, st, u_lin, eps)
        du = np.abs(eq.u - eps * u_lin).max() / (eps * np.abs(u_lin).max())
        contact = np.flatnonzero(np.repeat(st.mode != FREE, 2))
        dF = np.abs(eq.reaction[contact] - eps * F_lin[contact]).max() / (eps * checker.weight)
        errors.append((du, dF))
    (du1, dF1), (du2, dF2) = errors
    assert du2 < 1e-4 and dF2 < 1e-4
    assert du1 / du2 == pytest.approx(10.0, rel=0.05)
    assert dF1 / dF2 == pytest.approx(10.0, rel=0.05)


def test_every_exact_state_is_an_equilibrium_under_the_replay_modes(example):
    plan, check = example
    obj = plan.space.obj
    model = ExactSolid.of(obj)  # an independent evaluation of the internal forces
    G, X, nb, W = obj.gravity(), obj.nodes, obj.n_boundary, obj.weight
    R = plan.scenario.spec.grasp.finger_radius
    assert len(check.states) == len(plan.states)
    for rep, ex in zip(plan.states, check.states):
        st = rep.state
        u = ex.displacement.ravel()
        r = (model.internal_force(u) - G).reshape(-1, 2)
        loaded = np.zeros(len(X), bool)
        loaded[np.flatnonzero(st.mode != FREE)] = True
        assert np.abs(r[~loaded]).max() <= 1e-7 * W  # load-free off the contacts
        table = st.mode == TABLE
        assert np.abs(r[:nb][table, 0]).max(initial=0.0) <= 1e-7 * W  # frictionless table
        np.testing.assert_allclose(ex.forces[loaded], r[loaded], atol=1e-7 * W)
        x = X[:nb] + ex.displacement[:nb]
        assert np.abs(x[table, 1]).max(initial=0.0) <= 1e-12
        stick = np.flatnonzero(st.mode == STICK)
        # carried rigidly: at the stored offset's distance from their (shifted) fingertip centre
        d = np.linalg.norm(x[stick] - ex.centres[st.finger[stick]], axis=1)
        np.testing.assert_allclose(d, R, rtol=1e-6)
    # the start: fingertips touching the exact resting object, no force
    assert np.abs(check.states[0].forces).max() <= 1e-7 * W + np.abs(check.states[0].forces[:nb][
        plan.states[0].state.mode == TABLE]).max()


def test_the_rest_sag_is_recomputed_by_plain_newton_from_the_reference(example):
    """Gravity applied from the undeformed object (load stepping), full Newton, the exact
    rest's table nodes held at y = 0 and the same x gauge: the same sag; and close to the
    linear sag (the strains are small) without being equal to it."""
    plan, check = example
    obj = plan.space.obj
    model = ExactSolid.of(obj)
    table, g = check.rest.table_nodes, int(plan.space.rest.gauge_node)
    cons = Constraints(np.r_[2 * table + 1, 2 * g], np.r_[-obj.nodes[table, 1], 0.0])
    eq = solve_equilibrium(model, cons, obj.gravity())
    sag = float(np.linalg.norm(eq.u.reshape(-1, 2), axis=1).max())
    rep = check.report
    assert rep["sag"] == pytest.approx(sag, rel=1e-6)
    assert eq.reaction[2 * table + 1].sum() == pytest.approx(obj.weight, rel=1e-9)
    linear = float(np.linalg.norm(plan.space.rest.displacement, axis=1).max())
    assert abs(sag - linear) / linear < 0.05
    assert abs(sag - linear) / linear > 1e-4
    size = float(np.ptp(obj.nodes, axis=0).max())
    assert rep["sag_ratio"] == pytest.approx(sag / size)
    assert rep["rest_stable"] is True


def test_the_cone_margins_are_recomputed_from_the_states(example):
    """F_a per finger from the state forces and the fingertip geometry (Section IV-B), its angle
    from the normal, and the margins to atan(kappa mu) and atan(mu)."""
    plan, check = example
    g = plan.scenario.spec.grasp
    nb, W = plan.space.obj.n_boundary, plan.space.obj.weight
    narrowed, true = [], []
    for rep, ex in zip(plan.states, check.states):
        st = rep.state
        x = plan.space.obj.nodes[:nb] + ex.displacement[:nb]
        for j in range(2):
            idx = np.flatnonzero((st.finger == j) & (st.mode >= STICK))
            n = x[idx] - ex.centres[j]
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            t = np.column_stack([-n[:, 1], n[:, 0]])
            f = ex.forces[idx]
            ft, fn = np.sum(f * t), np.sum(f * n)
            if np.hypot(ft, fn) <= 1e-3 * W:
                continue
            angle = np.degrees(np.arctan2(abs(ft), fn))
            narrowed.append(np.degrees(np.arctan(g.kappa * g.mu)) - angle)
            true.append(np.degrees(np.arctan(g.mu)) - angle)
    rep = check.report
    assert rep["min_cone_margin_deg"] == pytest.approx(min(narrowed), abs=1e-9)
    assert rep["min_true_cone_margin_deg"] == pytest.approx(min(true), abs=1e-9)
    assert rep["min_true_cone_margin_deg"] - rep["min_cone_margin_deg"] == pytest.approx(
        np.degrees(np.arctan(g.mu) - np.arctan(g.kappa * g.mu)), abs=1e-9)


@pytest.mark.parametrize("k", [1, 20, -1])
def test_full_newton_finds_the_states_of_the_fast_chord(example, k):
    """Plain Newton (no boundary chord) from the linear state finds the same exact state."""
    plan, check = example
    g = plan.scenario.spec.grasp
    newton = Checker(plan.space.obj, g.finger_radius, Friction(g.mu, g.kappa), chord=False)
    newton.place_fingers(plan.space.start, check.rest)
    rep = plan.states[k]
    ex, _ = newton.state(rep.phi, newton.frame(rep.state), plan.space.model.full_displacement(rep.state).ravel())
    fast = check.states[k]
    scale = np.abs(fast.displacement).max()
    assert np.abs(ex.displacement - fast.displacement).max() <= 1e-7 * scale
    np.testing.assert_allclose(ex.cone_margin_deg, fast.cone_margin_deg, atol=1e-4)


@pytest.mark.slow
def test_full_newton_gives_the_same_report_as_the_fast_chord(example):
    plan, check = example
    slow = check_solid_plan(plan, chord=False).report
    fast = check.report
    for key in SPEC_KEYS:
        a, b = fast[key], slow[key]
        if isinstance(a, float):
            assert a == pytest.approx(b, rel=1e-6, abs=1e-9), key
        else:
            assert a == b, key


def test_the_report_is_consistent_with_its_parts(example):
    plan, check = example
    rep = check.report
    assert SPEC_KEYS <= set(rep)
    json.dumps(rep)
    assert rep["model"] == "linear"
    first = rep["first_inconsistent_state"]
    flags = [not s.consistent for s in check.states]
    assert first == (flags.index(True) if any(flags) else None)
    assert rep["modes_consistent"] == (first is None)
    if first is not None:  # the violation re-measured: free nodes below the table or in a fingertip,
        ex, st = check.states[first], plan.states[first].state  # or a force outside its bound
        nb = plan.space.obj.n_boundary
        x = plan.space.obj.nodes[:nb] + ex.displacement[:nb]
        free = st.mode == FREE
        sink = -x[free, 1].min()
        assert any(v < 0 for v in ex.worst.values())
        if "below the table" in rep["inconsistency"]:
            assert sink > 1e-4 * float(np.ptp(plan.space.obj.nodes, axis=0).max())
    # the goal: every boundary node above the table under exact mechanics
    goal = check.states[-1]
    nb = plan.space.obj.n_boundary
    lowest = (plan.space.obj.nodes[:nb, 1] + goal.displacement[:nb, 1]).min()
    assert rep["lifts_at_goal"] == (lowest > 0) and rep["lifts_at_goal"]
    assert rep["table_force_at_goal"] == 0.0 and rep["extra_lift"] is None
    ok = (rep["lifts_at_goal"] and rep["modes_consistent"] and rep["rest_stable"] and not rep["self_intersecting"]
          and rep["min_cone_margin_deg"] >= 0 and rep["min_true_cone_margin_deg"] >= 0
          and rep["sag_ratio"] <= SAG_RATIO_LIMIT)
    assert rep["ok"] == ok
    warning = trust_warning(rep)
    assert (warning is None) == ok
    if first is not None:
        assert f"from state {first} on" in warning


def test_extra_lift_of_a_lowered_goal(example, checker):
    """Lower the goal's fingertips by its exact clearance above the table plus 0.5 mm: the exact
    model then needs an extra rise e > 0 for the table force to vanish; rising 1 % less still
    leaves weight on the table."""
    plan, check = example
    space = plan.space
    checker.place_fingers(space.start, check.rest)
    up = space.basis[:, 1].reshape(2, 2)
    nb = space.obj.n_boundary
    clearance = (space.obj.nodes[:nb, 1] + check.states[-1].displacement[:nb, 1]).min()
    drop = clearance + 5e-4
    lowered = checker.frame(plan.states[-1].state)
    lowered = type(lowered)(**{**lowered.__dict__, "centres": lowered.centres - up * drop / up[0, 1]})
    u0 = check.states[-1].displacement.ravel()
    force, table, extra, _ = checker.lift_goal(lowered, u0, space.basis[:, 1])
    assert force > 1e-3 * checker.weight and len(table) > 0
    assert extra is not None and 0 < extra < drop
    for rise, lifted in ((extra, True), (0.99 * extra, False)):  # re-solved directly at both heights
        moved = type(lowered)(**{**lowered.__dict__, "centres": lowered.centres + up * rise / up[0, 1]})
        cons = mode_constraints(space.obj.nodes, checker.radius, checker.mu, moved, table=np.zeros(0, np.int64))
        eq, tab = checker.solve_with_table(cons, table, u0)
        f = eq.reaction[2 * tab + 1].sum()
        assert (f <= 1e-6 * checker.weight) == lifted


def test_plan_json_carries_the_nonlinear_report(example):
    plan, check = example
    data = plan.to_json()
    assert data["nonlinear"] == check.report
    json.dumps(data["nonlinear"])


def test_fingerlift_plan_prints_the_trust_warning_for_a_solid(tmp_path, capsys):
    """The command line prints the report's one warning line (the example's modes fail at a state)."""
    from fingerlift.cli import main

    rc = main(["plan", str(EXAMPLES / "ellipse_solid.toml"), "--out", str(tmp_path), "--no-figures", "--quiet"])
    err = capsys.readouterr().err
    data = json.loads((tmp_path / "plan.json").read_text())
    assert rc == 0
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert warnings == [trust_warning(data["nonlinear"], exact_planning=False)]  # one line, on stderr
    assert "warning: under exact mechanics" in warnings[0]
    assert "nonlinear" not in warnings[0]  # no advice to plan a solid exactly: it would be planned linear


# -- segment contacts (contact between nodes) -------------------------------------------------------


def segment_scenario():
    """test_between_nodes.py's plan whose fingertips touch segments: the example on a coarse mesh
    (40 boundary nodes, 7.9 mm apart) with 5 mm fingertips."""
    return fl.load_scenario(SEGMENT_EXAMPLE).replace(object={"nodes": 40}, grasp={"finger_radius": 0.005, "mu": 0.45})


@pytest.fixture(scope="module")
def segment_example():
    plan = plan_solid(segment_scenario())
    assert plan.feasible
    assert any(r.state.n_segments for r in plan.states)
    return plan, exact_check(plan)


def segment_frames_of(x, st):
    """(i, i2, e, L, n, t) of a linear state's segment contacts on the outline x (nb, 2)."""
    nb = len(x)
    i = np.asarray(st.seg_first, int)
    i2 = (i + 1) % nb
    e = x[i2] - x[i]
    L = np.linalg.norm(e, axis=1)
    n = np.column_stack([-e[:, 1], e[:, 0]]) / L[:, None]
    return i, i2, e, L, n, np.column_stack([-n[:, 1], n[:, 0]])


def test_a_plan_with_segment_contacts_is_checked_with_them(segment_example):
    """Every state with segment contacts, re-evaluated with an independent internal force: the
    shares (1 - xi) f, xi f on the segment's nodes, nothing elsewhere off the contacts, each
    sticking contact's material point carried at R times the linear state's segment normal from
    its (shifted) fingertip centre, its force re-measured against the cone about the current
    segment normal; and the report complete (no refusal), with ok the conjunction of its parts."""
    plan, check = segment_example
    obj = plan.space.obj
    model = ExactSolid.of(obj)
    G, X, nb, W = obj.gravity(), obj.nodes, obj.n_boundary, obj.weight
    g = plan.scenario.spec.grasp
    R, mu = g.finger_radius, g.mu
    seen = 0
    for rep, ex in zip(plan.states, check.states):
        st = rep.state
        if not st.n_segments:
            continue
        seen += 1
        u = ex.displacement.ravel()
        r = (model.internal_force(u) - G).reshape(-1, 2)
        x = X[:nb] + ex.displacement[:nb]
        i, i2, _, _, n, t = segment_frames_of(x, st)
        xi, f = ex.seg_xi, ex.seg_forces
        share = np.zeros((len(X), 2))
        np.add.at(share, i, (1 - xi)[:, None] * f)
        np.add.at(share, i2, xi[:, None] * f)
        loaded = np.zeros(len(X), bool)
        loaded[np.flatnonzero(st.mode != FREE)] = True
        loaded[np.r_[i, i2]] = True
        assert np.abs(r[~loaded]).max() <= 1e-7 * W
        ends = np.setdiff1d(np.r_[i, i2], np.flatnonzero(st.mode != FREE))  # segment ends not otherwise in contact
        np.testing.assert_allclose(r[ends], share[ends], atol=1e-7 * W)
        np.testing.assert_allclose(ex.forces[loaded], r[loaded], atol=1e-7 * W)
        stick = st.seg_mode == STICK
        assert stick.all()  # this plan's segment contacts all stick
        P = X[:nb] + st.u  # the linear state's outline
        *_, n_lin, _ = segment_frames_of(P, st)
        point = (1 - xi[:, None]) * x[i] + xi[:, None] * x[i2]
        np.testing.assert_allclose(point, ex.centres[st.seg_finger.astype(int)] + R * n_lin, atol=1e-12)
        np.testing.assert_array_equal(xi, st.seg_xi)
        fn, ft = np.sum(f * n, 1), np.sum(f * t, 1)
        assert fn.min() > 0.1 * W  # they carry the grasp
        assert ex.worst["segment_stick_cone"] == pytest.approx(np.min(mu * fn - np.abs(ft)), abs=1e-12)
        # the exact forces stay near the linear ones (strains of a few percent under a 5 mm fingertip)
        assert np.abs(f - st.seg_force).max() <= 0.2 * np.abs(st.seg_force).max()
    assert seen >= 5
    rep = check.report
    assert SPEC_KEYS <= set(rep) and "error" not in rep
    json.dumps(rep)
    assert rep["states_with_segment_contacts"] == seen
    ok = (rep["lifts_at_goal"] and rep["modes_consistent"] and rep["rest_stable"] and not rep["self_intersecting"]
          and rep["min_cone_margin_deg"] >= 0 and rep["min_true_cone_margin_deg"] >= 0
          and rep["sag_ratio"] <= SAG_RATIO_LIMIT)
    assert rep["ok"] == ok
    assert (trust_warning(rep) is None) == ok
    assert plan.to_json()["nonlinear"] == rep


def test_the_cone_margins_with_segment_contacts_are_recomputed(segment_example):
    """F_a per finger: its nodes' forces rotated by their normals from the centre and its segment
    contacts' forces rotated by the current segment normals (Section IV-B), from the states."""
    plan, check = segment_example
    g = plan.scenario.spec.grasp
    nb, W = plan.space.obj.n_boundary, plan.space.obj.weight
    narrowed = []
    for rep, ex in zip(plan.states, check.states):
        st = rep.state
        x = plan.space.obj.nodes[:nb] + ex.displacement[:nb]
        _, _, _, _, sn, stt = segment_frames_of(x, st)
        own = ex.forces[:nb].copy()  # the nodes' own forces: shares taken off
        i = np.asarray(st.seg_first, int)
        np.add.at(own, i, -(1 - ex.seg_xi)[:, None] * ex.seg_forces)
        np.add.at(own, (i + 1) % nb, -ex.seg_xi[:, None] * ex.seg_forces)
        for j in range(2):
            idx = np.flatnonzero((st.finger == j) & (st.mode >= STICK))
            n = x[idx] - ex.centres[j]
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            t = np.column_stack([-n[:, 1], n[:, 0]])
            k = st.seg_finger == j
            ft = np.sum(own[idx] * t) + np.sum(ex.seg_forces[k] * stt[k])
            fn = np.sum(own[idx] * n) + np.sum(ex.seg_forces[k] * sn[k])
            np.testing.assert_allclose(ex.aggregate[j], [ft, fn], atol=1e-9 * W)
            if np.hypot(ft, fn) > 1e-3 * W:
                narrowed.append(np.degrees(np.arctan(g.kappa * g.mu)) - np.degrees(np.arctan2(abs(ft), fn)))
    assert check.report["min_cone_margin_deg"] == pytest.approx(min(narrowed), abs=1e-9)


@pytest.mark.parametrize("k", [33, -1])
def test_small_loads_with_sticking_segment_contacts_reproduce_the_linear_state(segment_example, k):
    """The small-load limit with segment contacts: the exact solution -> eps (u_lin, F_lin), the
    segment contacts' forces -> eps f_lin, relative errors O(eps)."""
    plan, _ = segment_example
    st = plan.states[k].state
    assert st.n_segments
    g = plan.scenario.spec.grasp
    chk = Checker(plan.space.obj, g.finger_radius, Friction(g.mu, g.kappa))
    model = plan.space.model
    u_lin, F_lin = model.full_displacement(st).ravel(), model.full_forces(st).ravel()
    nb = plan.space.obj.n_boundary
    i = np.asarray(st.seg_first, int)
    contact = np.flatnonzero(np.repeat(np.isin(np.arange(len(u_lin) // 2), np.r_[np.flatnonzero(st.mode != FREE),
                                                                                   i, (i + 1) % nb]), 2))
    errors = []
    for eps in (1e-2, 1e-3):
        eq = scaled_state(chk, st, u_lin, eps)
        du = np.abs(eq.u - eps * u_lin).max() / (eps * np.abs(u_lin).max())
        dF = np.abs(eq.reaction[contact] - eps * F_lin[contact]).max() / (eps * chk.weight)
        df = np.abs(eq.seg_forces - eps * st.seg_force).max() / (eps * chk.weight)
        errors.append((du, dF, df))
    (du1, dF1, df1), (du2, dF2, df2) = errors
    assert max(du2, dF2, df2) < 1e-3  # the 5 mm fingertips strain the coarse mesh more than the example's
    for e1, e2 in ((du1, du2), (dF1, dF2), (df1, df2)):
        assert e1 / e2 == pytest.approx(10.0, rel=0.05)


@pytest.fixture(scope="module")
def sliding(small):  # noqa: F811
    """test_between_nodes.py's small fingertip sliding along the top of the example (R = 0.5 mm,
    mu = 0.3) and an exact checker whose fingertips start tangent to the exact resting object."""
    from fingerlift.solid.events import touching_state

    obj, model, rest = small
    _, states, _ = slide(small)
    chk = Checker(obj, model.radius, Friction(model.mu, 0.9))
    P = model.reference + np.asarray(rest.displacement)[: model.nb]
    top, right = int(np.argmax(P[:, 1])), int(np.argmax(P[:, 0]))
    chk.place_fingers(touching_state(model, rest, (top, right)), chk.rest(rest))
    return obj, model, chk, states


def test_a_slipping_segment_contact_stays_tangent_with_its_force_on_the_cone_edge(sliding):
    """States of the sliding motion with slipping segment contacts, solved exactly: each segment
    is tangent to its (shifted) fingertip at the solved coordinate (distance from the centre to
    its line R, the centre's foot at xi), the force F_n (n + mu sigma t) with n the current
    segment normal; the reported flags re-measured (pushing, within its segment); and full Newton
    (no boundary chord) finds the same state."""
    obj, model, chk, states = sliding
    picked = [k for k, s in enumerate(states) if np.any(s.seg_mode == SLIP)][::6][:4]
    assert len(picked) >= 3
    nb, X, R, mu = chk.nb, obj.nodes, chk.radius, chk.mu
    newton = Checker(obj, R, Friction(mu, 0.9), chord=False)
    newton.shift, newton.start_offsets = chk.shift, chk.start_offsets
    for k in picked:
        st = chk.frame(states[k])
        guess = model.full_displacement(states[k]).ravel()
        ex, _ = chk.state([0.0, 0.0], st, guess)
        x = X[:nb] + ex.displacement[:nb]
        i, _, e, L, n, t = segment_frames_of(x, st)
        slip = np.flatnonzero(st.seg_mode == SLIP)
        c = st.centres[st.seg_finger.astype(int)]
        q = c - x[i]
        assert np.allclose(-np.sum(q * n, 1)[slip], R, rtol=0, atol=1e-10 * chk.size)
        foot = np.sum(q * e, 1) / L**2
        np.testing.assert_allclose(ex.seg_xi[slip], foot[slip], atol=1e-9)
        f = ex.seg_forces[slip]
        fn, ft = np.sum(f * n[slip], 1), np.sum(f * t[slip], 1)
        np.testing.assert_allclose(ft, mu * st.seg_sigma[slip] * fn, atol=1e-9 * chk.weight)
        assert ex.worst["segment_slip_normal"] == pytest.approx(fn.min(), abs=1e-12)
        assert ex.worst["segment_end"] == pytest.approx(np.min(np.minimum(ex.seg_xi, 1 - ex.seg_xi) * L), abs=1e-15)
        flagged = [v for v in ex.violations if "segment contact" in v]
        # (summed as ints: NumPy booleans add as "or")
        expected = sum(int(v) for v in (fn.min() < -chk.tol_f, ex.worst["segment_end"] < -chk.tol_x,
                                         ex.worst["segment_stick_cone"] < -chk.tol_f,
                                         ex.worst["segment_stick_normal"] < -chk.tol_f))
        assert len(flagged) == expected
        ex2, _ = newton.state([0.0, 0.0], st, guess)
        assert np.abs(ex2.displacement - ex.displacement).max() <= 1e-7 * np.abs(ex.displacement).max()
        np.testing.assert_allclose(ex2.seg_forces, ex.seg_forces, atol=1e-7 * chk.weight)


def test_a_solid_with_model_nonlinear_is_said_to_be_planned_linear(capsys):
    """``[mechanics] model = "nonlinear"`` on a solid prints one warning that it is planned under
    linear mechanics; on a ring, and with the linear model, nothing is printed; the solid's trust
    warning advises what applies to it."""
    from fingerlift.cli import _solid_is_linear

    solid = fl.load_scenario(EXAMPLES / "ellipse_solid.toml")
    _solid_is_linear(solid.replace(mechanics={"model": "nonlinear"}))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "planned under linear mechanics" in err[0]
    _solid_is_linear(solid)
    _solid_is_linear(fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").replace(mechanics={"model": "nonlinear"}))
    assert capsys.readouterr().err == ""
    rep = {"ok": False, "model": "linear", "lifts_at_goal": True, "modes_consistent": False}
    assert 'model = "nonlinear"' in trust_warning(rep)
    line = trust_warning(rep, exact_planning=False)
    assert "nonlinear" not in line and "linear mechanics only" in line
