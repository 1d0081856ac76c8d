"""A sweep's workers: the sweep backend of an object kind, looked up in the one registry
(``sweeper`` of the kind's entry in ``fingerlift.plan.KINDS``: ``"module:Class"``, imported when
first used), and the worker entry point that plans every placement of a batch with it.

The kinds' backends live beside their kinds (:class:`fingerlift.hollow.sweeper.HollowSweeper`,
:class:`fingerlift.solid.sweeper.SolidSweeper`); built once per process from a scenario, each
answers ``placement(pair, trials) -> (trial rows, exclusion)`` and ``verdict(pair, rows,
exclusion) -> VerdictRow`` with the rows of :mod:`fingerlift.planning.trials`, and may leave the
certificate of a proven verdict in ``last_certificate``.
"""

from __future__ import annotations

import json
from functools import lru_cache

from ..errors import ScenarioError
from ..planning.trials import NUMERICAL_ERRORS  # noqa: F401  (re-exported: a placement's numerical failures)
from ..scenario import Scenario
from .certificates import compress_certificate
from .rows import BatchResult, Exclusion, SweepTask, VerdictRow


def sweeper_class(kind: str):
    """The sweep backend of an object kind: built once per process from a scenario, it answers
    ``placement(pair, trials) -> (rows, exclusion)``."""
    from ..plan import KINDS

    cls = KINDS[kind].sweeper_class() if kind in KINDS else None
    if cls is None:
        raise ScenarioError(f"sweeps of kind = {kind!r} are not available yet", key="object.kind")
    return cls


@lru_cache(maxsize=4)
def _sweeper(scenario_json: str, layout: str = ""):
    """The backend for a scenario (and its candidate ``layout``, when not the default), built once
    per process (workers keep it between batches)."""
    scenario = Scenario.from_dict(json.loads(scenario_json))
    cls = sweeper_class(scenario.kind)
    return cls(scenario, layout) if layout else cls(scenario)


def run_batch(task: SweepTask) -> BatchResult:
    """Worker entry point: plan every placement of a batch (picklable for processes and Dask)."""
    sweeper = _sweeper(task.scenario_json, task.layout)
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
