"""Solid planning (Section IV): goal estimate, planning loop, replay, plan.json and figures.

Every plan made here goes through the independent state checker of ``solid_checker``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from solid_checker import check_plan

import fingerlift as fl
from fingerlift.scenario import Scenario
from fingerlift.solid.contact import STICK, aggregate_forces, solve_state
from fingerlift.solid.goal import GOAL_CONE_MARGIN, LIFT_CLEARANCE, estimate_goal
from fingerlift.solid.plan import GOAL_AGREEMENT, plan_solid

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"


def checked(scenario, seed=None):
    result = plan_solid(scenario, seed=seed)
    data = json.loads(json.dumps(result.to_json()))  # plain JSON, as written to plan.json
    check_plan(data, scenario.build_object(), scenario.spec.replay.states_per_segment)
    return result, data


@pytest.fixture(scope="module")
def example():
    scenario = fl.load_scenario(EXAMPLE)
    result, data = checked(scenario)
    return scenario, result, data


def test_example_plans_and_lifts(example):
    scenario, result, data = example
    assert result.feasible and result.reason is None
    goal = data["states"][-1]
    assert goal["phi"] == data["goal"] and goal["table_contacts"] == []
    assert data["work"] > 0
    assert data["rounds"][-1]["lifted"]


def test_plan_json_has_the_spec_fields(example):
    _, _, data = example
    for key in ("kind", "mu", "kappa", "finger_radius", "seed", "finger_centres", "basis", "feasible", "reason",
                "goal", "work", "rrt_path", "path", "straight", "states"):
        assert key in data
    assert set(data["straight"]) >= {"feasible", "first_violation"}
    n = len(data["states"][0]["displacement"])
    for s in data["states"]:
        assert set(s) >= {"phi", "displacement", "forces", "finger_contacts", "table_contacts", "slipping"}
        assert len(s["displacement"]) == len(s["forces"]) == n and len(s["finger_contacts"]) == 2
    fv = data["straight"]["first_violation"]
    assert fv is None or len(fv) == 2


def test_same_seed_same_plan(example):
    scenario, _, data = example
    again = plan_solid(scenario).to_json()
    assert json.dumps(again, sort_keys=True) == json.dumps(data, sort_keys=True)
    seq = np.random.SeedSequence(7)
    a = json.dumps(plan_solid(scenario, seed=seq).to_json(), sort_keys=True)
    b = json.dumps(plan_solid(scenario, seed=np.random.SeedSequence(7)).to_json(), sort_keys=True)
    assert a == b


def test_goal_estimate_minimizes_energy_on_the_lift_off_line(example):
    scenario, result, _ = example
    space = result.space
    est = result.goal
    glued = est.glued  # the estimate holds this contact region glued, without the table
    phi0, v0 = est.line
    lo, hi = est.interval
    assert lo <= est.t <= hi
    K, G = space.obj.stiffness(), space.obj.gravity()
    model = space.model

    def probe(t):
        s = solve_state(model, glued, space.centres(phi0 + t * v0))
        d = model.condensation.displacement(s.u.ravel())
        return s, 0.5 * d @ (K @ d) - G @ d

    s_star, e_star = probe(est.t)
    y = model.reference[:, 1] + s_star.u[:, 1]
    assert y.min() == pytest.approx(LIFT_CLEARANCE * model.size, rel=1e-6)
    dt = 0.05 * np.linalg.norm(est.phi)
    for t in (est.t - dt, est.t + dt):
        if lo <= t <= hi:
            assert probe(t)[1] >= e_star - 1e-12 * abs(e_star)
    agg = aggregate_forces(model, s_star)
    k = (1 - GOAL_CONE_MARGIN) * space.kappa * model.mu  # inside the narrowed cone by the margin
    assert np.all(np.abs(agg[:, 0]) <= k * agg[:, 1] + 1e-9 * model.weight)  # eqs. (29, 30)
    assert agg[:, 1].sum() > 0
    if est.t == hi:  # the energy's minimum beyond the interval: the goal is on the margin's cone edge
        assert np.max(np.abs(agg[:, 0]) / agg[:, 1]) == pytest.approx(k, rel=1e-6)


def test_rounds_agree_on_the_goal(example):
    """The loop stops when the goal re-estimated from the region reached moves by at most
    GOAL_AGREEMENT of |Phi*|; the planned goal is that round's, reached by the squeeze-then-lift
    path 0 -> (s*, 0) -> Phi* when it served the round."""
    scenario, result, data = example
    last = data["rounds"][-1]
    assert last["agree"] and last["lifted"] and last["goal_change"] <= GOAL_AGREEMENT
    assert np.linalg.norm(np.subtract(last["next_goal"], last["goal"])) == pytest.approx(
        last["goal_change"] * np.linalg.norm(last["goal"]), rel=1e-9)
    assert all(not r["agree"] and r["goal_change"] > GOAL_AGREEMENT for r in data["rounds"][:-1] if "goal_change" in r)
    assert data["goal"] == last["goal"]
    for before, after in zip(data["rounds"][:-1], data["rounds"][1:]):
        assert after["goal"] == before["next_goal"]  # each round's goal is the previous one's re-estimate
    if last["found_by"] == "squeeze-lift":
        assert last["iterations"] == 0
        s, l = data["goal"]
        assert data["rrt_path"] == [[0.0, 0.0], [s, 0.0], [s, l]]


def test_estimate_needs_both_fingers(example):
    _, result, _ = example
    space = result.space
    est = estimate_goal(space, space.start, [0.0, 0.0])  # at rest: fingers touch, table holds
    assert est.contacts == ((space.finger_nodes[0],), (space.finger_nodes[1],))


def test_figures(example, tmp_path):
    from PIL import Image

    from fingerlift.viz.solid import write_figures

    _, result, _ = example
    files = write_figures(result, tmp_path)
    assert {f.suffix for f in files} == {".png", ".gif"} and len(files) == 6
    for f in files:
        assert f.stat().st_size > 10_000
    assert Image.open([f for f in files if f.suffix == ".gif"][0]).n_frames > 10


def test_space_basis(example):
    _, result, data = example
    B = result.space.basis
    assert np.allclose(B.T @ B, np.eye(2), atol=1e-14)
    c = np.asarray(data["finger_centres"])
    assert (B[:2, 0] @ (c[1] - c[0])) > 0  # positive s moves finger 1 toward finger 2


def test_unliftable_reports_a_reason():
    scenario = fl.load_scenario(EXAMPLE).replace(grasp={"mu": 0.0})
    result, data = checked(scenario)
    assert not result.feasible and result.reason
    assert data["feasible"] is False and data["states"][0]["phi"] == [0.0, 0.0]


# -- property tests over random solids -----------------------------------------------------------
def solid_scenario(outline_kind, size, aspect, young, mu, nodes, radius, seed, finger_height=0.5):
    w = size
    h = size * aspect
    obj = {"kind": "solid", "nodes": nodes, "depth": 0.02}
    if outline_kind == "ellipse":
        obj.update(shape="ellipse", width=w, height=h)
        fingers = [[-w / 2 * np.sqrt(1 - (2 * finger_height - 1) ** 2), h * finger_height],
                   [w / 2 * np.sqrt(1 - (2 * finger_height - 1) ** 2), h * finger_height]]
    else:  # a house-shaped hexagon with vertical sides, fingers on the sides
        obj.update(shape="polygon", vertices=[[0, 0], [w, 0], [w, 0.7 * h], [0.6 * w, h], [0.4 * w, h], [0, 0.7 * h]])
        fingers = [[0, 0.7 * h * finger_height], [w, 0.7 * h * finger_height]]
    data = {"name": f"random-{outline_kind}", "seed": seed, "object": obj,
            "material": {"young": young, "poisson": 0.3, "density": 600},
            "grasp": {"mu": mu, "kappa": 0.9, "fingers": fingers, "finger_radius": radius},
            "planner": {"max_iterations": 150}}
    return Scenario.from_dict(data)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["ellipse", "polygon"]), size=st.floats(0.06, 0.14), aspect=st.floats(0.5, 0.9),
       young=st.sampled_from([5e4, 2e5, 1e6]), mu=st.floats(0.4, 1.0), nodes=st.sampled_from([30, 42]),
       radius=st.floats(0.006, 0.015), height=st.floats(0.35, 0.6), seed=st.integers(0, 5))
def test_random_solids_obey_the_checker(kind, size, aspect, young, mu, nodes, radius, height, seed):
    try:
        scenario = solid_scenario(kind, size, aspect, young, mu, nodes, radius, seed, height)
    except fl.ScenarioError:
        return  # a finger point off the outline for this shape: not a solid-planning case
    result, data = checked(scenario)
    assert result.feasible == data["feasible"]
    if not result.feasible:
        assert data["reason"]


@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1))
def test_seed_reproduces_random_solid(seed):
    scenario = solid_scenario("polygon", 0.1, 0.7, 2e5, 0.8, 30, 0.01, 0)
    a = json.dumps(plan_solid(scenario, seed=seed).to_json(), sort_keys=True)
    b = json.dumps(plan_solid(scenario, seed=seed).to_json(), sort_keys=True)
    assert a == b


# -- regressions from the placement sweep (stride 8, 40 iterations) ---------------------------
SWEEP_PAIRS = [(16, 24), (16, 48), (16, 56), (24, 56), (48, 56)]


def test_contact_rolling_onto_the_next_node_has_no_force_jump():
    """Placement (48, 56): fingertip 1 grazes node 48 and reaches node 49. The event locates node
    49 within the length tolerance of the circle; gluing it there (not snapped onto the circle)
    keeps the forces continuous, so the squeeze goes on instead of stopping at a spurious
    tensile force ("cannot locate an event", NaN steps before the crossing test was fixed)."""
    from fingerlift.solid.contact import contact_normals
    from fingerlift.solid.goal import SQUEEZE_LIMIT
    from fingerlift.solid.space import SolidSpace
    from fingerlift.sweep import placement_scenario

    space = SolidSpace.of(placement_scenario(fl.load_scenario(EXAMPLE), (48, 56)))
    model, state = space.model, space.start
    s_max = SQUEEZE_LIMIT * float(np.linalg.norm(state.centres[1] - state.centres[0]))
    for k in range(1, 31):
        seg = space.motion(state, np.array([k * s_max / 40, 0.0]))
        assert seg.t == 1.0 and seg.violation is None, (k, seg.violation)
        state = seg.state
        for _, s0, _ in seg.steps + [(None, state, None)]:
            touch = s0.mode >= STICK
            fn = np.sum(s0.force * contact_normals(model, s0), axis=1)[touch]
            assert np.all(np.isfinite(s0.u)) and np.all(fn >= -1e-9 * model.weight)


def test_sweep_placements_plan_or_fail_cleanly():
    """The placements where the sweep met NaN steps and SVD failures: every plan ends with a
    short reason (never a numerical error) and the feasible ones pass the checker."""
    from fingerlift.sweep import placement_scenario

    scenario = fl.load_scenario(EXAMPLE).replace(planner={"max_iterations": 40})
    for pair in SWEEP_PAIRS:
        result, _ = checked(placement_scenario(scenario, pair), seed=0)
        if not result.feasible:
            assert result.reason and "nan" not in result.reason and "cannot locate" not in result.reason, \
                (pair, result.reason)


def test_plan_json_keeps_the_spec_keys_for_sweep_seeds_and_unplaceable_fingertips():
    scenario = fl.load_scenario(EXAMPLE).replace(planner={"max_iterations": 40})
    data = plan_solid(scenario, seed=np.random.SeedSequence([1, 55, 18, 0])).to_json()
    assert data["seed"] == {"entropy": [1, 55, 18, 0], "spawn_key": []}
    json.dumps(data, allow_nan=False)
    # fingertips far too large to touch the sides without cutting into the table
    big = scenario.replace(grasp={"finger_radius": 0.05})
    data = plan_solid(big, seed=0).to_json()
    assert data["feasible"] is False and data["reason"]
    for key in ("finger_centres", "basis", "goal", "work", "rrt_path", "path", "straight", "states"):
        assert key in data


@pytest.mark.slow
def test_the_graded_example_converges_under_refinement():
    """Issue #14's criterion on the graded example (benchmarks/bench_solid_convergence.py): the
    planned goal and the work change by less than 2 % between the two finest of three levels
    (patch_nodes 6, 9, 13 with the coarse spacing refined alike; about 30 s)."""
    base = fl.load_scenario(Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid_area.toml")
    out = []
    for pn in (6.0, 9.0, 13.0):
        coarse = int(round(50 * pn / 6))
        res = plan_solid(base.replace(object={"patch_nodes": pn, "nodes": 4 * (coarse // 4) + 2}))
        assert res.feasible and res.rounds[-1]["agree"]
        out.append((res.goal.phi, res.work, [len(res.states[-1].state.nodes_of(j)) for j in range(2)]))
    (g1, w1, p1), (g2, w2, p2) = out[-2:]
    assert np.linalg.norm(g2 - g1) < 0.02 * np.linalg.norm(g2)
    assert abs(w2 - w1) < 0.02 * w2
    assert min(p2) > min(p1) >= 5  # the patch spans more nodes as the mesh is refined


def test_the_extender_reports_progress_while_it_simulates(monkeypatch):
    """The RRT's edge simulations print a progress line (motions, events, seconds) at most every
    PROGRESS_SECONDS: a long solid plan is never silent."""
    import fingerlift.solid.space as space_module

    class Space:  # motions that complete at once, three events each
        def motion(self, payload, b):
            return type("Seg", (), {"events": 3, "t": 1.0, "state": None})()

    lines = []
    monkeypatch.setattr(space_module, "PROGRESS_SECONDS", 0.0)
    ext = space_module.SolidExtender(Space(), progress=lines.append)
    for _ in range(2):
        ext.extend(None, np.zeros(2), np.ones(2))
    assert lines[-1].startswith("solid: 2 motions simulated (6 contact events), ")
    monkeypatch.setattr(space_module, "PROGRESS_SECONDS", 3600.0)
    ext.extend(None, np.zeros(2), np.ones(2))
    assert len(lines) == 2
