"""Statistics of a sweep store (fingerlift.sweep.stats) on a store written row by row here, whose
counts are known by construction: per placement (successes, rate, graspable by planning and by a
straight squeeze, the work saved) and over the map (the summary and its line of text)."""

from __future__ import annotations

import numpy as np
import pytest
from stores import ring, row, write_store

from fingerlift.sweep import placements
from fingerlift.sweep.rows import Exclusion, SweepOptions, VerdictRow
from fingerlift.sweep.stats import PlacementStats, placement_stats, summarize
from fingerlift.sweep.store import read_rows

OPTIONS = SweepOptions(stride=4, trials=3)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """p0: 2 of 3 plan, a straight squeeze lifts at more work (saves 1 mJ); p1: nothing lifts;
    p2: 2 of 3 plan, trial 1's straight motion to its goal lifts (a solid's row: no straight_work);
    p3: 2 trials of 3 (incomplete), both plan, the straight squeeze's work equal to the goal's
    but for round-off (saves 0); p4, p5 excluded by the support rule, p6 by contact."""
    scenario = ring()
    every = placements(scenario, OPTIONS.stride)
    p = every[:7]
    rows = ([row(p[0], t, t < 2, False, 2e-3, 3e-3) for t in range(3)]
            + [row(p[1], t, False, False, 2e-3, None) for t in range(3)]
            + [row(p[2], t, t > 0, t == 1, 1e-3, None) for t in range(3)]
            + [row(p[3], t, True, False, 2e-3, 2e-3 * (1 + 1e-12)) for t in range(2)])
    excluded = [Exclusion(*p[4], "support", "x"), Exclusion(*p[5], "support", "x"), Exclusion(*p[6], "contact", "x")]
    verdicts = [VerdictRow(*p[0], "planned", "rrt", ""), VerdictRow(*p[1], "unknown", "certificate", ""),
                VerdictRow(*p[2], "planned", "certificate", ""), VerdictRow(*p[4], "excluded", "support", "x")]
    path = write_store(tmp_path_factory.mktemp("stats") / "s.sqlite", scenario, OPTIONS, rows, excluded, verdicts)
    return path, p, len(every)


def test_placement_statistics_sum_up_each_placements_trials(store):
    path, p, _ = store
    stats = {(s.finger1, s.finger2): s for s in placement_stats(read_rows(path))}
    assert sorted(stats) == sorted(p[:4])
    s0, s1, s2, s3 = (stats[q] for q in p[:4])
    assert (s0.trials, s0.successes, s0.rate) == (3, 2, pytest.approx(2 / 3))
    assert s0.by_planning and s0.by_straight and s0.saved == pytest.approx(1e-3, rel=1e-12)
    assert not s1.by_planning and not s1.by_straight and s1.saved is None
    assert s2.by_planning and s2.straight and s2.by_straight and s2.saved is None  # no straight-squeeze goal
    assert s3.trials == 2 and s3.saved == 0.0  # a difference of 1e-12 of the work is round-off
    beyond = PlacementStats(0, 1, 1, 1, False, 2e-3, 2e-3 * (1 + 1e-6))
    assert beyond.saved == pytest.approx(2e-9, rel=1e-6)  # 1e-6 of the work is not


def test_the_summary_counts_the_map(store):
    path, _, total = store
    s = summarize(path)
    assert (s.stride, s.trials, s.candidates) == (OPTIONS.stride, OPTIONS.trials, total)
    assert s.excluded == {"support": 2, "contact": 1}
    assert (s.swept, s.complete) == (4, 3)
    assert (s.by_planning, s.by_straight, s.by_straight_to_goal) == (3, 3, 1)  # p0, p2, p3; p0, p2, p3; p2
    assert s.median_saved == pytest.approx(np.median([1e-3, 0.0]))
    assert s.verdicts == {"planned": 2, "unknown": 1, "excluded": 1, "certificate_only": 1}
    assert s.enlargement == 1.0 and s.mechanics == "linear" and s.points is None
    line = s.text()
    assert f"{total} placements (stride 4), excluded 3 (1 contact, 2 support); 3/4 swept placements complete" in line
    assert "graspable by planning 3, by straight squeeze 3 (x1)" in line
    assert "2 planned (1 by the certifier only), 0 proven unreachable" in line
