"""The placements of a 2-D sweep (fingerlift.sweep.placements): every stride-th node of the outline
the fingers snap to, all their unordered pairs (m (m - 1) / 2 of m candidates), and the store's
placements those of the outline for 2-D objects."""

from __future__ import annotations

import math
import tomllib

import pytest
from rings import ring_toml

import fingerlift as fl
from fingerlift.sweep.placements import candidate_nodes, placements, store_placements, sweep_layout
from fingerlift.sweep.rows import SweepOptions


@pytest.fixture(scope="module")
def ring():
    return fl.Scenario.from_dict(tomllib.loads(ring_toml()))


@pytest.mark.parametrize("stride", [1, 2, 5, 7, 23, 24, 100])
def test_candidates_are_every_stride_th_node_and_placements_their_pairs(ring, stride):
    n = len(ring.finger_outline)  # 24 nodes
    nodes = candidate_nodes(ring, stride)
    assert nodes.tolist() == list(range(0, n, stride)) and len(nodes) == math.ceil(n / stride)
    pairs = placements(ring, stride)
    m = len(nodes)
    assert len(pairs) == m * (m - 1) // 2 and len(set(pairs)) == len(pairs)
    assert all(i < j and i in nodes and j in nodes for i, j in pairs)  # finger 1 on the lower index
    assert pairs == sorted(pairs)


def test_a_2d_stores_placements_are_the_outlines(ring, tmp_path):
    assert sweep_layout(ring.kind) is None  # no layout of its own: the outline pairs
    opts = SweepOptions(stride=3, trials=1)
    assert store_placements(tmp_path / "never-read.sqlite", ring, opts) == placements(ring, 3)
