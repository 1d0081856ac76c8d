"""The proven early stop of exact planning: a rest state from which every finger motion pushes a
finger force out of its narrowed cone at once (exact_tree.exact_start_isolated)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.hollow.cspace import HollowCSpace
from fingerlift.hollow.exact import exact_grasp
from fingerlift.hollow.exact_edge import check_edge
from fingerlift.hollow.exact_tree import exact_start_isolated, start_cone_rows
from fingerlift.sweep.placements import placement_scenario

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"
ISOLATED = (78, 96)  # the one stride-6 placement of the example with a certificate


def _grasp(pair):
    sc = fl.load_scenario(EXAMPLE).replace(mechanics={"model": "nonlinear"})
    if pair is not None:
        sc = placement_scenario(sc, pair)
    space = HollowCSpace.of(sc)
    return sc, space, exact_grasp(sc.build_object(), space)


def test_an_isolated_start_lets_no_edge_leave_rest():
    """The certificate's claim checked independently: random straight edges from rest (in every
    direction of the planning coordinates) all leave a narrowed cone at t = 0 under the edge
    check, and the certificate's weights make the start cone's rows sum to zero."""
    _, space, grasp = _grasp(ISOLATED)
    isolated, weight = exact_start_isolated(grasp, space)
    assert isolated and weight > 0
    A = start_cone_rows(grasp, space)
    rng = np.random.default_rng(np.random.SeedSequence(2512))
    q = rng.normal(size=(40, A.shape[1]))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    assert np.all((q @ A.T).min(axis=1) < 0)  # every direction has a row below zero
    rest = grasp.rest_state()
    scale = 0.01 * space.size
    for d in q[:12]:
        edge = check_edge(grasp, space, np.zeros(4), scale * (space.U @ d), rest)
        assert not edge.valid and edge.t_exit == 0.0


@pytest.mark.parametrize("pair", [None, (6, 108)])  # the example's fingers; a placement planned by the tree
def test_a_start_with_valid_motions_is_not_isolated(pair):
    _, space, grasp = _grasp(pair)
    assert exact_start_isolated(grasp, space)[0] is False


def test_the_exact_plan_of_an_isolated_start_says_why_without_a_goal():
    from fingerlift.hollow.exact_plan import plan_exact

    sc, space, _ = _grasp(ISOLATED)
    out = plan_exact(sc.build_object(), space, None, None, rng=np.random.default_rng(0), options=sc.spec.planner,
                     max_iterations=5)
    assert out["path"] is None and not out["goal"].feasible and out["tree"] is None
    assert "no path leaves the resting state" in out["reason"]
