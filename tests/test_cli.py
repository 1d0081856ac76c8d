"""The command line: plan, show, exit statuses, and what lands in the output directory."""

import json

import numpy as np
from conftest import EXAMPLES

from fingerlift.cli import main


def test_plan_writes_plan_json_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(out)]) == 0
    data = json.loads((out / "plan.json").read_text())
    for key in ("kind", "supports", "fingers", "mu", "kappa", "seed", "gravity_displacement", "feasible", "reason",
                "goal", "work", "rrt_path", "path", "straight"):
        assert key in data
    assert data["kind"] == "hollow" and data["feasible"] is True and data["reason"] is None
    assert len(data["gravity_displacement"]) == 120 and len(data["goal"]) == 4
    assert data["path"][0] == [0, 0, 0, 0] and data["path"][-1] == data["goal"] == data["rrt_path"][-1]
    assert data["straight"]["feasible"] is False and len(data["straight"]["first_violation"]) == 4
    for name in ("rest.png", "shapes.png", "paths.png", "margins.png", "replay.gif", "index.html"):
        assert (out / name).stat().st_size > 10_000
    assert "plan found" in capsys.readouterr().out


def test_plan_is_reproducible_on_disk(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert main(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(d), "--no-figures", "-q"]) == 0
    assert (a / "plan.json").read_bytes() == (b / "plan.json").read_bytes()


def test_infeasible_scenario_exits_1_with_a_reason(tmp_path, capsys):
    text = (EXAMPLES / "ellipse_hollow.toml").read_text().replace("mu = 0.8", "mu = 0.05")
    sc = tmp_path / "slippery.toml"
    sc.write_text(text)
    out = tmp_path / "out"
    assert main(["plan", str(sc), "--out", str(out), "--no-figures", "-q"]) == 1
    data = json.loads((out / "plan.json").read_text())
    assert data["feasible"] is False and "friction" in data["reason"] and data["goal"] is None
    assert "no plan" in capsys.readouterr().out


def test_show_writes_the_resting_state(tmp_path):
    out = tmp_path / "show"
    assert main(["show", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(out), "--magnify", "2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert abs(sum(summary["support_forces"]) - summary["weight"]) < 1e-9 * summary["weight"]
    assert summary["max_displacement"] == np.max(np.linalg.norm(summary["gravity_displacement"], axis=1))
    assert (out / "rest.png").stat().st_size > 10_000


def test_usage_errors_exit_2(tmp_path, capsys):
    assert main(["plan"]) == 2
    assert main(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(tmp_path), "--seed", "-3"]) == 2
    assert "--seed" in capsys.readouterr().err


def test_show_solid_writes_the_resting_state(tmp_path):
    out = tmp_path / "show"
    assert main(["show", str(EXAMPLES / "ellipse_solid.toml"), "--out", str(out), "--magnify", "5"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert abs(sum(s["table_forces"]) - s["weight"]) < 1e-9 * s["weight"]
    assert min(s["table_forces"]) >= 0 and len(s["table_nodes"]) >= 2
    assert len(s["gravity_displacement"]) == s["nodes"]
    assert (out / "rest.png").stat().st_size > 10_000


def test_an_unreachable_placement_exits_1_and_its_certificate_checks(tmp_path, capsys):
    """docs/verdicts.md's certificate example: plan says 'no path exists', certify writes a proof that
    the independent checker accepts."""
    sc = str(EXAMPLES / "certify" / "ellipse_unreachable.toml")
    assert main(["plan", sc, "--out", str(tmp_path / "p"), "--no-figures", "-q"]) == 1
    data = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert data["reason"].startswith("no path exists") and data["certificate"]["verdict"] == "unreachable"
    assert main(["certify", sc, "--out", str(tmp_path / "c")]) == 0
    assert main(["check-certificate", str(tmp_path / "c" / "certificate.json")]) == 0


# -- the smaller defects of issue 19 ------------------------------------------------------------
def test_an_interrupt_masked_by_a_clean_up_error_is_still_an_interrupt(tmp_path, capsys, monkeypatch):
    """Ctrl-C as the GIF starts once gave exit 3 (the GIF writer's clean-up raised IndexError while
    the KeyboardInterrupt unwound): it is exit 130 and "interrupted", and the output folder is untouched."""
    import fingerlift.output as output

    def gif_writer(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        finally:
            [].pop()  # IndexError: pop from empty list, with the interrupt as its context

    monkeypatch.setattr(output, "plan_and_write", gif_writer)
    from conftest import EXAMPLES

    rc = main(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err
    assert rc == 130 and "interrupted" in err and "internal error" not in err
    assert not (tmp_path / "out").exists()


def test_sweep_help_keeps_the_section_names_and_shows_no_bool_metavars(capsys):
    """The help text is plain text: "[planner]" and "[mechanics]" are not swallowed as markup,
    flags show no "<bool>", and the usage names the argument in capitals."""
    assert main(["sweep", "--help"]) == 0
    out = capsys.readouterr().out
    assert "[planner] max_iterations" in " ".join(out.split()) and "[mechanics] model" in " ".join(out.split())
    assert "<bool>" not in out and "SCENARIO" in out


def test_an_ompl_algorithm_with_the_rrt_backend_is_warned_about(tmp_path, capsys):
    """planner.algorithm names an OMPL planner; with the 'rrt' backend it was ignored silently: the
    command line now says so (one warning line), and the default says nothing."""
    import fingerlift as fl
    from conftest import hollow_dict

    sc = fl.Scenario.from_dict(hollow_dict(planner={"algorithm": "BITstar"}))
    assert "planner.algorithm = 'BITstar' is for backend = 'ompl' only" in sc.planner_warning()
    assert fl.Scenario.from_dict(hollow_dict()).planner_warning() is None
    assert fl.Scenario.from_dict(hollow_dict(planner={"algorithm": "BITstar", "backend": "ompl"})).planner_warning() is None
    path = tmp_path / "s.toml"
    path.write_text((EXAMPLES / "ellipse_hollow.toml").read_text() + '\n[planner]\nalgorithm = "BITstar"\n'
                    if "[planner]" not in (EXAMPLES / "ellipse_hollow.toml").read_text() else
                    (EXAMPLES / "ellipse_hollow.toml").read_text().replace("[planner]", '[planner]\nalgorithm = "BITstar"', 1))
    assert main(["show", str(path), "--out", str(tmp_path / "show")]) == 0
    assert "warning: planner.algorithm = 'BITstar'" in capsys.readouterr().err
