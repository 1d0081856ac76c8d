"""The sweep backend of 3-D objects: plan every trial of one placement of two fingertips on the
surface (:mod:`fingerlift.solid3d.plan`), placements from :mod:`fingerlift.solid3d.placements`.
"""

from __future__ import annotations

import math

from ..errors import ScenarioError
from ..planning.trials import Exclusion, TrialRow, VerdictRow, squeeze_trials, uncertified_verdict
from ..scenario import Scenario
from .contact import ContactModel, aggregate
from .model import ContactError
from .placements import (MIRROR_PLANES, SurfacePoints, cached_surface_points, mirror_pairs, mirror_points,
                         placement_scenario, squeeze_pairs, surface_points)
from .plan import plan_solid3d
from .space import Space3D, fingertips, nearest_surface_nodes
from .tracking import rest_state


def plan3d_min_margin(result) -> float:
    """Least cone margin (rad) over the replayed states of a 3-D plan: sampled, not exact.

    The margin of finger j is atan(kappa mu) - atan(|F_t| / F_n) of its aggregate force about its
    patch normal (:func:`fingerlift.solid3d.contact.aggregate`; the 3-D form of eqs. 29, 30), at
    every reported state of the replay (vertices and ``[replay] states_per_segment`` states per
    segment). Fingers carrying no force beyond the contact model's tolerance (the start) are
    skipped.
    """
    model = result.space.model
    worst = -math.inf
    for rep in result.states:
        for j in range(len(model.tips)):
            Fn, Ft = aggregate(model, rep.node.state, j)
            if math.hypot(Fn, Ft) > model.tol_f:
                worst = max(worst, math.atan2(Ft, Fn))
    return float(math.atan(result.space.kappa * model.mu) - worst) if worst > -math.inf else math.nan


class Solid3DSweeper:
    """Plans every trial of a placement on one 3-D object (:func:`fingerlift.solid3d.plan.plan_solid3d`).

    A placement (i, j) puts finger 1 on candidate point i and finger 2 on candidate point j of
    :func:`fingerlift.solid3d.placements.surface_points` (the same points in every worker: farthest-point
    sampling is a prefix, so the points up to the pair's larger index are those of the store). The
    mesh, its contact model and the resting state are built once per object (per worker); each
    placement builds its start (fingertips touching at the surface nodes the placement scenario's
    fingers snap to, as ``fingerlift plan`` does) and its trials share that space. A mesh graded
    toward the contacts (``[object] grading``) depends on where the fingers are: it is made per
    placement, from the placement scenario.

    A trial whose every round took the squeeze-then-lift path drew no random number: when trial 0
    is such a trial, the other trials repeat its row (``seconds`` 0).

    A placement is excluded when no trial can differ: ``contact`` (the placement is no valid
    scenario, e.g. the fingertips overlap, or the fingertips cannot touch the resting object there)
    or ``no-lift-off`` (no squeeze makes the goal estimate feasible). Trial rows record
    ``planned``, ``straight`` (the straight motion from rest to the goal is valid and lifts),
    ``work`` (J, the replayed path's), ``segments``, ``iterations`` (RRT iterations over the rounds,
    0 when every round took the squeeze-then-lift path) and ``min_margin`` (:func:`plan3d_min_margin`);
    ``goal_*`` and ``straight_work`` are NULL (a 3-D goal has six coordinates: plan the placement
    scenario for it).

    ``pairs`` (``fingerlift sweep --pairs``): None for the squeeze pairs of well-spread points, or
    a mirror plane (``"mirror-x"``, ``"mirror-z"``) for the pairs across it
    (:func:`~fingerlift.solid3d.placements.mirror_points`).

    The candidates themselves are the kind's geometry (:mod:`fingerlift.solid3d.placements`); the
    sweep (which imports no kind) asks this class for them: :meth:`candidates`,
    :meth:`candidates_from_rows` and :meth:`pairs`.
    """

    @staticmethod
    def candidates(scenario: Scenario, count: int, pairs: str | None = None) -> SurfacePoints:
        """The first ``count`` candidate points of a scenario (meshes the object;
        :func:`~fingerlift.solid3d.placements.surface_points`), or with ``pairs`` a mirror plane
        (``"mirror-x"``, ``"mirror-z"``) ``count`` mirror pairs of them, interleaved
        (:func:`~fingerlift.solid3d.placements.mirror_points`)."""
        if pairs in MIRROR_PLANES:
            return mirror_points(scenario, count, pairs)
        return surface_points(scenario, count)

    @staticmethod
    def candidates_from_rows(rows: list[dict]) -> SurfacePoints:
        """The candidate points from the rows of a store's ``candidates`` table
        (:meth:`~fingerlift.solid3d.placements.SurfacePoints.from_rows`)."""
        return SurfacePoints.from_rows(rows)

    @staticmethod
    def pairs(cands: SurfacePoints, angle: float, pairs: str | None = None) -> list[tuple[int, int]]:
        """The placements among the candidate points: the pairs whose line makes at most ``angle``
        degrees with both inward normals (:func:`~fingerlift.solid3d.placements.squeeze_pairs`), or
        for mirror candidates (``pairs`` a mirror plane) each point with its partner
        (:func:`~fingerlift.solid3d.placements.mirror_pairs`)."""
        return mirror_pairs(cands) if pairs in MIRROR_PLANES else squeeze_pairs(cands, angle)

    def __init__(self, scenario: Scenario, pairs: str | None = None):
        self.scenario = scenario
        self.mode = pairs
        self.parts = None
        if not scenario.spec.object.grading:
            obj = scenario.build_object()
            model = ContactModel.of(obj, fingertips(scenario), scenario.grasp.friction)
            self.parts = (obj, model, rest_state(model))

    def space(self, sc: Scenario) -> Space3D:
        """The placement's space, sharing the object-wide parts (:class:`~fingerlift.solid3d.space.Space3D`)."""
        if self.parts is None:
            return Space3D.of(sc)
        obj, model, rest = self.parts
        return Space3D.build(obj, fingertips(sc), sc.grasp.friction, nearest_surface_nodes(obj, sc.finger_points),
                             model=model, rest=rest)

    def placement(self, pair: tuple[int, int], trials: int) -> tuple[list[TrialRow], Exclusion | None]:
        """All trials of one placement, or the reason it cannot hold the object."""
        cands = cached_surface_points(self.scenario, max(pair) + 1, self.mode)
        try:
            sc = placement_scenario(self.scenario, cands, pair)
        except ScenarioError as exc:
            return [], Exclusion(*pair, "contact", f"not a valid placement: {exc}")
        try:
            space = self.space(sc)
        except ContactError as exc:
            return [], Exclusion(*pair, "contact", str(exc))
        return squeeze_trials(self.scenario, pair, trials, lambda seed: plan_solid3d(sc, seed, space=space), self.row)

    @staticmethod
    def verdict(pair: tuple[int, int], rows: list[TrialRow], excluded: Exclusion | None) -> VerdictRow:
        """The placement's ``verdicts`` row (a 3-D object's C-space has no certificate)."""
        return uncertified_verdict(pair, rows, excluded, "a 3-D object's C-space")

    @staticmethod
    def row(pair, trial, result, seconds) -> TrialRow:
        """The ``results`` row of one trial's :class:`~fingerlift.solid3d.plan.Plan3D`."""
        ok = bool(result.feasible)
        return TrialRow.of(pair, trial, planned=ok, straight=bool(result.straight.get("feasible")), work=result.work,
                           goal=None, straight_work=None, segments=len(result.path) - 1 if ok else None,
                           iterations=int(sum(r["iterations"] for r in result.rounds)),
                           min_margin=plan3d_min_margin(result) if ok else None, seconds=seconds)
