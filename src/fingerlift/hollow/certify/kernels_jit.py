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
    """CSR arrays (indptr (n+1,) and indices int32, data) of the symmetric touching graph: the alive edges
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
    total = count[n]
    # int32, scipy's index type (the caller makes sure the graph fits)
    indptr = count.astype(np.int32)
    indices = np.empty(total, np.int32)
    data = np.empty(total, np.float64)
    pos = count[:n].copy()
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
    """Whether the closed dyadic cells nu[t] and nv[t] (rows of lev, ijk) intersect (tree.touching)."""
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


_EPS64 = 64.0 * np.finfo(np.float64).eps


@_jit
def _upper3(p0, p1, p2, a0, a1, a2):
    """sum_i max of a_i u^2 + p_i u on [-1, 1] (CellForms.upper's per-axis terms, summed in order)."""
    s = 0.0
    for i in range(3):
        p = p0 if i == 0 else (p1 if i == 1 else p2)
        a = a0 if i == 0 else (a1 if i == 1 else a2)
        ap = abs(p)
        if a < 0 and ap < -2 * a:
            t = -p * p / (4 * a)
        else:
            t = a + ap
        s = t if i == 0 else s + t
    return s


@_jit
def combinations(rest, g, p, a, off, lo, up, allow_cells, rtol, pairs, lambdas):
    """The removals of CellForms._combinations: for each cell of ``rest`` the first pair (j, k)
    (in ``pairs`` order) and the first weight lambda (of ``lambdas``) with
    lambda g_j + (1 - lambda) g_k < -rtol on the whole cell (upper bound plus rounding allowance).
    Returns (cells, j, k, lambda) of the removed cells, in the order of ``rest``."""
    n = len(rest)
    out_c = np.empty(n, np.int64)
    out_j = np.empty(n, np.int64)
    out_k = np.empty(n, np.int64)
    out_l = np.empty(n, np.float64)
    found = 0
    r = rtol
    for ci in range(n):
        c = rest[ci]
        done = False
        for q in range(len(pairs)):
            j, k = pairs[q, 0], pairs[q, 1]
            if not (lo[c, j] < -r and lo[c, k] < -r and min(g[c, j], g[c, k]) < -r):
                continue
            s_j = max(up[c, j] - lo[c, j], 1e-300)
            s_k = max(up[c, k] - lo[c, k], 1e-300)
            for L in range(len(lambdas)):
                lam = lambdas[L] / s_j
                lam = lam / (lam + (1 - lambdas[L]) / s_k)
                mu = 1.0 - lam
                gc = lam * g[c, j] + mu * g[c, k]
                if not gc < -r:
                    continue
                p0 = lam * p[c, j, 0] + mu * p[c, k, 0]
                p1 = lam * p[c, j, 1] + mu * p[c, k, 1]
                p2 = lam * p[c, j, 2] + mu * p[c, k, 2]
                a0 = lam * a[c, j, 0] + mu * a[c, k, 0]
                a1 = lam * a[c, j, 1] + mu * a[c, k, 1]
                a2 = lam * a[c, j, 2] + mu * a[c, k, 2]
                offc = lam * off[c, j] + mu * off[c, k]
                upc = gc + _upper3(p0, p1, p2, a0, a1, a2) + offc
                sp = (abs(p0) + abs(p1)) + abs(p2)
                sa = (abs(a0) + abs(a1)) + abs(a2)
                allow = lam * allow_cells[c, j] + mu * allow_cells[c, k] + _EPS64 * (abs(gc) + sp + sa + offc)
                if upc + allow < -r:
                    out_c[found], out_j[found], out_k[found], out_l[found] = c, j, k, lam
                    found += 1
                    done = True
                    break
            if done:
                break
    return out_c[:found], out_j[:found], out_k[:found], out_l[:found]


@numba.extending.intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once (LLVM's llvm.fma.f64)."""
    sig = numba.types.float64(numba.types.float64, numba.types.float64, numba.types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@_jit
def witness_slack(m, h, offs, T, Q, b, c):
    """The witness roadmap's candidate points of cells and their slack (the smallest of the eight
    constraints): psi[i, p] = T (m_i + h_i offs_p) (k, P, 4) and slack (k, P), in the operation
    order of NumPy's path on x86-64 with OpenBLAS (each matrix product entry a product then fused
    multiply-adds in index order, as its dgemm kernel; the quadratic forms' four products summed
    as (p0 + p2) + (p1 + p3), as NumPy's einsum). Used only where a probe finds the two equal
    bit for bit (:func:`fingerlift.hollow.certify.kernels.witness_slack`)."""
    k, P = m.shape[0], offs.shape[0]
    psi = np.empty((k, P, 4))
    slack = np.empty((k, P))
    s = np.empty(4)
    for i in range(k):
        for p in range(P):
            w0 = m[i, 0] + h[i] * offs[p, 0]
            w1 = m[i, 1] + h[i] * offs[p, 1]
            w2 = m[i, 2] + h[i] * offs[p, 2]
            for a in range(4):
                s[a] = _fma(w2, T[a, 2], _fma(w1, T[a, 1], w0 * T[a, 0]))
                psi[i, p, a] = s[a]
            low = np.inf
            s0, s1, s2, s3 = s[0], s[1], s[2], s[3]
            for j in range(8):
                r = 4 * j
                q0 = _fma(s3, Q[r, 3], _fma(s2, Q[r, 2], _fma(s1, Q[r, 1], s0 * Q[r, 0])))
                q1 = _fma(s3, Q[r + 1, 3], _fma(s2, Q[r + 1, 2], _fma(s1, Q[r + 1, 1], s0 * Q[r + 1, 0])))
                q2 = _fma(s3, Q[r + 2, 3], _fma(s2, Q[r + 2, 2], _fma(s1, Q[r + 2, 1], s0 * Q[r + 2, 0])))
                q3 = _fma(s3, Q[r + 3, 3], _fma(s2, Q[r + 3, 2], _fma(s1, Q[r + 3, 1], s0 * Q[r + 3, 0])))
                quad = (q0 * s0 + q2 * s2) + (q1 * s1 + q3 * s3)
                lin = _fma(s3, b[j, 3], _fma(s2, b[j, 2], _fma(s1, b[j, 1], s0 * b[j, 0])))
                g = (quad + lin) + c[j]
                if g < low or g != g:
                    low = g
            slack[i, p] = low
    return psi, slack
