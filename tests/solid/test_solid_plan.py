"""The plan of solids (fingerlift.solid.plan: the rounds' steps, post-processing, replay) on the
example sponge meshed coarsely (30 boundary nodes), where one squeeze-then-lift round plans it:
its path, the replay as the same computations as the planner's (identical states), the shortcut
pass, and the plan's repeatability."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.solid.plan import plan_solid, replay_path, shortcut, squeeze_then_lift
from fingerlift.solid.space import SolidExtender

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"


@pytest.fixture(scope="module")
def coarse():
    d = tomllib.loads(EXAMPLE.read_text())
    d["object"]["nodes"] = 30
    sc = fl.Scenario.from_dict(d)
    return sc, plan_solid(sc)


def test_one_squeeze_then_lift_round_plans_the_lift(coarse):
    sc, plan = coarse
    assert plan.feasible and plan.reason is None
    assert [r["found_by"] for r in plan.rounds] == ["squeeze-lift"] and plan.rounds[0]["iterations"] == 0
    s, l = plan.goal.phi
    np.testing.assert_array_equal(plan.rrt_path, [[0.0, 0.0], [s, 0.0], [s, l]])
    # post-processed: a subsequence of the planner's path, from rest to the goal
    assert all(any(np.array_equal(p, q) for q in plan.rrt_path) for p in plan.path)
    assert np.array_equal(plan.path[0], [0, 0]) and np.array_equal(plan.path[-1], plan.goal.phi)
    n = sc.spec.replay.states_per_segment
    assert len(plan.states) == 1 + (len(plan.path) - 1) * n
    assert [r.vertex for r in plan.states].count(True) == len(plan.path)
    end = plan.states[-1].state
    assert len(end.table_nodes) == 0 and plan.work == end.work > 0  # lifted, the fingers did work
    assert plan.stats == {"simulations": 2, "events": plan.stats["events"], "rounds": 1}


def test_the_replay_repeats_the_planners_simulations(coarse):
    _, plan = coarse
    space = plan.space
    states, why = replay_path(space, plan.path, 4)
    assert why is None and len(states) == 1 + 4 * (len(plan.path) - 1)
    st = space.start
    for k, b in enumerate(plan.path[1:], start=1):
        st = space.motion(st, b).state  # the same computations from the start: the same states, bit for bit
        vertex = states[4 * k]
        assert vertex.vertex and np.array_equal(vertex.phi, b)
        assert np.array_equal(vertex.state.u, st.u) and np.array_equal(vertex.state.force, st.force)
        np.testing.assert_allclose(vertex.state.centres, space.centres(b), atol=1e-15)
    # a path through the table is reported up to where it leaves the C-space
    bad, why = replay_path(space, np.array([[0.0, 0.0], [0.0, -0.1]]), 4)
    assert why.startswith("the replay leaves the C-space at Phi = ") and len(bad) == 1


def test_the_squeeze_then_lift_path_needs_a_squeeze_and_draws_nothing(coarse):
    _, plan = coarse
    space = plan.space
    ext = SolidExtender(space)
    assert squeeze_then_lift(space, [0.0, 1e-3], ext) is None and ext.simulations == 0
    res = squeeze_then_lift(space, plan.goal.phi, ext)
    assert res.success and res.iterations == 0 and ext.simulations == 2
    np.testing.assert_array_equal(res.path, plan.rrt_path)
    two = space.motion(space.motion(space.start, res.path[1]).state, res.path[2]).state
    assert np.array_equal(res.payloads[-1].u, two.u)  # the state the two motions reach


def test_the_shortcut_jumps_to_the_farthest_vertex_its_exact_state_reaches(coarse):
    _, plan = coarse
    space = plan.space
    s, l = plan.goal.phi
    path = np.array([[0.0, 0.0], [s, 0.0], [s, 0.5 * l], [s, l]])  # a vertex half way up the lift
    payloads = [space.start]
    for b in path[1:]:
        payloads.append(space.motion(payloads[-1], b).state)
    keep = shortcut(space, path, payloads)
    assert not plan.straight["feasible"]  # rest -> goal in one motion fails: two segments at least
    # from rest, the farthest vertex whose straight motion is valid (recomputed here), then on
    far = max(j for j in (1, 2) if space.motion(space.start, path[j]).t >= 1.0)
    assert keep == [0, far, 3]


def test_the_same_seed_plans_the_same(coarse):
    sc, plan = coarse
    again = plan_solid(sc, seed=sc.seed)
    assert json.dumps(again.to_json()) == json.dumps(plan.to_json())
