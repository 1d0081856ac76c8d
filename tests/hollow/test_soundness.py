"""The certifier against the RRT, over many random placements of several rings (slow).

Soundness, checked from the outside: a placement the RRT solves (any seed, budgets up to 20,000,
in displacement and in force coordinates, ``[planner] coordinates``; seeds 0-2 at 2,000 iterations on
every certified-unreachable placement, seed 3 at 20,000 on every third) is never certified
unreachable, and every witness the certifier returns passes the exact segment test segment by
segment. Every planner's path is checked the same way. The RRT's trees stay inside the
certifier's box (|q_i| <= 3 |q*|: the displacement sampling box is inside it, and the force
sampler cuts its region to it), so a success would contradict a certificate.

    PYTHONPATH=src python -m pytest -q -p no:cacheprovider -m slow -s tests/hollow/test_soundness.py

The placements are drawn with a fresh seed every run; it is printed (and named in every failure).
"""

from __future__ import annotations

import json
import zlib
from functools import cache

import numpy as np
import pytest
from conftest import EXAMPLES, hollow_dict

import fingerlift as fl
from fingerlift.certcheck import check
from fingerlift.hollow.certify import REACHABLE, UNREACHABLE, UNREACHABLE_WITHIN, CertifyOptions, certify
from fingerlift.hollow.cspace import HollowCSpace, PreparedRing
from fingerlift.hollow.goal import least_work_goal
from fingerlift.hollow.motion import check_segment
from fingerlift.hollow.planner import plan_path

pytestmark = pytest.mark.slow

#: ring -> how to build its scenario: ellipses of aspect 1.39, 2.86, 1 and 0.72 (upright), polygons
RINGS = {
    "ellipse-36": lambda: fl.Scenario.from_dict(hollow_dict(object={"nodes": 36})),
    "flat-32": lambda: fl.Scenario.from_dict(hollow_dict(object={"width": 0.2, "height": 0.07, "nodes": 32})),
    "round-40": lambda: fl.Scenario.from_dict(hollow_dict(object={"width": 0.12, "height": 0.12, "nodes": 40},
                                                          grasp={"fingers": [[-0.06, 0.06], [0.06, 0.06]]})),
    "polygon-40": lambda: fl.load_scenario(EXAMPLES / "polygon_hollow.toml").replace(object={"nodes": 40}),
    "polygon-example": lambda: fl.load_scenario(EXAMPLES / "polygon_hollow.toml"),
    "ellipse-example": lambda: fl.load_scenario(EXAMPLES / "ellipse_hollow.toml"),
    "paper-fig3": lambda: fl.load_scenario(EXAMPLES / "paper_fig3.toml"),
}
PER_RING = 45  # 7 rings: 315 placements
COORDINATES = ("displacement", "force")
#: (seed, budget) of the RRT runs on a certified-unreachable placement, per coordinates; on every
#: LONG_EVERY-th of them also LONG_RUN (a failing force tree may explore 20,000 states: seconds)
UNREACHABLE_RUNS = [(0, 2_000), (1, 2_000), (2, 2_000)]
LONG_RUN, LONG_EVERY = (3, 20_000), 3
#: ... and on any other placement (to count what the RRT solves)
OTHER_RUNS = [(0, 2_000)]


@cache
def ring(name: str):
    sc = RINGS[name]()
    obj = sc.build_object()
    return sc, obj, PreparedRing.of(obj, sc.support_nodes)


def random_placements(name: str, count: int, rng: np.random.Generator):
    """Up to ``count`` distinct random placements with a goal and a start that is not isolated."""
    sc, obj, pre = ring(name)
    g = sc.grasp
    n, sup = len(obj.nodes), set(sc.support_nodes)
    out, seen = [], set()
    for _ in range(40 * count):
        if len(out) == count:
            break
        pair = tuple(int(i) for i in rng.choice(n, 2, replace=False))
        if sup & set(pair) or pair in seen:
            continue
        seen.add(pair)
        space = HollowCSpace.build(obj, pair, sc.support_nodes, g.friction, prepared=pre)
        goal = least_work_goal(space)
        if goal.feasible and space.start_cone()[1] > space.rtol:
            out.append((pair, space, goal))
    return out


def bound(name: str, pair) -> dict:
    """The ring's scenario with the fingers on ``pair`` (what a certificate binds)."""
    sc = ring(name)[0]
    pts = sc.outline
    return sc.replace(grasp={"fingers": [pts[pair[0]].tolist(), pts[pair[1]].tolist()]}).to_dict()


def assert_exact_path(space, goal, path, what):
    assert np.array_equal(path[0], np.zeros(4)), what
    assert np.array_equal(path[-1], goal.psi), what
    for a, b in zip(path[:-1], path[1:]):
        assert check_segment(space, a, b).valid, what


def rrt_solves(name, space, goal, runs, what) -> dict:
    """Which coordinates solve the placement in any of ``runs``; every success's paths are exact and its
    tree inside the certifier's box."""
    sc = ring(name)[0]
    half = 3.0 * np.linalg.norm(space.U.T @ goal.psi) * (1 + 1e-9)
    solved = {}
    for c in COORDINATES:
        solved[c] = False
        for seed, budget in runs:
            opts = sc.spec.planner.model_copy(update={"max_iterations": budget, "coordinates": c})
            res = plan_path(space, goal.psi, opts, np.random.default_rng(seed))
            assert np.all(np.abs(res.tree @ space.U) <= half), (what, c, seed)
            if res.success:
                assert_exact_path(space, goal, res.rrt_path, (what, c, seed))
                assert_exact_path(space, goal, res.path, (what, c, seed))
                solved[c] = True
                break
    return solved


@pytest.mark.parametrize("name", list(RINGS))
def test_rrt_successes_are_never_certified_unreachable(name):
    entropy = np.random.SeedSequence().entropy
    rng = np.random.default_rng(entropy)
    placements = random_placements(name, PER_RING, rng)
    assert len(placements) >= 0.8 * PER_RING, (name, entropy)
    tally = {"placements": len(placements), REACHABLE: 0, UNREACHABLE: 0, UNREACHABLE_WITHIN: 0, "unknown": 0,
             "rrt displacement": 0, "rrt force": 0, "force only": 0, "displacement only": 0,
             "budget 20,000": 0}
    for pair, space, goal in placements:
        what = (name, pair, f"placement seed {entropy}")
        v = certify(space, goal, CertifyOptions(max_seconds=10.0), bound(name, pair))
        tally[v.verdict] += 1
        proof = v.verdict in (UNREACHABLE, UNREACHABLE_WITHIN)  # either covers the RRT's box
        if v.verdict == REACHABLE:
            assert_exact_path(space, goal, v.path, what)
        runs = OTHER_RUNS
        if proof:
            runs = UNREACHABLE_RUNS + ([LONG_RUN] if tally[UNREACHABLE] % LONG_EVERY == 1 else [])
            tally["budget 20,000"] += len(runs) > len(UNREACHABLE_RUNS)
        solved = rrt_solves(name, space, goal, runs, what)
        for c in COORDINATES:
            tally[f"rrt {c}"] += solved[c]
        tally["force only"] += solved["force"] and not solved["displacement"]
        tally["displacement only"] += solved["displacement"] and not solved["force"]
        if proof:
            assert not any(solved.values()), what
            assert check(json.loads(json.dumps(v.certificate.to_json())))[0], what
    print(f"\n{name}: {tally} (placement seed {entropy})")
    assert tally["rrt displacement"] > 0 and tally[UNREACHABLE] + tally[UNREACHABLE_WITHIN] > 0  # can fail


@pytest.mark.parametrize("name", ["ellipse-36", "flat-32", "round-40", "ellipse-example"])
def test_globally_unreachable_placements_resist_every_documented_option(name):
    """An 'unreachable' placement (no valid lift-off state at all) is planned neither by the RRT with
    force coordinates, sample_scale 10 and 30,000 iterations (two seeds), nor by the certifier with
    a box ten times larger; its certificate checks."""
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    proven = 0
    for pair, space, goal in random_placements(name, 30, rng):
        if proven == 3:
            break
        v = certify(space, goal, CertifyOptions(max_seconds=np.inf, max_cells=30_000), bound(name, pair))
        if v.verdict != UNREACHABLE:
            continue
        proven += 1
        assert check(json.loads(json.dumps(v.certificate.to_json())))[0], (name, pair)
        opts = ring(name)[0].spec.planner.model_copy(
            update={"max_iterations": 30_000, "coordinates": "force", "sample_scale": 10.0})
        for seed in (0, 1):
            assert not plan_path(space, goal.psi, opts, np.random.default_rng(seed)).success, (name, pair, seed)
        big = certify(space, goal, CertifyOptions(max_seconds=np.inf, max_cells=60_000, box=30.0, max_box=30.0))
        assert big.verdict != REACHABLE and not big.reason.startswith("not unreachable"), (name, pair, big.reason)
    assert proven  # the test can fail
