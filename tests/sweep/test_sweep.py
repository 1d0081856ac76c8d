"""Sweeps over finger placements: determinism, resumability, refusal, Dask, reports (fingerlift.sweep)."""

from __future__ import annotations

import itertools
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rings import ARGS, OPTIONS, ring_toml

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.errors import ScenarioError
from fingerlift.hollow.margins import path_min_margin, start_is_isolated
from fingerlift.hollow.sweeper import HollowSweeper
from fingerlift.plan import plan
from fingerlift.sweep import (
    OUTCOME_COLUMNS,
    iter_results,
    placement_scenario,
    placements,
    read_exclusions,
    read_meta,
    read_rows,
    run_sweep,
    summarize,
    trial_seed,
)
from fingerlift.sweep.report import write_report


def outcomes(store) -> list[tuple]:
    return [tuple(r[c] for c in OUTCOME_COLUMNS) for r in read_rows(store)]


def exclusions(store) -> list[tuple]:
    return [tuple(e.values()) for e in read_exclusions(store)]


@pytest.fixture(scope="module")
def toml(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sweep") / "small.toml"
    path.write_text(ring_toml(mu=0.8))
    return path


@pytest.fixture(scope="module")
def scenario(toml):
    return fl.load_scenario(toml)


@pytest.fixture(scope="module")
def clean(scenario, tmp_path_factory) -> Path:
    """The reference store: one worker, one uninterrupted run."""
    store = tmp_path_factory.mktemp("clean") / "clean.sqlite"
    run_sweep(scenario, store, OPTIONS, workers=1)
    return store


def test_placements_and_exclusions(scenario, clean):
    pairs = placements(scenario, 2)
    assert pairs == list(itertools.combinations(range(0, 24, 2), 2))
    ex = read_exclusions(clean)
    rows = read_rows(clean)
    support = {(e["finger1"], e["finger2"]) for e in ex if e["rule"] == "support"}
    assert support == {p for p in pairs if set(p) & set(scenario.support_nodes)}
    assert {e["rule"] for e in ex} == {"support", "no-lift-off", "isolated-start"}
    swept = {(r["finger1"], r["finger2"]) for r in rows}
    assert swept | {(e["finger1"], e["finger2"]) for e in ex} == set(pairs)
    assert not swept & {(e["finger1"], e["finger2"]) for e in ex}
    assert len(rows) == 2 * len(swept)
    assert all(r["work"] is not None for r in rows)  # excluded placements are those without a goal
    s = summarize(clean)
    assert s.complete == s.swept == len(swept) and 0 < s.by_straight <= s.by_planning
    meta = read_meta(clean)
    assert meta["options"] == {"stride": 2, "trials": 2} and meta["fingerlift_version"] == fl.__version__


def test_exclusions_are_exact(scenario, clean):
    """No-lift-off pairs have no goal; from an isolated start the planner never adds a state."""
    sweeper = HollowSweeper(scenario)
    ex = read_exclusions(clean)
    for e in ex:
        pair = (e["finger1"], e["finger2"])
        if e["rule"] == "no-lift-off":
            assert not sweeper.model(pair)[1].feasible
        elif e["rule"] == "isolated-start":
            p = plan(placement_scenario(scenario, pair), trial_seed(scenario, pair, 0), do_replay=False)
            assert p.goal.feasible and not p.feasible and not p.straight.valid and p.path.tree_size == 1
    for r in read_rows(clean)[::2]:  # a swept placement with a straight squeeze is not isolated
        space = sweeper.model((r["finger1"], r["finger2"]))[0]
        assert not (r["straight"] and start_is_isolated(space))


def test_rows_agree_with_plan(scenario, clean):
    """Every row is what a single plan() with the trial's seed and no shared model gives (the RRT's
    own outcome: a trial row is not certified). A trial skipped because the pre-pass proved the
    placement unreachable records no iterations, and the RRT indeed fails there."""
    from fingerlift.sweep import read_verdicts

    rows = read_rows(clean)
    verdicts = {(v["finger1"], v["finger2"]): v["verdict"] for v in read_verdicts(clean)}
    skipped = [r for r in rows if r["iterations"] is None]
    ran = [r for r in rows if r["iterations"] is not None]
    assert skipped and ran  # the test can fail both ways
    for r in ran[:: max(1, len(ran) // 10)] + skipped[:: max(1, len(skipped) // 4)]:
        pair = (r["finger1"], r["finger2"])
        p = plan(placement_scenario(scenario, pair), trial_seed(scenario, pair, r["trial"]), do_replay=False,
                 certify=False)
        assert r["planned"] == int(p.feasible) and r["straight"] == int(p.straight.valid)
        assert r["work"] == p.goal.work and r["straight_work"] == p.straight_goal.work
        assert [r[c] for c in ("goal_1x", "goal_1y", "goal_2x", "goal_2y")] == p.goal.psi.tolist()
        assert r["segments"] == (len(p.path.path) - 1 if p.feasible else None)
        if r["iterations"] is None:
            assert verdicts[pair] in ("unreachable", "unreachable_within") and r["seconds"] == 0.0 and r["min_margin"] is None
        else:
            assert r["iterations"] == p.path.iterations


def test_min_margin_is_exact(scenario, clean):
    """The closed-form least cone margin equals a dense sampling of the path (and never exceeds it)."""
    sweeper = HollowSweeper(scenario)
    t = np.concatenate([np.logspace(-9, -3, 100), np.linspace(0.0, 1.0, 4001)[1:]])  # dense near rest, too
    done = [r for r in read_rows(clean) if r["planned"]][:4]
    assert done
    for r in done:
        pair = (r["finger1"], r["finger2"])
        space, goal, straight = sweeper.model(pair)
        p = plan(placement_scenario(scenario, pair), trial_seed(scenario, pair, r["trial"]), do_replay=False,
                 space=space, goals=(goal, straight))
        for path in (p.path.path, np.vstack([p.path.path[:-1], 0.5 * (p.path.path[-2] + p.path.path[-1])])):
            dense = min(space.cone_margin(a + t[:, None] * (b - a)).min() for a, b in zip(path[:-1], path[1:]))
            exact = path_min_margin(space, path)
            assert exact <= dense + 1e-12 and dense - exact < 1e-6
        assert r["min_margin"] == path_min_margin(space, p.path.path)


def test_two_workers_identical(scenario, clean, tmp_path):
    store = tmp_path / "two.sqlite"
    run_sweep(scenario, store, OPTIONS, workers=2, batch_size=3)
    assert outcomes(store) == outcomes(clean) and exclusions(store) == exclusions(clean)


def _count(store: Path) -> int:
    try:
        with sqlite3.connect(store, timeout=5) as conn:
            return conn.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet
        return 0


def test_kill_and_resume(toml, clean, tmp_path):
    """SIGKILL a running `fingerlift sweep`, rerun it: the same rows, no damage; its workers leave."""
    psutil = pytest.importorskip("psutil")
    store = tmp_path / "killed.sqlite"
    cmd = [sys.executable, "-m", "fingerlift.cli", "sweep", str(toml), "--out", str(store), *ARGS, "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    workers = []
    try:
        deadline = time.monotonic() + 60
        while _count(store) == 0 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        workers = psutil.Process(proc.pid).children(recursive=True)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        _, alive = psutil.wait_procs(workers, timeout=10)
        for p in alive:
            p.kill()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    assert workers and not alive, "workers outlived the killed sweep"
    partial = _count(store)
    assert 0 < partial < len(read_rows(clean)), "the sweep was not interrupted mid-way"
    with sqlite3.connect(store) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert main(["sweep", str(toml), "--out", str(store), *ARGS, "--workers", "1"]) == 0  # workers may change
    with sqlite3.connect(store) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        total, distinct = conn.execute("SELECT COUNT(*), COUNT(DISTINCT finger1 || ',' || finger2 || ',' || trial) "
                                       "FROM results").fetchone()
    assert total == distinct
    assert outcomes(store) == outcomes(clean) and exclusions(store) == exclusions(clean)
    rows = outcomes(store)
    assert main(["sweep", str(toml), "--out", str(store), *ARGS]) == 0  # nothing left to do
    assert outcomes(store) == rows


def test_changed_scenario_or_options_refused(toml, clean, tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text(ring_toml(mu=0.7))
    before = outcomes(clean)
    assert main(["sweep", str(other), "--out", str(clean), *ARGS]) == 2
    err = capsys.readouterr().err
    assert str(clean) in err and "grasp.mu" in err and "Traceback" not in err
    assert main(["sweep", str(toml), "--out", str(clean), "--stride", "2", "--trials", "3", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(clean) in err and "trials" in err
    assert outcomes(clean) == before


def test_not_a_store_refused(toml, tmp_path, capsys):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database")
    assert main(["sweep", str(toml), "--out", str(junk), *ARGS]) == 2
    assert str(junk) in capsys.readouterr().err
    with pytest.raises(ScenarioError, match="no such sweep store"):
        read_rows(tmp_path / "missing.sqlite")


def test_dask_missing_is_a_clear_error(scenario, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # makes `import distributed` fail
    with pytest.raises(ScenarioError, match="fingerlift\\[dask\\]"):
        iter_results(scenario, [(2, 14)], 1, scheduler="tcp://127.0.0.1:1")


def test_dask_cluster_identical(scenario, clean, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        store = tmp_path / "dask.sqlite"
        run_sweep(scenario, store, OPTIONS, scheduler=cluster.scheduler_address)
    assert outcomes(store) == outcomes(clean) and exclusions(store) == exclusions(clean)


def test_report(clean, tmp_path):
    out = tmp_path / "report"
    files = write_report(clean, out)
    assert {f.name for f in files} == {"placements.png", "success_rate.png", "work_saved.png", "summary.md",
                                       "rows.csv", "excluded.csv", "index.html"}
    assert all(f.stat().st_size > 0 for f in files)
    s = summarize(clean)
    text = (out / "summary.md").read_text()
    assert f"| graspable by planning (any of 2 trials) | {s.by_planning} |" in text
    assert len((out / "rows.csv").read_text().splitlines()) == 1 + len(read_rows(clean))
    assert main(["report", str(tmp_path / "missing.sqlite"), "--out", str(tmp_path / "r2")]) == 2
    assert not (tmp_path / "r2").exists()
