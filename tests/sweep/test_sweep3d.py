"""Sweeps of 3-D objects: the candidate points and pairs (fingerlift.solid3d.placements), the store, resume
and the surface-map report (fingerlift.sweep.report3d).

The default tests sweep the tiny box of tests/solid3d/tiny_box.toml with its planner replaced by a
stand-in (a real 3-D plan costs a minute of CPU): they test the sweep's machinery (rows, resume,
report counts) and the candidates' geometry, not the mechanics. ``-m slow`` sweeps real placements.
"""

from __future__ import annotations

import csv
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.errors import ScenarioError
from fingerlift.solid3d.placements import (
    CREASE_ANGLE,
    farthest_points,
    node_normals,
    squeeze_pairs,
    surface_points,
)
from fingerlift.solid3d.plan import Plan3D, ReportedState3D
from fingerlift.solid3d.space import Node3D
from fingerlift.solid3d import sweeper as sweeper3d
from fingerlift.sweep.report import write_report
from fingerlift.sweep.rows import SweepOptions
from fingerlift.sweep.run import run_sweep
from fingerlift.sweep.store import read_candidates, read_exclusions, read_rows, read_verdicts

TINY = Path(__file__).resolve().parents[1] / "solid3d" / "tiny_box.toml"


@pytest.fixture(scope="module")
def box():
    return fl.load_scenario(TINY)


# -- the candidates ----------------------------------------------------------------------------
def covering_radius(X: np.ndarray, chosen: np.ndarray) -> float:
    """Largest distance of a point of X to its nearest chosen point."""
    d = np.linalg.norm(X[:, None, :] - X[chosen][None, :, :], axis=2)
    return float(d.min(axis=1).max())


def min_pairwise(P: np.ndarray) -> float:
    d = np.linalg.norm(P[:, None, :] - P[None, :, :], axis=2)
    return float(d[np.triu_indices(len(P), 1)].min())


def test_farthest_points_are_spread_at_least_their_covering_radius():
    """The greedy choice's invariant on random clouds: every two chosen points are at least as far
    apart as any point is from its nearest chosen one (and every chosen point is distinct)."""
    seed = np.random.SeedSequence()
    rng = np.random.default_rng(seed)
    for _ in range(20):
        X = rng.normal(size=(int(rng.integers(5, 80)), 3)) * rng.uniform(0.01, 1.0, size=3)
        count = int(rng.integers(2, len(X) + 1))
        chosen = farthest_points(X, count)
        assert len(set(chosen.tolist())) == count, seed.entropy
        assert min_pairwise(X[chosen]) >= covering_radius(X, chosen) * (1 - 1e-12), seed.entropy
        assert np.array_equal(farthest_points(X, count // 2 + 1), chosen[: count // 2 + 1]), seed.entropy  # a prefix


def test_box_candidates_are_well_spread_deterministic_and_fit_a_fingertip(box):
    R = box.spec.grasp.finger_radius
    a = surface_points(box, 12)
    b = surface_points(fl.load_scenario(TINY), 12)  # meshed afresh
    assert np.array_equal(a.nodes, b.nodes) and np.allclose(a.points, b.points, rtol=0, atol=1e-12)
    assert np.array_equal(surface_points(box, 5).nodes, a.nodes[:5])  # finger index i: the same point for any N
    # the admissible nodes, recomputed: flat there, fingertip above the table and off the object
    obj = box.build_object()
    surface, normals, flat = node_normals(obj.nodes, obj.surface)
    X = obj.nodes[surface]
    centres = X + R * normals
    ok = (flat >= math.cos(math.radians(CREASE_ANGLE))) & (centres[:, 1] >= 0.99 * R) & (box.distance(centres) >= 0.99 * R)
    assert set(a.nodes.tolist()) <= set(surface[ok].tolist())
    cover = covering_radius(X[ok], np.searchsorted(surface[ok], a.nodes))
    assert min_pairwise(a.points) >= cover * (1 - 1e-12)
    # a box's faces are flat: the candidates' normals are the faces' (+-x, +y, +-z), never -y (the table)
    assert np.allclose(np.abs(a.normals).max(axis=1), 1.0, atol=1e-9)
    assert np.all(a.normals[:, 1] > -0.5)
    # 12 points on the box's usable area (top, and the sides above R): no two closer than
    # sqrt(area / 12) / 2 (a spread set's spacing is of the order of sqrt(area / N))
    ex = box.extents
    area = ex[0] * ex[2] + 2 * (ex[0] + ex[2]) * (ex[1] - R)
    assert min_pairwise(a.points) >= 0.5 * math.sqrt(area / 12)


def test_box_pairs_lie_on_opposite_faces(box):
    """On a box, a line within 40 degrees of both inward normals joins opposite faces (two faces at right
    angles need 45 degrees at least); recounted by brute force with the angles themselves."""
    c = surface_points(box, 16)
    pairs = squeeze_pairs(c, 40.0)
    assert pairs
    for i, j in pairs:
        assert c.normals[i] @ c.normals[j] == pytest.approx(-1.0, abs=1e-9)
    expected = []
    for i in range(16):
        for j in range(i + 1, 16):
            d = c.points[j] - c.points[i]
            u = d / np.linalg.norm(d)
            if max(math.degrees(math.acos(np.clip(u @ -c.normals[i], -1, 1))),
                   math.degrees(math.acos(np.clip(-u @ -c.normals[j], -1, 1)))) <= 40.0:
                expected.append((i, j))
    assert pairs == expected


# -- the sweep's machinery, with a stand-in planner --------------------------------------------
class StandIn:
    """In place of plan_solid3d: lifts when finger1 + finger2 is even (by the placement's start
    nodes), counts its calls; trial 0 takes the squeeze-then-lift path on odd finger1, so the
    other trials repeat it."""

    def __init__(self):
        self.calls = 0

    def __call__(self, sc, seed, space=None, **_):
        self.calls += 1
        i, j = seed.entropy[1], seed.entropy[2]
        lifts = (i + j) % 2 == 0
        found = "squeeze-lift" if i % 2 else "rrt"
        states = [ReportedState3D(np.zeros(3), Node3D(space.start, 1e-3 if lifts else 0.0), True)]
        return Plan3D(sc, seed, space, lifts, None if lifts else "stand-in: no lift",
                      path=np.zeros((2, 3)), states=states, rounds=[{"found_by": found, "iterations": 3}],
                      straight={"feasible": False})


@pytest.fixture
def stand_in(monkeypatch):
    fake = StandIn()
    monkeypatch.setattr(sweeper3d, "plan_solid3d", fake)
    return fake


OPTIONS = SweepOptions(trials=2, points=8)


def test_sweep_writes_rows_resumes_and_reports_the_store(box, stand_in, tmp_path):
    store = tmp_path / "box.sqlite"
    line = run_sweep(box, store, OPTIONS)
    pairs = squeeze_pairs(surface_points(box, 8), 40.0)
    assert len(pairs) >= 4 and f"{len(pairs)} placements (pairs of 8 surface points)" in line
    rows, excl = read_rows(store), read_exclusions(store)
    swept = {(r["finger1"], r["finger2"]) for r in rows}
    assert swept | {(e["finger1"], e["finger2"]) for e in excl} == set(pairs)
    assert len(rows) == OPTIONS.trials * len(swept)
    for r in rows:
        assert r["planned"] == ((r["finger1"] + r["finger2"]) % 2 == 0)
        assert r["goal_1x"] is None and r["straight_work"] is None
    # trial 1 repeats trial 0 where trial 0 drew nothing (odd finger 1): one call there, two elsewhere
    assert stand_in.calls == sum(1 if i % 2 else 2 for i, _ in swept)
    assert len(read_verdicts(store)) == len(pairs)
    assert len(read_candidates(store)) == 8
    # resume: nothing left to plan
    calls = stand_in.calls
    again = run_sweep(box, store, OPTIONS)
    assert stand_in.calls == calls and "; 0 placements planned now" in again
    assert read_rows(store) == rows

    out = tmp_path / "report"
    files = write_report(store, out)
    names = {f.name for f in files}
    assert {"surface_map.png", "summary.md", "rows.csv", "excluded.csv", "points.csv"} <= names
    png = out / "surface_map.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    # the report's counts are the store's
    conn = sqlite3.connect(store)
    try:
        lifting = conn.execute("SELECT COUNT(*) FROM (SELECT 1 FROM results GROUP BY finger1, finger2 "
                               "HAVING MAX(planned) = 1)").fetchone()[0]
        n_rows = conn.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    finally:
        conn.close()
    summary = (out / "summary.md").read_text()
    assert f"| placements (pairs within 40° of both inward normals) | {len(pairs)} |" in summary
    assert f"| graspable by planning (any of 2 trials) | {lifting} |" in summary
    with open(out / "rows.csv") as fh:
        assert sum(1 for _ in fh) == n_rows + 1
    with open(out / "points.csv") as fh:
        points = list(csv.DictReader(fh))
    for k, p in enumerate(points):
        mine = [q for q in swept if k in q]
        assert int(p["lifting"]) == sum((a + b) % 2 == 0 for a, b in mine)
        assert int(p["placements"]) == sum(k in q for q in pairs)
        if mine:
            assert float(p["share"]) == pytest.approx(int(p["lifting"]) / len(mine), abs=1e-4)


def test_a_partial_store_is_reported_as_partial(box, stand_in, tmp_path):
    """A placement without rows (as a killed sweep leaves it) is counted as not swept, with a warning,
    and resuming plans just that one."""
    store = tmp_path / "box.sqlite"
    run_sweep(box, store, OPTIONS)
    conn = sqlite3.connect(store)
    i, j = conn.execute("SELECT finger1, finger2 FROM results LIMIT 1").fetchone()
    conn.execute("DELETE FROM results WHERE finger1 = ? AND finger2 = ?", (i, j))
    conn.execute("DELETE FROM verdicts WHERE finger1 = ? AND finger2 = ?", (i, j))
    conn.commit()
    conn.close()
    warnings = []
    write_report(store, tmp_path / "report", csv=False, warn=warnings.append)
    assert len(warnings) == 1 and "1 of" in warnings[0]
    assert "| not swept yet | 1 |" in (tmp_path / "report" / "summary.md").read_text()
    calls = stand_in.calls
    assert "; 1 placements planned now" in run_sweep(box, store, OPTIONS)
    assert stand_in.calls - calls == (1 if i % 2 else 2)


def test_a_dask_sweep_writes_the_same_rows(box, stand_in, tmp_path):
    """Through the Dask executor (an in-process cluster, so that its workers plan with the stand-in)."""
    distributed = pytest.importorskip("distributed")
    local = tmp_path / "local.sqlite"
    run_sweep(box, local, OPTIONS)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        store = tmp_path / "dask.sqlite"
        run_sweep(box, store, OPTIONS, scheduler=cluster.scheduler_address)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]  # noqa: E731
    assert strip(read_rows(store)) == strip(read_rows(local)) and read_candidates(store) == read_candidates(local)


def test_a_store_of_other_points_is_refused(box, stand_in, tmp_path):
    store = tmp_path / "box.sqlite"
    run_sweep(box, store, OPTIONS)
    with pytest.raises(ScenarioError, match="different options"):
        run_sweep(box, store, SweepOptions(trials=2, points=9))


def test_3d_keys_are_refused_for_2d_objects_and_stride_for_3d(box, ellipse, tmp_path):
    with pytest.raises(ScenarioError) as exc:
        run_sweep(ellipse, tmp_path / "e.sqlite", SweepOptions(stride=12, trials=1, points=8))
    assert exc.value.key == "--points"
    with pytest.raises(ScenarioError) as exc:
        run_sweep(box, tmp_path / "b.sqlite", SweepOptions(stride=2, trials=1))
    assert exc.value.key == "--stride"
    assert not (tmp_path / "e.sqlite").exists() and not (tmp_path / "b.sqlite").exists()


def test_the_cli_refuses_points_for_a_2d_object(tmp_path):
    from fingerlift.cli import main

    ellipse = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"
    assert main(["sweep", str(ellipse), "--out", str(tmp_path / "e.sqlite"), "--points", "8", "-q"]) == 2
    assert not (tmp_path / "e.sqlite").exists()


def test_a_2d_store_made_before_the_candidates_table_still_opens(ellipse, tmp_path):
    """A store without ``candidates`` (as every store made before it) opens, gets the table empty, and
    its identity (options without the 3-D keys) is unchanged."""
    from fingerlift.sweep.store import close_store, open_store, read_meta

    path = tmp_path / "old.sqlite"
    options = SweepOptions(stride=12, trials=1)
    close_store(open_store(path, ellipse, options))
    conn = sqlite3.connect(path)
    conn.execute("DROP TABLE candidates")
    conn.commit()
    conn.close()
    assert read_candidates(path) == []
    close_store(open_store(path, ellipse, options))
    assert read_candidates(path) == [] and read_meta(path)["options"] == {"stride": 12, "trials": 1}


# -- real plans -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_a_real_sweep_plans_each_placement_as_fingerlift_plan_does(box, tmp_path):
    """Two placements of the tiny box (4 points), one trial: every row agrees with planning the
    placement's scenario on its own (fingerlift.plan, same seed), and a planned row's margin is
    inside the narrowed cone."""
    from fingerlift.solid3d.placements import placement_scenario
    from fingerlift.sweep.placements import trial_seed

    store = tmp_path / "real.sqlite"
    run_sweep(box, store, SweepOptions(trials=1, points=4), workers=2)  # worker processes: the real planner
    cands = surface_points(box, 4)
    rows = read_rows(store)
    assert rows or read_exclusions(store)
    for r in rows:
        pair = (r["finger1"], r["finger2"])
        alone = fl.plan(placement_scenario(box, cands, pair), seed=trial_seed(box, pair, 0))
        assert bool(r["planned"]) == bool(alone.feasible)
        if r["planned"]:
            assert r["work"] == pytest.approx(alone.work, rel=1e-9)
            assert 0 <= r["min_margin"] <= math.atan(box.spec.grasp.kappa * box.spec.grasp.mu)
    out = tmp_path / "report"
    write_report(store, out)
    assert (out / "surface_map.png").stat().st_size > 0


@pytest.mark.slow
def test_a_placement_row_matches_its_plan_and_margin(box):
    """The sweeper's row of placement (7, 9) of 12 points (opposite x faces; it planned in the sweep
    of docs/plan3d.md) against planning its scenario on its own: same outcome and work, and a planned
    row's margin inside the narrowed cone, recomputed from the plan's replayed states."""
    from fingerlift.solid3d.contact import aggregate
    from fingerlift.solid3d.placements import placement_scenario
    from fingerlift.sweep.placements import trial_seed
    from fingerlift.solid3d.sweeper import Solid3DSweeper

    pair = (7, 9)
    rows, excluded = Solid3DSweeper(box).placement(pair, 1)
    assert excluded is None and len(rows) == 1
    alone = fl.plan(placement_scenario(box, surface_points(box, 12), pair), seed=trial_seed(box, pair, 0))
    row = rows[0]
    assert bool(row.planned) == bool(alone.feasible)
    if alone.feasible:
        assert row.work == pytest.approx(alone.work, rel=1e-9) and row.work > 0
        g = box.spec.grasp
        angles = [math.atan2(ft, fn) for rep in alone.states for fn, ft in
                  (aggregate(alone.space.model, rep.node.state, j) for j in range(2))
                  if math.hypot(fn, ft) > alone.space.model.tol_f]
        assert row.min_margin == pytest.approx(math.atan(g.kappa * g.mu) - max(angles), abs=1e-9)
        assert 0 <= row.min_margin <= math.atan(g.kappa * g.mu)


# -- mirror pairs ------------------------------------------------------------------------------
@pytest.mark.parametrize("plane", ["mirror-x", "mirror-z"])
def test_mirror_candidates_are_mirror_images_within_the_mesh_resolution(box, plane):
    """Point 2k lies below the plane, point 2k + 1 above it, at the admissible node nearest the
    exact mirror image (brute force over the surface nodes that can be candidates there); the
    recorded mirror error is that distance and is within the mesh's resolution (the longest surface
    edge at the partner); the points are a prefix (4 pairs start with the 2 pairs)."""
    from fingerlift.solid3d.placements import MIRROR_PLANES, mirror_pairs, mirror_points

    axis = MIRROR_PLANES[plane]
    c = mirror_points(box, 4, plane)
    assert len(c) == 8 and mirror_pairs(c) == [(0, 1), (2, 3), (4, 5), (6, 7)]
    flip = np.ones(3)
    flip[axis] = -1.0
    every = surface_points(box, 10_000)  # every admissible node
    above = every.points[every.points[:, axis] > 0]
    for k in range(4):
        p, q = c.points[2 * k], c.points[2 * k + 1]
        assert p[axis] < 0 < q[axis]
        image = p * flip
        assert c.mirror_error[k] == pytest.approx(np.linalg.norm(q - image), abs=1e-15)
        assert c.mirror_error[k] <= np.linalg.norm(above - image, axis=1).min() + 1e-15
        assert 0 < c.resolution[k] and c.mirror_error[k] <= c.resolution[k]
    first = mirror_points(box, 2, plane)
    assert np.array_equal(first.nodes, c.nodes[:4])


def test_a_mirror_sweep_sweeps_the_pairs_across_the_plane(box, stand_in, tmp_path):
    """``--pairs mirror-x``: the placements are (2k, 2k + 1) of the mirror candidates, every trial of
    each in the store, the candidates table holds both points of every pair, the store's meta keeps
    each pair's mirror error and resolution, a rerun plans nothing and the report reads the store."""
    from fingerlift.solid3d.placements import mirror_points
    from fingerlift.sweep.layout3d import stored_mirror

    options = SweepOptions(trials=2, points=3, pairs="mirror-x")
    store = tmp_path / "mirror.sqlite"
    run_sweep(box, store, options)
    rows = read_rows(store)
    assert {(r["finger1"], r["finger2"]) for r in rows} | {(e["finger1"], e["finger2"]) for e in read_exclusions(store)} \
        == {(0, 1), (2, 3), (4, 5)}
    cands = read_candidates(store)
    want = mirror_points(box, 3, "mirror-x")
    assert [r["node"] for r in cands] == want.nodes.tolist()
    info = stored_mirror(store)
    assert info["plane"] == "mirror-x" and [p["pair"] for p in info["pairs"]] == [[0, 1], [2, 3], [4, 5]]
    assert np.allclose([p["mirror_error"] for p in info["pairs"]], want.mirror_error, rtol=0, atol=1e-15)
    assert all(p["mirror_error"] <= p["resolution"] for p in info["pairs"])
    calls = stand_in.calls
    assert "; 0 placements planned now" in run_sweep(box, store, options) and stand_in.calls == calls
    files = write_report(store, tmp_path / "report")
    assert any(f.name == "surface_map.png" for f in files)
    with pytest.raises(ScenarioError, match="mirror"):
        SweepOptions(points=3, pairs="mirror-y")
