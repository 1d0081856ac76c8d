"""Local worker processes get single-threaded BLAS unless the environment says otherwise, and the
sweep's own environment is left as it was."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from fingerlift.sweep.executors import BLAS_THREAD_VARIABLES, single_threaded_blas_in_children


def _child_environment() -> dict:
    return {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}


def test_workers_start_with_one_blas_thread_and_the_parent_is_restored(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")  # set by the user: kept
    with single_threaded_blas_in_children():
        with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
            seen = pool.submit(_child_environment).result()
    assert seen == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "3"}
    assert "OPENBLAS_NUM_THREADS" not in os.environ and "OMP_NUM_THREADS" not in os.environ
    assert os.environ["MKL_NUM_THREADS"] == "3"
