"""The tree search's edge reuse under exact mechanics (ExactExtender.follow): a motion that ends
within NEAR_RTOL of an edge already followed from the same state takes that edge, and the tree's
new state is where the checked edge's accepted state is."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.hollow.exact import exact_grasp
from fingerlift.hollow.exact_tree import NEAR_RTOL, ExactExtender, exact_start_ray
from fingerlift.hollow.sweeper import HollowSweeper

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_hollow.toml"


@pytest.fixture(scope="module")
def placed():
    """Placement (6, 30) of the example: its exact start cone has no interior (the steering
    returns one ray for every target)."""
    sc = fl.load_scenario(EXAMPLE).replace(mechanics={"model": "nonlinear"})
    sweeper = HollowSweeper(sc)
    space = sweeper.model((6, 30))[0]
    return exact_grasp(sweeper.obj, space), space


def test_a_motion_near_a_followed_edge_takes_that_edge(placed):
    grasp, space = placed
    ext = ExactExtender(grasp, space)
    rest = grasp.rest_state()
    ray = exact_start_ray(grasp, space)[0]
    d = 2e-3 * ray / np.linalg.norm(ray)
    qa = np.zeros(3)
    t1, s1, d1 = ext.follow(rest, qa, d)
    assert ext.edges == 1 and np.array_equal(d1, d)
    # the state is the equilibrium at the point the tree records: Psi = U (qa + t d)
    size = float(np.linalg.norm(space.U @ d))
    assert np.abs(s1.psi - space.U @ (qa + t1 * d1)).max() <= 1e-12 * size
    # a direction differing by 1e-9 rad (the projection's conditioning): the same edge, no new solve
    rng = np.random.default_rng()
    kick = rng.normal(size=3)
    kick -= (kick @ d) / (d @ d) * d
    d2 = d + 1e-9 * np.linalg.norm(d) * kick / np.linalg.norm(kick)
    t2, s2, got = ext.follow(rest, qa, d2)
    assert ext.edges == 1 and ext.near_hits == 1
    assert np.array_equal(got, d1) and t2 == t1 and s2 is s1
    # a motion farther than NEAR_RTOL is followed anew, from its own end point
    d3 = d + 100 * NEAR_RTOL * np.linalg.norm(d) * kick / np.linalg.norm(kick)
    t3, s3, got3 = ext.follow(rest, qa, d3)
    assert ext.edges == 2 and np.array_equal(got3, d3)
    assert np.abs(s3.psi - space.U @ (qa + t3 * d3)).max() <= 1e-12 * size
    # the same motion from another start point is another edge
    ext.follow(rest, qa + 1e-3 * d, d)
    assert ext.edges == 3
