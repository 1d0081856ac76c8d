"""Long runs, deselected by default: ``python -m pytest -m slow``."""

import pytest

import fingerlift as fl
from fingerlift.sweep import SweepOptions, read_rows, run_sweep, summarize

pytestmark = pytest.mark.slow


def test_planning_enlarges_the_ellipses_graspable_region(tmp_path, ellipse):
    """The whole map of docs/sweeps.md (every node, 5 trials, budget 200, about a minute): planning
    grasps more placements."""
    sc = ellipse.replace(planner={"max_iterations": 200})
    store = tmp_path / "ellipse.sqlite"
    run_sweep(sc, store, SweepOptions(stride=1, trials=5), workers=2, progress=False)
    rows = read_rows(store)
    planned = {(r["finger1"], r["finger2"]) for r in rows if r["planned"]}
    straight_to_goal = {(r["finger1"], r["finger2"]) for r in rows if r["straight"]}
    assert straight_to_goal <= planned  # a valid straight segment to the goal is itself a plan
    s = summarize(store)
    assert s.candidates == 7140 and s.complete == s.swept == s.candidates - sum(s.excluded.values())
    assert s.by_planning == len(planned) and s.by_straight_to_goal == len(straight_to_goal)
    assert s.by_planning > 1.15 * s.by_straight  # the paper's claim, measured: x1.18 in docs/sweeps.md
    # success is nearly all or nothing per placement (the paper's observation): few mixed placements
    per = {}
    for r in rows:
        per.setdefault((r["finger1"], r["finger2"]), []).append(r["planned"])
    mixed = sum(1 for v in per.values() if 0 < sum(v) < len(v))
    assert mixed < 0.05 * len(per)


def _number(text: str, pattern: str) -> int:
    import re

    m = re.search(pattern, text, flags=re.S)
    assert m, f"the page no longer says {pattern!r}"
    return int(m.group(1).replace(",", ""))


def _page(name: str, start: str, end: str) -> str:
    """The part of docs/NAME from ``start`` up to ``end``, where a page quotes a run's counts."""
    from conftest import ROOT

    text = (ROOT / "docs" / name).read_text(encoding="utf-8")
    return text[text.index(start):text.index(end)]


def test_the_sweeps_pages_whole_map_numbers(tmp_path, ellipse):
    """Every count docs/sweeps.md gives for the whole map, re-derived by its own command (hours on 2 cores: the certifier's global claim searches up to
    200,000 cells on each unknown placement; 8,964 s at low priority beside other work): they
    cannot drift from what the code computes."""
    from fingerlift.sweep.report import SweepData

    text = _page("sweeps.md", "## The whole map of the ellipse", "## Sampling in force coordinates")
    store = tmp_path / "ellipse.sqlite"
    run_sweep(ellipse.replace(planner={"max_iterations": 200}), store, SweepOptions(stride=1, trials=5), workers=2)
    s = summarize(store)
    data = SweepData(store)
    counts = [p.successes for p in data.stats]
    assert _number(text, r"of the ([\d,]+) placements") == s.candidates
    assert _number(text, r"([\d,]+) are excluded exactly") == sum(s.excluded.values())
    assert _number(text, r"\(([\d,]+) with\s+a finger on a support") == s.excluded["support"]
    assert _number(text, r"([\d,]+) with no valid lift-off state") == s.excluded["no-lift-off"]
    assert _number(text, r"([\d,]+) whose resting state is an\s+isolated point") == s.excluded["isolated-start"]
    assert _number(text, r"\*\*([\d,]+) are graspable by a planned path\*\*") == s.by_planning
    assert _number(text, r"\*\*([\d,]+) by a\s+straight squeeze\*\*") == s.by_straight
    assert _number(text, r"\(([\d,]+) if it must\s+reach the least-work goal\)") == s.by_straight_to_goal
    assert _number(text, r"([\d,]+) placements succeed in all\s+5 trials") == counts.count(5)
    assert _number(text, r"([\d,]+) in none") == counts.count(0)
    assert _number(text, r"([\d,]+) in some") == len(counts) - counts.count(5) - counts.count(0)
    v = s.verdicts
    assert _number(text, r"Verdicts: ([\d,]+) planned") == v.get("planned", 0)
    assert _number(text, r"\(([\d,]+) of them by the certifier's witness alone\)") == v.get("certificate_only", 0)
    assert _number(text, r"([\d,]+) proven\s+unreachable, [\d,]+ proven unreachable within") == v.get("unreachable", 0)
    assert _number(text, r"([\d,]+) proven\s+unreachable\s+within\s+a\s+range") == v.get("unreachable_within", 0)
    assert _number(text, r"within\s+a\s+range, ([\d,]+) unknown") == v.get("unknown", 0)
    assert _number(text, r"unknown, ([\d,]+) excluded") == v.get("excluded", 0)


def test_the_solids_pages_sweep_numbers(tmp_path):
    """Every count docs/solids.md gives for the graded solid's graspable regions, re-derived by its
    own command (every 2nd coarse node, 5 trials, budget 20; about 10 CPU minutes)."""
    from conftest import EXAMPLES

    text = _page("solids.md", "## Graspable regions of the solid", "![graspable placements of the solid")
    sc = fl.load_scenario(EXAMPLES / "ellipse_solid_area.toml").replace(planner={"max_iterations": 20})
    store = tmp_path / "solid.sqlite"
    run_sweep(sc, store, SweepOptions(stride=2, trials=5), workers=2)
    s = summarize(store)
    rows = read_rows(store)
    planned = {(r["finger1"], r["finger2"]) for r in rows if r["planned"]}
    no_rrt = {(r["finger1"], r["finger2"]) for r in rows if r["planned"] and r["iterations"] == 0}
    per = {}
    for r in rows:
        per.setdefault((r["finger1"], r["finger2"]), []).append(r["planned"])
    assert _number(text, r"of the ([\d,]+) placements") == s.candidates
    assert _number(text, r"([\d,]+) are excluded") == sum(s.excluded.values())
    assert _number(text, r"\(([\d,]+) where a fingertip cannot touch") == s.excluded.get("contact", 0)
    assert _number(text, r"([\d,]+) where no squeeze makes") == s.excluded.get("no-lift-off", 0)
    assert _number(text, r"\*\*([\d,]+) are graspable by\s+a\s+planned\s+path\*\*") == s.by_planning == len(planned)
    assert _number(text, r"([\d,]+) of them by the\s+squeeze-then-lift\s+path") == len(no_rrt)
    assert _number(text, r"\*\*([\d,]+) by a\s+straight squeeze\*\*") == s.by_straight
    assert _number(text, r"([\d,]+) placements succeed in all\s+5 trials") == sum(1 for v in per.values() if all(v))
    assert _number(text, r"([\d,]+) in none") == sum(1 for v in per.values() if not any(v))


def test_the_exact_mechanics_pages_linear_against_exact_counts(tmp_path, ellipse):
    """The four counts of docs/exact-mechanics.md's linear-against-exact comparison (stride 6, one
    trial, budget 200), re-derived by its own commands: about 30 minutes of the exact sweep on 2 cores."""
    import re

    from fingerlift.sweep.report import compare_stores

    text = _page("exact-mechanics.md", "## The whole map under both models", "![graspable under the linear and the exact")
    sc = ellipse.replace(planner={"max_iterations": 200})
    stores = {}
    for model in ("linear", "nonlinear"):
        stores[model] = tmp_path / f"{model}.sqlite"
        run_sweep(sc.replace(mechanics={"model": model}), stores[model], SweepOptions(stride=6, trials=1),
                  workers=2, progress=False)
    compare_stores(stores["linear"], stores["nonlinear"], tmp_path / "cmp")
    table = (tmp_path / "cmp" / "compare.md").read_text()

    def counted(row: str) -> int:
        return int(re.search(rf"\| {re.escape(row)} \| (\d+) \|", table).group(1))

    assert _number(text, r"Of the ([\d,]+) placements") == 190
    assert _number(text, r"placements, ([\d,]+) are graspable under both") == counted("graspable in both")
    assert _number(text, r"\*\*([\d,]+) are graspable under the linear model but fail") == \
        counted("graspable under the linear model only")
    assert _number(text, r"([\d,]+) are graspable\s+under the exact model only") == \
        counted("graspable under the exact (nonlinear) model only")
    assert _number(text, r"and ([\d,]+) under neither") == counted("graspable in neither")
