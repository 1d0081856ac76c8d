"""The paper's own ellipse (examples/paper_fig3.toml, Fig. 3 and Section V of the paper).

The goal is compared with the paper's printed (1.521, 1.162, 1.521, 1.164) x 1e-2 m (x components
without their signs; the paper's finger 3 is our right finger, see benchmarks/paper_fig3.py) and
re-computed independently by a dense scan of the lift-off line. The straight squeeze is checked
against the structure that explains why it fails at once here and cannot first fail at t = 0.30
in the linear model: along t Psi* the force direction is fixed and the normal turns monotonically.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import null_space

from fingerlift import load_scenario
from fingerlift.cli import main
from fingerlift.hollow.cspace import HollowCSpace, rest_normals
from fingerlift.hollow.goal import least_work_goal
from fingerlift.hollow.motion import check_segment
from fingerlift.scenario import Friction

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_fig3.toml"
PAPER_GOAL = np.array([1.521, 1.162, 1.521, 1.164]) * 1e-2  # m, Section V, (finger 3, finger 4)
PAPER_STRAIGHT_T = 0.30  # (4.56, 3.49) mm of the goal's (15.21, 11.63) mm


@pytest.fixture(scope="module")
def space() -> HollowCSpace:
    sc = load_scenario(EXAMPLE)
    g = sc.grasp
    return HollowCSpace.build(sc.build_object(), sc.finger_nodes, sc.support_nodes, g.friction)


@pytest.fixture(scope="module")
def goal(space):
    return least_work_goal(space)


def _paper_order(psi):
    """|psi| in the paper's order: its finger 3 is our right finger (our finger 2)."""
    return np.abs(np.asarray(psi)[[2, 3, 0, 1]])


def test_example_places_the_fingers_about_20_degrees_above_the_midline():
    sc = load_scenario(EXAMPLE)
    p = sc.outline[list(sc.finger_nodes)]
    b = sc.spec.object.height / 2
    assert p[0, 0] < 0 < p[1, 0] and np.allclose(p[0], p[1] * [-1, 1], atol=1e-12)  # mirror pair, left first
    phase = np.degrees(np.arcsin((p[:, 1] - b) / b))  # parametric angle above the horizontal midline
    assert np.all(np.abs(phase - 20.0) < 1.0)
    assert sc.support_nodes == (119, 0)  # the two lowest nodes, straddling the bottom


def test_linear_goal_is_within_half_a_percent_of_the_papers(goal):
    assert goal.feasible and goal.active == [1, 3]  # on both narrowed cones' edges
    err = (_paper_order(goal.psi) - PAPER_GOAL) / PAPER_GOAL
    # x 0.37 % above, y 0.18 % and 0.35 % below (our ring is mirror-symmetric, both y are
    # 11.599 mm; the paper's differ by 0.17 %): issue 12's 0.5 % for all four components.
    assert np.all(np.abs(err) < 5e-3)
    assert np.all(err[[0, 2]] > 0) and np.all(err[[1, 3]] < 0)
    assert goal.psi[0] > 0 > goal.psi[2] and abs(goal.psi[1] - goal.psi[3]) < 1e-9 * abs(goal.psi[1])


def test_the_examples_kappa_is_the_reading_that_fits_the_papers_goal_best(space):
    """The paper gives neither mu nor kappa, and its goal lies on both narrowed cones' edges, so
    kappa mu is read from the goal: of kappa = 0.930, 0.931, ..., 0.960 (mu = 0.5), the example's
    0.945 has the smallest largest error (0.37 %), and only 0.944 to 0.947 bring all four within 0.5 %."""
    kappas = np.round(np.arange(0.930, 0.9605, 0.001), 3)
    worst = np.array([np.abs((_paper_order(least_work_goal(dataclasses.replace(space, friction=Friction(space.mu, k))).psi) - PAPER_GOAL)
                             / PAPER_GOAL).max() for k in kappas])
    assert kappas[np.argmin(worst)] == space.kappa == 0.945
    assert set(kappas[worst < 5e-3]) == {0.944, 0.945, 0.946, 0.947}
    assert worst[kappas == 0.95][0] > 6e-3  # kappa mu = 0.475 fits x alone: y is then 0.65 % off


def test_goal_by_an_independent_scan_of_the_lift_off_line(space, goal):
    """Lift-off states from a null space of C2 (scipy), forces and normals from C1, n, L directly,
    angles by arctan2, the least work on a dense grid of the squeeze-lift line."""
    C1, C2 = space.C[:4, :4], space.C[4:, :4]
    psi0 = np.linalg.lstsq(C2, -space.J, rcond=None)[0]
    N = null_space(C2)  # (4, 2): spans V1 and V2
    v1 = np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(2)
    v2 = N @ null_space(v1[None, :] @ N)[:, 0]
    psi0 = psi0 - v1 * (v1 @ psi0)
    beta = np.linspace(-2.0, 2.0, 400_001) * np.linalg.norm(goal.psi)  # step 1e-5 |goal|
    psi = psi0[None, :] + beta[:, None] * v2[None, :]
    f = (psi @ C1.T).reshape(-1, 2, 2)
    a = space.n[None] + (psi @ space.L.reshape(4, 4).T).reshape(-1, 2, 2)
    theta = np.arctan2(f[..., 0] * a[..., 1] - f[..., 1] * a[..., 0], (f * a).sum(-1))
    ok = np.all(np.abs(theta) <= np.arctan(space.kappa * space.mu), axis=1)
    work = 0.5 * np.einsum("ki,ij,kj->k", psi, C1, psi)
    best = psi[ok][np.argmin(work[ok])]
    assert np.allclose(C2 @ goal.psi, -space.J, atol=1e-9 * space.weight)
    assert np.linalg.norm(best - goal.psi) < 2e-5 * np.linalg.norm(goal.psi)  # two grid steps


def test_straight_squeeze_fails_at_once_and_is_far_outside_at_the_papers_state(space, goal):
    chk = check_segment(space, np.zeros(4), goal.psi)
    assert not chk.valid and chk.t_exit < 1e-6 and chk.constraint in range(6)  # a cone, not a support
    theta = np.degrees(np.abs(space.angles(PAPER_STRAIGHT_T * goal.psi)))
    cone, true_cone = np.degrees(np.arctan(space.k)), np.degrees(np.arctan(space.mu))
    assert np.all(theta > true_cone + 6.0) and np.all(theta > cone + 7.5)  # 33.2 deg vs 25.3 / 26.6


def _variants(space):
    n0 = rest_normals(space.nodes, np.zeros_like(space.rest_displacement))[list(space.fingers)]
    return [space, dataclasses.replace(space, friction=Friction(space.mu, 1.0)), dataclasses.replace(space, n=n0),
            dataclasses.replace(space, n=n0, friction=Friction(space.mu, 1.0))]


def test_no_linear_variant_first_fails_inside_the_straight_squeeze(space):
    """Along t Psi* the force t R Psi* keeps its direction (eq. 16) and the normal n + t L Psi*
    turns one way (n x L Psi* is constant): the valid t form one interval, ending at 1 for a valid
    goal. So for our normals, the undeformed ones, the narrowed cone and the true mu cone alike,
    the straight squeeze to each variant's own goal fails at once (valid only at t = 1)."""
    t = np.arange(1, 2001) / 2000
    for v in _variants(space):
        g = least_work_goal(v)
        f = v.finger_forces(t[:, None] * g.psi)
        assert np.allclose(f / t[:, None, None], v.finger_forces(g.psi), rtol=1e-12, atol=1e-15 * v.weight)
        turn = v.n[:, 0] * (v.L @ g.psi)[:, 1] - v.n[:, 1] * (v.L @ g.psi)[:, 0]
        theta = np.abs(v.angles(t[:, None] * g.psi))
        assert np.all(turn != 0) and np.all(np.diff(theta, axis=0) < 0)  # it turns towards the force
        ok = v.is_valid(t[:, None] * g.psi)
        assert ok[-1] and not ok[:-1].any()
        assert check_segment(v, np.zeros(4), g.psi).t_exit < 1e-6


def test_example_plans_with_the_cli(tmp_path):
    out = tmp_path / "paper"
    assert main(["plan", str(EXAMPLE), "--out", str(out), "--no-figures", "-q"]) == 0
    data = json.loads((out / "plan.json").read_text())
    assert data["feasible"] is True and data["scenario"] == "paper-fig3"
    assert data["straight"]["feasible"] is False and data["straight"]["t_exit"] < 1e-6
    err = (_paper_order(data["goal"]) - PAPER_GOAL) / PAPER_GOAL
    assert np.all(np.abs(err) < 5e-3)


def test_the_paper_pages_exact_mechanics_numbers():
    """docs/paper.md, "What the exact (geometrically nonlinear) model says about the paper's plan"
    (benchmarks/paper_fig3_exact.py):
    the exact rest sags 6.39 mm; our plan and the paper's path lift but leave the narrowed cone by
    7.7 and 7.2 degrees (the true cone by 6.4 and 6.0; the worst states located, not sampled); the exact straight squeeze leaves the
    narrowed cone between t = 0.300 and 0.325; the exact-model plan's goal is (18.00, 11.56) mm,
    2.999 mJ, 1.27 degrees inside the true cone at worst."""
    import fingerlift as fl
    from fingerlift.hollow.exact import exact_grasp, nonlinear_report
    from fingerlift.hollow.exact_edge import check_edge

    sc = load_scenario(EXAMPLE)
    obj = sc.build_object()
    ours = fl.plan(sc, seed=1, do_replay=False)
    paper_path = 1e-3 * np.array([[0, 0, 0, 0], [5.21, -2.23, -5.21, -1.84], [15.21, 11.64, -15.21, 11.62]])
    r_ours, r_paper = (nonlinear_report(obj, ours.space, p) for p in (ours.path.path, paper_path))
    assert round(r_ours["sag"] * 1e3, 2) == 6.39 and r_ours["rest_stable"]
    for r, cone, true in ((r_ours, -7.7, -6.4), (r_paper, -7.2, -6.0)):
        assert r["lifts_at_goal"] and not r["ok"]
        assert round(r["min_cone_margin_deg"], 1) == cone and round(r["min_true_cone_margin_deg"], 1) == true
    grasp = exact_grasp(obj, ours.space)
    edge = check_edge(grasp, ours.space, np.zeros(4), ours.goal.psi, grasp.rest_state())
    assert not edge.valid and (edge.t_valid, edge.t_exit) == pytest.approx((0.300, 0.325))
    nl = fl.plan(sc.replace(mechanics={"model": "nonlinear"}), seed=1, do_replay=False)
    assert nl.feasible
    assert np.allclose(np.round(nl.goal.psi * 1e3, 2), [18.00, 11.56, -18.00, 11.56])
    assert round(nl.goal.work * 1e3, 3) == 2.999
    assert round(nl.to_json()["nonlinear"]["min_true_cone_margin_deg"], 2) == 1.27
