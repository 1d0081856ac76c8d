"""Statistics of a sweep store: per placement and over the whole map.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..scenario import Scenario
from .placements import store_placements
from .rows import SweepOptions
from .store import read_exclusions, read_meta, read_rows, read_verdicts


# -- statistics -------------------------------------------------------------------------
@dataclass(frozen=True)
class PlacementStats:
    """The trials of one placement, summed up (work in J).

    Attributes
    ----------
    trials : int
        Rows present.
    successes : int
        Trials that planned a path to the least-work goal.
    straight : bool
        The straight squeeze to the goal is valid (in some trial: a solid's goal varies).
    work : float or None
        Work of the least-work lift-off goal (rings); of the first trial's plan (solids).
    straight_work : float or None
        Least work of a lift-off reachable by a straight squeeze (None: none is).
    """

    finger1: int
    finger2: int
    trials: int
    successes: int
    straight: bool
    work: float | None
    straight_work: float | None

    @property
    def rate(self) -> float:
        """Planning success rate over the trials."""
        return self.successes / self.trials

    @property
    def by_planning(self) -> bool:
        """Graspable by planning: some trial succeeded."""
        return self.successes > 0

    @property
    def by_straight(self) -> bool:
        """Graspable by a straight squeeze: to the best lift-off it can reach (rings), or
        straight to some trial's goal (solids, which have no straight-squeeze goal)."""
        return self.straight_work is not None or self.straight

    @property
    def saved(self) -> float | None:
        """Work saved by the planned goal against the straight squeeze's (J), when both lift.

        Differences within 1e-9 of the work are round-off of the two goal computations: 0.
        """
        if not self.by_planning or self.straight_work is None:
            return None
        saved = self.straight_work - self.work
        return 0.0 if abs(saved) <= 1e-9 * abs(self.straight_work) else saved


def placement_stats(rows: list[dict]) -> list[PlacementStats]:
    """Group rows (from :func:`read_rows`) by placement."""
    out = []
    for (i, j), group in itertools.groupby(rows, key=lambda r: (r["finger1"], r["finger2"])):
        group = list(group)
        first = group[0]
        out.append(PlacementStats(i, j, len(group), sum(r["planned"] for r in group),
                                  any(r["straight"] for r in group), first["work"], first["straight_work"]))
    return out


@dataclass(frozen=True)
class SweepSummary:
    """Counts over a store (work in J).

    Attributes
    ----------
    candidates : int
        Unordered pairs of candidate nodes.
    excluded : dict
        Excluded pairs per rule.
    swept : int
        Placements with at least one row.
    complete : int
        Placements with all their trials.
    by_planning, by_straight, by_straight_to_goal : int
        Placements graspable by planning (some trial succeeded), by a straight squeeze to the
        best lift-off it reaches, and by a straight squeeze to the least-work goal.
    median_saved : float or None
        Median over placements graspable both ways of the work saved by planning.
    verdicts : dict
        Placements per verdict of the ``verdicts`` table ('planned', 'unreachable', 'unknown',
        'excluded'), and ``certificate_only``: planned by the certifier's witness alone.
    mechanics : str
        The store's ``[mechanics] model``. Under "nonlinear" the rows' ``straight_work`` is the
        linear model's straight-squeeze goal, which says nothing of the exact model: there
        ``by_straight`` counts the exact straight squeeze to the exact goal (``by_straight_to_goal``)
        and ``median_saved`` is None.
    exact_checked, exact_ok : int
        Planned placements whose plan was checked under exact mechanics (``verdicts.exact_ok``,
        :mod:`~fingerlift.sweep.exact_column`), and how many of them hold.
    """

    name: str
    stride: int
    trials: int
    candidates: int
    excluded: dict
    swept: int
    complete: int
    by_planning: int
    by_straight: int
    by_straight_to_goal: int
    median_saved: float | None
    verdicts: dict = field(default_factory=dict)
    mechanics: str = "linear"
    exact_checked: int = 0
    exact_ok: int = 0
    #: 3-D objects: the candidate surface points (the placements are their pairs); None in 2-D
    points: int | None = None

    @property
    def enlargement(self) -> float | None:
        """Graspable placements by planning over those by a straight squeeze."""
        return self.by_planning / self.by_straight if self.by_straight else None

    def text(self) -> str:
        """One line for the terminal."""
        excl = ", ".join(f"{n} {rule}" for rule, n in sorted(self.excluded.items())) or "none"
        factor = "n/a" if self.enlargement is None else f"x{self.enlargement:.3g}"
        saved = "n/a" if self.median_saved is None else f"{self.median_saved:.3g} J"
        where = f"stride {self.stride}" if self.points is None else f"pairs of {self.points} surface points"
        return (f"{self.name}: {self.candidates} placements ({where}), excluded {sum(self.excluded.values())} "
                f"({excl}); {self.complete}/{self.swept} swept placements complete x {self.trials} trials; "
                f"graspable by planning {self.by_planning}, by straight squeeze {self.by_straight} ({factor}"
                + ("; under exact mechanics: the exact straight squeeze to the exact goal" if self.mechanics == "nonlinear"
                   else "") + f"); median work saved {saved}"
                + (f"; verdicts: {self.verdict_text()}" if self.verdicts else "")
                + (f"; exact check: {self.exact_ok} of {self.exact_checked} checked plans hold"
                   if self.exact_checked else ""))

    def verdict_text(self) -> str:
        """The verdict counts: planned (by the certifier only), proven unreachable, proven unreachable
        within a range of finger travel, unknown, excluded."""
        v = self.verdicts
        return (f"{v.get('planned', 0)} planned ({v.get('certificate_only', 0)} by the certifier only), "
                f"{v.get('unreachable', 0)} proven unreachable, {v.get('unreachable_within', 0)} proven unreachable "
                f"within a range, {v.get('unknown', 0)} unknown, "
                f"{v.get('excluded', 0)} excluded")


def summarize(store: str | Path) -> SweepSummary:
    """The :class:`SweepSummary` of a store."""
    meta = read_meta(store)
    opts = SweepOptions(**meta["options"])
    scenario = Scenario.from_dict(meta["scenario"])
    stats = placement_stats(read_rows(store))
    excluded: dict[str, int] = {}
    for e in read_exclusions(store):
        excluded[e["rule"]] = excluded.get(e["rule"], 0) + 1
    exact = scenario.spec.mechanics.model == "nonlinear"
    saved = [] if exact else [s.saved for s in stats if s.saved is not None]
    verdicts: dict[str, int] = {}
    checked = holds = 0
    for v in read_verdicts(store):
        verdicts[v["verdict"]] = verdicts.get(v["verdict"], 0) + 1
        if v["verdict"] == "planned" and v["found_by"] == "certificate":
            verdicts["certificate_only"] = verdicts.get("certificate_only", 0) + 1
        if v.get("exact_ok") is not None:
            checked += 1
            holds += int(v["exact_ok"])
    to_goal = sum(s.straight for s in stats)
    return SweepSummary(scenario.name, opts.stride, opts.trials, len(store_placements(store, scenario, opts)), excluded,
                        len(stats), sum(s.trials >= opts.trials for s in stats), sum(s.by_planning for s in stats),
                        to_goal if exact else sum(s.by_straight for s in stats), to_goal,
                        float(np.median(saved)) if saved else None, verdicts, scenario.spec.mechanics.model,
                        checked, holds, opts.points)
