"""The levelling of the exact lift-off family (exact_plan._level): a secant whose step is capped
at LEVEL_STEP_RTOL of the object's size, so that the goal search does not hang on round-off.

Where the support heights barely depend on tau (near a fold of the lift-off family) the
secant's slope is a difference of nearly equal numbers; uncapped, its step was many times the
object's size on the placements below, and the hanging continuation over that finger motion
landed, by round-off, on different equilibria under the NumPy and the compiled kernels (their
goals differed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
import fingerlift.hollow.exact_plan as ep
from fingerlift.fem import exact_kernels
from fingerlift.fem.exact_ring import ExactSolveError
from fingerlift.hollow.cspace import HollowCSpace
from fingerlift.hollow.exact import clear_rest_cache, exact_grasp
from fingerlift.hollow.goal import least_work_goal
from fingerlift.sweep.placements import placement_scenario

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"
#: Placements of the example's stride-6 sweep whose goal differed between the two kernels before the cap.
FLIPPED = [pytest.param((66, 102), marks=pytest.mark.slow), (12, 54), (66, 108)]


def _setup(pair):
    sc = fl.load_scenario(EXAMPLE)
    if pair is not None:
        sc = placement_scenario(sc, pair)
    space = HollowCSpace.of(sc)
    return sc, space, float(least_work_goal(space).psi[0])


def _secant_steps(monkeypatch, pair):
    """exact_goal on ``pair`` with every levelling's secant steps recorded (m)."""
    sc, space, hint = _setup(pair)
    steps, taus = [], []
    level, hang = ep._level, ep._hang_at

    def record_level(grasp, start, s, tau0, size, *nodes):
        taus.clear()
        try:
            return level(grasp, start, s, tau0, size, *nodes)
        finally:
            steps.extend(abs(b - a) for a, b in zip(taus[1:], taus[2:]))  # after the 1e-4 size probe

    def record_hang(grasp, start, s, tau):
        taus.append(tau)
        return hang(grasp, start, s, tau)

    monkeypatch.setattr(ep, "_level", record_level)
    monkeypatch.setattr(ep, "_hang_at", record_hang)
    grasp = exact_grasp(sc.build_object(), space)
    goal = ep.exact_goal(grasp, space, hint)
    return goal, np.array(steps), grasp.ring.size


@pytest.mark.parametrize("pair", [(66, 108)])
def test_levelling_steps_stay_within_the_trust_region(monkeypatch, pair):
    """No secant step moves finger 2 by more than LEVEL_STEP_RTOL of the size; without the cap the
    same placement steps by more than the object's size (so the check can fail)."""
    _, steps, size = _secant_steps(monkeypatch, pair)
    assert steps.size and steps.max() <= ep.LEVEL_STEP_RTOL * size * (1 + 1e-12)
    monkeypatch.setattr(ep, "LEVEL_STEP_RTOL", math.inf)
    _, free_steps, _ = _secant_steps(monkeypatch, pair)
    assert free_steps.max() > size


@pytest.mark.parametrize("pair", [None, (12, 108)])
def test_the_cap_leaves_well_posed_levellings_unchanged(monkeypatch, pair):
    """Where no secant step reaches the cap, the goal is the uncapped one bit for bit."""
    sc, space, hint = _setup(pair)
    capped = ep.exact_goal(exact_grasp(sc.build_object(), space), space, hint)
    monkeypatch.setattr(ep, "LEVEL_STEP_RTOL", math.inf)
    free = ep.exact_goal(exact_grasp(sc.build_object(), space), space, hint)
    assert capped.feasible and free.feasible
    assert np.array_equal(capped.psi, free.psi) and capped.work == free.work


@pytest.mark.skipif(not exact_kernels.HAVE_NUMBA, reason="the compiled kernels need numba")
@pytest.mark.parametrize("pair", FLIPPED)
def test_the_goal_search_agrees_between_the_numpy_and_the_compiled_kernels(monkeypatch, pair):
    """The same outcome (a goal or none) and the same goal to 1e-9 m on both kernel paths."""
    sc, space, hint = _setup(pair)
    goals = {}
    for enabled in (True, False):
        monkeypatch.setattr(exact_kernels, "ENABLED", enabled)
        clear_rest_cache()  # each path's own rest state
        goals[enabled] = ep.exact_goal(exact_grasp(sc.build_object(), space), space, hint)
    clear_rest_cache()
    a, b = goals[True], goals[False]
    assert a.feasible == b.feasible
    if a.feasible:
        assert np.abs(a.psi - b.psi).max() <= 1e-9


def test_a_family_followed_up_to_a_fold_keeps_its_valid_states():
    """Where the lift-off family cannot be followed past some squeeze (here the capped levelling
    fails), the goal is the least-work valid state among those followed: a level hanging state
    (both supports on y = 0, recomputed by an independent hanging solve from the nearest followed
    state) with both forces in their narrowed cones, no farther out than the last state followed."""
    sc, space, hint = _setup((66, 102))
    grasp = exact_grasp(sc.build_object(), space)
    grid = math.copysign(1.0, hint) * np.linspace(0.0, ep.SCAN_FACTOR * abs(hint), ep.SCAN_STATES + 1)
    failures = []
    fam = ep.lift_off_family(grasp, grid, space, failures=failures)
    assert failures and 0 < len(fam) < len(grid)  # followed part of the way
    with pytest.raises(ExactSolveError):
        ep.lift_off_family(grasp, grid, space)  # without the list the failure propagates
    goal = ep.exact_goal(exact_grasp(sc.build_object(), space), space, hint)
    assert goal.feasible and abs(goal.psi[0]) <= abs(fam[-1][0]) + 1e-12
    valid = [f for f in fam if f[3] >= 0]
    assert valid and goal.work <= min(f[2] for f in valid) + 1e-12 * abs(goal.work)
    near = min(fam, key=lambda f: abs(f[0] - goal.psi[0]))
    b = goal.psi[1]
    hang = grasp.hang(goal.psi - np.array([0.0, b, 0.0, b]), near[4])  # the supports released, unlifted
    heights = hang.positions[list(grasp.supports), 1] + b
    assert np.abs(heights).max() <= 1e-8 * grasp.ring.size
    f, a = hang.finger_forces, hang.normals
    theta = np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))
    assert np.all(theta <= math.atan(space.kappa * space.mu) + 1e-8)
    assert np.sum(f[:, 1]) == pytest.approx(space.weight, rel=1e-6)  # the fingers carry the weight
