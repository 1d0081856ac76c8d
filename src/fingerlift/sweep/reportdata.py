"""What every sweep report reads from a store, and the store's tables as CSV.

:class:`StoreData` is the part of a report's view of a store that does not depend on the
object's kind: the store's metadata, scenario and options, its rows, exclusions and verdicts,
the per-placement statistics and the summary, and which placements are not swept yet. The 2-D
report (:class:`fingerlift.sweep.report.SweepData`) and the 3-D one
(:class:`fingerlift.sweep.report3d.SweepData3D`) add their own geometry to it.
"""

from __future__ import annotations

import csv as csv_module
from pathlib import Path

from ..scenario import Scenario
from .rows import SweepOptions, TrialRow
from .stats import SweepSummary, placement_stats, summarize
from .store import read_exclusions, read_meta, read_rows, read_verdicts

#: Columns of ``excluded.csv`` (those of the store's ``excluded`` table).
EXCLUDED_COLUMNS = ("finger1", "finger2", "rule", "reason")


class StoreData:
    """A store's kind-independent contents, read once.

    Attributes
    ----------
    meta : dict
    scenario : Scenario
    options : SweepOptions
    rows, exclusions : list of dict
    verdicts : dict
        Placement (finger1, finger2) -> its row of the ``verdicts`` table (stores made before
        it have none).
    stats : list of PlacementStats
    summary : SweepSummary
    unswept : list of (int, int)
        After :meth:`mark_swept`: the placements with no row and no exclusion.
    incomplete : list of PlacementStats
        After :meth:`mark_swept`: the swept placements with fewer rows than trials.
    """

    def __init__(self, store: str | Path):
        self.meta = read_meta(store)
        self.scenario = Scenario.from_dict(self.meta["scenario"])
        self.options = SweepOptions(**self.meta["options"])
        self.rows = read_rows(store)
        self.exclusions = read_exclusions(store)
        self.verdicts = {(v["finger1"], v["finger2"]): v for v in read_verdicts(store)}
        self.stats = placement_stats(self.rows)
        self.summary: SweepSummary = summarize(store)

    def mark_swept(self, placements: list[tuple[int, int]]) -> None:
        """Set :attr:`unswept` and :attr:`incomplete` against ``placements``, every placement the
        sweep makes."""
        seen = {(s.finger1, s.finger2) for s in self.stats} | {(e["finger1"], e["finger2"]) for e in self.exclusions}
        self._placements = len(placements)
        self.unswept = [p for p in placements if p not in seen]
        self.incomplete = [s for s in self.stats if s.trials < self.options.trials]

    def partial(self) -> str | None:
        """A one-line warning when the store is partial (the sweep has not finished), else None."""
        if not self.unswept and not self.incomplete:
            return None
        return (f"the store is partial: {len(self.unswept)} of {self._placements} placements not swept yet, "
                f"{len(self.incomplete)} with trials missing; rerun the same sweep command to finish it")

    def write_tables(self, out: Path) -> list[Path]:
        """``rows.csv`` and ``excluded.csv`` in the folder ``out``: the store's rows and exclusions."""
        return [write_csv(out / "rows.csv", TrialRow._fields, self.rows),
                write_csv(out / "excluded.csv", EXCLUDED_COLUMNS, self.exclusions)]


def write_csv(path: Path, columns, rows) -> Path:
    """Write ``rows`` (dicts) as CSV with a header of ``columns``, in that order; returns ``path``."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv_module.writer(fh)
        w.writerow(columns)
        w.writerows([r[c] for c in columns] for r in rows)
    return path
