"""docs/tutorial.md runs as written: every file it shows is saved, every ``$`` command is run in
order in a fresh folder, and each prints what the page shows (tests/doc_commands.py)."""

from __future__ import annotations

import pytest
from conftest import ROOT
from doc_commands import prepare, run_steps, steps

PAGE = ROOT / "docs" / "tutorial.md"
#: the section from which on the tutorial re-plans under exact mechanics (about 35 s of CPU more)
EXACT_SECTION = "6. When the plan would slip: plan under exact mechanics"


def test_the_tutorial_shows_a_whole_run():
    """The page saves a scenario, shows, plans, reads, sweeps and re-plans, in that order, and the
    pasted output of every command is there to compare."""
    page = steps(PAGE)
    runs = [s.target.split()[:2] for s in page if s.kind == "run"]
    assert page[0].kind == "write" and page[0].target.endswith(".toml")
    for command in (["fingerlift", "show"], ["fingerlift", "plan"], ["fingerlift", "sweep"], ["fingerlift", "report"]):
        assert command in runs, command
    assert all(s.text and s.text.strip() for s in page if s.kind == "run"), "a command without its output"
    assert any(s.section == EXACT_SECTION for s in page)


def test_the_tutorial_up_to_the_sweep_runs_as_written(tmp_path):
    """Sections 1 to 5 (write the file, show, plan, read, sweep, report): about 30 s of CPU."""
    page = steps(PAGE)
    first_exact = next(k for k, s in enumerate(page) if s.section == EXACT_SECTION)
    run_steps(page[:first_exact], prepare(tmp_path))


@pytest.mark.slow
def test_the_whole_tutorial_runs_as_written(tmp_path):
    """All of it, with the plan under exact mechanics (about a minute of CPU more)."""
    run_steps(steps(PAGE), prepare(tmp_path))


def test_the_comparison_catches_a_changed_result(tmp_path):
    """Round-off in the last printed digit passes; a changed count, number or word does not."""
    from doc_commands import SHOWN_ROOT, differences

    pasted = "plan found: goal work 3.179e-05 J, 1 turn(s); sag (mm) 1.17; in 4.5 s\n"
    assert not differences(pasted, "plan found: goal work 3.180e-05 J, 1 turn(s); sag (mm) 1.18; in 20.9 s\n", tmp_path)
    for changed in ("plan found: goal work 3.4e-05 J, 1 turn(s); sag (mm) 1.17; in 4.5 s",
                    "plan found: goal work 3.179e-05 J, 2 turn(s); sag (mm) 1.17; in 4.5 s",
                    "plan found: goal work 3.179e-05 J, 1 turn(s); sag (mm) 1.20; in 4.5 s",
                    "no plan: goal work 3.179e-05 J, 1 turn(s); sag (mm) 1.17; in 4.5 s",
                    pasted + "warning: the fingers slip"):
        assert differences(pasted, changed, tmp_path), changed
    assert not differences(f"{SHOWN_ROOT}/out/rest.png", f"{tmp_path}/out/rest.png", tmp_path)
