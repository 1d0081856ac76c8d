"""The one dispatch on the object kind: plan any scenario with :func:`plan`.

Each kind of object (``[object] kind`` in the scenario) has a pipeline of its own:
:mod:`fingerlift.hollow.plan` for rings, :mod:`fingerlift.solid.plan` for solids. Both results
share one small interface (``feasible``, ``reason``, ``path``, ``goal``, ``to_json()``).
"""

from __future__ import annotations

from .hollow.plan import plan_hollow
from .solid.plan import plan_solid

#: object kind -> its planner, ``planner(scenario, seed=None, progress=None, space=None, ...)``
PLANNERS = {"hollow": plan_hollow, "solid": plan_solid}


def plan(scenario, seed=None, **options):
    """Plan finger movements that lift the scenario's object.

    Parameters
    ----------
    scenario : Scenario
    seed : int, SeedSequence or Generator, optional
        Source of all randomness; the scenario's seed when omitted.
    **options
        Passed to the kind's planner: ``progress`` (a callable taking status strings) and
        ``space`` (a prebuilt model of the placement) for both kinds; ``do_replay`` and
        ``goals`` for hollow objects (:func:`fingerlift.hollow.plan.plan_hollow`).

    Returns
    -------
    HollowPlan or SolidPlan
    """
    return PLANNERS[scenario.kind](scenario, seed=seed, **options)
