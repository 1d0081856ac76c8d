"""The sweep's ``verdicts`` table: one row per placement, never 'unreachable' where a trial planned."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

import fingerlift as fl
from fingerlift.hollow.certify import UNREACHABLE, certify
from fingerlift.sweep import (
    HollowSweeper,
    SweepOptions,
    placements,
    read_exclusions,
    read_rows,
    read_verdicts,
    run_sweep,
)

SMALL = """
name = "verdict-ring"
seed = 5
[object]
kind = "hollow"
shape = "ellipse"
width = 0.164
height = 0.118
nodes = 24
wall = 0.0018
depth = 0.012
[material]
young = 5e7
density = 1000
[grasp]
mu = 0.8
kappa = 0.9
fingers = [[-0.082, 0.059], [0.082, 0.059]]
[planner]
max_iterations = 30
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    scenario = fl.Scenario.from_dict(tomllib.loads(SMALL))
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
            assert v["verdict"] in ("planned", "unreachable", "unknown") and v["found_by"] == "certificate"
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
    assert " / ".join(str(counts.get(k, 0)) for k in ("planned", "unreachable", "unknown", "excluded")) in md
    data = SweepData(store)
    codes = {_outcome(st, data.verdicts.get((st.finger1, st.finger2))) for st in data.stats}
    assert _VERDICT_CODE["unreachable"] in codes  # drawn apart from "neither"
