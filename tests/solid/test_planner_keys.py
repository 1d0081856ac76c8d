"""The solid planner's budgets as [planner] keys, and eq. (24) for solids (the vulnerability sampler)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from solid_checker import check_plan

import fingerlift as fl
from fingerlift.scenario import PlannerSpec
from fingerlift.solid import goal as goal_mod
from fingerlift.solid import plan as plan_mod
from fingerlift.solid.plan import plan_solid
from fingerlift.solid.space import SolidSpace, VulnerabilitySampler, vulnerability

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml"


def test_defaults_are_the_former_constants():
    p = PlannerSpec()
    assert (p.solid_iterations, p.max_rounds) == (plan_mod.SOLID_ITERATIONS, plan_mod.MAX_ROUNDS) == (400, 4)
    assert (p.squeeze_limit, p.squeeze_samples) == (goal_mod.SQUEEZE_LIMIT, goal_mod.SQUEEZE_SAMPLES) == (0.1, 40)
    assert p.solid_sampler == "uniform"


def test_budget_keys_bound_the_planner():
    sc = fl.load_scenario(EXAMPLE).replace(planner={"max_rounds": 1, "solid_iterations": 3, "squeeze_samples": 8})
    result = plan_solid(sc)
    assert len(result.rounds) == 1 and result.rounds[0]["iterations"] <= 3
    space = result.space
    s_max = 0.1 * float(np.linalg.norm(space.start.centres[1] - space.start.centres[0]))
    k = result.squeeze["s"] / (s_max / 8)
    assert abs(k - round(k)) < 1e-9  # a whole number of the 8 squeeze steps


def test_vulnerability_acceptance_is_eq_24():
    sc = fl.load_scenario(EXAMPLE)
    space = SolidSpace.of(sc)
    smp = VulnerabilitySampler(space, np.array([1e-3, 3e-3]), 1.5, mean=0.0, sigma=0.5)
    assert smp.acceptance(np.array([0.0, 0.0])) == 1.0
    assert smp.acceptance(np.array([0.5, 1.0])) == pytest.approx(np.exp(-(0.25 + 1.0) / 0.5))
    assert smp.acceptance(np.array([1.01, 0.0])) == 0.0  # outside the cone: never sampled near
    np.testing.assert_array_equal(vulnerability(space, space.start), [0.0, 0.0])


def test_vulnerability_sampling_plans_valid_paths():
    sc = fl.load_scenario(EXAMPLE).replace(planner={"solid_sampler": "vulnerability"})
    result = plan_solid(sc)
    data = json.loads(json.dumps(result.to_json()))
    check_plan(data, sc.build_object(), sc.spec.replay.states_per_segment)
    assert result.feasible and "rejections" in result.stats
