"""Sweeps of a solid on a mesh graded toward its contacts: a mesh per placement (fingerlift.sweep)."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.plan import plan
from fingerlift.sweep import (
    OUTCOME_COLUMNS,
    SweepOptions,
    placement_scenario,
    placements,
    read_exclusions,
    read_rows,
    read_verdicts,
    run_sweep,
    summarize,
    trial_seed,
)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid_area.toml"
# The graded sponge, coarse (24 coarse nodes, 3 nodes across a patch: about 70 boundary nodes per
# placement) with a small budget, so that the sweep (stride 6: 6 placements, 2 trials) takes seconds.
SMALL = {"nodes = 50": "nodes = 24", "patch_nodes = 6": "patch_nodes = 3"}
PLANNER = "\n[planner]\nmax_iterations = 10\nmax_rounds = 1\n"
ARGS = ["--stride", "6", "--trials", "2", "--quiet"]


@pytest.fixture(scope="module")
def toml(tmp_path_factory) -> Path:
    text = EXAMPLE.read_text()
    for old, new in SMALL.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path_factory.mktemp("graded") / "graded.toml"
    path.write_text(text + PLANNER)
    return path


@pytest.fixture(scope="module")
def scenario(toml):
    return fl.load_scenario(toml)


@pytest.fixture(scope="module")
def clean(scenario, tmp_path_factory) -> Path:
    store = tmp_path_factory.mktemp("graded-clean") / "clean.sqlite"
    run_sweep(scenario, store, SweepOptions(stride=6, trials=2))
    return store


def _outcomes(store) -> list[tuple]:
    return [tuple(r[c] for c in OUTCOME_COLUMNS) for r in read_rows(store)]


def test_placements_are_coarse_nodes_and_meshes_follow_them(scenario, clean):
    """Candidates are every 6th node of the coarse outline, and each placement is graded toward its
    own fingers: the boundary is fine at both fingers (2 a / patch_nodes), coarse between them."""
    assert len(scenario.finger_outline) == 24 and len(scenario.outline) > 24
    assert placements(scenario, 6) == [(0, 6), (0, 12), (0, 18), (6, 12), (6, 18), (12, 18)]
    rows, ex = read_rows(clean), read_exclusions(clean)
    assert {(r["finger1"], r["finger2"]) for r in rows} | {(e["finger1"], e["finger2"]) for e in ex} == \
        set(placements(scenario, 6))
    assert "contact" in {e["rule"] for e in ex} and any(r["planned"] for r in rows)
    coarse = float(np.mean(np.hypot(*np.diff(scenario.finger_outline, axis=0).T)))
    for pair in [(6, 18), (0, 12)]:
        sc = placement_scenario(scenario, pair)
        fine = sc.grading.fine_spacing()
        edge = np.hypot(*(np.roll(sc.outline, -1, axis=0) - sc.outline).T)
        # the fingers stay on the coarse nodes (on the dense true outline, to 1e-7 of the size; the
        # graded outline is set on the table by its own lowest node: one vertical shift for both)
        d = sc.outline[list(sc.finger_nodes)] - scenario.finger_outline[list(pair)]
        tol = 1e-7 * scenario.size
        assert np.allclose(d[:, 0], 0, atol=tol) and d[0, 1] == pytest.approx(d[1, 1], abs=tol)
        for k, i in enumerate(sc.finger_nodes):
            assert edge[i] == pytest.approx(fine[k], rel=0.2) and edge[i - 1] == pytest.approx(fine[k], rel=0.2)
        assert edge.max() > 0.8 * coarse > 5 * fine[:2].max()


def test_rows_are_the_placements_plans(scenario, clean):
    """Each trial row is `fingerlift plan` of the scenario with its fingers on that placement."""
    rows = [r for r in read_rows(clean) if r["planned"]]
    assert rows
    r = rows[0]
    pair = (r["finger1"], r["finger2"])
    p = plan(placement_scenario(scenario, pair), trial_seed(scenario, pair, r["trial"]))
    assert (r["planned"], r["straight"], r["work"]) == (int(p.feasible), int(p.straight["feasible"]), p.work)
    assert [r[c] for c in ("goal_1x", "goal_1y", "goal_2x", "goal_2y")] == (p.space.basis @ p.goal.phi).tolist()


def test_resume_and_report(toml, clean, tmp_path):
    """Placements lost from the store (a sweep killed mid-way loses its batches in flight) are swept
    again by the same command, to the same rows; the report maps the coarse outline's candidates."""
    store = tmp_path / "resumed.sqlite"
    shutil.copy(clean, store)
    lost = [(0, 12), (6, 12), (12, 18)]
    with sqlite3.connect(store) as conn:
        for table in ("results", "excluded", "verdicts"):
            conn.executemany(f"DELETE FROM {table} WHERE finger1 = ? AND finger2 = ?", lost)
        conn.execute("DELETE FROM results WHERE finger1 = 6 AND finger2 = 18 AND trial = 1")  # a trial missing
    assert len(read_rows(store)) < len(read_rows(clean)) and len(read_exclusions(store)) < len(read_exclusions(clean))
    assert main(["sweep", str(toml), "--out", str(store), *ARGS]) == 0
    assert _outcomes(store) == _outcomes(clean)
    assert [tuple(e.values()) for e in read_exclusions(store)] == [tuple(e.values()) for e in read_exclusions(clean)]
    assert read_verdicts(store) == read_verdicts(clean)
    out = tmp_path / "report"
    assert main(["report", str(store), "--out", str(out)]) == 0
    assert (out / "placements.png").stat().st_size > 0
    s = summarize(store)
    text = (out / "summary.md").read_text()
    assert f"| graspable by planning (any of 2 trials) | {s.by_planning} |" in text
    assert "every 6-th of 24 outline nodes" in text
