"""The exact-mechanics column of linear sweeps (verdicts.exact_ok, fingerlift.sweep.exact_column)."""

from __future__ import annotations

import sqlite3

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.hollow.exact import nonlinear_report
from fingerlift.sweep import (
    SweepOptions,
    placement_scenario,
    read_rows,
    read_verdicts,
    run_sweep,
    summarize,
    trial_seed,
)

from rings import ring_toml

SMALL = ring_toml(mu=0.8)  # the sweep tests' 24-node ring (rings.py)
OPTIONS = SweepOptions(stride=4, trials=2)

# the verdicts table as stores made before the column wrote it
OLD_VERDICTS = ("CREATE TABLE verdicts (finger1 INTEGER NOT NULL, finger2 INTEGER NOT NULL, verdict TEXT NOT NULL, "
                "found_by TEXT NOT NULL, detail TEXT NOT NULL, UNIQUE (finger1, finger2))")


def test_old_store_opens_and_the_column_is_filled_on_request(tmp_path):
    sc = fl.Scenario.from_dict(__import__("tomllib").loads(SMALL))
    store = tmp_path / "old.sqlite"
    with sqlite3.connect(store) as conn:
        conn.execute(OLD_VERDICTS)
    run_sweep(sc, store, OPTIONS)
    before = read_verdicts(store)
    assert before and all(v["exact_ok"] is None for v in before)  # an old store reads, the column NULL
    assert "exact check" not in summarize(store).text()
    run_sweep(sc, store, OPTIONS, exact_check=True)  # a resume that only fills the column
    after = read_verdicts(store)
    assert [{k: v for k, v in r.items() if k != "exact_ok"} for r in after] == [
        {k: v for k, v in r.items() if k != "exact_ok"} for r in before]  # nothing else changed
    planned = [v for v in after if v["verdict"] == "planned"]
    assert planned and all(v["exact_ok"] in (0, 1) for v in planned)
    assert all(v["exact_ok"] is None for v in after if v["verdict"] != "planned")
    s = summarize(store)
    assert s.exact_checked == len(planned) and s.exact_ok == sum(v["exact_ok"] for v in planned)
    assert f"exact check: {s.exact_ok} of {len(planned)} checked plans hold" in s.text()
    # independently: the first planned trial's plan, planned alone and checked under exact mechanics
    rows = read_rows(store)
    v = planned[0]
    pair = (v["finger1"], v["finger2"])
    trial = min([r["trial"] for r in rows if (r["finger1"], r["finger2"]) == pair and r["planned"]], default=0)
    p = fl.plan(placement_scenario(sc, pair), trial_seed(sc, pair, trial), do_replay=False)
    assert p.feasible
    ok = nonlinear_report(p.scenario.build_object(), p.space, p.path.path)["ok"]
    assert v["exact_ok"] == int(ok)


def test_exact_check_is_refused_where_it_does_not_apply(tmp_path):
    toml = tmp_path / "small.toml"
    toml.write_text(SMALL)
    out = tmp_path / "nl.sqlite"
    assert main(["sweep", str(toml), "--out", str(out), "--stride", "4", "--trials", "1", "--quiet",
                 "--mechanics", "nonlinear", "--exact-check"]) == 2
    assert not out.exists()
