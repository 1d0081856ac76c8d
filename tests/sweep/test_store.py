"""The sweep store (fingerlift.sweep.store) written row by row: batches that never overwrite (a
resumed sweep keeps what it has), rows read back in placement and trial order with their values,
the placements already done, and the store's identity (another scenario or other options are
refused, naming the difference). The store under misuse (partial, locked, foreign databases):
test_store_hardening.py."""

from __future__ import annotations

import tomllib

import pytest
from rings import ring_toml

import fingerlift as fl
from fingerlift.errors import ScenarioError
from fingerlift.sweep.rows import Exclusion, SweepOptions, TrialRow, VerdictRow
from fingerlift.sweep.store import (close_store, finished_pairs, open_store, read_exclusions, read_meta, read_rows,
                                    read_verdicts, write_batch)

OPTIONS = SweepOptions(stride=4, trials=2)


def row(pair, trial, work):
    return TrialRow.of(pair, trial, planned=True, straight=False, work=work, goal=[0.1, 0.2, 0.3, 0.4],
                       straight_work=None, segments=2, iterations=9, min_margin=0.05, seconds=0.25)


@pytest.fixture()
def ring():
    return fl.Scenario.from_dict(tomllib.loads(ring_toml(mu=0.8)))


def test_batches_never_overwrite_and_rows_come_back_in_order(ring, tmp_path):
    path = tmp_path / "s.sqlite"
    conn = open_store(path, ring, OPTIONS)
    write_batch(conn, [row((4, 8), 1, 2e-3), row((0, 4), 0, 1e-3)], [Exclusion(0, 8, "support", "on a support")],
                [VerdictRow(0, 4, "planned", "rrt", "d")])
    write_batch(conn, [row((4, 8), 1, 9.0), row((0, 4), 1, 3e-3)], [Exclusion(0, 8, "contact", "again")],
                [VerdictRow(0, 4, "unknown", "certificate", "later")])
    assert finished_pairs(conn, OPTIONS.trials) == {(0, 8), (0, 4)}  # excluded, or every trial there
    close_store(conn)
    rows = read_rows(path)
    assert [(r["finger1"], r["finger2"], r["trial"]) for r in rows] == [(0, 4, 0), (0, 4, 1), (4, 8, 1)]
    assert rows[2]["work"] == 2e-3  # the first write of a row stays: a resumed sweep overwrites nothing
    assert {k: rows[0][k] for k in ("planned", "goal_1x", "goal_2y", "segments", "iterations", "seconds")} == \
        {"planned": 1, "goal_1x": 0.1, "goal_2y": 0.4, "segments": 2, "iterations": 9, "seconds": 0.25}
    assert [(e["rule"], e["reason"]) for e in read_exclusions(path)] == [("support", "on a support")]
    assert [(v["verdict"], v["detail"]) for v in read_verdicts(path)] == [("planned", "d")]
    meta = read_meta(path)
    assert meta["options"] == OPTIONS.to_dict() and fl.Scenario.from_dict(meta["scenario"]).name == ring.name


def test_a_store_reopens_only_for_its_own_scenario_and_options(ring, tmp_path):
    path = tmp_path / "s.sqlite"
    close_store(open_store(path, ring, OPTIONS))
    close_store(open_store(path, ring, OPTIONS))  # the same sweep resumes
    with pytest.raises(ScenarioError, match="trials"):
        open_store(path, ring, SweepOptions(stride=4, trials=3))
    other = ring.replace(grasp={"mu": 0.5})
    with pytest.raises(ScenarioError, match="mu"):
        open_store(path, other, OPTIONS)
    assert read_rows(path) == []  # nothing written by the refusals
