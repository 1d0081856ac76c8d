"""The exact-mechanics check of solid plans (fingerlift.solid.exact) on the shipped example:
the small-load limit, the equilibria and modes of every state, and the report's numbers
re-computed independently."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.fem.solid_exact import Constraints, ExactSolid, solve_equilibrium
from fingerlift.planning.trust import SAG_RATIO_LIMIT, trust_warning
from fingerlift.solid.contact import FREE, STICK, TABLE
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
    return Checker(plan.space.obj, g.finger_radius, g.mu, g.kappa)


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
    newton = Checker(plan.space.obj, g.finger_radius, g.mu, g.kappa, chord=False)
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
    assert warnings == [trust_warning(data["nonlinear"])]  # one line, on stderr
    assert "warning: under exact mechanics" in warnings[0]
