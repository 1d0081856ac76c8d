"""The sweep's ``verdicts`` table: one row per placement, never 'unreachable' where a trial planned."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from rings import ring_toml

import fingerlift as fl
from fingerlift.hollow.certify import UNREACHABLE, certify
from fingerlift.hollow.sweeper import HollowSweeper
from fingerlift.sweep import (
    SweepOptions,
    placements,
    read_exclusions,
    read_rows,
    read_verdicts,
    run_sweep,
)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    scenario = fl.Scenario.from_dict(tomllib.loads(ring_toml(seed=5, name="verdict-ring")))
    store = tmp_path_factory.mktemp("verdicts") / "s.sqlite"
    run_sweep(scenario, store, SweepOptions(stride=3, trials=2))
    return scenario, store


def test_one_verdict_per_placement(swept):
    scenario, store = swept
    verdicts = read_verdicts(store)
    assert sorted((v["finger1"], v["finger2"]) for v in verdicts) == sorted(placements(scenario, 3))
    excluded = {(e["finger1"], e["finger2"]): e["rule"] for e in read_exclusions(store)}
    planned = {(r["finger1"], r["finger2"]) for r in read_rows(store) if r["planned"]}
    for v in verdicts:
        pair = (v["finger1"], v["finger2"])
        if pair in excluded:
            assert (v["verdict"], v["found_by"]) == ("excluded", excluded[pair])
        elif pair in planned:
            assert v["verdict"] == "planned" and v["found_by"] in ("straight", "rrt")
        else:
            assert v["verdict"] in ("planned", "unreachable", "unreachable_within", "unknown")
            assert v["found_by"] == "certificate"
    kinds = {v["verdict"] for v in verdicts}
    assert {"planned", "unreachable", "excluded"} <= kinds  # the test can fail


def test_unreachable_verdicts_are_proofs(swept):
    """Each 'unreachable' row is the certifier's verdict on that placement (re-run here)."""
    scenario, store = swept
    sweeper = HollowSweeper(scenario)
    rows = [v for v in read_verdicts(store) if v["verdict"] == "unreachable"]
    for v in rows[:3]:
        space, goal, _ = sweeper.model((v["finger1"], v["finger2"]))
        assert certify(space, goal).verdict == UNREACHABLE
        assert "no path exists" in v["detail"]


def test_resume_keeps_verdicts(swept):
    scenario, store = swept
    before = read_verdicts(store)
    run_sweep(scenario, store, SweepOptions(stride=3, trials=2))
    assert read_verdicts(store) == before
    assert Path(store).exists()


def test_summary_and_report_count_the_verdicts(swept, tmp_path):
    """The summary line, summary.md and the map show planned / proven unreachable / unknown apart."""
    from fingerlift.sweep import summarize
    from fingerlift.sweep.report import _VERDICT_CODE, SweepData, _outcome, write_report

    _, store = swept
    counts = {}
    for v in read_verdicts(store):
        counts[v["verdict"]] = counts.get(v["verdict"], 0) + 1
    s = summarize(store)
    assert {k: s.verdicts.get(k, 0) for k in counts} == counts
    assert f"{counts.get('unreachable', 0)} proven unreachable" in s.text()
    write_report(store, tmp_path)
    md = (tmp_path / "summary.md").read_text()
    keys = ("planned", "unreachable", "unreachable_within", "unknown", "excluded")
    assert " / ".join(str(counts.get(k, 0)) for k in keys) in md
    data = SweepData(store)
    codes = {_outcome(st, data.verdicts.get((st.finger1, st.finger2))) for st in data.stats}
    assert _VERDICT_CODE["unreachable"] in codes  # drawn apart from "neither"


def test_proven_placements_skip_their_trials(swept):
    """A placement proven unreachable by the pre-pass has rows for every trial that plan nothing,
    record no iterations and no time, and carry the goals of the model; every other non-excluded
    placement's trials ran."""
    scenario, store = swept
    sweeper = HollowSweeper(scenario)
    verdicts = {(v["finger1"], v["finger2"]): v for v in read_verdicts(store)}
    by_pair = {}
    for r in read_rows(store):
        by_pair.setdefault((r["finger1"], r["finger2"]), []).append(r)
    skipped = [p for p, rows in by_pair.items() if any(r["iterations"] is None for r in rows)]
    assert skipped and len(skipped) < len(by_pair)  # the test can fail both ways
    for pair, rows in by_pair.items():
        if pair not in skipped:
            assert all(r["iterations"] is not None for r in rows)
            continue
        assert verdicts[pair]["verdict"] in ("unreachable", "unreachable_within")
        assert verdicts[pair]["found_by"] == "certificate"
        _space, goal, straight_goal = sweeper.model(pair)
        assert [r["trial"] for r in rows] == [0, 1]
        for r in rows:
            assert (r["planned"], r["straight"], r["segments"], r["min_margin"], r["seconds"]) == (0, 0, None, None, 0.0)
            assert r["iterations"] is None
            assert r["work"] == goal.work and r["straight_work"] == straight_goal.work
            assert [r[c] for c in ("goal_1x", "goal_1y", "goal_2x", "goal_2y")] == goal.psi.tolist()


def test_the_pre_pass_changes_no_verdict_and_no_outcome(swept, tmp_path, monkeypatch):
    """The same sweep with the pre-pass switched off runs every trial: every verdict is the same
    (the pre-pass continues into the same deterministic search), and every row too, but for the
    iterations the skipped trials did not spend."""
    from fingerlift.sweep import OUTCOME_COLUMNS

    scenario, store = swept
    monkeypatch.setattr(HollowSweeper, "prepass_applies", lambda self: False)
    other = tmp_path / "without.sqlite"
    run_sweep(scenario, other, SweepOptions(stride=3, trials=2))  # one worker: in this process
    key = lambda v: (v["finger1"], v["finger2"])
    strip = lambda v: (v["verdict"], v["found_by"])
    assert {key(v): strip(v) for v in read_verdicts(store)} == {key(v): strip(v) for v in read_verdicts(other)}
    cols = [c for c in OUTCOME_COLUMNS if c != "iterations"]
    row = lambda r: tuple(r[c] for c in cols)
    with_pre = sorted(read_rows(store), key=lambda r: (r["finger1"], r["finger2"], r["trial"]))
    without = sorted(read_rows(other), key=lambda r: (r["finger1"], r["finger2"], r["trial"]))
    assert [row(r) for r in with_pre] == [row(r) for r in without]
    skipped = [(a, b) for a, b in zip(with_pre, without) if a["iterations"] is None]
    assert skipped and all(b["iterations"] is not None and not b["planned"] for _, b in skipped)
    assert all(a["iterations"] == b["iterations"] for a, b in zip(with_pre, without) if a["iterations"] is not None)


def test_a_failing_pre_pass_leaves_the_trials_and_the_verdict_as_before(swept, monkeypatch):
    """A numerical failure of the certifier does not exclude the placement: its trials run, and its
    verdict is 'unknown' naming the failure (what the sweep did before it had a pre-pass)."""
    from fingerlift.hollow import certify

    scenario, store = swept
    pair = next((v["finger1"], v["finger2"]) for v in read_verdicts(store) if v["verdict"] == "unreachable")

    def broken(self, max_cells=None):
        raise ArithmeticError("broken on purpose")

    monkeypatch.setattr(certify.Certifier, "run", broken)
    sweeper = HollowSweeper(scenario)
    rows, excluded = sweeper.placement(pair, 2)
    assert excluded is None and len(rows) == 2 and all(r.iterations is not None and not r.planned for r in rows)
    from fingerlift.sweep.sweepers import run_batch  # the worker's handling of a failing verdict
    from fingerlift.sweep.rows import SweepTask, canonical_json

    result = run_batch(SweepTask(canonical_json(scenario.to_dict()), 2, (pair,)))
    assert result.exclusions == () and len(result.rows) == 2
    assert result.verdicts[0].verdict == "unknown" and "broken on purpose" in result.verdicts[0].detail
