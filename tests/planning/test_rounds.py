"""The planning rounds shared by the solid kinds (fingerlift.planning.rounds), on a toy world whose
goal estimates follow a closed form: the estimate from the region a path reaches is
g* + c (goal - g*), so the k-th round's goal is g* + c^k d0 and its goal change
|(c - 1) c^k d0| / |g* + c^k d0| is known before the loop runs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from fingerlift.planning.rounds import GOAL_AGREEMENT, RoundSteps, plan_rounds
from fingerlift.planning.rrt import RRTResult
from fingerlift.scenario import PlannerSpec

G_STAR = np.array([1.0, 2.0])
D0 = np.array([0.5, 0.5])


@dataclass
class Estimate:
    phi: np.ndarray
    feasible: bool = True
    reason: str | None = None

    @property
    def contacts(self):
        return [[int(round(10 * self.phi[0]))], [int(round(10 * self.phi[1]))]]


class Extender:
    """Certifies every motion (``free``) or none."""

    def __init__(self, free: bool):
        self.free, self.observer, self.calls = free, None, 0

    def extend(self, payload, a, b):
        self.calls += 1
        return (1.0, np.asarray(b, float)) if self.free else (0.0, payload)


def straight_path(goal):
    """The toy squeeze-then-lift path 0 -> (s*, 0) -> goal, its payloads the states themselves."""
    path = np.array([[0.0, 0.0], [goal[0], 0.0], goal])
    return RRTResult(True, path, list(path), 0, 2, path, np.array([-1, 0, 1]))


def steps(c=0.1, direct=True, free=True, lifts=lambda st: True, feasible=lambda phi: True, seen=None):
    seen = [] if seen is None else seen

    def squeeze_then_lift(goal, previous):
        seen.append(previous)
        return straight_path(goal) if direct else None

    def estimate(state, goal):
        phi = G_STAR + c * (np.asarray(goal) - G_STAR)
        return Estimate(phi) if feasible(phi) else Estimate(None, False, "no region")

    class Vulnerable:
        def __init__(self, goal):
            self.goal, self.rejections = goal, 3

        def add(self, *args):
            pass

        def __call__(self, rng):
            return rng.uniform(0, 2 * self.goal)

    return RoundSteps(squeeze_then_lift=squeeze_then_lift, box_sampler=lambda goal: (lambda rng: rng.uniform(0, 2 * goal)),
                      vulnerability_sampler=Vulnerable, extender=Extender(free), start=lambda: np.zeros(2),
                      reached=lambda res: res.payloads[-1], lifted=lifts, contacts=lambda st: Estimate(st).contacts,
                      estimate=estimate)


def goal_k(k, c=0.1):
    return G_STAR + c ** k * D0


def change_k(k, c=0.1):
    return float(np.linalg.norm((c - 1) * c ** k * D0) / np.linalg.norm(goal_k(k, c)))


OPTS = PlannerSpec(max_rounds=4, solid_iterations=20)


def test_the_rounds_stop_at_the_first_agreement_with_that_rounds_goal():
    first = next(k for k in range(10) if change_k(k) <= GOAL_AGREEMENT)  # closed form: round 3 (k = 2)
    assert first == 2
    rng = np.random.default_rng(1)
    before = rng.bit_generator.state
    lines = []
    out = plan_rounds(Estimate(goal_k(0)), steps(), OPTS, rng, "toy", ("s", "l"), lines.append)
    assert len(out.rounds) == first + 1 and out.reason is None
    for k, rec in enumerate(out.rounds):
        np.testing.assert_allclose(rec["goal"], goal_k(k), rtol=1e-14)
        assert rec["goal_change"] == pytest.approx(change_k(k), rel=1e-12)
        assert rec["agree"] == (k == first) and rec["lifted"] and rec["found_by"] == "squeeze-lift"
        assert rec["reached_contacts"] == Estimate(goal_k(k)).contacts
    np.testing.assert_allclose(out.best[0].phi, goal_k(first), rtol=1e-14)
    assert rng.bit_generator.state == before  # the squeeze-then-lift path draws nothing
    assert lines[0] == f"toy: round 1, goal (s, l) = ({goal_k(0)[0]:.4g}, {goal_k(0)[1]:.4g}) m"
    path = out.planner_path()
    assert (path[0] == 0).all() and (path[-1] == out.best[0].phi).all()


def test_a_round_that_does_not_lift_never_agrees_nor_is_planned():
    lifts = lambda st: st[0] > 1.2  # noqa: E731  only round 1's goal (s = 1.5) lifts
    out = plan_rounds(Estimate(goal_k(0)), steps(lifts=lifts), OPTS, np.random.default_rng(1), "toy", ("s", "l"))
    assert len(out.rounds) == OPTS.max_rounds  # converged goals that do not lift: no agreement
    assert [r["lifted"] for r in out.rounds] == [True, False, False, False]
    assert not any(r["agree"] for r in out.rounds)
    np.testing.assert_allclose(out.best[0].phi, goal_k(0))  # the last round that lifted
    # the last estimate is the one made from the last round's reached region (not yet planned)
    np.testing.assert_allclose(out.last.phi, goal_k(OPTS.max_rounds))


def test_no_lifting_round_gives_the_reason_and_no_plan():
    out = plan_rounds(Estimate(goal_k(0)), steps(lifts=lambda st: False), OPTS, np.random.default_rng(1), "t", "sl")
    assert out.best is None and out.reason == "the planned goal does not lift the object off the table"


def test_an_infeasible_next_estimate_ends_the_rounds():
    feasible = lambda phi: phi[0] > 1.01  # noqa: E731  round 2's estimate (s = 1.005) is infeasible
    out = plan_rounds(Estimate(goal_k(0)), steps(feasible=feasible), OPTS, np.random.default_rng(1), "t", "sl")
    assert len(out.rounds) == 2 and out.rounds[-1]["next_estimate"] == "no region"
    assert "goal_change" not in out.rounds[-1] and out.rounds[-1]["agree"] is False
    np.testing.assert_allclose(out.best[0].phi, goal_k(1))


def test_the_rrt_plans_where_the_squeeze_then_lift_path_fails_and_sees_the_previous_round():
    seen, lines = [], []
    out = plan_rounds(Estimate(goal_k(0)), steps(direct=False, seen=seen), OPTS, np.random.default_rng(1), "toy",
                      ("s", "l"), lines.append)
    assert [r["found_by"] for r in out.rounds] == ["rrt"] * 3 and out.best is not None
    assert seen[0] is None and all(isinstance(p, RRTResult) for p in seen[1:])
    np.testing.assert_allclose(seen[1].path[-1], goal_k(0))  # round 2 is handed round 1's path
    assert "toy: the squeeze-then-lift path leaves the C-space; planning with the RRT" in lines


def test_no_path_within_the_budget():
    st = steps(direct=False, free=False)
    out = plan_rounds(Estimate(goal_k(0)), st, OPTS, np.random.default_rng(1), "t", "sl")
    assert len(out.rounds) == 1 and not out.rounds[0]["path_found"] and out.rounds[0]["iterations"] == 20
    assert out.reason == "no path to the goal within the planner budget"
    assert st.extender.calls > 20 and st.extender.observer is None  # the box sampler observes nothing


def test_the_vulnerability_sampler_observes_the_extender_and_counts_rejections():
    opts = PlannerSpec(max_rounds=4, solid_iterations=20, solid_sampler="vulnerability")
    st = steps(direct=False, free=False)
    out = plan_rounds(Estimate(goal_k(0)), st, opts, np.random.default_rng(1), "t", "sl")
    assert out.rejections == 3  # one round: its sampler's rejections
    np.testing.assert_allclose(st.extender.observer.__self__.goal, out.rounds[0]["goal"])  # that round's sampler
