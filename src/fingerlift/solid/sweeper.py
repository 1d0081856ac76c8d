"""The sweep backend of solid objects: plan every trial of one placement on a solid (Section IV),
excluding the placements where the fingertips cannot touch or nothing lifts.

Registered as the ``sweeper`` of ``fingerlift.plan.KINDS["solid"]``; it answers with the rows of
:mod:`fingerlift.planning.trials`.
"""

from __future__ import annotations

import numpy as np

from ..planning.trials import Exclusion, TrialRow, VerdictRow, placement_scenario, squeeze_trials, uncertified_verdict
from ..scenario import Scenario
from .contact import ContactError, aggregate_forces
from .plan import plan_solid
from .space import SolidSpace


def solid_min_margin(result) -> float:
    """Least cone margin (rad) over the replayed states of a solid plan: sampled, not exact.

    The margin of finger j is atan(kappa mu) - atan(|F_t| / F_n) for its aggregate force
    (F_t, F_n) (eqs. 29, 30); it is evaluated at every path vertex and at
    ``replay.states_per_segment`` states per segment (the solid C-space has no closed form).
    States where a finger carries no force beyond the contact model's tolerance (the start)
    are skipped.
    """
    model = result.space.model
    F = np.array([aggregate_forces(model, rep.state) for rep in result.states])  # (k, 2, 2): (F_t, F_n)
    loaded = np.linalg.norm(F, axis=-1) > model.tol_f  # not round-off (the start carries ~1e-15 N)
    angles = np.arctan2(np.abs(F[..., 0]), F[..., 1])[loaded]
    return float(np.arctan(result.space.kappa * model.mu) - angles.max())


class SolidSweeper:
    """Plans every trial of a placement on one solid (Section IV, :mod:`fingerlift.solid.plan`).

    The mesh, its boundary condensation and the resting state are built once per object (per
    worker); each placement only places its fingertips, and its trials share that space. A mesh
    graded toward the contacts (``[object] grading``) depends on where the fingers are, so it is
    made per placement: the placement scenario (:func:`placement_scenario`, fingers on two nodes
    of the coarse outline ``scenario.finger_outline``) is graded toward its own fingers and
    meshed, condensed and put to rest once, and its trials share that space. Every placement is
    then planned exactly as ``fingerlift plan`` plans the scenario with its fingers there.

    A round served by the squeeze-then-lift path (:func:`fingerlift.solid.plan.squeeze_then_lift`)
    draws no random number: when every round of trial 0 is, the other trials repeat its row.

    A placement is excluded when the planner stops before any random choice, which makes every
    trial alike: ``contact`` (the fingertips cannot touch the resting object there: on a node
    on the table, overlapping the object, or cutting into the table) or ``no-lift-off`` (no
    squeeze makes the goal estimate of Section IV-B feasible).
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        #: the object-wide work, once; None for a graded mesh (made per placement)
        self.parts = None if scenario.grading is not None else SolidSpace.object_parts(scenario)

    def placement(self, pair: tuple[int, int], trials: int) -> tuple[list[TrialRow], Exclusion | None]:
        """All trials of one placement, or the reason it cannot hold the object."""
        sc = placement_scenario(self.scenario, pair)
        try:
            space = SolidSpace.of(sc, parts=self.parts)
        except ContactError as exc:
            return [], Exclusion(*pair, "contact", str(exc))
        return squeeze_trials(self.scenario, pair, trials, lambda seed: plan_solid(sc, seed, space=space), self._row)

    @staticmethod
    def verdict(pair: tuple[int, int], rows: list[TrialRow], excluded: Exclusion | None) -> VerdictRow:
        """The placement's ``verdicts`` row: a solid's C-space has no certificate (docs/certificates.md)."""
        return uncertified_verdict(pair, rows, excluded, "a solid's C-space")

    @staticmethod
    def _row(pair, trial, result, seconds) -> TrialRow:
        ok = bool(result.feasible)
        goal = None if result.goal is None or result.goal.phi is None else result.space.basis @ result.goal.phi
        return TrialRow.of(pair, trial, planned=ok, straight=bool(result.straight["feasible"]), work=result.work,
                           goal=goal, straight_work=None, segments=len(result.path) - 1 if ok else None,
                           iterations=sum(r["iterations"] for r in result.rounds),
                           min_margin=solid_min_margin(result) if ok else None, seconds=seconds)
