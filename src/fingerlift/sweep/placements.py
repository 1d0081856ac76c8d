"""Placements: the candidate finger pairs, the table rule and each trial's seed.

Placements are pairs of nodes of ``scenario.finger_outline`` (the outline, or a graded solid's
coarse outline, whose mesh is then made per placement). Finger 1 is the lower node index of the pair. Trial ``t`` of placement ``(i, j)`` draws all its
randomness from ``numpy.random.SeedSequence([seed, i, j, t])``, with ``seed`` the scenario's, so
outcomes depend neither on the order of the work nor on the number of workers.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..scenario import Scenario
from .rows import Exclusion, SweepOptions


# -- placements -----------------------------------------------------------------------
def candidate_nodes(scenario: Scenario, stride: int) -> np.ndarray:
    """Indices of the candidate finger nodes: every ``stride``-th node of the outline the fingers
    snap to (``scenario.finger_outline``: the outline, or a graded solid's coarse outline), from node 0."""
    return np.arange(0, len(scenario.finger_outline), stride)


def placements(scenario: Scenario, stride: int) -> list[tuple[int, int]]:
    """All unordered pairs (i, j), i < j, of candidate finger nodes, before any exclusion."""
    return [(int(i), int(j)) for i, j in itertools.combinations(candidate_nodes(scenario, stride), 2)]


def table_exclusion(scenario: Scenario, pair: tuple[int, int]) -> Exclusion | None:
    """The ``support`` rule: an :class:`Exclusion` when a finger is on a table support."""
    supports = scenario.support_nodes or ()
    on = [i for i in pair if i in supports]
    if not on:
        return None
    return Exclusion(*pair, "support", f"finger on table support node {on[0]}")


def trial_seed(scenario: Scenario, pair: tuple[int, int], trial: int) -> np.random.SeedSequence:
    """The seed of one trial: ``SeedSequence([scenario seed, finger1, finger2, trial])``."""
    return np.random.SeedSequence([scenario.seed, pair[0], pair[1], trial])


def placement_scenario(scenario: Scenario, pair: tuple[int, int]) -> Scenario:
    """The scenario with its fingers on the nodes of ``pair`` of ``scenario.finger_outline``
    (finger order as in the pair). A graded solid's placement scenario is graded toward its own
    fingers: its ``outline`` (and mesh) is the placement's."""
    pts = scenario.finger_outline
    return scenario.replace(grasp={"fingers": [pts[pair[0]].tolist(), pts[pair[1]].tolist()]})


def sweep_layout(kind: str):
    """The module of a kind's own sweep placements and report (``plan.KINDS[kind].sweep_layout``,
    e.g. :mod:`fingerlift.sweep.layout3d`), or None for the outline pairs of this module."""
    from ..plan import KINDS

    return KINDS[kind].layout_module() if kind in KINDS else None


def store_placements(store, scenario: Scenario, options: SweepOptions) -> list[tuple[int, int]]:
    """Every placement of a store's sweep: the outline pairs (:func:`placements`), or those of the
    kind's own layout (3-D: from the candidate points kept in the store)."""
    layout = sweep_layout(scenario.kind)
    return placements(scenario, options.stride) if layout is None else layout.stored_placements(store, options)
