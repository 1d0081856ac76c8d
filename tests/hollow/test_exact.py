"""The trust check of hollow plans under geometrically exact mechanics (plan.json's ``nonlinear``)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fingerlift.cli import main
from fingerlift.hollow.exact import (
    exact_grasp,
    nonlinear_report,
    replay_exact,
    rest_report,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SPEC_KEYS = {"model", "lifts_at_goal", "table_force_at_goal", "extra_lift", "min_cone_margin_deg",
             "min_true_cone_margin_deg", "sag", "sag_ratio", "rest_stable", "self_intersecting", "ok"}


@pytest.fixture(scope="module")
def example_report(ellipse_plan):
    return ellipse_plan.to_json()["nonlinear"]


def plain_angle(force, positions, node):
    """Angle (deg) between a force and the inward normal ROT90(next - previous), written plainly."""
    n = len(positions)
    t = positions[(node + 1) % n] - positions[(node - 1) % n]
    normal = np.array([-t[1], t[0]])
    c = np.dot(force, normal) / (np.linalg.norm(force) * np.linalg.norm(normal))
    return math.degrees(math.acos(min(1.0, c)))


def test_example_report_against_the_independent_numbers(ellipse_plan, example_report):
    r = example_report
    assert SPEC_KEYS <= set(r)
    W = ellipse_plan.space.weight
    assert r["model"] == "linear"
    assert r["rest_stable"] is True and r["self_intersecting"] is False
    # tests/fem/test_exact_ring.py recomputes these by scipy.optimize on a plainly written energy:
    assert r["sag"] == pytest.approx(0.0128, abs=0.0002)  # 12.8 mm (linear: 11.7 mm)
    assert r["sag_ratio"] == pytest.approx(r["sag"] / ellipse_plan.space.size)
    assert r["lifts_at_goal"] is False  # as the issue says: the linear goal does not lift
    assert r["table_force_at_goal"] / W == pytest.approx(2 * 0.1228, abs=0.004)  # ~0.12 W per support
    assert r["extra_lift"] == pytest.approx(0.0005, abs=0.0001)  # about half a millimetre more
    assert r["min_cone_margin_deg"] == pytest.approx(-3.1, abs=0.1)  # 3.1 degrees outside the narrowed cone
    assert r["min_true_cone_margin_deg"] == pytest.approx(-0.2, abs=0.05)  # and 0.2 outside the mu cone
    assert r["ok"] is False and r["warning"].startswith("warning: under exact mechanics the object does not lift")
    json.dumps(r, allow_nan=False)


def test_true_lift_off_is_where_the_table_lets_go(ellipse, ellipse_plan, example_report):
    """At the reported lift-off both supports are free with zero force; a little below, they
    still carry the object; the cone margins there, recomputed plainly, are the reported minimum."""
    sp_ = ellipse_plan.space
    grasp = exact_grasp(ellipse.build_object(), sp_)
    lift = np.array(example_report["true_lift_off"])
    goal = ellipse_plan.goal.psi
    assert lift[[0, 2]] == pytest.approx(goal[[0, 2]], abs=1e-12)
    assert lift[1] - goal[1] == pytest.approx(example_report["extra_lift"], rel=1e-9)
    above = grasp.solve(lift + np.array([0, 1e-6, 0, 1e-6]))
    below = grasp.solve(lift - np.array([0, 5e-6, 0, 5e-6]))
    assert above.lifted and below.active.any() and below.support_forces.max() > 0
    assert below.support_forces.sum() < 0.01 * sp_.weight
    margins = [math.degrees(math.atan(sp_.kappa * sp_.mu)) - plain_angle(above.finger_forces[k], above.positions, f)
               for k, f in enumerate(sp_.fingers)]
    assert min(margins) == pytest.approx(example_report["min_cone_margin_deg"], abs=0.01)


def test_dense_replay_agrees_and_does_not_depend_on_the_path_taken(ellipse, ellipse_plan, example_report):
    sp_ = ellipse_plan.space
    obj = ellipse.build_object()
    dense = nonlinear_report(obj, sp_, ellipse_plan.path.path, states_per_segment=60)
    for key in ("table_force_at_goal", "extra_lift"):
        assert dense[key] == pytest.approx(example_report[key], rel=1e-7)
    assert dense["min_cone_margin_deg"] == pytest.approx(example_report["min_cone_margin_deg"], abs=0.02)
    assert dense["states"] > example_report["states"]
    # elastic equilibria do not remember the way: a state solved straight from rest equals the replayed one
    grasp = exact_grasp(obj, sp_)
    replayed = replay_exact(grasp, sp_, ellipse_plan.path.path, 20)["states"]
    for state in replayed[::13]:
        direct = grasp.solve(state.psi)
        assert direct.finger_forces == pytest.approx(state.finger_forces, abs=1e-7 * sp_.weight)
        assert direct.support_forces == pytest.approx(state.support_forces, abs=1e-7 * sp_.weight)
        assert np.all(direct.support_forces >= 0)


def test_infeasible_plan_carries_the_rest_keys_only(tmp_path):
    text = (EXAMPLES / "ellipse_hollow.toml").read_text().replace("mu = 0.8", "mu = 0.05")
    sc = tmp_path / "slippery.toml"
    sc.write_text(text)
    out = tmp_path / "out"
    assert main(["plan", str(sc), "--out", str(out), "--no-figures", "-q"]) == 1
    r = json.loads((out / "plan.json").read_text())["nonlinear"]
    assert SPEC_KEYS <= set(r)
    assert r["sag"] == pytest.approx(0.0128, abs=0.0002) and r["rest_stable"] is True
    assert r["lifts_at_goal"] is False and r["ok"] is False
    for key in ("table_force_at_goal", "extra_lift", "min_cone_margin_deg", "min_true_cone_margin_deg"):
        assert r[key] is None


def test_cli_prints_one_warning_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(out), "--no-figures", "-q"]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(lines) == 1
    assert "does not lift" in lines[0] and "mm further" in lines[0] and 'model = "nonlinear"' in lines[0]


def test_show_reports_sag_and_warns_when_the_rest_is_unstable(tmp_path, capsys):
    out = tmp_path / "show"
    assert main(["show", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["sag"] == pytest.approx(0.0128, abs=0.0002) and s["rest_stable"] is True and s["warning"] is None
    assert "warning" not in capsys.readouterr().err
    soft = tmp_path / "soft.toml"
    soft.write_text((EXAMPLES / "ellipse_hollow.toml").read_text().replace("young = 5e7", "young = 1.25e7"))
    assert main(["show", str(soft), "--out", str(tmp_path / "soft")]) == 0
    s = json.loads((tmp_path / "soft" / "summary.json").read_text())
    assert s["rest_stable"] is False
    err = capsys.readouterr().err
    assert sum(line.startswith("warning:") for line in err.splitlines()) == 1 and "not stable" in err


def test_unstable_rest_fails_the_check(ellipse):
    obj = dataclasses.replace(ellipse.build_object(), young=ellipse.build_object().young / 4)  # E/4
    r = rest_report(obj, ellipse.support_nodes)
    assert r["rest_stable"] is False and r["rest_stability"] < 0 and "not stable" in r["warning"]


def test_worst_margin_is_located_within_0_05_degrees_of_a_dense_replay():
    """The paper's ellipse: the reported worst margins (sampled states plus the located worst ones)
    agree with a 200-states-per-segment replay within 0.05 degrees and are not more optimistic
    than it by more than round-off; mu_required is tan of the largest finger angle."""
    import fingerlift as fl
    from fingerlift.hollow.exact import _margins

    sc = fl.load_scenario(EXAMPLES / "paper_fig3.toml")
    p = fl.plan(sc, seed=1, do_replay=False)
    obj = sc.build_object()
    rep = nonlinear_report(obj, p.space, p.path.path)
    dense = replay_exact(exact_grasp(obj, p.space), p.space, p.path.path, 200)
    narrow, true = _margins(dense["states"] + dense["lift"], p.space)
    assert abs(rep["min_cone_margin_deg"] - narrow) <= 0.05
    assert abs(rep["min_true_cone_margin_deg"] - true) <= 0.05
    assert rep["min_cone_margin_deg"] <= narrow + 1e-9
    assert math.isclose(math.degrees(math.atan(rep["mu_required"])), math.degrees(math.atan(p.space.mu)) - true,
                        abs_tol=0.05)
    assert rep["verdict"] == "fails" and rep["max_penetration"] >= 0.0


def test_every_node_on_the_table_under_exact_mechanics():
    """[mechanics] table = "nodes": the exact trust check has every node unilateral too. On the
    paper's ellipse (two nodes touch) it agrees with the two-support check to round-off; on the
    soft box its exact states keep every node above the table (the two-support check lets the
    bottom sink through it)."""
    import fingerlift as fl

    sc = fl.load_scenario(EXAMPLES / "paper_fig3.toml")
    a = fl.plan(sc, seed=1).to_json()["nonlinear"]
    b = fl.plan(sc.replace(mechanics={"table": "nodes"}), seed=1).to_json()["nonlinear"]
    assert b["table"] == "nodes" and "table" not in a
    assert abs(a["min_cone_margin_deg"] - b["min_cone_margin_deg"]) <= 1e-6
    assert abs(a["min_true_cone_margin_deg"] - b["min_true_cone_margin_deg"]) <= 1e-6
    box = fl.load_scenario(EXAMPLES / "box_hollow_soft.toml")
    plan = fl.plan(box, seed=1, do_replay=False)
    r = plan.to_json()["nonlinear"]
    assert r["error"] is None and r["lifts_at_goal"]
    assert r["max_penetration"] <= 1e-9 * plan.space.size
    assert r["verdict"] in ("holds", "marginal", "fails") and r["mu_required"] > 0


@pytest.mark.slow  # (five random rings, each replayed densely under exact mechanics: ~1 min)
def test_property_worst_margin_within_0_05_degrees_of_a_dense_replay():
    """Random rings, soft and stiff: the trust check's worst narrowed-cone margin is within 0.05
    degrees of a 200-states-per-segment exact replay with its support events added (each located
    by 40 bisections between the dense states where a support's contact changes: a kink there is
    steep, and 200 states alone miss it by up to 0.06 degrees on a stiff tall ring), and never
    more optimistic than the 200 states alone."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    import fingerlift as fl
    from fingerlift.hollow.exact import _margins

    @settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(aspect=st.floats(0.6, 1.5), log_young=st.floats(7.0, 9.0))
    def check(aspect, log_young):
        sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").replace(
            object={"width": 0.1, "height": 0.1 * aspect, "nodes": 60}, material={"young": 10.0**log_young},
            grasp={"fingers": [[-0.05, 0.05 * aspect], [0.05, 0.05 * aspect]]})
        p = fl.plan(sc, seed=1, do_replay=False)
        if not p.feasible:
            return
        obj = sc.build_object()
        try:
            dense = replay_exact(exact_grasp(obj, p.space), p.space, p.path.path, 200)
        except Exception:  # no exact rest or replay: nothing to compare
            return
        rep = nonlinear_report(obj, p.space, p.path.path)
        grasp = exact_grasp(obj, p.space)
        states = dense["states"]
        events = []  # the states where a support releases or touches, by bisection between dense states
        path, per = p.path.path, 199
        for i in range(1, len(states)):
            if (states[i].active != states[i - 1].active).any():
                seg = (i - 1) // per
                a, b = path[seg], path[seg + 1]
                lo, hi = ((i - 1) % per) / per, (((i - 1) % per) + 1) / per
                lo_state = states[i - 1] if i - 1 >= 0 else grasp.rest_state()
                for _ in range(40):
                    mid = 0.5 * (lo + hi)
                    st_ = grasp.solve(a + mid * (b - a), lo_state)
                    if (st_.active == states[i - 1].active).all():
                        lo, lo_state = mid, st_
                    else:
                        hi = mid
                    events.append(st_)
        narrow, _ = _margins(states + dense["lift"] + events, p.space)
        if narrow is None or rep["min_cone_margin_deg"] is None:
            return
        assert abs(rep["min_cone_margin_deg"] - narrow) <= 0.05
        # never more optimistic than the dense replay itself (the located states are real states)
        sampled, _ = _margins(states + dense["lift"], p.space)
        assert rep["min_cone_margin_deg"] <= sampled + 1e-6  # (continuation round-off)

    check()
