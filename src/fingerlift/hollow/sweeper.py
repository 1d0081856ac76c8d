"""The sweep backend of hollow objects: plan every trial of one placement on a ring, with the
exclusion rules of :mod:`fingerlift.sweep` applied first, and give the placement its verdict
(the certifier's when every trial failed).

Registered as the ``sweeper`` of ``fingerlift.plan.KINDS["hollow"]``; it answers with the rows of
:mod:`fingerlift.planning.trials`.
"""

from __future__ import annotations

import math
import time

from ..planning.trials import (
    NUMERICAL_ERRORS,
    Exclusion,
    TrialRow,
    VerdictRow,
    table_exclusion,
    trial_seed,
)
from ..scenario import Placement, Scenario
from .certify import (
    UNREACHABLE,
    UNREACHABLE_WITHIN,
    Certifier,
    CertifyOptions,
    not_certifiable_reason,
    placement_verdict,
)
from .cspace import HollowCSpace, PreparedRing
from .goal import least_work_goal, straight_squeeze_goal
from .margins import path_min_margin, start_is_isolated
from .plan import plan_hollow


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
        certificate binds; :func:`~fingerlift.planning.trials.placement_scenario` without validating it again per pair)."""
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
            result = plan_hollow(self.scenario, trial_seed(self.scenario, pair, trial), do_replay=False, space=space,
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
        result = plan_hollow(self.scenario, trial_seed(self.scenario, pair, trial), do_replay=False, space=space,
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
