"""The one-line trust warning of plan.json's ``nonlinear`` report (fingerlift.planning.trust)."""

from fingerlift.planning.trust import SAG_RATIO_LIMIT, trust_warning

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
