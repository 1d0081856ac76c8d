"""Long runs, deselected by default: ``python -m pytest -m slow``."""

import pytest

from fingerlift.sweep import SweepOptions, read_rows, run_sweep, summarize

pytestmark = pytest.mark.slow


def test_planning_enlarges_the_ellipses_graspable_region(tmp_path, ellipse):
    """The README's map (every node, 5 trials, budget 200, about a minute): planning grasps more placements."""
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
    assert s.by_planning > 1.15 * s.by_straight  # the paper's claim, measured: x1.18 in the README
    # success is nearly all or nothing per placement (the paper's observation): few mixed placements
    per = {}
    for r in rows:
        per.setdefault((r["finger1"], r["finger2"]), []).append(r["planned"])
    mixed = sum(1 for v in per.values() if 0 < sum(v) < len(v))
    assert mixed < 0.05 * len(per)
