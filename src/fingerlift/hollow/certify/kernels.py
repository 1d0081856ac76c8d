"""Compiled kernels of the certifier's octree (:mod:`.tree`): the touching graph's CSR arrays,
the edges a split hits and the touching test of new edges; the pair test of mixed cells
(:mod:`.bounds`); the witness roadmap's candidate points and their slack (:mod:`.witness`).

Each kernel computes exactly what the NumPy reference code in :mod:`.tree` computes: the graph's
CSR arrays are those of a stable sort of the edge list by row (a counting sort gives that order
in one pass), with the same edge weights 0.5 (c_u + c_v); the other two are integer and boolean
tests. None of them rounds differently from the NumPy path, so the search, its verdicts and its
certificates do not depend on which path runs (tests/hollow/test_certify_kernels.py compares the
two). The witness's points and slack are matrix products and quadratic forms whose NumPy
evaluation (OpenBLAS's dgemm, NumPy's einsum) orders its floating-point operations by the CPU's
kernels: the compiled version follows the order found on x86-64 with AVX2, and is used only after
a probe on the process's first batch of cells of each size class (the batch's bit length) finds it
equal to NumPy's bit for bit (:func:`witness_slack`); elsewhere the NumPy path runs. The kernels are compiled by numba in nopython mode with ``cache=True``, without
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


#: Whether the compiled witness slack equals NumPy's bit for bit here: False once a probe found
#: a difference (NumPy's path from then on), else the batch sizes probed so far, by their bit
#: length (OpenBLAS and NumPy may pick other kernels for other sizes, so each size class is
#: probed once); None: not probed yet.
WITNESS_SLACK_EXACT = None


def witness_slack_numpy(space, m, h, offs, T):
    """The witness roadmap's candidate points psi (k, P, 4) of cells (centres m (k, 3), half-widths
    h (k,)): psi = T (m + h offs), and their slack (k, P), the smallest scaled constraint (the
    NumPy reference path)."""
    psi = ((m[:, None] + h[:, None, None] * offs[None]).reshape(-1, 3) @ T.T).reshape(len(m), len(offs), 4)
    return psi, space.constraints(psi).min(axis=-1)


def witness_slack(space, m, h, offs, T):
    """:func:`witness_slack_numpy`, compiled when :data:`ENABLED` and when the compiled result
    equals NumPy's bit for bit on the first batch of its size class this process sees (probed
    once per size class; on any difference the NumPy path is used from then on)."""
    global WITNESS_SLACK_EXACT
    if not ENABLED or WITNESS_SLACK_EXACT is False or not len(m):
        return witness_slack_numpy(space, m, h, offs, T)
    import numpy as np

    Q, b, c = space.quadratic_forms
    args = (np.ascontiguousarray(m, float), np.ascontiguousarray(h, float), np.ascontiguousarray(offs, float),
            np.ascontiguousarray(T, float), np.ascontiguousarray(Q.reshape(32, 4)), np.ascontiguousarray(b),
            np.ascontiguousarray(c, float))
    psi, slack = get().witness_slack(*args)
    size_class = (len(m) * len(offs)).bit_length()
    if WITNESS_SLACK_EXACT is None or size_class not in WITNESS_SLACK_EXACT:
        ref_psi, ref_slack = witness_slack_numpy(space, m, h, offs, T)
        if not (np.array_equal(psi, ref_psi) and np.array_equal(slack, ref_slack)):
            WITNESS_SLACK_EXACT = False
            return ref_psi, ref_slack
        WITNESS_SLACK_EXACT = (WITNESS_SLACK_EXACT or set()) | {size_class}
    return psi, slack
