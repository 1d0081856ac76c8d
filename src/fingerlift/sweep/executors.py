"""Where a sweep's batches run: local worker processes or a Dask cluster.
"""

from __future__ import annotations

import math
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from multiprocessing import get_context
from typing import Iterator

from ..errors import ScenarioError
from ..scenario import Scenario
from .rows import BatchResult, SweepTask, canonical_json
from .sweepers import run_batch, sweeper_class


# -- executors --------------------------------------------------------------------------
def _batches(scenario_json: str, trials: int, pairs: list, batch_size: int, layout: str = "") -> list[SweepTask]:
    return [SweepTask(scenario_json, trials, tuple(pairs[k:k + batch_size]), layout)
            for k in range(0, len(pairs), batch_size)]


def default_batch_size(n_pairs: int, workers: int) -> int:
    """Placements per batch: about 16 batches per worker, between 1 and 16 placements."""
    return max(1, min(16, math.ceil(n_pairs / (16 * max(workers, 1)))))


def _exit_with_parent(parent: int) -> None:
    """Worker initializer: leave as soon as the sweep's process is gone (even after SIGKILL),
    instead of finishing batches nobody will store."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


#: Thread counts of the BLAS libraries, set to 1 in worker processes unless the environment sets them:
#: the workers already use the cores, and a BLAS thread pool per worker would only compete with them.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def single_threaded_blas_in_children():
    """While the pool's processes start: the BLAS thread variables the environment leaves unset
    are "1" (children read them when they import NumPy; this process's BLAS is loaded already)."""
    unset = [k for k in BLAS_THREAD_VARIABLES if k not in os.environ]
    for k in unset:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k in unset:
            os.environ.pop(k, None)


def _local_results(tasks: list[SweepTask], workers: int) -> Iterator[BatchResult]:
    if workers == 1:
        for task in tasks:
            yield run_batch(task)
        return
    # spawn, not fork: the progress bar runs a thread in this process
    with single_threaded_blas_in_children(), ProcessPoolExecutor(
            max_workers=workers, mp_context=get_context("spawn"), initializer=_exit_with_parent,
            initargs=(os.getpid(),)) as pool:
        futures = [pool.submit(run_batch, task) for task in tasks]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            for fut in futures:
                fut.cancel()


def dask_client(address: str, timeout: str = "20s"):
    """A ``distributed.Client`` connected to ``address``; ScenarioErrors when Dask is missing or the
    scheduler cannot be reached."""
    try:
        import distributed
    except ImportError:
        raise ScenarioError("needs Dask: pip install 'fingerlift[dask]'", key="--scheduler") from None
    try:
        return distributed.Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ScenarioError(f"cannot connect to the Dask scheduler {address!r} ({exc})", key="--scheduler") from None


def _dask_results(tasks: list[SweepTask], scheduler) -> Iterator[BatchResult]:
    """Connect to the scheduler now (an address; or use a connected client), then stream the batches."""
    client = dask_client(scheduler) if isinstance(scheduler, str) else scheduler
    import distributed

    return _dask_stream(client, tasks, distributed.as_completed)


def _dask_stream(client, tasks: list[SweepTask], completed) -> Iterator[BatchResult]:
    with client:
        futures = client.map(run_batch, tasks, pure=False)
        for fut in completed(futures):
            yield fut.result()
            fut.release()


def iter_results(scenario: Scenario, pairs: list[tuple[int, int]], trials: int, workers: int = 1,
                 scheduler: str | None = None, batch_size: int | None = None,
                 layout: str | None = None) -> Iterator[BatchResult]:
    """Plan ``trials`` trials of every pair, yielding batches as they finish (in any order).

    Parameters
    ----------
    scenario : Scenario
    pairs : list of (int, int)
        Placements, finger 1 first.
    trials : int
    workers : int
        Local worker processes (1: in this process). Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        Address of a Dask distributed scheduler, e.g. ``"tcp://10.0.0.5:8786"`` (or a client
        connected to one: :func:`dask_client`).
    batch_size : int, optional
        Placements per task; :func:`default_batch_size` when omitted.
    layout : str, optional
        The kind's candidate layout when not its default (3-D: ``SweepOptions.pairs``), handed to
        each worker's sweeper.
    """
    sweeper_class(scenario.kind)  # refuse unsupported kinds before starting workers
    size = batch_size or default_batch_size(len(pairs), workers)
    tasks = _batches(canonical_json(scenario.to_dict()), trials, list(pairs), size, layout or "")
    if scheduler:
        return _dask_results(tasks, scheduler)
    return _local_results(tasks, workers)
