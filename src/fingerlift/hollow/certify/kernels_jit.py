"""The numba-compiled kernels of the certifier's octree (see :mod:`.kernels`, which selects them
and imports this module at first use).

Compiled in nopython mode with ``cache=True``, ``fastmath=False``, no parallel loops.
"""

from __future__ import annotations

import numba
import numpy as np


def _jit(f):
    return numba.njit(cache=True, fastmath=False, parallel=False, nogil=True)(f)


@_jit
def graph_csr(eu, ev, alive, cost, drop, use_drop, n):
    """CSR arrays (indptr (n+1,), indices, data) of the symmetric touching graph: the alive edges
    (u, v) whose ends are not dropped, both directions, rows in the order of a stable sort of
    (u..., v...) by row, the weight of an edge 0.5 (cost[u] + cost[v]) (CellTree.graph)."""
    m = len(eu)
    count = np.zeros(n + 1, np.int64)
    for e in range(m):
        if alive[e]:
            u, v = eu[e], ev[e]
            if use_drop and (drop[u] or drop[v]):
                continue
            count[u + 1] += 1
            count[v + 1] += 1
    for i in range(n):
        count[i + 1] += count[i]
    indptr = count.copy()
    total = indptr[n]
    indices = np.empty(total, np.int64)
    data = np.empty(total, np.float64)
    pos = indptr[:n].copy()
    # the stable order: first every (u -> v) entry in edge order, then every (v -> u) entry
    for e in range(m):
        if alive[e]:
            u, v = eu[e], ev[e]
            if use_drop and (drop[u] or drop[v]):
                continue
            k = pos[u]
            indices[k] = v
            data[k] = 0.5 * (cost[u] + cost[v])
            pos[u] = k + 1
    for e in range(m):
        if alive[e]:
            u, v = eu[e], ev[e]
            if use_drop and (drop[u] or drop[v]):
                continue
            k = pos[v]
            indices[k] = u
            data[k] = 0.5 * (cost[v] + cost[u])
            pos[v] = k + 1
    return indptr, indices, data


@_jit
def split_hits(eu, ev, alive, rank):
    """Indices of the alive edges with an end among the split cells (rank >= 0), in edge order."""
    m = len(eu)
    out = np.empty(m, np.int64)
    k = 0
    for e in range(m):
        if alive[e] and (rank[eu[e]] >= 0 or rank[ev[e]] >= 0):
            out[k] = e
            k += 1
    return out[:k]


@_jit
def touch(lev, ijk, nu, nv):
    """Whether the closed dyadic cells nu[t] and nv[t] (rows of lev, ijk) intersect (tree._touch)."""
    t = len(nu)
    out = np.empty(t, np.bool_)
    for s in range(t):
        a, b = nu[s], nv[s]
        la, lb = lev[a], lev[b]
        level = la if la > lb else lb
        sa, sb = level - la, level - lb
        ok = True
        for i in range(3):
            alo = ijk[a, i] << sa
            blo = ijk[b, i] << sb
            ahi = alo + (np.int64(1) << sa)
            bhi = blo + (np.int64(1) << sb)
            if not (alo <= bhi and blo <= ahi):
                ok = False
                break
        out[s] = ok
    return out
