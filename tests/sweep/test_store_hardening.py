"""The sweep store under misuse: partial stores reported as partial, read-only reports, one writer
at a time, and a resume that plans only what is missing.

The resume test pins a mutation gap (tried by hand: resuming with every placement instead of the
missing ones fails it); the seed test beside it is in tests/hollow/test_hollow_sweeper.py.
"""

from __future__ import annotations

import json

import os
import shutil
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
import fingerlift.sweep.executors as executors
from fingerlift.cli import main
from fingerlift.output import MARKER
from fingerlift.sweep import read_rows, run_sweep
from fingerlift.sweep.store import open_store

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def toml(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("hard") / "small.toml"
    path.write_text(ring_toml(mu=0.8))
    return path


@pytest.fixture(scope="module")
def scenario(toml):
    return fl.load_scenario(toml)


@pytest.fixture(scope="module")
def full(scenario, tmp_path_factory) -> Path:
    store = tmp_path_factory.mktemp("full") / "full.sqlite"
    run_sweep(scenario, store, OPTIONS)
    return store


def files_of(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def partial_copy(full: Path, folder: Path, drop: int = 5) -> tuple[Path, list]:
    """A copy of ``full`` without the rows of ``drop`` planned placements and one trial of another."""
    store = folder / "partial.sqlite"
    shutil.copy(full, store)
    with sqlite3.connect(store) as conn:
        pairs = conn.execute("SELECT DISTINCT finger1, finger2 FROM results ORDER BY finger1, finger2").fetchall()
        gone = pairs[:drop]
        for i, j in gone:
            conn.execute("DELETE FROM results WHERE finger1 = ? AND finger2 = ?", (i, j))
        i, j = pairs[drop]
        conn.execute("DELETE FROM results WHERE finger1 = ? AND finger2 = ? AND trial = 1", (i, j))
    conn.close()
    return store, [tuple(p) for p in gone]


def test_a_partial_store_is_reported_as_partial(full, tmp_path, capsys):
    store, gone = partial_copy(full, tmp_path)
    before = files_of(tmp_path)
    out = tmp_path / "report"
    assert main(["report", str(store), "--out", str(out), "--no-csv"]) == 0
    err = capsys.readouterr().err
    assert f"warning: the store is partial: {len(gone)} of " in err and "1 with trials missing" in err
    assert len(err.strip().splitlines()) == 1
    text = (out / "summary.md").read_text()
    assert f"| not swept yet | {len(gone)} |" in text
    # read-only: the store and its folder are as they were (no -wal, -shm or journal left)
    assert files_of(tmp_path) == before
    # the complete store is not partial and counts nothing unswept
    from fingerlift.sweep.report import SweepData, summary_markdown

    data = SweepData(full)
    assert data.partial() is None and "| not swept yet | 0 |" in summary_markdown(data)


def test_unswept_placements_are_drawn_as_their_own_category(full, tmp_path):
    from fingerlift.sweep.report import OUTCOMES, UNSWEPT_CODE, SweepData

    store, gone = partial_copy(full, tmp_path)
    data = SweepData(store)
    assert sorted(data.unswept) == sorted(gone)
    code = UNSWEPT_CODE
    assert "not swept" in OUTCOMES[code][0]
    M = data.matrix(lambda s: 1, lambda e: 5, 0, code)
    index = {int(n): k for k, n in enumerate(data.nodes)}
    for i, j in gone:
        assert M[index[i], index[j]] == M[index[j], index[i]] == code
    assert (np.diag(M) == 0).all() and np.count_nonzero(M == code) == 2 * len(gone)


def test_a_second_sweep_on_a_store_being_written_is_refused(scenario, toml, tmp_path, capsys):
    store = tmp_path / "busy.sqlite"
    conn = open_store(store, scenario, OPTIONS)  # a sweep holding the store
    try:
        size = store.stat().st_size
        assert main(["sweep", str(toml), "--out", str(store), *ARGS]) == 2
        err = capsys.readouterr().err
        assert "busy.sqlite: another sweep is writing this store" in err and "Traceback" not in err
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True) as ro:
            assert ro.execute("SELECT COUNT(*) FROM results").fetchone()[0] == 0  # nothing planned twice
        assert store.stat().st_size == size
    finally:
        conn.close()  # releases the lock (close_store does the same)
    assert main(["sweep", str(toml), "--out", str(store), *ARGS]) == 0  # free again


def test_a_killed_sweep_does_not_block_its_resume(toml, full, tmp_path):
    """The lock dies with its process (SIGKILL included)."""
    store = tmp_path / "killed.sqlite"
    cmd = [sys.executable, "-m", "fingerlift.cli", "sweep", str(toml), "--out", str(store), *ARGS]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
    try:
        deadline = time.monotonic() + 60
        while not store.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert main(["sweep", str(toml), "--out", str(store), *ARGS]) == 0
    key = lambda rows: [(r["finger1"], r["finger2"], r["trial"], r["planned"], r["work"]) for r in rows]  # noqa: E731
    assert key(read_rows(store)) == key(read_rows(full))


def test_a_resume_plans_only_the_missing_placements(scenario, full, tmp_path, monkeypatch):
    planned = []
    real = executors.run_batch

    def counting(task):
        planned.extend(tuple(p) for p in task.pairs)
        return real(task)

    monkeypatch.setattr(executors, "run_batch", counting)
    store, gone = partial_copy(full, tmp_path, drop=3)
    with sqlite3.connect(store) as conn:
        short = conn.execute("SELECT finger1, finger2 FROM results GROUP BY finger1, finger2 "
                             "HAVING COUNT(*) < 2").fetchall()
    conn.close()
    summary = run_sweep(scenario, store, OPTIONS)
    assert sorted(planned) == sorted(gone + [tuple(p) for p in short])
    assert f"; {len(planned)} placements planned now" in summary
    planned.clear()
    summary = run_sweep(scenario, store, OPTIONS)  # complete: nothing to plan
    assert planned == [] and "; 0 placements planned now" in summary
    strip = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]  # noqa: E731
    assert strip(read_rows(store)) == strip(read_rows(full))


def test_report_output_folder_is_one_reports(full, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "summary.md").write_text("an earlier report\n")
    (out / "stale.png").write_bytes(b"old")
    (out / MARKER).write_text(json.dumps({"command": "report", "files": ["stale.png", "summary.md"]}))
    assert main(["report", str(full), "--out", str(out), "--no-csv"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "placements.png", "success_rate.png",
                                                            "work_saved.png", "summary.md", "index.html"])


def test_report_refuses_a_folder_of_foreign_files_and_force_keeps_them(full, tmp_path, capsys):
    """A folder with a summary.md and other files that no run's manifest lists (docs/) survives
    untouched with exit 2; with --force the report is written beside them and they are kept."""
    out = tmp_path / "docs"
    (out / "img").mkdir(parents=True)
    (out / "design.md").write_text("design\n")
    (out / "summary.md").write_text("mine\n")
    (out / "img" / "a.png").write_bytes(b"png")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(["report", str(full), "--out", str(out), "--no-csv"]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert main(["report", str(full), "--out", str(out), "--no-csv", "--force"]) == 0
    assert (out / "design.md").read_text() == "design\n" and (out / "img" / "a.png").read_bytes() == b"png"
    assert (out / "placements.png").exists()
    assert not list(tmp_path.glob(".docs.partial-*"))


def test_planner_coordinates_key_keeps_old_stores_resumable(toml, tmp_path):
    """[planner] coordinates came after the first store format: at its default it is left out of the
    store's identity (stores made before it resume); set to "force" it is a different scenario."""
    from fingerlift.errors import ScenarioError
    from fingerlift.sweep import read_meta

    sc = fl.load_scenario(toml)
    old, new = tmp_path / "default.sqlite", tmp_path / "force.sqlite"
    open_store(old, sc, OPTIONS).close()
    assert "coordinates" not in read_meta(old)["scenario"]["planner"]
    open_store(old, sc, OPTIONS).close()  # resumes
    force = sc.replace(planner={"coordinates": "force"})
    open_store(new, force, OPTIONS).close()
    assert read_meta(new)["scenario"]["planner"]["coordinates"] == "force"
    with pytest.raises(ScenarioError, match="planner.coordinates"):
        open_store(old, force, OPTIONS)
    with pytest.raises(ScenarioError, match="planner.coordinates"):
        open_store(new, sc, OPTIONS)


@pytest.mark.parametrize("table", ["notes", "results"])
def test_sweep_refuses_an_sqlite_database_that_is_not_a_store_and_leaves_it_unchanged(tmp_path, capsys, table):
    """An unrelated database (a table of its own, or one named like a store's) is refused with exit
    2 naming it; its bytes are unchanged and no file appears beside it."""
    db = tmp_path / "mine.sqlite"
    conn = sqlite3.connect(db)
    conn.execute(f"CREATE TABLE {table} (x TEXT)")
    conn.execute(f"INSERT INTO {table} VALUES ('keep')")
    conn.commit()
    conn.close()
    sc = tmp_path / "s.toml"
    sc.write_text((Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml").read_text())
    before = db.read_bytes()
    assert main(["sweep", str(sc), "--out", str(db), "-q"]) == 2
    err = capsys.readouterr().err
    assert "mine.sqlite" in err and "not a fingerlift sweep store" in err and "Traceback" not in err
    assert db.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.sqlite", "s.toml"]
