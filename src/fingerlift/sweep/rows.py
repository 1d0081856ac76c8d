"""What a sweep computes and what it returns: options, result rows, exclusions, tasks.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

from ..errors import ScenarioError
from ..planning.trials import Exclusion, TrialRow, VerdictRow  # noqa: F401  (the rows of a kind's sweeper)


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
    pairs : str or None
        3-D objects: ``"mirror-x"`` or ``"mirror-z"`` makes the placements the pairs of points
        across the symmetry plane x = 0 or z = 0 (``points`` pairs of them;
        :mod:`fingerlift.solid3d.placements`); None: the squeeze pairs of ``angle``.
    """

    stride: int = 1
    trials: int = 5
    points: int | None = None
    angle: float | None = None
    pairs: str | None = None

    def __post_init__(self):
        for key in ("stride", "trials"):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < 1:
                raise ScenarioError("must be an integer >= 1", key=key)
        if self.points is not None and (not isinstance(self.points, int) or self.points < 2):
            raise ScenarioError("must be an integer >= 2", key="points")
        if self.angle is not None and not (isinstance(self.angle, (int, float)) and 0 < self.angle <= 90):
            raise ScenarioError("must be an angle in degrees in (0, 90]", key="angle")
        if self.pairs is not None and self.pairs not in ("mirror-x", "mirror-z"):
            raise ScenarioError(f"must be 'mirror-x' or 'mirror-z' (or left out), not {self.pairs!r}", key="--pairs")

    def to_dict(self) -> dict:
        """The options as a dictionary; the 3-D keys only when set (a 2-D store's identity is
        the same as before they existed)."""
        return {k: v for k, v in asdict(self).items() if v is not None or k in ("stride", "trials")}


#: Columns whose values are reproducible (everything but the timing).
OUTCOME_COLUMNS = TrialRow._fields[:-1]


@dataclass(frozen=True)
class SweepTask:
    """A picklable batch of placements for a worker: the scenario travels as canonical JSON."""

    scenario_json: str
    trials: int
    pairs: tuple[tuple[int, int], ...]
    #: the kind's candidate layout when not its default (3-D: ``SweepOptions.pairs``), "" otherwise
    layout: str = ""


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
