"""Run a sweep: every placement not yet in the store, with a progress bar.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from ..scenario import Scenario
from .exact_column import check_exact_column_scenario, fill_exact_column
from .executors import dask_client, iter_results
from .placements import placements, sweep_layout, table_exclusion
from .rows import SweepOptions, VerdictRow
from .stats import summarize
from .store import check_store_location, close_store, finished_pairs, open_store, write_batch
from .sweepers import sweeper_class


# -- the sweep --------------------------------------------------------------------------
@contextmanager
def _progress(enabled: bool, total: int):
    """A rich progress bar over placements (rate and ETA) on stderr; yields ``advance(n)``."""
    if not enabled:
        yield lambda n: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("placements"), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(),
               TextColumn("[progress.data.speed]{task.fields[rate]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task("sweep", total=total, rate="-")
        t0 = time.perf_counter()

        def advance(n: int) -> None:
            done = bar.tasks[0].completed + n
            bar.update(task, advance=n, rate=f"{done / max(time.perf_counter() - t0, 1e-9):.3g} placements/s")
        yield advance


def run_sweep(scenario: Scenario, store: str | Path, options: SweepOptions = SweepOptions(), workers: int = 1,
              scheduler: str | None = None, progress: bool = False, batch_size: int | None = None,
              exact_check: bool = False) -> str:
    """Sweep every placement of ``scenario`` into ``store`` (created, or resumed), return a summary line.

    Parameters
    ----------
    scenario : Scenario
        Its own finger placement is ignored.
    store : path
        SQLite file; an existing store must have been made with the same scenario and options.
    options : SweepOptions
        Stride and trials (3-D objects: candidate points and angle instead of the stride,
        :mod:`fingerlift.sweep.layout3d`).
    workers : int
        Local worker processes (not part of the store's identity).
    scheduler : str, optional
        Dask distributed scheduler address; ``workers`` is then ignored. It is connected to
        before the store is opened, so an unreachable scheduler creates nothing.
    progress : bool
        Show a progress bar with rate and ETA on stderr.
    batch_size : int, optional
        Placements per task (and per transaction).
    exact_check : bool
        Also fill the verdicts' exact-mechanics column for the planned placements
        (:func:`~fingerlift.sweep.exact_column.fill_exact_column`, on ``workers`` local processes;
        hollow objects under linear mechanics only). Not part of the store's identity: a resumed
        sweep may ask for it later.

    Raises
    ------
    ScenarioError
        Unsupported object kind, bad store, store made with another scenario or options,
        store being written by another sweep, Dask missing or unreachable.
    """
    if not isinstance(workers, int) or workers < 1:
        raise ScenarioError("must be an integer >= 1", key="workers")
    sweeper_class(scenario.kind)
    layout = sweep_layout(scenario.kind)
    if layout is not None:  # the kind's own candidates (3-D: surface points), its defaults in the store's identity
        options = layout.resolve_options(options)
        scenario = layout.prepare_scenario(scenario)
    else:
        for key in ("points", "angle", "pairs"):
            if getattr(options, key) is not None:
                raise ScenarioError("only for 3-D objects (a 2-D object's candidates are every --stride-th node)",
                                    key=f"--{key}")
    if exact_check:
        check_exact_column_scenario(scenario)
    check_store_location(store)
    # the scheduler is reached before the store is touched: an unreachable one creates nothing
    client = dask_client(scheduler) if scheduler else None
    try:
        conn = open_store(store, scenario, options)
    except BaseException:
        if client is not None:
            client.close()
        raise
    try:
        pairs = placements(scenario, options.stride) if layout is None else layout.start_store(conn, scenario, options)
        table = [e for e in (table_exclusion(scenario, p) for p in pairs) if e is not None]
        write_batch(conn, [], table, [VerdictRow(e.finger1, e.finger2, "excluded", e.rule, e.reason) for e in table])
        done = finished_pairs(conn, options.trials)
        todo = [p for p in pairs if p not in done]
        # a fixed shuffle spreads costly regions of the outline over the run: steadier ETA and load
        todo = [todo[k] for k in np.random.default_rng(0).permutation(len(todo))]
        t0 = time.perf_counter()
        with _progress(progress, len(todo)) as advance:
            for batch in iter_results(scenario, todo, options.trials, workers, client, batch_size, options.pairs):
                write_batch(conn, batch.rows, batch.exclusions, batch.verdicts, batch.certificates)
                advance(len(batch.pairs))
        if exact_check:
            fill_exact_column(conn, scenario, workers)
        elapsed = time.perf_counter() - t0
    finally:
        close_store(conn)
        if client is not None:
            client.close()
    return f"{summarize(store).text()}; {len(todo)} placements planned now in {elapsed:.1f} s; store {store}"
