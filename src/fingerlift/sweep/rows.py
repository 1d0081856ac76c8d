"""What a sweep computes and what it returns: options, result rows, exclusions, tasks.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import NamedTuple

from ..errors import ScenarioError


# -- options and rows -----------------------------------------------------------------
@dataclass(frozen=True)
class SweepOptions:
    """What a sweep computes (part of the store's identity).

    Attributes
    ----------
    stride : int
        Every ``stride``-th outline node (0, K, 2K, ...) is a candidate finger node.
    trials : int
        Planning attempts per placement.
    points : int or None
        3-D objects: the number of candidate fingertip points on the surface
        (:mod:`fingerlift.sweep.layout3d`); None for 2-D objects (and, before a 3-D sweep
        resolves it, its default).
    angle : float or None
        3-D objects: a pair of candidate points is a placement when the line between them makes at
        most this angle (degrees) with the inward normal at both points; None as for ``points``.
    """

    stride: int = 1
    trials: int = 5
    points: int | None = None
    angle: float | None = None

    def __post_init__(self):
        for key in ("stride", "trials"):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < 1:
                raise ScenarioError("must be an integer >= 1", key=key)
        if self.points is not None and (not isinstance(self.points, int) or self.points < 2):
            raise ScenarioError("must be an integer >= 2", key="points")
        if self.angle is not None and not (isinstance(self.angle, (int, float)) and 0 < self.angle <= 90):
            raise ScenarioError("must be an angle in degrees in (0, 90]", key="angle")

    def to_dict(self) -> dict:
        """The options as a dictionary; the 3-D keys only when set (a 2-D store's identity is
        the same as before they existed)."""
        return {k: v for k, v in asdict(self).items() if v is not None or k in ("stride", "trials")}


class TrialRow(NamedTuple):
    """One row of the ``results`` table: trial ``trial`` of placement (``finger1``, ``finger2``).

    Lengths in m, work in J, angles in rad, time in s. NULL (None) where undefined. The
    comments describe rings; for solids the goal is the fingertip displacement basis @ Phi*
    of the trial's final goal estimate, ``work`` that of the replayed path (NULL without a
    plan), ``straight_work`` is NULL (no straight-squeeze goal) and ``min_margin`` is sampled
    at the replayed states (:func:`solid_min_margin`).

    When trial 0 of a ring placement reaches the goal from rest in one segment, the planner has
    drawn no random number, so every trial plans the same: the other trials repeat its row
    with ``seconds`` 0.

    When the certifier's pre-pass proves a ring placement unreachable before its trials
    (:class:`~fingerlift.sweep.sweepers.HollowSweeper`), no trial runs, since none can plan: every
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


#: Columns whose values are reproducible (everything but the timing).
OUTCOME_COLUMNS = TrialRow._fields[:-1]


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


@dataclass(frozen=True)
class SweepTask:
    """A picklable batch of placements for a worker: the scenario travels as canonical JSON."""

    scenario_json: str
    trials: int
    pairs: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class BatchResult:
    """What a worker returns for a :class:`SweepTask`."""

    pairs: tuple[tuple[int, int], ...]
    rows: tuple[TrialRow, ...]
    exclusions: tuple[Exclusion, ...]
    verdicts: tuple[VerdictRow, ...] = ()
    #: (finger1, finger2, zlib-compressed certificate JSON) of each 'unreachable' or 'unreachable_within' verdict
    certificates: tuple[tuple[int, int, bytes], ...] = ()


def canonical_json(data) -> str:
    """Key-sorted compact JSON: equal inputs give equal text."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
