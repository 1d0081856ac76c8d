"""Long runs, deselected by default: ``python -m pytest -m slow``."""

import pytest

from fingerlift.sweep import SweepOptions, read_rows, run_sweep, summarize

pytestmark = pytest.mark.slow


def test_planning_enlarges_the_ellipses_graspable_region(tmp_path, ellipse):
    """The README's sweep (every 6th node, 5 trials, budget 1,000): planning grasps more placements."""
    sc = ellipse.replace(planner={"max_iterations": 1000})
    store = tmp_path / "ellipse.sqlite"
    run_sweep(sc, store, SweepOptions(stride=6, trials=5), workers=2, progress=False)
    rows = read_rows(store)
    planned = {(r["finger1"], r["finger2"]) for r in rows if r["planned"]}
    straight_to_goal = {(r["finger1"], r["finger2"]) for r in rows if r["straight"]}
    assert straight_to_goal <= planned  # a valid straight segment to the goal is itself a plan
    s = summarize(store)
    assert s.complete == s.swept == s.candidates - sum(s.excluded.values())
    assert s.by_planning == len(planned) and s.by_straight_to_goal == len(straight_to_goal)
    assert s.by_planning > 1.15 * s.by_straight  # the paper's claim, measured: x1.24 in the README
