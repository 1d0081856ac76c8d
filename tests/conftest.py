"""Shared fixtures: the shipped ellipse and small scenarios built from dictionaries."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

import fingerlift as fl

# CI explores the same examples every run (reproducible verdicts); locally hypothesis explores freely.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def hollow_dict(**over) -> dict:
    """A valid hollow scenario as a dictionary; sections in ``over`` are merged in."""
    d = {
        "name": "test-ring",
        "seed": 3,
        "object": {"kind": "hollow", "shape": "ellipse", "width": 0.164, "height": 0.118, "nodes": 48,
                   "wall": 0.0018, "depth": 0.012},
        "material": {"young": 5e7, "poisson": 0.3, "density": 1000.0},
        "grasp": {"mu": 0.8, "kappa": 0.9, "fingers": [[-0.082, 0.057], [0.082, 0.057]]},
    }
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    return d


@pytest.fixture(scope="session")
def ellipse():
    return fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")


@pytest.fixture(scope="session")
def ellipse_space(ellipse):
    from fingerlift.hollow.cspace import HollowCSpace

    g = ellipse.grasp
    return HollowCSpace.build(ellipse.build_object(), ellipse.finger_nodes, ellipse.support_nodes, g.friction)


@pytest.fixture(scope="session")
def ellipse_plan(ellipse):
    from fingerlift.plan import plan

    return plan(ellipse)


def circle_ring(n: int, R: float = 0.05, wall: float = 5e-4, depth: float = 0.01, E: float = 1e9):
    """A circular ring of ``n`` nodes, node 0 at angle 0 (for closed-form tests)."""
    from fingerlift.fem.ring import RingObject

    th = 2 * np.pi * np.arange(n) / n
    return RingObject(np.column_stack([R * np.cos(th), R + R * np.sin(th)]), E, 1000.0, wall, depth)
