"""The one-line trust warning of plan.json's ``nonlinear`` report (fingerlift.planning.trust)."""

from fingerlift.planning.trust import PENETRATION_RTOL, SAG_RATIO_LIMIT, trust_warning

FINE = {"model": "linear", "lifts_at_goal": True, "table_force_at_goal": 0.0, "extra_lift": None,
        "min_cone_margin_deg": 4.7, "min_true_cone_margin_deg": 7.6, "sag": 6e-4, "sag_ratio": 0.006,
        "rest_stable": True, "self_intersecting": False, "ok": True}


def test_no_warning_for_a_trusted_plan_or_no_report():
    assert trust_warning(FINE) is None
    assert trust_warning(None) is None


def test_the_warning_says_what_fails_how_badly_and_what_to_do():
    bad = {**FINE, "ok": False, "lifts_at_goal": False, "table_force_at_goal": 0.12, "extra_lift": 5e-4,
           "min_cone_margin_deg": -3.1, "min_true_cone_margin_deg": -0.2}
    line = trust_warning(bad)
    assert "\n" not in line
    assert "0.12 N" in line and "0.5 mm further" in line
    assert "0.2 degrees" in line and "lower kappa" in line


def test_solid_mode_inconsistency_and_sag():
    bad = {**FINE, "ok": False, "modes_consistent": False, "first_inconsistent_state": 23,
           "inconsistency": "a free node sinks below the table by 4.92e-05 m", "sag_ratio": 2 * SAG_RATIO_LIMIT}
    line = trust_warning(bad)
    assert "from state 23 on" in line and "4.92e-05 m" in line and "leaves the table later" in line
    assert "sags" in line and 'model = "nonlinear"' in line


def _one_line_with_advice(line):
    assert line.startswith("warning: under exact mechanics ") and "\n" not in line
    assert line.endswith(".") and ": " in line[len("warning: under exact mechanics "):]  # what fails: what to do


def test_every_failure_gets_one_line_saying_what_to_do():
    cases = {
        "no rest state": ({**FINE, "ok": False, "sag": None, "sag_ratio": None, "error": "Newton did not converge"},
                          ["no rest state", "Newton did not converge", "stiffer"]),
        "unstable rest": ({**FINE, "ok": False, "rest_stable": False, "rest_stability": -0.031},
                          ["not stable", "-0.031", "stiffer material or other supports"]),
        "replay stopped": ({**FINE, "ok": False, "error": "exact replay failed at Psi = [1, 2, 3, 4] mm"},
                           ["replay stopped", "[1, 2, 3, 4] mm", 'model = "nonlinear"']),
        "narrowed cone only": ({**FINE, "ok": False, "min_cone_margin_deg": -1.5, "min_true_cone_margin_deg": 0.8},
                               ["by 1.5 degrees", "inside the true friction cone by only 0.8 degrees", "lower kappa"]),
        "exact plan fails": ({**FINE, "model": "nonlinear", "ok": False, "min_cone_margin_deg": -0.5}, ["replan"]),
    }
    for name, (report, words) in cases.items():
        line = trust_warning(report)
        _one_line_with_advice(line)
        for w in words:
            assert w in line, (name, w, line)


def test_a_rest_check_without_a_path_gives_no_planning_advice():
    line = trust_warning({**FINE, "ok": False, "rest_stable": False, "rest_stability": 0.0, "sag_ratio": 0.2},
                         has_path=False)
    _one_line_with_advice(line)
    assert "not stable" in line and "sags 20 %" in line and "nonlinear" not in line


def test_rings_use_the_shared_writer():
    """One writer: the hollow report's line is trust_warning's, and hollow.exact has no writer of its own."""
    import fingerlift.hollow.exact as hexact

    assert not hasattr(hexact, "warning_line")
    assert hexact.trust_warning is trust_warning


def test_verdict_holds_marginal_fails_by_the_documented_thresholds():
    from fingerlift.planning.trust import (
        MARGINAL_MU_RATIO,
        MARGINAL_PENETRATION_RATIO,
        MARGINAL_TABLE_RATIO,
        trust_verdict,
    )

    mu, W, size = 0.5, 1.0, 0.1
    assert trust_verdict(FINE, mu, W, size) == "holds"
    near = {**FINE, "ok": False, "mu_required": 0.99 * MARGINAL_MU_RATIO * mu, "table_force_at_goal": 0.0,
            "max_penetration": 0.0}
    assert trust_verdict(near, mu, W, size) == "marginal"
    assert trust_verdict({**near, "mu_required": 1.01 * MARGINAL_MU_RATIO * mu}, mu, W, size) == "fails"
    assert trust_verdict({**near, "table_force_at_goal": 0.99 * MARGINAL_TABLE_RATIO * W}, mu, W, size) == "marginal"
    assert trust_verdict({**near, "table_force_at_goal": 1.01 * MARGINAL_TABLE_RATIO * W}, mu, W, size) == "fails"
    assert trust_verdict({**near, "max_penetration": 1.01 * MARGINAL_PENETRATION_RATIO * size}, mu, W, size) == "fails"
    assert trust_verdict({**near, "rest_stable": False}, mu, W, size) == "fails"
    assert trust_verdict({**near, "error": "Newton"}, mu, W, size) == "fails"
    line = trust_warning({**near, "verdict": "marginal"})
    _one_line_with_advice(line)
    assert "Verdict: marginal" in line


def test_a_node_below_the_table_is_named_only_beyond_round_off():
    """A penetration deeper than PENETRATION_RTOL of the size is named in mm, with the advice to put
    every node on the table when only the supports touch it; round-off depth is not named."""
    size = 0.1
    deep = {**FINE, "ok": False, "max_penetration": 9.1e-3}
    line = trust_warning(deep, size=size)
    assert "9.1 mm below the table" in line and 'table = "nodes"' in line
    assert "below the table" not in (trust_warning({**deep, "max_penetration": 0.5 * PENETRATION_RTOL * size},
                                                   size=size) or "")
    nodes = trust_warning({**deep, "table": "nodes"}, size=size)
    assert "9.1 mm below the table" in nodes and 'table = "nodes"' not in nodes
