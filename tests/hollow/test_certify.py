"""The certifier: sound verdicts (never 'unreachable' where a path exists), exact witnesses,
cells that are what they claim, and agreement with a brute-force flood fill."""

from __future__ import annotations

import json
import zlib
from functools import cache

import numpy as np
import pytest
from conftest import EXAMPLES, hollow_dict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.certcheck import check
from fingerlift.hollow.certify import (
    REACHABLE,
    UNKNOWN,
    UNREACHABLE,
    UNREACHABLE_WITHIN,
    Certifier,
    CertifyOptions,
    cell_boxes,
    certify,
    classify_cells,
    certify_scenario,
    not_certifiable_reason,
    placement_verdict,
)
from fingerlift.hollow.cspace import HollowCSpace, PreparedRing
from fingerlift.hollow.goal import least_work_goal
from fingerlift.hollow.motion import check_segment, segments_valid
from fingerlift.hollow.planner import plan_path
from fingerlift.output import write_outcome
from fingerlift.plan import KINDS

# a budget of cells, not seconds: the verdicts the tests expect must not depend on the machine's load
FAST = CertifyOptions(max_seconds=np.inf, max_cells=30_000)


@cache
def ring(name: str):
    """(scenario, object, prepared ring) of a few test rings: ellipses and polygons, coarse and fine."""
    if name == "ellipse-36":
        sc = fl.Scenario.from_dict(hollow_dict(object={"nodes": 36}))
    elif name == "flat-32":
        sc = fl.Scenario.from_dict(hollow_dict(object={"width": 0.2, "height": 0.07, "nodes": 32}))
    elif name == "polygon-40":
        sc = fl.load_scenario(EXAMPLES / "polygon_hollow.toml").replace(object={"nodes": 40})
    elif name == "ellipse-example":
        sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    else:
        raise KeyError(name)
    obj = sc.build_object()
    return sc, obj, PreparedRing.of(obj, sc.support_nodes)


#: The verdicts that are proofs.
PROOFS = (UNREACHABLE, UNREACHABLE_WITHIN)


def bound(name: str, pair) -> dict:
    """The validated scenario of ring ``name`` with the fingers on nodes ``pair`` (what a certificate binds)."""
    sc = ring(name)[0]
    pts = sc.outline
    return sc.replace(grasp={"fingers": [pts[pair[0]].tolist(), pts[pair[1]].tolist()]}).to_dict()


def placement(name: str, pair):
    sc, obj, pre = ring(name)
    g = sc.grasp
    space = HollowCSpace.build(obj, pair, sc.support_nodes, g.friction, prepared=pre)
    return space, least_work_goal(space)


def random_placements(name: str, count: int, rng: np.random.Generator):
    """Up to ``count`` random placements with a goal and a start that is not isolated."""
    sc, obj, _ = ring(name)
    n, sup = len(obj.nodes), set(sc.support_nodes)
    out, tries = [], 0
    while len(out) < count and tries < 20 * count:
        tries += 1
        pair = tuple(int(i) for i in rng.choice(n, 2, replace=False))
        if sup & set(pair):
            continue
        space, goal = placement(name, pair)
        if goal.feasible and space.start_cone()[1] > space.rtol:
            out.append((pair, space, goal))
    return out


def rrt_solves(name: str, space, goal, budget: int, seeds) -> bool:
    sc = ring(name)[0]
    opts = sc.spec.planner.model_copy(update={"max_iterations": budget})
    return any(plan_path(space, goal.psi, opts, np.random.default_rng(s)).success for s in seeds)


def assert_witness(space, goal, verdict):
    """Rest first, the exact goal last, every segment through the exact segment test."""
    path = verdict.path
    assert np.array_equal(path[0], np.zeros(4))
    assert np.array_equal(path[-1], goal.psi)
    for a, b in zip(path[:-1], path[1:]):
        assert check_segment(space, a, b).valid


# -- soundness -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ellipse-36", "flat-32", "polygon-40", "ellipse-example"])
def test_solved_placements_are_never_unreachable(name):
    """Any placement the RRT solves is reachable or unknown, and every witness is exact."""
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    solved = 0
    for pair, space, goal in random_placements(name, 5, rng):
        v = certify(space, goal, FAST, bound(name, pair))
        if v.verdict == REACHABLE:
            assert_witness(space, goal, v)
        if rrt_solves(name, space, goal, 500, [0, 1]):
            solved += 1
            assert v.verdict not in PROOFS, (name, pair)
        if v.verdict in PROOFS:
            assert check(json.loads(json.dumps(v.certificate.to_json())))[0], (name, pair)
    assert solved > 0  # the test can fail


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ellipse-36", "flat-32", "polygon-40", "ellipse-example"])
def test_solved_placements_are_never_unreachable_many(name):
    """>= 300 placements in all (80 per ring), RRT budgets up to 20,000, three seeds."""
    rng = np.random.default_rng()
    for pair, space, goal in random_placements(name, 80, rng):
        v = certify(space, goal, CertifyOptions(max_seconds=10.0), bound(name, pair))
        if v.verdict == REACHABLE:
            assert_witness(space, goal, v)
        if v.verdict in PROOFS:
            assert not rrt_solves(name, space, goal, 20_000, [0, 1, 2]), (name, pair)
            assert check(json.loads(json.dumps(v.certificate.to_json())))[0], (name, pair)


# -- the cells are what they claim -----------------------------------------------------------
@cache
def _failing(name="ellipse-example", pair=(7, 15)):
    space, goal = placement(name, pair)
    v = certify(space, goal, FAST, bound(name, pair))
    assert v.verdict == UNREACHABLE
    return space, goal, v


def sample_cells(cert, cells, rng, per_cell):
    m, h = cell_boxes(cells)
    u = rng.uniform(-1, 1, (len(m), per_cell, 3))
    w = m[:, None] + h[:, None, None] * u
    return w, (w @ cert.P.T) @ cert.U.T  # w and Psi = U P w


def test_points_in_cells_are_what_the_cells_claim():
    """10^5 random points: in removed cells they violate (or leave the box); in full cells they are valid."""
    space, goal, v = _failing()
    cert, rng = v.certificate, np.random.default_rng(7)
    per = max(1, 60_000 // len(cert.removed))
    w, psi = sample_cells(cert, cert.removed, rng, per)
    outside = cert.proofs[:, 0] < 0
    low = space.constraints(psi).min(axis=-1)  # (cells, per)
    assert np.all(low[~outside] < -space.rtol)
    q = w[outside] @ cert.P.T
    assert np.all(np.abs(q).max(axis=-1) > cert.half_width)
    # full cells: random cells of every size about a placement with room, classified by the search
    space, goal = placement("ellipse-example", tuple(ring("ellipse-example")[0].finger_nodes))
    cells = cells_along_witness(space, goal, rng, 5_000)
    status, _, P, _half = classify_cells(space, space.U.T @ goal.psi, cells)
    cells = cells[status == "full"]
    assert len(cells) > 20
    m, h = cell_boxes(cells)
    w = m[:, None] + h[:, None, None] * rng.uniform(-1, 1, (len(m), max(1, 40_000 // len(m)), 3))
    assert np.all(space.is_valid((w @ P.T) @ space.U.T))


def cells_along_witness(space, goal, rng, n):
    """n cells of random levels (4 to 13) containing random points of the placement's witness path."""
    from fingerlift.hollow.certify import cell_coordinates

    path = certify(space, goal).path
    P, _ = cell_coordinates(space, space.U.T @ goal.psi, 3.0)
    seg = rng.integers(len(path) - 1, size=n)
    t = rng.random(n)[:, None]
    w = \
        (((1 - t) * path[seg] + t * path[seg + 1]) @ space.U) @ np.linalg.inv(P).T
    lev = rng.integers(4, 14, n)
    ijk = np.clip(np.floor((w + 1) / 2 * (1 << lev)[:, None]), 0, (1 << lev)[:, None] - 1).astype(np.int64)
    return np.column_stack([lev, ijk])


def random_cells(rng, n, levels=(3, 9)):
    """n random dyadic cells (level, i, j, k) of the box, levels in [3, 9)."""
    lev = rng.integers(*levels, n)
    return np.column_stack([lev, (rng.random((n, 3)) * (1 << lev)[:, None]).astype(np.int64)])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1))
def test_property_random_points_of_random_cells(seed):
    """Whatever cell is drawn, a point of a removed cell is invalid, one of a full cell valid."""
    space, goal, v = _failing()
    cert, rng = v.certificate, np.random.default_rng(seed)
    i = rng.integers(len(cert.removed))
    w, psi = sample_cells(cert, cert.removed[i:i + 1], rng, 50)
    if cert.proofs[i, 0] >= 0:
        assert np.all(space.constraints(psi[0]).min(axis=-1) < -space.rtol)
    else:
        assert np.all(np.abs(w[0] @ cert.P.T).max(axis=-1) > cert.half_width)
    # a random cell of the ellipse's own placement, whatever the search says of it
    space, goal = placement("ellipse-example", tuple(ring("ellipse-example")[0].finger_nodes))
    cell = random_cells(rng, 1, (2, 12))
    status, proofs, P, half = classify_cells(space, space.U.T @ goal.psi, cell)
    m, h = cell_boxes(cell)
    w = m + h[:, None] * rng.uniform(-1, 1, (200, 3))
    psi = (w @ P.T) @ space.U.T
    if status[0] == "full":
        assert np.all(space.is_valid(psi))
    elif status[0] == "removed" and proofs[0, 0] >= 0:
        assert np.all(space.constraints(psi).min(axis=-1) < -space.rtol)
    elif status[0] == "removed":
        assert np.all(np.abs(w @ P.T).max(axis=-1) > half)


def test_goal_and_start_lie_in_kept_cells_and_box_contains_sampling_box():
    space, goal, v = _failing()
    cert = v.certificate
    m, h = cell_boxes(cert.kept)
    w_goal = np.linalg.solve(cert.P, cert.q_goal)
    assert np.any(np.all(np.abs(m - w_goal) <= h[:, None], axis=1))
    assert np.any(np.all(np.abs(m) <= h[:, None], axis=1))
    # the RRT's sampling box, q_goal/2 +- 1.5 |q_goal|, lies in |q_i| <= 3 |q_goal| <= half_width
    assert 2.0 * np.linalg.norm(cert.q_goal) < cert.half_width
    assert v.box == 3.0 and cert.box == 3.0


# -- brute force ---------------------------------------------------------------------------
def flood_fill_connects(space, goal, n: int = 9) -> bool:
    """A grid of n^3 states in force coordinates over the box, rest and the goal; neighbours (26) joined
    when the segment between them is exactly valid; do rest and the goal meet?"""
    from fingerlift.hollow.certify import cell_coordinates

    q_goal = space.U.T @ goal.psi
    P, r = cell_coordinates(space, q_goal, 3.0)
    g = np.linspace(-1, 1, n)
    W = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    pts = np.vstack([W @ P.T, [np.zeros(3), q_goal]])
    pts = pts[np.abs(pts).max(axis=1) <= r * (1 + 1e-9)]
    psi = pts @ space.U.T
    N = len(psi)
    start, end = N - 2, N - 1
    valid = space.is_valid(psi)
    valid[[start, end]] = True
    # neighbours: grid offsets in w, and rest / goal to every state in their cells' neighbourhood
    wpts = np.linalg.solve(P, pts.T).T
    step = 2.0 / (n - 1)
    i, j = np.triu_indices(N, 1)
    near = np.abs(wpts[i] - wpts[j]).max(axis=1) <= step * (1 + 1e-9)
    i, j = i[near], j[near]
    keep = valid[i] & valid[j]
    i, j = i[keep], j[keep]
    ok = segments_valid(space, psi[i], psi[j])
    parent = list(range(N))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in zip(i[ok], j[ok]):
        parent[find(a)] = find(b)
    return find(start) == find(end)


def test_flood_fill_agrees_on_small_rings():
    """Whenever a grid flood fill with exact segment tests joins rest and the goal, the verdict is
    not unreachable (and some placements do connect, so the test can fail)."""
    rng = np.random.default_rng(11)
    connected = 0
    for name in ("ellipse-36", "flat-32"):
        for pair, space, goal in random_placements(name, 6, rng):
            if flood_fill_connects(space, goal):
                connected += 1
                assert certify(space, goal, FAST).verdict not in PROOFS, (name, pair)
    assert connected > 0


# -- scope, scenarios, sweeps --------------------------------------------------------------
def test_not_certifiable_models():
    sc = fl.Scenario.from_dict(hollow_dict(mechanics={"model": "nonlinear"}))
    assert "not certifiable" in not_certifiable_reason(sc)
    v, space, _ = certify_scenario(sc)
    assert v.verdict == UNKNOWN and "not certifiable" in v.reason and space is None
    solid = fl.load_scenario(EXAMPLES / "ellipse_solid.toml")
    v, space, _ = KINDS["solid"].certify_scenario(solid)  # a kind without a certifier says why
    assert v.verdict == UNKNOWN and "not certifiable: a solid's C-space" in v.reason and space is None
    assert not_certifiable_reason(fl.Scenario.from_dict(hollow_dict())) is None


def test_budget_gives_unknown():
    space, goal = placement("ellipse-example", (7, 15))
    v = certify(space, goal, CertifyOptions(max_cells=100))
    assert v.verdict == UNKNOWN and "budget exhausted" in v.reason and v.certificate is None


def test_a_time_budget_shorter_than_one_round_gives_unknown():
    """No round of the search fits in a nanosecond: the verdict is unknown, naming the time budget,
    not final (a later run could decide), and proves nothing."""
    space, goal = placement("ellipse-example", (7, 15))
    c = Certifier(space, goal, CertifyOptions(max_seconds=1e-9))
    v = c.run()
    assert v.verdict == UNKNOWN and v.reason == "budget exhausted: 1e-09 s" and not v.final
    assert v.certificate is None and v.path is None and c.verdict is None


def _same(a, b):
    """Two verdicts say the same: verdict, reason, cells, and the same proof or witness."""
    assert (a.verdict, a.reason, a.cells, a.found_by) == (b.verdict, b.reason, b.cells, b.found_by)
    assert (a.path is None) == (b.path is None) and (a.path is None or np.array_equal(a.path, b.path))
    assert (a.certificate is None) == (b.certificate is None)
    if a.certificate is not None:
        assert a.certificate.to_json() == b.certificate.to_json()


@pytest.mark.parametrize("name", ["ellipse-36", "polygon-40", "ellipse-example"])
def test_a_resumed_search_is_the_search_in_one_run(name):
    """Runs with budgets 300 < 2,000 < the full one end exactly as one full run: same verdict, same
    cells, same certificate or witness (what a sweep's pre-pass relies on)."""
    rng = np.random.default_rng(zlib.crc32(name.encode()) + 1)
    opts = CertifyOptions(max_seconds=np.inf, max_cells=60_000)
    kinds = set()
    for _pair, space, goal in random_placements(name, 4, rng):
        whole = certify(space, goal, opts)
        c = Certifier(space, goal, opts)
        first = c.run(300)
        assert first.verdict in (whole.verdict, UNKNOWN) and first.cells <= max(300, c.cells)
        c.run(2_000)
        _same(c.run(), whole)
        _same(c.run(), whole)  # decided: returned again
        kinds.add((first.verdict, whole.verdict))
    assert any(f == UNKNOWN and w != UNKNOWN for f, w in kinds) or name != "ellipse-example"


def test_a_small_budget_never_says_unreachable_where_the_rrt_plans():
    """The sweep's pre-pass budget (HollowSweeper.PREPASS_CELLS): wherever it proves a placement
    unreachable the RRT fails at a budget 10 times the sweep's, and wherever the RRT plans, the
    pre-pass says reachable or unknown."""
    from fingerlift.hollow.sweeper import HollowSweeper

    rng = np.random.default_rng(7)
    proven = solved = 0
    for name in ("ellipse-36", "polygon-40"):
        for _pair, space, goal in random_placements(name, 8, rng):
            v = Certifier(space, goal, CertifyOptions(max_seconds=np.inf)).run(HollowSweeper.PREPASS_CELLS)
            plans = rrt_solves(name, space, goal, 2_000, [0, 1])
            solved += plans
            proven += v.verdict in PROOFS
            assert not (plans and v.verdict in PROOFS), (name, _pair)
    assert proven and solved  # the test can fail both ways


def test_straight_placement_is_reachable():
    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    v, space, goal = certify_scenario(sc)
    assert v.verdict == REACHABLE
    assert_witness(space, goal, v)


def test_placement_verdict():
    space, goal = placement("ellipse-example", (7, 15))
    assert placement_verdict(space, goal, planned=True, straight=True)[:2] == ("planned", "straight")
    verdict, found_by, detail = placement_verdict(space, goal, planned=False, options=FAST)
    assert (verdict, found_by) == ("unreachable", "certificate") and "no path exists" in detail


def test_write_outcome(tmp_path):
    space, goal, v = _failing()
    files = write_outcome(v, tmp_path)
    assert {f.name for f in files} == {"certificate.json", "summary.json"}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["verdict"] == UNREACHABLE and summary["box"] == 3.0 and summary["cells"] == v.cells


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_property_cell_bounds_contain_the_constraints(seed):
    """On any cell, every constraint's value at random points lies within the search's bounds (which
    tighten as the cell shrinks)."""
    from fingerlift.hollow.certify import cell_bounds

    rng = np.random.default_rng(seed)
    space, goal = placement("ellipse-example", tuple(ring("ellipse-example")[0].finger_nodes))
    cell = random_cells(rng, 1, (0, 16))
    lo, up, P = cell_bounds(space, space.U.T @ goal.psi, cell)
    m, h = cell_boxes(cell)
    w = m + h[:, None] * rng.uniform(-1, 1, (500, 3))
    g = space.constraints((w @ P.T) @ space.U.T)
    scale = 1e-9 * (1 + np.abs(g).max())
    assert np.all(g >= lo - scale) and np.all(g <= up + scale)


def test_plan_after_a_failed_rrt(tmp_path):
    """The RRT fails, the certifier proves it final: 'no path exists', the certificate entry, exit 1."""
    from fingerlift.cli import main
    from fingerlift.plan import plan

    sc = ring("ellipse-example")[0]
    pts = sc.outline
    failing = sc.replace(grasp={"fingers": [pts[7].tolist(), pts[15].tolist()]}, planner={"max_iterations": 200})
    data = plan(failing, do_replay=False).to_json()
    assert not data["feasible"] and data["reason"].startswith("no path exists")
    assert data["certificate"]["verdict"] == UNREACHABLE and data["certificate"]["box"] == 3.0
    assert data["found_by"] is None
    # without the certifier, the same failure is only a budget
    plain = plan(failing, do_replay=False, certify=False).to_json()
    assert plain["reason"].startswith("budget exhausted") and "certificate" not in plain
    ok = plan(sc, do_replay=False).to_json()
    assert ok["feasible"] and ok["found_by"] == "rrt" and "certificate" not in ok
    text = (EXAMPLES / "ellipse_hollow.toml").read_text().replace(
        "fingers = [[-0.082, 0.057], [0.082, 0.057]]", f"fingers = [{pts[7].tolist()}, {pts[15].tolist()}]")
    (tmp_path / "fail.toml").write_text(text + "\n[planner]\nmax_iterations = 200\n")
    assert main(["plan", str(tmp_path / "fail.toml"), "--out", str(tmp_path / "out"), "--no-figures", "-q"]) == 1
    assert json.loads((tmp_path / "out" / "plan.json").read_text())["certificate"]["verdict"] == UNREACHABLE


def test_plan_found_by_the_certificate():
    """A placement the RRT misses at 200 iterations: the witness is post-processed and replayed."""
    from fingerlift.plan import plan

    sc = ring("ellipse-example")[0]
    pts = sc.outline
    missed = sc.replace(grasp={"fingers": [pts[55].tolist(), pts[86].tolist()]}, planner={"max_iterations": 200})
    result = plan(missed)
    data = result.to_json()
    assert data["feasible"] and data["found_by"] == "certificate" and data["certificate"]["verdict"] == REACHABLE
    assert result.replay is not None and "replay" in data
    path = np.array(data["path"])
    assert np.array_equal(path[0], np.zeros(4)) and np.array_equal(path[-1], result.goal.psi)
    for a, b in zip(path[:-1], path[1:]):
        assert check_segment(result.space, a, b).valid
    assert len(path) <= len(data["rrt_path"])  # a subsequence of the witness


def test_witness_tries_bounds_the_roadmaps_built():
    """A placement whose witness comes from a roadmap through the cells (no straight or cone path),
    found by the second roadmap built: with the default tries it is reachable; with
    witness_tries = 1 only the first roadmap is built, so within a small budget it stays unknown
    (and never claims a proof); with 2 it is reachable again."""
    import dataclasses

    space, goal = placement("ellipse-example", (55, 86))
    v = certify(space, goal, FAST, bound("ellipse-example", (55, 86)))
    assert v.verdict == REACHABLE and v.found_by == "cells"
    assert_witness(space, goal, v)
    tries = {k: certify(space, goal, dataclasses.replace(FAST, max_cells=5_000, witness_tries=k),
                        bound("ellipse-example", (55, 86))) for k in (1, 2)}
    assert tries[1].verdict == "unknown" and tries[1].path is None
    assert tries[2].verdict == REACHABLE and tries[2].found_by == "cells"


def test_a_valid_lift_off_state_beside_the_goal_rules_out_a_global_proof():
    """On ellipse-36 with the fingers on nodes 16 and 23, cells join rest to a valid lift-off state
    other than the least-work goal and a witness path reaches it, outside the first box: no global
    'unreachable' can stand, and the proof is bounded (unreachable_within), its certificate
    accepted by the independent checker."""
    space, goal = placement("ellipse-36", (16, 23))
    v = certify(space, goal, FAST, bound("ellipse-36", (16, 23)))
    assert v.verdict == UNREACHABLE_WITHIN, v.reason
    ok, msg = check(v.certificate.to_json())
    assert ok, msg


@pytest.mark.parametrize("bad", [{"box": 0.0}, {"max_cells": 0}, {"max_seconds": 0.0}, {"box": 4.0, "max_box": 3.0},
                                 {"start_level": 3, "max_level": 2}])
def test_options_refuse_each_bad_value_alone(bad):
    with pytest.raises(ValueError):
        CertifyOptions(**bad)


def test_cells_count_every_box_the_search_tried():
    """flat-32 with the fingers on nodes 8 and 19: the start's valid set reaches the boundary of
    every box up to the largest (48 |q_goal|), so the search runs in boxes of 3, 12 and 48 |q_goal|.
    Its cell count is at least that of the same search confined to the first box (max_box = box,
    the same steps there) plus the first grid of each larger box; and within its budget."""
    import dataclasses

    space, goal = placement("flat-32", (8, 19))
    grown = certify(space, goal, FAST)
    first = certify(space, goal, dataclasses.replace(FAST, max_box=FAST.box))
    assert grown.verdict == first.verdict == UNREACHABLE_WITHIN
    assert first.box == FAST.box and grown.box == FAST.max_box
    grid = 8 ** FAST.start_level
    assert first.cells + 2 * grid <= grown.cells <= FAST.max_cells
