"""The report of a 2-D sweep (fingerlift.sweep.report) on stores written row by row (tests/sweep/
stores.py): each placement's outcome class in the matrix, the nodes' shares, the work saved, and
the comparison of two stores, every count known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from stores import ring, row, write_store

from fingerlift.errors import ScenarioError
from fingerlift.sweep import placements
from fingerlift.sweep.report import SweepData, compare_counts, graspable, outcome_matrix, work_saved
from fingerlift.sweep.rows import Exclusion, SweepOptions, VerdictRow

OPTIONS = SweepOptions(stride=4, trials=2)  # 6 candidate nodes, 15 placements


@pytest.fixture(scope="module")
def a(tmp_path_factory):
    """p0 planned and straight (saves 1 mJ of 3), p1 planned only, p2 straight only, p3 neither
    (no verdict), p4 neither but a certifier's witness, p5 neither and proven unreachable, p6 and
    p7 excluded (support, contact); the other 7 not swept."""
    sc = ring()
    p = placements(sc, OPTIONS.stride)
    rows = ([row(p[0], t, True, work=2e-3, straight_work=3e-3) for t in range(2)]
            + [row(p[1], t, t == 1) for t in range(2)]
            + [row(p[2], t, False, straight_work=4e-3) for t in range(2)]
            + [row(q, t, False) for q in p[3:6] for t in range(2)])
    verdicts = [VerdictRow(*p[4], "planned", "certificate", ""), VerdictRow(*p[5], "unreachable", "certificate", "")]
    excluded = [Exclusion(*p[6], "support", "x"), Exclusion(*p[7], "contact", "x")]
    path = write_store(tmp_path_factory.mktemp("a") / "a.sqlite", sc, OPTIONS, rows, excluded, verdicts)
    return SweepData(path), p


def test_each_placement_has_its_outcome_class_in_the_matrix(a):
    data, p = a
    M = outcome_matrix(data)
    index = {int(n): k for k, n in enumerate(data.nodes)}
    code = {q: int(M[index[q[0]], index[q[1]]]) for q in p}
    assert [code[q] for q in p[:8]] == [1, 2, 3, 4, 11, 12, 7, 8]
    assert all(code[q] == 10 for q in p[8:])  # not swept yet
    assert (M == M.T).all() and (np.diag(M) == 0).all()
    assert data.partial().startswith(f"the store is partial: {len(p) - 8} of {len(p)} placements not swept yet")


def test_node_shares_and_work_saved(a):
    data, p = a
    share = data.node_share()
    good = [q for q in p[:2]]  # planned by a trial: p0, p1
    expect = np.array([sum(n in q for q in good) for n in data.nodes]) / (len(data.nodes) - 1)
    np.testing.assert_allclose(share, expect, rtol=0)
    saved, ratio = work_saved(data)
    np.testing.assert_allclose(saved, [1e-3], rtol=1e-12)  # only p0 is graspable both ways
    np.testing.assert_allclose(ratio, [1 / 3], rtol=1e-12)


def test_two_stores_compared_placement_by_placement(a, tmp_path):
    data, p = a
    g = graspable(data)
    assert [g[q] for q in p[:8]] == [True, True, False, False, True, False, False, False]
    assert all(g[q] is None for q in p[8:])
    # b: p0, p2 planned; p1 fails; every other placement fails: swept, none unswept
    sc = ring()
    rows = [row(q, t, q in (p[0], p[2])) for q in p for t in range(2)]
    b = SweepData(write_store(tmp_path / "b.sqlite", sc, OPTIONS, rows))
    counts = compare_counts(data, b)
    # p0: both; p1, p4: a only; p2: b only; p3, p5, p6, p7: neither; p8..: unswept in a
    assert counts == {"both": 1, "a_only": 2, "b_only": 1, "neither": 4, "unswept": len(p) - 8}
    assert sum(counts.values()) == len(p)
    other = SweepData(write_store(tmp_path / "c.sqlite", sc, SweepOptions(stride=6, trials=2)))
    with pytest.raises(ScenarioError, match="different strides"):
        compare_counts(data, other)
