"""Compiled kernels of the certifier's octree (:mod:`.tree`): the touching graph's CSR arrays,
the edges a split hits and the touching test of new edges.

Each kernel computes exactly what the NumPy reference code in :mod:`.tree` computes: the graph's
CSR arrays are those of a stable sort of the edge list by row (a counting sort gives that order
in one pass), with the same edge weights 0.5 (c_u + c_v); the other two are integer and boolean
tests. None of them rounds differently from the NumPy path, so the search, its verdicts and its
certificates do not depend on which path runs (tests/hollow/test_certify_kernels.py compares the
two). The kernels are compiled by numba in nopython mode with ``cache=True``, without
``fastmath`` and without parallel loops.

Selection: the compiled path is used when numba imports and the environment variable
``FINGERLIFT_CERTIFY_KERNELS`` is not ``numpy``; :data:`ENABLED` is read at every call, so
``kernels.ENABLED = False`` switches a running process to the NumPy reference path.
"""

from __future__ import annotations

import importlib
import importlib.util
import os

#: numba is installed (the compiled path is optional: without it the NumPy reference path runs).
HAVE_NUMBA = importlib.util.find_spec("numba") is not None


def enabled_by(environ) -> bool:
    """Whether the environment ``environ`` selects the compiled path: numba is importable and
    FINGERLIFT_CERTIFY_KERNELS is not ``numpy`` (the NumPy reference path)."""
    return HAVE_NUMBA and environ.get("FINGERLIFT_CERTIFY_KERNELS", "numba").strip().lower() != "numpy"


#: Use the compiled kernels (read at every call; set False for the NumPy reference path).
ENABLED = enabled_by(os.environ)

_MODULE = None


def get():
    """The compiled kernels (:mod:`fingerlift.hollow.certify.kernels_jit`, imported at the first
    call: numba's import and the cached machine code's load cost about a second)."""
    global _MODULE
    if _MODULE is None:
        _MODULE = importlib.import_module("fingerlift.hollow.certify.kernels_jit")
    return _MODULE
