"""The per-object backends of a sweep: plan every trial of one placement (hollow or solid), with
the exclusion rules of :mod:`fingerlift.sweep` applied first.
"""

from __future__ import annotations

import json
import math
import time
from functools import lru_cache

import numpy as np

from ..errors import FingerliftError, ScenarioError
from .certificates import compress_certificate
from ..hollow.certify import (
    UNREACHABLE,
    UNREACHABLE_WITHIN,
    Certifier,
    CertifyOptions,
    not_certifiable_reason,
    placement_verdict,
)
from ..hollow.cspace import HollowCSpace, PreparedRing
from ..hollow.goal import least_work_goal, straight_squeeze_goal
from ..hollow.margins import path_min_margin, start_is_isolated
from ..plan import plan
from ..scenario import Placement, Scenario
from .placements import placement_scenario, table_exclusion, trial_seed
from .rows import BatchResult, Exclusion, SweepTask, TrialRow, VerdictRow


# -- the per-object backends -----------------------------------------------------------
class HollowSweeper:
    """Plans every trial of a placement on one ring; the object-wide work is done once.

    Under ``[mechanics] model = "nonlinear"`` every trial is planned under geometrically exact
    mechanics (:func:`fingerlift.hollow.exact_plan.plan_exact`): only the support rule excludes
    (no-lift-off and isolated-start are facts of the linear model), a trial row's ``planned`` and
    ``straight`` are the exact plan's and the exact straight squeeze's, and an unplanned
    placement's verdict is 'unknown' (the certificates prove linear-model facts).

    Under the linear model a placement that is not excluded is first given to the certifier
    (:class:`fingerlift.hollow.certify.Certifier`) with a small budget of :attr:`PREPASS_CELLS`
    cells. When that proves it unreachable, no RRT trial can succeed (every state the planner
    visits lies in its sampling box, inside the proven box: checked, see :meth:`prepass_applies`),
    so the trials are not run: their rows record ``planned`` 0 and ``straight`` 0 with the goals
    as usual, ``iterations`` NULL (the planner did not run) and ``seconds`` 0, and the placement's
    verdict is that proof. Otherwise the trials run as usual and, when all of them fail, the
    verdict continues the same search up to the full budget (the same verdict as a search
    started afresh: it is deterministic).

    Parameters
    ----------
    scenario : Scenario
        A hollow scenario; its own finger placement is ignored.
    """

    #: The pre-pass's budget (cells) before the trials. A fixed number, not seconds, so that
    #: which trials are skipped does not depend on the machine. 8,192 cells decide most
    #: unreachable placements of the shipped ellipse and cap the pre-pass's cost on placements
    #: the RRT plans anyway.
    PREPASS_CELLS = 8192
    #: The certifier's budget for a placement whose trials all failed (cells only, no seconds:
    #: a verdict must not depend on the machine or its load).
    CERTIFY_OPTIONS = CertifyOptions(max_seconds=math.inf)

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.exact = scenario.spec.mechanics.model == "nonlinear"
        self.obj = scenario.build_object()
        self.prepared = PreparedRing.of(self.obj, scenario.support_nodes)
        self._certifier = None  # (pair, Certifier) of the last placement's pre-pass

    def prepass_applies(self) -> bool:
        """Whether an unreachable verdict proves that every trial fails: linear mechanics, and every
        state the planner can reach lies inside the certifier's box |q_i| <= R |q_goal|.

        The tree holds rest, the goal and states on segments from tree states towards samples, so
        it stays in any convex set holding those (in force coordinates z = A q too: A is linear).
        In displacement coordinates the samples lie in the box of centre q_goal / 2 and half-width
        ``sample_scale`` |q_goal|, so |q_i| <= (1/2 + sample_scale) |q_goal|; in force coordinates
        they come from a box of forces cut to |q_i| <= 2 ``sample_scale`` |q_goal| (both lie inside
        R = 3 with the default 1.5). An ``unreachable_within`` verdict is proven for a box at least
        that large (the box only grows), so it applies too.
        """
        if not_certifiable_reason(self.scenario) is not None:
            return False
        planner = self.scenario.spec.planner
        scale = planner.sample_scale
        reach = 2.0 * scale if planner.coordinates == "force" else 0.5 + scale
        return reach <= self.CERTIFY_OPTIONS.box

    def placement_dict(self, pair: tuple[int, int]) -> dict:
        """The placement's scenario as a dictionary, the fingers on the nodes of ``pair`` (what its
        certificate binds; :func:`placement_scenario` without validating it again per pair)."""
        data = self.scenario.to_dict()
        pts = self.scenario.finger_outline
        data["grasp"]["fingers"] = [pts[pair[0]].tolist(), pts[pair[1]].tolist()]
        return data

    #: The certificate of the last proven verdict (run_batch stores it, compressed), or None.
    last_certificate = None

    def certifier(self, pair: tuple[int, int]) -> "Certifier":
        """The certifier of a placement (kept for the last placement, so that the pre-pass's search
        is continued by :meth:`verdict`)."""
        last = self._certifier
        if last is not None and last[0] == pair:
            return last[1]
        space, goal, _ = self.model(pair)
        self._certifier = (pair, Certifier(space, goal, self.CERTIFY_OPTIONS, scenario=self.placement_dict(pair)))
        return self._certifier[1]

    def model(self, pair: tuple[int, int]):
        """The reduced model of a placement and its two goals (deterministic: once per placement;
        the last placement's is kept for :meth:`verdict`)."""
        last = getattr(self, "_last", None)
        if last is not None and last[0] == pair:
            return last[1]
        at = Placement(tuple(pair), self.scenario.placement.supports)
        space = HollowCSpace.placed(self.obj, at, self.scenario.grasp, prepared=self.prepared)
        self._last = (pair, (space, least_work_goal(space), straight_squeeze_goal(space)))
        return self._last[1]

    def verdict(self, pair: tuple[int, int], rows: list[TrialRow], excluded: Exclusion | None) -> VerdictRow:
        """The placement's row of the ``verdicts`` table: its trials' outcome, or the certifier's
        (:func:`fingerlift.hollow.certify.placement_verdict`) when every trial failed."""
        if excluded is not None:
            return VerdictRow(*pair, "excluded", excluded.rule, excluded.reason)
        planned = any(r.planned for r in rows)
        if planned and self.exact:
            return VerdictRow(*pair, "planned", "straight" if rows[0].straight else "rrt",
                              "planned by the sweep's trials under exact mechanics")
        why = None if planned else not_certifiable_reason(self.scenario)
        if why is not None:
            return VerdictRow(*pair, "unknown", "certificate", why)
        space, goal, _ = self.model(pair)
        certifier = None if planned else self.certifier(pair)
        row = VerdictRow(*pair, *placement_verdict(space, goal, planned, bool(rows and rows[0].straight),
                                                   self.CERTIFY_OPTIONS, certifier))
        last = None if certifier is None else certifier.last
        if row.verdict in (UNREACHABLE, UNREACHABLE_WITHIN) and last is not None and last.certificate is not None:
            self.last_certificate = last.certificate  # kept in the store's certificates table
        return row

    def placement(self, pair: tuple[int, int], trials: int) -> tuple[list[TrialRow], Exclusion | None]:
        """All trials of one placement, or the reason it cannot hold the object."""
        excluded = table_exclusion(self.scenario, pair)
        if excluded is not None:
            return [], excluded
        space, goal, straight_goal = self.model(pair)
        if self.exact:
            return self._exact_trials(pair, trials, space, (goal, straight_goal)), None
        if not goal.feasible:
            return [], Exclusion(*pair, "no-lift-off", goal.reason)
        if start_is_isolated(space):
            return [], Exclusion(*pair, "isolated-start", "every finger motion from rest pushes a force out of its "
                                 "narrowed friction cone at once: no path leaves the resting state")
        if self.prepass_applies() and self._prepass(pair) in (UNREACHABLE, UNREACHABLE_WITHIN):
            return self._skipped_trials(pair, trials, goal, straight_goal), None
        margins: dict = {}  # trials often find the same path (always [0, goal] when straight)
        first = self._trial(pair, 0, space, (goal, straight_goal), margins)
        if first.planned and first.iterations == 0:  # the goal seen from rest, before any random draw:
            # every trial plans the same, so the others repeat trial 0 (and take no time)
            return [first] + [first._replace(trial=t, seconds=0.0) for t in range(1, trials)], None
        return [first] + [self._trial(pair, trial, space, (goal, straight_goal), margins)
                          for trial in range(1, trials)], None

    def _prepass(self, pair) -> str | None:
        """The pre-pass's verdict, or None when the certifier fails numerically: then the trials run
        as usual and :meth:`verdict` meets the failure again (an 'unknown' row naming it), as
        without a pre-pass."""
        try:
            return self.certifier(pair).run(self.PREPASS_CELLS).verdict
        except NUMERICAL_ERRORS:
            self._certifier = None
            return None

    @staticmethod
    def _skipped_trials(pair, trials: int, goal, straight_goal) -> list[TrialRow]:
        """The rows of trials not run because the placement is proven unreachable: nothing planned
        (no path exists), the straight squeeze invalid (the certifier tried it first), the goals as
        any trial records them, ``iterations`` NULL and ``seconds`` 0 (no planner ran)."""
        return [TrialRow.of(pair, t, planned=False, straight=False, work=goal.work, goal=goal.psi,
                            straight_work=straight_goal.work, segments=None, iterations=None, min_margin=None,
                            seconds=0.0) for t in range(trials)]

    def _exact_trials(self, pair, trials: int, space, goals) -> list[TrialRow]:
        """The trials under exact mechanics. The exact plan draws random numbers only when the
        exact goal is feasible and the exact straight squeeze fails (the linear RRT path it may
        re-target, the tree search under exact mechanics); otherwise every trial plans like
        trial 0, and the others repeat its row (and take no time)."""
        rows = []
        for trial in range(trials):
            t0 = time.perf_counter()
            result = plan(self.scenario, trial_seed(self.scenario, pair, trial), do_replay=False, space=space,
                          goals=goals, certify=False)
            # the linear margin (path_min_margin) is a linear-model number: not recorded here
            rows.append(self._row(pair, trial, result, None, time.perf_counter() - t0))
            straight_ok = result.straight is not None and bool(result.straight.valid)
            random = goals[0].feasible or self.scenario.spec.planner.exact_iterations > 0
            if trial == 0 and (not result.goal.feasible or straight_ok or not random):
                return rows + [rows[0]._replace(trial=t, seconds=0.0) for t in range(1, trials)]
        return rows

    def _trial(self, pair, trial: int, space, goals, margins: dict) -> TrialRow:
        t0 = time.perf_counter()
        # with the model and goals given, plan() reads only the planner options from the
        # scenario: the sweep's own serves (placement_scenario would revalidate it per pair)
        result = plan(self.scenario, trial_seed(self.scenario, pair, trial), do_replay=False, space=space,
                      goals=goals, certify=False)  # a trial's row is the RRT's; verdicts are per placement
        margin = None
        if result.feasible:
            key = result.path.path.tobytes()
            if key not in margins:
                margins[key] = path_min_margin(space, result.path.path)
            margin = margins[key]
        return self._row(pair, trial, result, margin, time.perf_counter() - t0)

    @staticmethod
    def _row(pair, trial, result, margin, seconds) -> TrialRow:
        ok, path = bool(result.feasible), result.path
        straight = result.straight is not None and bool(result.straight.valid)
        return TrialRow.of(pair, trial, planned=ok, straight=straight, work=result.goal.work, goal=result.goal.psi,
                           straight_work=result.straight_goal.work, segments=len(path.path) - 1 if ok else None,
                           iterations=int(path.iterations) if path is not None else 0, min_margin=margin,
                           seconds=seconds)


def solid_min_margin(result) -> float:
    """Least cone margin (rad) over the replayed states of a solid plan: sampled, not exact.

    The margin of finger j is atan(kappa mu) - atan(|F_t| / F_n) for its aggregate force
    (F_t, F_n) (eqs. 29, 30); it is evaluated at every path vertex and at
    ``replay.states_per_segment`` states per segment (the solid C-space has no closed form).
    States where a finger carries no force beyond the contact model's tolerance (the start)
    are skipped.
    """
    from ..solid.contact import aggregate_forces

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
        from ..solid.space import SolidSpace

        self.scenario = scenario
        #: the object-wide work, once; None for a graded mesh (made per placement)
        self.parts = None if scenario.grading is not None else SolidSpace.object_parts(scenario)

    def placement(self, pair: tuple[int, int], trials: int) -> tuple[list[TrialRow], Exclusion | None]:
        """All trials of one placement, or the reason it cannot hold the object."""
        from ..solid.contact import ContactError
        from ..solid.space import SolidSpace

        sc = placement_scenario(self.scenario, pair)
        try:
            space = SolidSpace.of(sc, parts=self.parts)
        except ContactError as exc:
            return [], Exclusion(*pair, "contact", str(exc))
        rows = []
        for trial in range(trials):
            t0 = time.perf_counter()
            result = plan(sc, trial_seed(self.scenario, pair, trial), space=space)
            if not result.rounds:
                return [], Exclusion(*pair, "no-lift-off", result.reason)
            rows.append(self._row(pair, trial, result, time.perf_counter() - t0))
            if trial == 0 and all(r.get("found_by") != "rrt" for r in result.rounds):
                # every round took the squeeze-then-lift path: no random draw, so every trial plans
                # the same and the others repeat trial 0's row (and take no time)
                return rows + [rows[0]._replace(trial=t, seconds=0.0) for t in range(1, trials)], None
        return rows, None

    @staticmethod
    def verdict(pair: tuple[int, int], rows: list[TrialRow], excluded: Exclusion | None) -> VerdictRow:
        """The placement's ``verdicts`` row: a solid's C-space has no certificate (docs/certificates.md)."""
        if excluded is not None:
            return VerdictRow(*pair, "excluded", excluded.rule, excluded.reason)
        if any(r.planned for r in rows):
            return VerdictRow(*pair, "planned", "straight" if rows[0].straight else "rrt", "planned by the sweep's trials")
        return VerdictRow(*pair, "unknown", "certificate", "not certifiable: a solid's C-space comes from a contact "
                          "solve per state, with no closed-form bounds on a cell")

    @staticmethod
    def _row(pair, trial, result, seconds) -> TrialRow:
        ok = bool(result.feasible)
        goal = None if result.goal is None or result.goal.phi is None else result.space.basis @ result.goal.phi
        return TrialRow.of(pair, trial, planned=ok, straight=bool(result.straight["feasible"]), work=result.work,
                           goal=goal, straight_work=None, segments=len(result.path) - 1 if ok else None,
                           iterations=sum(r["iterations"] for r in result.rounds),
                           min_margin=solid_min_margin(result) if ok else None, seconds=seconds)


def sweeper_class(kind: str):
    """The sweep backend of an object kind: built once per process from a scenario, it answers
    ``placement(pair, trials) -> (rows, exclusion)``."""
    from ..plan import KINDS

    cls = KINDS[kind].sweeper_class() if kind in KINDS else None
    if cls is None:
        raise ScenarioError(f"sweeps of kind = {kind!r} are not available yet", key="object.kind")
    return cls


#: Failures of the numerics of one placement, recorded as its ``error`` exclusion (programming
#: errors such as TypeError still stop the sweep).
NUMERICAL_ERRORS = (FingerliftError, ValueError, ArithmeticError, np.linalg.LinAlgError)


@lru_cache(maxsize=4)
def _sweeper(scenario_json: str):
    """The backend for a scenario, built once per process (workers keep it between batches)."""
    scenario = Scenario.from_dict(json.loads(scenario_json))
    return sweeper_class(scenario.kind)(scenario)


def run_batch(task: SweepTask) -> BatchResult:
    """Worker entry point: plan every placement of a batch (picklable for processes and Dask)."""
    sweeper = _sweeper(task.scenario_json)
    rows, exclusions, verdicts, certificates = [], [], [], []
    for pair in task.pairs:
        pair = tuple(pair)
        sweeper.last_certificate = None
        try:
            r, ex = sweeper.placement(pair, task.trials)
        except NUMERICAL_ERRORS as exc:  # deterministic: a rerun would fail alike
            r, ex = [], Exclusion(*pair, "error", f"{exc.__class__.__name__}: {exc}")
        try:
            verdicts.append(sweeper.verdict(pair, r, ex))
            if getattr(sweeper, "last_certificate", None) is not None:
                certificates.append((*pair, compress_certificate(sweeper.last_certificate)))
        except NUMERICAL_ERRORS as exc:
            verdicts.append(VerdictRow(*pair, "unknown", "certificate", f"{exc.__class__.__name__}: {exc}"))
        rows.extend(r)
        if ex is not None:
            exclusions.append(ex)
    return BatchResult(task.pairs, tuple(rows), tuple(exclusions), tuple(verdicts), tuple(certificates))
