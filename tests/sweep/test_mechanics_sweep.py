"""Sweeps under exact mechanics (``fingerlift sweep --mechanics``) and the comparison of two maps
(``fingerlift report --compare``, :func:`fingerlift.sweep.report.compare_stores`)."""

from __future__ import annotations

import shutil
import sqlite3

import pytest

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.hollow.certify import not_certifiable_reason
from fingerlift.scenario import load_scenario
from fingerlift.sweep import placement_scenario, placements, read_exclusions, read_meta, read_rows, trial_seed
from fingerlift.sweep.report import SweepData, compare_counts, compare_stores
from fingerlift.sweep.store import read_verdicts
from rings import ring_toml

# A 24-node ring (the paper's ellipse, coarsely meshed); stride 4 gives 15 placements
SMALL = ring_toml(mu=0.8)  # the sweep tests' 24-node ring (rings.py)
ARGS = ["--stride", "4", "--trials", "1", "--quiet"]


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """The same ring swept through the CLI under the linear and under the exact model."""
    d = tmp_path_factory.mktemp("mech")
    toml = d / "small.toml"
    toml.write_text(SMALL)
    lin, nl = d / "lin.sqlite", d / "nl.sqlite"
    assert main(["sweep", str(toml), "--out", str(lin), *ARGS]) == 0
    assert main(["sweep", str(toml), "--out", str(nl), "--mechanics", "nonlinear", *ARGS]) == 0
    return toml, lin, nl


def test_cli_option_sets_the_model(stores):
    toml, lin, nl = stores
    assert read_meta(nl)["scenario"]["mechanics"]["model"] == "nonlinear"
    # the default mechanics is left out of the store's identity (stores made before it stay valid)
    assert read_meta(lin)["scenario"].get("mechanics", {"model": "linear"})["model"] == "linear"


def test_bad_mechanics_exits_2(tmp_path, capsys):
    toml = tmp_path / "small.toml"
    toml.write_text(SMALL)
    assert main(["sweep", str(toml), "--out", str(tmp_path / "s.sqlite"), "--mechanics", "exact", *ARGS]) == 2
    assert "--mechanics" in capsys.readouterr().err
    assert not (tmp_path / "s.sqlite").exists()


def test_rows_are_the_exact_plans(stores):
    """Re-plan a planned and an unplanned placement with fl.plan on the placement's own scenario."""
    toml, _, nl = stores
    sc = load_scenario(toml).replace(mechanics={"model": "nonlinear"})
    rows = {(r["finger1"], r["finger2"]): r for r in read_rows(nl)}
    planned = [p for p, r in rows.items() if r["planned"]]
    failed = [p for p, r in rows.items() if not r["planned"]]
    assert planned and failed  # the check below sees both outcomes
    for pair in (planned[0], failed[0]):
        result = fl.plan(placement_scenario(sc, pair), trial_seed(sc, pair, 0), do_replay=False, certify=False)
        straight = result.straight is not None and bool(result.straight.valid)
        assert (rows[pair]["planned"], rows[pair]["straight"]) == (int(result.feasible), int(straight))


def test_no_linear_exclusion_in_a_nonlinear_store(stores):
    toml, lin, nl = stores
    assert {e["rule"] for e in read_exclusions(lin)} - {"support"}  # the linear rules do exclude here
    assert {e["rule"] for e in read_exclusions(nl)} == {"support"}
    sc = load_scenario(toml).replace(mechanics={"model": "nonlinear"})
    rows = {(r["finger1"], r["finger2"]): r for r in read_rows(nl)}
    for v in read_verdicts(nl):
        pair = (v["finger1"], v["finger2"])
        if v["verdict"] == "excluded":
            assert v["found_by"] == "support" and pair not in rows
        elif rows[pair]["planned"]:
            assert v["verdict"] == "planned" and v["found_by"] == ("straight" if rows[pair]["straight"] else "rrt")
        else:
            assert (v["verdict"], v["detail"]) == ("unknown", not_certifiable_reason(sc))


def test_comparison_counts_add_up(stores, tmp_path):
    toml, lin, nl = stores
    out = tmp_path / "cmp"
    assert main(["report", str(lin), "--out", str(out), "--no-csv", "--compare", str(nl)]) == 0
    assert (out / "compare.png").stat().st_size > 0 and (out / "placements.png").exists()

    def good(store):  # independently: a trial planned it, or its verdict is 'planned'
        return ({(r["finger1"], r["finger2"]) for r in read_rows(store) if r["planned"]}
                | {(v["finger1"], v["finger2"]) for v in read_verdicts(store) if v["verdict"] == "planned"})

    a, b = good(lin), good(nl)
    every = set(placements(load_scenario(toml), 4))
    expected = [len(a & b), len(a - b), len(b - a), len(every - a - b)]
    assert sum(expected) == len(every) == 15
    counts = [int(line.rsplit("|", 2)[1]) for line in (out / "compare.md").read_text().splitlines()
              if line.startswith("| graspable")]
    assert counts == expected
    # the library function writes the same into an existing folder
    files = compare_stores(lin, nl, tmp_path / "again")
    assert [f.name for f in files] == ["compare.png", "compare.md"]
    assert (tmp_path / "again" / "compare.md").read_text() == (out / "compare.md").read_text()


def test_a_placement_not_swept_is_its_own_class(stores, tmp_path):
    """A partial store: the placement it has not reached is neither graspable nor not."""
    _, lin, nl = stores
    partial = tmp_path / "partial.sqlite"
    shutil.copy(nl, partial)
    pair = next((r["finger1"], r["finger2"]) for r in read_rows(nl))
    with sqlite3.connect(partial) as conn:
        for table in ("results", "excluded", "verdicts"):
            conn.execute(f"DELETE FROM {table} WHERE finger1 = ? AND finger2 = ?", pair)
    full, part = compare_counts(SweepData(lin), SweepData(nl)), compare_counts(SweepData(lin), SweepData(partial))
    assert full["unswept"] == 0 and part["unswept"] == 1
    assert sum(part.values()) == sum(full.values()) == 15


def test_compare_refuses_another_stride(stores, tmp_path):
    toml, lin, _ = stores
    other = tmp_path / "s3.sqlite"
    assert main(["sweep", str(toml), "--out", str(other), "--stride", "6", "--trials", "1", "--quiet"]) == 0
    assert main(["report", str(lin), "--out", str(tmp_path / "r"), "--compare", str(other)]) == 2
    assert not (tmp_path / "r").exists()


def test_summary_counts_the_exact_straight_squeeze_in_a_nonlinear_store(stores):
    """In a nonlinear store the rows' straight_work is the linear model's: the summary counts the
    exact straight squeeze to the exact goal instead, and no work saved."""
    from fingerlift.sweep import placement_stats, summarize

    _, lin, nl = stores
    s = summarize(nl)
    assert s.mechanics == "nonlinear" and s.median_saved is None
    assert s.by_straight == s.by_straight_to_goal == sum(st.straight for st in placement_stats(read_rows(nl)))
    assert "the exact straight squeeze to the exact goal" in s.text()
    assert "exact straight squeeze" not in summarize(lin).text() and summarize(lin).mechanics == "linear"
