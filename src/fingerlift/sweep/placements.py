"""Placements: the candidate finger pairs, the table rule and each trial's seed.

Placements are pairs of nodes of ``scenario.finger_outline`` (the outline, or a graded solid's
coarse outline, whose mesh is then made per placement). Finger 1 is the lower node index of the pair. Trial ``t`` of placement ``(i, j)`` draws all its
randomness from ``numpy.random.SeedSequence([seed, i, j, t])``, with ``seed`` the scenario's, so
outcomes depend neither on the order of the work nor on the number of workers.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..planning.trials import placement_scenario, table_exclusion, trial_seed  # noqa: F401  (the rules every kind shares)
from ..scenario import Scenario
from .rows import SweepOptions


# -- placements -----------------------------------------------------------------------
def candidate_nodes(scenario: Scenario, stride: int) -> np.ndarray:
    """Indices of the candidate finger nodes: every ``stride``-th node of the outline the fingers
    snap to (``scenario.finger_outline``: the outline, or a graded solid's coarse outline), from node 0."""
    return np.arange(0, len(scenario.finger_outline), stride)


def placements(scenario: Scenario, stride: int) -> list[tuple[int, int]]:
    """All unordered pairs (i, j), i < j, of candidate finger nodes, before any exclusion."""
    return [(int(i), int(j)) for i, j in itertools.combinations(candidate_nodes(scenario, stride), 2)]


def sweep_layout(kind: str):
    """The module of a kind's own sweep placements and report (``plan.KINDS[kind].sweep_layout``,
    e.g. :mod:`fingerlift.sweep.layout3d`), or None for the outline pairs of this module."""
    from ..plan import KINDS

    return KINDS[kind].layout_module() if kind in KINDS else None


def store_placements(store, scenario: Scenario, options: SweepOptions) -> list[tuple[int, int]]:
    """Every placement of a store's sweep: the outline pairs (:func:`placements`), or those of the
    kind's own layout (3-D: from the candidate points kept in the store)."""
    layout = sweep_layout(scenario.kind)
    return placements(scenario, options.stride) if layout is None else layout.stored_placements(store, scenario, options)
