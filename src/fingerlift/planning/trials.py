"""What a kind's sweeper returns for one placement, and the placement rules every kind shares.

A sweep (:mod:`fingerlift.sweep`) hands each placement, a pair of nodes of
``scenario.finger_outline``, to its kind's sweeper (``sweeper`` of the kind's entry in
``fingerlift.plan.KINDS``), which answers with the rows defined here: a :class:`TrialRow` per
trial, an :class:`Exclusion` when the pair cannot hold the object, and one :class:`VerdictRow`.
The rules that do not depend on the kind are here too: the table-support exclusion, each trial's
seed (trial ``t`` of placement ``(i, j)`` draws from ``numpy.random.SeedSequence([seed, i, j, t])``,
``seed`` the scenario's), the placement's own scenario, and the trial loop and verdict of the kinds
whose rounds start with a squeeze (solids, 2-D and 3-D: :func:`squeeze_trials`,
:func:`uncertified_verdict`).
"""

from __future__ import annotations

import time
from typing import Callable, NamedTuple

import numpy as np

from ..errors import FingerliftError
from ..scenario import Scenario


#: Failures of the numerics of one placement, recorded as its ``error`` exclusion (programming
#: errors such as TypeError still stop the sweep).
NUMERICAL_ERRORS = (FingerliftError, ValueError, ArithmeticError, np.linalg.LinAlgError)


class TrialRow(NamedTuple):
    """One row of the ``results`` table: trial ``trial`` of placement (``finger1``, ``finger2``).

    Lengths in m, work in J, angles in rad, time in s. NULL (None) where undefined. The
    comments describe rings; for solids the goal is the fingertip displacement basis @ Phi*
    of the trial's final goal estimate, ``work`` that of the replayed path (NULL without a
    plan), ``straight_work`` is NULL (no straight-squeeze goal) and ``min_margin`` is sampled
    at the replayed states (:func:`fingerlift.solid.sweeper.solid_min_margin`).

    When trial 0 of a ring placement reaches the goal from rest in one segment, the planner has
    drawn no random number, so every trial plans the same: the other trials repeat its row
    with ``seconds`` 0.

    When the certifier's pre-pass proves a ring placement unreachable before its trials
    (:class:`~fingerlift.hollow.sweeper.HollowSweeper`), no trial runs, since none can plan: every
    trial's row has ``planned`` 0, ``straight`` 0, the goals (``work``, ``goal_*``,
    ``straight_work``) as any trial records them, ``segments`` and ``min_margin`` NULL,
    ``iterations`` NULL (the planner did not run; 0 would mean it ran and drew no sample) and
    ``seconds`` 0 (the certifier's time is in the placement's ``verdicts`` row).
    """

    finger1: int
    finger2: int
    trial: int
    planned: int  # 1: a valid path to the valid least-work goal was found
    straight: int  # 1: the straight segment from rest to that goal is valid
    work: float | None  # work of the least-work lift-off goal, 1/2 Psi*^T C1 Psi*
    goal_1x: float | None  # the goal Psi* (finger 1 x, y, finger 2 x, y)
    goal_1y: float | None
    goal_2x: float | None
    goal_2y: float | None
    straight_work: float | None  # least work of a lift-off reachable by a straight squeeze
    segments: int | None  # segments of the post-processed path
    iterations: int | None  # planner iterations (samples drawn); NULL: the trial was not run (proven unreachable)
    min_margin: float | None  # least cone margin along the path (rad), exact
    seconds: float  # wall time of the trial (0 when it repeats trial 0 or was not run, see below): not reproducible

    @classmethod
    def of(cls, pair: tuple[int, int], trial: int, *, planned: bool, straight: bool, work: float | None,
           goal, straight_work: float | None, segments: int | None, iterations: int | None,
           min_margin: float | None, seconds: float) -> "TrialRow":
        """A row from named values: ``goal`` the four goal coordinates (finger 1 x, y, finger 2 x, y;
        m) or None (every ``goal_*`` NULL); ``planned`` and ``straight`` stored as 0 or 1."""
        g = (None,) * 4 if goal is None else tuple(float(v) for v in goal)
        return cls(pair[0], pair[1], trial, int(planned), int(straight), work, *g, straight_work, segments,
                   iterations, min_margin, seconds)


class Exclusion(NamedTuple):
    """One row of the ``excluded`` table: a pair that cannot hold the object, and why."""

    finger1: int
    finger2: int
    rule: str  # "support", "no-lift-off", "isolated-start" or "error"
    reason: str


class VerdictRow(NamedTuple):
    """One row of the ``verdicts`` table: the final word on placement (``finger1``, ``finger2``).

    ``verdict`` is 'planned' (some trial planned it, or the certifier found a witness path),
    'unreachable' (proven: no valid lift-off state can be reached from rest, however far the
    fingers move, docs/certificates.md), 'unreachable_within' (proven only for paths along which
    the fingers stay within the range in mm that ``detail`` states),
    'unknown' (no trial planned it and the certifier did not decide) or 'excluded';
    ``found_by`` is 'straight', 'rrt', 'certificate', or for 'excluded' the exclusion rule.
    """

    finger1: int
    finger2: int
    verdict: str
    found_by: str
    detail: str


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


def squeeze_trials(scenario: Scenario, pair: tuple[int, int], trials: int, plan: Callable,
                   row: Callable) -> tuple[list[TrialRow], Exclusion | None]:
    """Every trial of one placement of a kind planned in squeeze-then-lift rounds (solids).

    Parameters
    ----------
    scenario : Scenario
        The swept scenario (its seed seeds every trial, :func:`trial_seed`).
    pair : (int, int)
        The placement.
    trials : int
        How many trials.
    plan : callable(numpy.random.SeedSequence) -> plan
        Plans the placement with one trial's seed; the plan has ``rounds`` (one dict per planning
        round, with ``found_by``) and ``reason``.
    row : callable(pair, trial, plan, seconds) -> TrialRow
        The kind's ``results`` row of one trial (``seconds`` its wall time, s).

    Returns
    -------
    rows : list of TrialRow
    excluded : Exclusion or None
        ``no-lift-off`` when the first trial's plan has no round (no squeeze makes the goal
        estimate feasible: no trial can differ), with its ``reason``.

    Notes
    -----
    A trial whose every round took the squeeze-then-lift path (``found_by`` other than
    ``"rrt"``) drew no random number: when trial 0 is such a trial, the other trials would plan
    the same, so they repeat its row with ``seconds`` 0 and are not run.
    """
    rows = []
    for trial in range(trials):
        t0 = time.perf_counter()
        result = plan(trial_seed(scenario, pair, trial))
        if not result.rounds:
            return [], Exclusion(*pair, "no-lift-off", result.reason or "no feasible goal estimate")
        rows.append(row(pair, trial, result, time.perf_counter() - t0))
        if trial == 0 and all(r.get("found_by") != "rrt" for r in result.rounds):
            return rows + [rows[0]._replace(trial=t, seconds=0.0) for t in range(1, trials)], None
    return rows, None


def uncertified_verdict(pair: tuple[int, int], rows: list[TrialRow], excluded: Exclusion | None,
                        what: str) -> VerdictRow:
    """The ``verdicts`` row of a placement of a kind with no certifier: ``excluded`` (its rule),
    ``planned`` (by some trial; ``found_by`` "straight" when trial 0's straight motion is valid,
    else "rrt") or ``unknown``, whose detail says that ``what`` (e.g. "a solid's C-space") has no
    closed-form bounds to certify."""
    if excluded is not None:
        return VerdictRow(*pair, "excluded", excluded.rule, excluded.reason)
    if any(r.planned for r in rows):
        return VerdictRow(*pair, "planned", "straight" if rows[0].straight else "rrt", "planned by the sweep's trials")
    return VerdictRow(*pair, "unknown", "certificate", f"not certifiable: {what} comes from a contact solve per "
                      "state, with no closed-form bounds on a cell")
