"""The small ring the sweep tests share, as scenario TOML text, and its sweep's options.

A plain module (no conftest.py in test subfolders), imported by name (``from rings import
ring_toml``) from any test folder: tests/ is on the path, as for ``conftest``.

The ring is the paper's ellipse coarsely meshed (24 nodes) with a small planner budget (30
iterations), so that a failing trial costs ~0.03 s and a sweep at :data:`OPTIONS` (stride 2,
2 trials) a few seconds.
"""

from __future__ import annotations

from fingerlift.sweep import SweepOptions

RING = """
name = "{name}"
seed = {seed}
[object]
kind = "hollow"
shape = "ellipse"
width = 0.164
height = 0.118
nodes = 24
wall = 0.0018
depth = 0.012
[material]
young = 5e7
density = 1000
[grasp]
mu = {mu}
kappa = 0.9
fingers = [[-0.082, 0.059], [0.082, 0.059]]
[planner]
max_iterations = 30
"""

#: The sweep of the small ring, as options and as ``fingerlift sweep`` arguments.
OPTIONS = SweepOptions(stride=2, trials=2)
ARGS = ["--stride", "2", "--trials", "2", "--quiet"]


def ring_toml(mu: float = 0.8, seed: int = 3, name: str = "small-ring") -> str:
    """The small ring's scenario file: friction coefficient ``mu``, the scenario's ``seed`` and ``name``."""
    return RING.format(name=name, seed=seed, mu=mu)
