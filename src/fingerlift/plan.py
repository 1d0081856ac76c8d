"""The one dispatch on the object kind: plan, draw, show, sweep and certify any scenario.

Each kind of object (``[object] kind`` in the scenario) has a pipeline of its own,
:mod:`fingerlift.hollow` for rings and :mod:`fingerlift.solid` for solids, registered here in
:data:`KINDS`; a new kind plugs in with one more entry, and nothing outside this module asks
which kind a scenario is (``tests/test_architecture.py``). Their results share one small
interface, :class:`Plan`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from .fem.rest3d import Resting3D
from .hollow.certify import UNKNOWN, CertifyOptions, Verdict, certify_scenario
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
    sweeper : str or None
        ``"module:Class"`` of its sweep backend (beside the kind, e.g.
        :class:`fingerlift.hollow.sweeper.HollowSweeper`: built once per process from a scenario, it
        answers ``placement(pair, trials) -> (trial rows, exclusion)`` and ``verdict`` with the rows
        of :mod:`fingerlift.planning.trials`), imported when first used by
        :mod:`fingerlift.sweep.sweepers`; None: the kind is not swept.
    certify : callable
        ``certify(scenario, options=None, table=None) -> (Verdict, space, goal)``: the certifier of
        ``fingerlift certify`` (:func:`~fingerlift.hollow.certify.certify_scenario`), or one that says
        why the kind is not certifiable (an ``unknown`` Verdict, space and goal None).
    straight_goal : bool
        Its plans have a straight-squeeze goal to compare the planned goal's work with (a sweep
        report's work-saved figure).
    exact_column : bool
        A linear sweep may add the exact-mechanics column (:mod:`fingerlift.sweep.exact_column`):
        its sweeper then has ``model(pair) -> (space, goal, straight_goal)`` and its ``plan`` takes
        ``goals`` and ``certify`` and returns a plan with ``nonlinear_report()``.
    exact_planning : bool
        ``[mechanics] model = "nonlinear"`` plans it under exact mechanics (the trust warning
        then advises that option).
    linear_note : str or None
        Said when ``[mechanics] model = "nonlinear"`` is set on a kind planned linear anyway.
    show_options : tuple of str
        The keyword options its figure module's ``show`` takes beyond the common ones
        (3-D objects: ``patch``, the pressed-patch figure of ``fingerlift show --patch``).
    sweep_layout : str or None
        The module of its own candidate placements and sweep report (3-D objects:
        :mod:`fingerlift.sweep.layout3d`, the 3-D options and the candidate points kept in the
        store; the points and the pairs that can squeeze come from the kind's sweeper, which
        holds the kind's geometry), imported when first used; None: pairs of every
        ``stride``-th outline node.
    sweep_report : str or None
        ``"module:Class"`` of its sweep report (3-D objects: :class:`fingerlift.sweep.report3d.SweepData3D`,
        built from a store, with ``write(out_dir, csv)`` and ``partial()``); None: the 2-D report
        (:class:`fingerlift.sweep.report.SweepData`).
    """

    plan: Callable
    space: Callable
    viz: str
    rest_check: Callable | None = None
    sweeper: str | None = None
    certify: Callable | None = None
    straight_goal: bool = False
    exact_column: bool = False
    exact_planning: bool = False
    linear_note: str | None = None
    show_options: tuple[str, ...] = ()
    sweep_layout: str | None = None
    sweep_report: str | None = None

    def figures_module(self):
        return importlib.import_module(self.viz)

    def sweeper_class(self):
        """The sweep backend's class, or None when the kind is not swept."""
        if self.sweeper is None:
            return None
        module, name = self.sweeper.split(":")
        return getattr(importlib.import_module(module), name)

    def layout_module(self):
        """The module of its own sweep placements and report (:attr:`sweep_layout`), or None."""
        return None if self.sweep_layout is None else importlib.import_module(self.sweep_layout)

    def sweep_report_class(self):
        """The class of its sweep report (:attr:`sweep_report`), or None for the 2-D report."""
        if self.sweep_report is None:
            return None
        module, name = self.sweep_report.split(":")
        return getattr(importlib.import_module(module), name)

    def certify_scenario(self, scenario, options: CertifyOptions | None = None, table: str | None = None):
        """(Verdict, space, goal) of the kind's certifier (:attr:`certify`)."""
        return (self.certify or not_certifiable("this kind's"))(scenario, options, table)


def not_certifiable(what: str) -> Callable:
    """The ``certify`` of a kind without a certifier: ``unknown``, saying why (``what``: whose C-space)."""
    def certify(scenario, options: CertifyOptions | None = None, table: str | None = None):
        reason = (f"not certifiable: {what} C-space comes from a contact solve per state, with no closed-form "
                  "bounds on a cell")
        return Verdict(UNKNOWN, reason, box=(options or CertifyOptions()).box), None, None

    return certify


#: object kind -> its pipeline
KINDS: dict[str, ObjectKind] = {
    "hollow": ObjectKind(plan_hollow, HollowCSpace.of, "fingerlift.viz.hollow", rest_check,
                         sweeper="fingerlift.hollow.sweeper:HollowSweeper", certify=certify_scenario,
                         straight_goal=True, exact_column=True, exact_planning=True),
    "solid": ObjectKind(plan_solid, SolidSpace.of, "fingerlift.viz.solid",
                        sweeper="fingerlift.solid.sweeper:SolidSweeper", certify=not_certifiable("a solid's"),
                        linear_note='[mechanics] model = "nonlinear" plans rings only; this solid is planned '
                        "under linear mechanics (and its plan checked under exact mechanics: plan.json's nonlinear)"),
    # space: what ``fingerlift show`` draws (the object at rest); plan_solid3d builds its own Space3D
    "solid3d": ObjectKind(plan_solid3d, lambda scenario: Resting3D.of(scenario.build_object()), "fingerlift.viz.solid3d",
                          sweeper="fingerlift.solid3d.sweeper:Solid3DSweeper", certify=not_certifiable("a 3-D object's"),
                          show_options=("patch",), sweep_layout="fingerlift.sweep.layout3d",
                          sweep_report="fingerlift.sweep.report3d:SweepData3D"),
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


def show(scenario, out_dir: Path, magnify: float = 1.0, **options) -> tuple[Path, dict]:
    """The object at rest under gravity: the figure ``out_dir/rest.png`` and a JSON-ready summary.

    ``options`` go to the kind's figure module (3-D objects: ``patch=True`` also draws a pressed
    patch, :func:`fingerlift.viz.solid3d.show`)."""
    kind = KINDS[scenario.kind]
    module = kind.figures_module()
    space = kind.space(scenario)
    figure, summary = module.show(scenario, space, Path(out_dir), magnify, **options)
    if kind.rest_check is not None:
        summary.update(kind.rest_check(scenario, space))
    return figure, summary
