"""The one dispatch on the object kind: plan, draw and show any scenario.

Each kind of object (``[object] kind`` in the scenario) has a pipeline of its own,
:mod:`fingerlift.hollow` for rings and :mod:`fingerlift.solid` for solids, registered here in
:data:`KINDS`; a new kind plugs in with one more entry. Their results share one small interface,
:class:`Plan`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from .fem.rest3d import Resting3D
from .hollow.cspace import HollowCSpace
from .hollow.exact import rest_check
from .hollow.plan import plan_hollow
from .solid.plan import plan_solid
from .solid.space import SolidSpace
from .solid3d.plan import plan_solid3d


@runtime_checkable
class Plan(Protocol):
    """What every planner returns, whatever the object (a HollowPlan or a SolidPlan).

    Attributes
    ----------
    kind : str
        The object kind, a key of :data:`KINDS`.
    feasible : bool
        A valid path to a valid lift-off goal was found.
    reason : str or None
        Why not, otherwise.
    goal : object
        The kind's goal (a hollow Goal, a solid GoalEstimate), or None.
    waypoints : (k, d) ndarray
        The post-processed path in the kind's state coordinates (m), the start first; empty
        when infeasible.
    """

    kind: str
    feasible: bool
    reason: str | None

    @property
    def waypoints(self) -> np.ndarray: ...

    def to_json(self) -> dict:
        """The plan in the ``plan.json`` format."""


@dataclass(frozen=True)
class ObjectKind:
    """How one kind of object is planned, modelled and drawn.

    Attributes
    ----------
    plan : callable
        ``plan(scenario, seed=None, progress=None, space=None, ...) -> Plan``.
    space : callable
        ``space(scenario)``: the model of the scenario's placement that ``plan`` and the figures take.
    viz : str
        The module of its figures, with ``write_figures(plan, out_dir) -> list[Path]`` and
        ``show(scenario, space, out_dir, magnify) -> (figure, summary)`` (imported when first
        drawn, so that planning does not load matplotlib).
    rest_check : callable or None
        ``rest_check(scenario, space) -> dict``: more about the resting state for the summary of
        ``fingerlift show`` (hollow: the rest under exact mechanics, with a ``warning``).
    """

    plan: Callable
    space: Callable
    viz: str
    rest_check: Callable | None = None

    def figures_module(self):
        return importlib.import_module(self.viz)


#: object kind -> its pipeline
KINDS: dict[str, ObjectKind] = {
    "hollow": ObjectKind(plan_hollow, HollowCSpace.of, "fingerlift.viz.hollow", rest_check),
    "solid": ObjectKind(plan_solid, SolidSpace.of, "fingerlift.viz.solid"),
    # space: what ``fingerlift show`` draws (the object at rest); plan_solid3d builds its own Space3D
    "solid3d": ObjectKind(plan_solid3d, lambda scenario: Resting3D.of(scenario.build_object()), "fingerlift.viz.solid3d"),
}


def plan(scenario, seed=None, **options) -> Plan:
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
    Plan
        A :class:`~fingerlift.hollow.plan.HollowPlan`, a :class:`~fingerlift.solid.plan.SolidPlan`
        or a :class:`~fingerlift.solid3d.plan.Plan3D`.
    """
    return KINDS[scenario.kind].plan(scenario, seed=seed, **options)


def figures(result: Plan, out_dir: Path) -> list[Path]:
    """Draw a plan's figures into ``out_dir``; returns the files written."""
    return KINDS[result.kind].figures_module().write_figures(result, Path(out_dir))


def show(scenario, out_dir: Path, magnify: float = 1.0) -> tuple[Path, dict]:
    """The object at rest under gravity: the figure ``out_dir/rest.png`` and a JSON-ready summary."""
    kind = KINDS[scenario.kind]
    module = kind.figures_module()
    space = kind.space(scenario)
    figure, summary = module.show(scenario, space, Path(out_dir), magnify)
    if kind.rest_check is not None:
        summary.update(kind.rest_check(scenario, space))
    return figure, summary
