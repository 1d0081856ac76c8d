"""The hollow sweep backend (:class:`fingerlift.hollow.sweeper.HollowSweeper`): every trial draws
from its own seed, and the certifier's pre-pass stands for the trials only when the planner's
sampling box lies inside the proven box.

The seed test pins a mutation gap (tried by hand: giving every trial the same seed fails it).
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from rings import ring_toml

import fingerlift as fl
import fingerlift.hollow.sweeper as hollow_sweeper
from fingerlift.hollow.sweeper import HollowSweeper
from fingerlift.sweep import placements


@pytest.fixture(scope="module")
def small_ring():
    """The sweep tests' 24-node ring (tests/rings.py), as tests/sweep/test_store_hardening.py sweeps it."""
    return fl.Scenario.from_dict(tomllib.loads(ring_toml(mu=0.8)))


@pytest.fixture(scope="module")
def verdict_ring():
    """The same ring with the seed and name of tests/sweep/test_verdicts.py."""
    return fl.Scenario.from_dict(tomllib.loads(ring_toml(seed=5, name="verdict-ring")))


def test_every_trial_draws_from_its_own_seed(small_ring, monkeypatch):
    scenario = small_ring
    seen = []
    real = hollow_sweeper.plan_hollow

    def spy(sc, seed, **kw):
        seen.append(seed)
        return real(sc, seed, **kw)

    monkeypatch.setattr(hollow_sweeper, "plan_hollow", spy)
    sweeper = hollow_sweeper.HollowSweeper(scenario)
    # a placement whose trials need the random planner (trial 0 does not reach the goal from rest)
    for pair in placements(scenario, 2):
        seen.clear()
        rows, ex = sweeper.placement(pair, 4)
        if ex is None and rows[0].iterations:
            break
    else:
        pytest.fail("no placement needs the random planner")
    assert len(seen) == 4
    states = [tuple(s.generate_state(4)) for s in seen]
    assert len(set(states)) == 4  # four different streams
    for t, s in enumerate(seen):  # and each the documented one
        assert tuple(s.generate_state(4)) == tuple(
            np.random.SeedSequence([scenario.seed, pair[0], pair[1], t]).generate_state(4))


def test_the_pre_pass_needs_the_sampling_box_inside_the_proven_box(verdict_ring):
    scenario = verdict_ring
    assert HollowSweeper(scenario).prepass_applies()
    assert not HollowSweeper(scenario.replace(planner={"sample_scale": 2.75})).prepass_applies()
    assert HollowSweeper(scenario.replace(planner={"sample_scale": 1.6})).prepass_applies()  # 2.1 <= 3
    # in force coordinates the samples are cut to |q_i| <= 2 sample_scale |q_goal|
    assert HollowSweeper(scenario.replace(planner={"coordinates": "force"})).prepass_applies()
    assert not HollowSweeper(scenario.replace(planner={"coordinates": "force", "sample_scale": 1.6})).prepass_applies()
    assert not HollowSweeper(scenario.replace(mechanics={"model": "nonlinear"})).prepass_applies()
