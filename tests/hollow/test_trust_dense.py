"""The trust check's worst state against a dense exact replay: besides the cone margins
(tests/hollow/test_exact.py), the support/table force it reports is within 1e-3 of the weight of
a 200-states-per-segment replay, under the paper's two supports and with every node on the table.

The dense replay is the same exact ring continued along the same path at ten times the states
(``replay_exact``); elastic equilibria do not remember the way, so the force at the goal must not
depend on the sampling, and the dense replay's margins bound the reported ones from above.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.hollow.exact import exact_grasp, nonlinear_report, replay_exact

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DENSE = 200  # states per segment
FORCE_TOL = 1e-3  # of the weight
ANGLE_TOL = 0.05  # degrees


def dense_margins(states, space):
    """Smallest narrowed-cone and true-cone margins (deg) over the states with finger force,
    written out here: the angle between each finger force and its deformed inward normal."""
    narrow = true = math.inf
    floor = 1e-9 * space.weight
    for s in states:
        f, a = s.finger_forces, s.normals
        th = np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))
        has = np.linalg.norm(f, axis=1) > floor
        if has.any():
            narrow = min(narrow, math.degrees(math.atan(space.kappa * space.mu) - th[has].max()))
            true = min(true, math.degrees(math.atan(space.mu) - th[has].max()))
    return narrow, true


def compare(report, dense, space, size):
    W = space.weight
    goal = dense["states"][-1]
    # the table force at the goal: every node's (or both supports') force, summed
    assert abs(report["table_force_at_goal"] - float(goal.support_forces.sum())) <= FORCE_TOL * W
    # where the goal does not lift, the dense replay's true lift-off carries nothing, as the report's
    if not report["lifts_at_goal"]:
        assert dense["lift"] and float(dense["lift"][-1].support_forces.sum()) <= FORCE_TOL * W
        assert abs(report["extra_lift"] - dense["extra_lift"]) <= 1e-6 * size
    # no table force pulls anywhere along the dense replay (unilateral contacts)
    every = dense["states"] + dense["lift"]
    assert min(float(s.support_forces.min()) for s in every) >= -FORCE_TOL * W
    narrow, true = dense_margins(every, space)
    assert report["min_cone_margin_deg"] <= narrow + 1e-6  # never more optimistic than the dense replay
    assert abs(report["min_cone_margin_deg"] - narrow) <= ANGLE_TOL
    assert abs(report["min_true_cone_margin_deg"] - true) <= ANGLE_TOL
    return every


@pytest.mark.parametrize("name", ["ellipse_hollow", "paper_fig3"])
def test_two_supports_force_and_margins_against_a_dense_replay(name):
    """The example ellipse (its linear goal leaves a quarter of the weight on the table under exact
    mechanics) and the paper's (it lifts), on their two supports."""
    sc = fl.load_scenario(EXAMPLES / f"{name}.toml")
    p = fl.plan(sc, seed=1, do_replay=False)
    obj = sc.build_object()
    report = nonlinear_report(obj, p.space, p.path.path)
    dense = replay_exact(exact_grasp(obj, p.space), p.space, p.path.path, DENSE)
    if name == "ellipse_hollow":
        assert not report["lifts_at_goal"] and report["table_force_at_goal"] > 0.1 * p.space.weight  # a real force
    compare(report, dense, p.space, p.space.size)


def tall_ring():
    """An ellipse 15 cm tall and 10 cm wide standing on its narrow end (E = 80 MPa, 60 nodes),
    held at mid-height: the issue's tall ring, whose true-cone margin the old sampled check
    put near -0.4 degrees."""
    return fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").replace(
        object={"width": 0.1, "height": 0.15, "nodes": 60}, material={"young": 8e7},
        grasp={"fingers": [[-0.05, 0.075], [0.05, 0.075]]})


def test_tall_ring_worst_state_against_a_dense_replay():
    """The tall ring: the trust check's worst narrowed-cone and true-cone margins and its table
    force at the goal agree with a replay of 200 states per segment (independent solves,
    continued from the exact rest state, each support's release located by 40 bisections
    between the dense states where its contact changes) within 0.05 degrees and 1e-3 of the
    weight, and are never more optimistic than the 200 states. The worst state is where the
    supports release: a replay of 20 states per segment alone misses it by far more than the
    tolerance (its true-cone margin is the old check's optimistic one)."""
    sc = tall_ring()
    assert sc.spec.object.height > sc.spec.object.width
    p = fl.plan(sc, seed=1, do_replay=False)
    assert p.feasible
    obj, space = sc.build_object(), p.space
    report = nonlinear_report(obj, space, p.path.path)
    assert report["error"] is None
    grasp = exact_grasp(obj, space)
    path = np.asarray(p.path.path, float)
    states, events, state = [], [], grasp.rest_state()
    for a, b in zip(path[:-1], path[1:]):
        ts = np.linspace(0.0, 1.0, DENSE)
        for t0, t1 in zip(ts[:-1], ts[1:]):
            nxt = grasp.solve(a + t1 * (b - a), state)
            if (nxt.active != state.active).any():  # a support touches or releases in between
                lo, hi, lo_state = t0, t1, state
                for _ in range(40):
                    mid = 0.5 * (lo + hi)
                    m = grasp.solve(a + mid * (b - a), lo_state)
                    events.append(m)
                    if (m.active == state.active).all():
                        lo, lo_state = mid, m
                    else:
                        hi = mid
            states.append(nxt)
            state = nxt
    assert events  # the supports release along the path
    W = space.weight
    goal = states[-1]
    assert report["lifts_at_goal"] and goal.lifted
    assert abs(report["table_force_at_goal"] - float(goal.support_forces.sum())) <= FORCE_TOL * W
    assert min(float(s.support_forces.min()) for s in states) >= -FORCE_TOL * W
    narrow, true = dense_margins(states + events, space)
    narrow200, true200 = dense_margins(states, space)
    assert abs(report["min_cone_margin_deg"] - narrow) <= ANGLE_TOL
    assert abs(report["min_true_cone_margin_deg"] - true) <= ANGLE_TOL
    assert report["min_cone_margin_deg"] <= narrow200 + 1e-6 and report["min_true_cone_margin_deg"] <= true200 + 1e-6
    assert true < -0.5  # the fingers slip at the release: well outside the true cone
    coarse = replay_exact(grasp, space, path, 20)
    _, true20 = dense_margins(coarse["states"] + coarse["lift"], space)
    assert true20 - true > 10 * ANGLE_TOL  # sampled alone, the check would be far too optimistic


@pytest.mark.slow  # (the soft box's exact replay with every node a unilateral contact, 200 states a segment)
def test_soft_box_every_node_force_and_margins_against_a_dense_replay():
    """The soft box with every node on the table: the reported table force, margins and
    penetration against the dense replay, whose every state keeps every node above the table."""
    sc = fl.load_scenario(EXAMPLES / "box_hollow_soft.toml")
    p = fl.plan(sc, seed=1, do_replay=False)
    assert p.feasible
    obj = sc.build_object()
    contacts = p.table.rest.table_nodes
    report = nonlinear_report(obj, p.space, p.path.path, table_contacts=contacts)
    assert report["error"] is None and report["table"] == "nodes"
    dense = replay_exact(exact_grasp(obj, p.space, contacts), p.space, p.path.path, DENSE)
    every = compare(report, dense, p.space, p.space.size)
    assert min(float(s.positions[:, 1].min()) for s in every) >= -1e-9 * p.space.size


@pytest.mark.slow  # (eight random rings, each replayed densely with every node a unilateral contact: ~15 s)
def test_property_every_node_worst_state_against_a_dense_replay():
    """Random rings, soft and stiff, with every node on the table: the trust check's table force at
    the goal, its worst margins and the penetration agree with a 200-states-per-segment replay
    (1e-3 of the weight, 0.05 degrees, every node above the table by 1e-9 of the size)."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    @settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(aspect=st.floats(0.6, 1.5), log_young=st.floats(6.8, 9.0))
    def check(aspect, log_young):
        sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").replace(
            object={"width": 0.1, "height": 0.1 * aspect, "nodes": 48}, material={"young": 10.0**log_young},
            grasp={"fingers": [[-0.05, 0.05 * aspect], [0.05, 0.05 * aspect]]}, mechanics={"table": "nodes"},
            planner={"max_iterations": 500})
        p = fl.plan(sc, seed=1, do_replay=False)
        if not p.feasible:
            return
        obj = sc.build_object()
        contacts = p.table.rest.table_nodes
        report = nonlinear_report(obj, p.space, p.path.path, table_contacts=contacts)
        if report["error"] is not None or report["min_cone_margin_deg"] is None:
            return
        try:
            dense = replay_exact(exact_grasp(obj, p.space, contacts), p.space, p.path.path, DENSE)
        except Exception:  # no exact replay: nothing to compare
            return
        every = compare(report, dense, p.space, p.space.size)
        assert min(float(s.positions[:, 1].min()) for s in every) >= -1e-9 * p.space.size

    check()
