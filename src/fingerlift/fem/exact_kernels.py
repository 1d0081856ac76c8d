"""Compiled kernels of the exact ring (:mod:`fingerlift.fem.exact_ring`): energy, gradient,
Hessian assembly, the banded LU and solve, and the Newton iteration's loop.

Each kernel computes what the NumPy code of :class:`~fingerlift.fem.exact_ring.ExactRing`
computes, element by element in the same order: every gradient and Hessian entry sums its
elements' terms in the order of an element-by-element assembly (which is also the order in
which the NumPy path's ``np.bincount`` sums them), and the band LU is LAPACK's unblocked
``dgbtf2`` with partial pivoting (the first largest pivot, as ``idamax`` picks it) followed by
``dgbtrs``'s forward and back substitution. The kernels are compiled by numba in nopython mode
with ``cache=True`` (the machine code is kept beside this file in ``__pycache__``), without
``fastmath`` (no reassociation, no fused multiply-add contraction, IEEE division and square
root) and without parallel loops, so a kernel's floats do not depend on the CPU or the number of
threads; the only library call is ``atan2`` (the C library's, where the NumPy path uses NumPy's
own ``arctan2``).

Selection: the compiled path is used when numba imports and the environment variable
``FINGERLIFT_EXACT_KERNELS`` is not ``numpy``; :data:`ENABLED` is read at every call of the
exact ring, so ``exact_kernels.ENABLED = False`` switches a running process to the NumPy
reference path. tests/fem/test_exact_kernels.py compares the two on random rings and states.

Why numba rather than Cython: the kernels are a few loops over NumPy arrays, which numba
compiles from Python source at first use with no C toolchain and no build step in the package
(the package stays pure Python; the compiled code is cached per machine); Cython would need a
compiler at install time and per-platform wheels.
"""

from __future__ import annotations

import importlib
import importlib.util
import os

#: numba is installed (the compiled path is optional: without it the NumPy reference path runs).
HAVE_NUMBA = importlib.util.find_spec("numba") is not None


def enabled_by(environ) -> bool:
    """Whether the environment ``environ`` selects the compiled path: numba is importable and
    FINGERLIFT_EXACT_KERNELS is not ``numpy`` (the NumPy reference path)."""
    return HAVE_NUMBA and environ.get("FINGERLIFT_EXACT_KERNELS", "numba").strip().lower() != "numpy"


#: Use the compiled kernels (read by the exact ring at every call; set False for the NumPy path).
ENABLED = enabled_by(os.environ)


_MODULE = None


def get():
    """The compiled kernels (the module :mod:`fingerlift.fem.exact_kernels_jit`, imported at the
    first call: numba's import and the cached machine code's load cost about a second each)."""
    global _MODULE
    if _MODULE is None:
        _MODULE = importlib.import_module("fingerlift.fem.exact_kernels_jit")
    return _MODULE
