"""The numba-compiled kernels of the exact ring (see :mod:`fingerlift.fem.exact_kernels`, which
selects them and imports this module at first use: importing numba costs about a second).

Compiled in nopython mode with ``cache=True``, ``fastmath=False``, no parallel loops.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Status codes of :func:`iterate`.
CONVERGED, NOT_CONVERGED, STALLED, SINGULAR = 0, 1, 2, 3


def _jit(f):
    return numba.njit(cache=True, fastmath=False, parallel=False, nogil=True)(f)


@_jit
def _bigger(norm, v):
    """max(norm, |v|) that keeps a NaN (as NumPy's max does)."""
    v = abs(v)
    if math.isnan(norm) or math.isnan(v):
        return math.nan
    return v if v > norm else norm


@_jit
def element_state(u, a, b, s_in, s_out, D0T, Phi):
    """Segment vectors d (2, ms), |d|^2, lengths and turning-angle changes (wrapped into
    [-pi, pi)) at displacements u (2n,), as ExactRing._kinematics_of."""
    ms, mb = len(a), len(s_in)
    d = np.empty((2, ms))
    r2 = np.empty(ms)
    length = np.empty(ms)
    for e in range(ms):
        dx = D0T[0, e] + (u[2 * b[e]] - u[2 * a[e]])
        dy = D0T[1, e] + (u[2 * b[e] + 1] - u[2 * a[e] + 1])
        d[0, e], d[1, e] = dx, dy
        s = dx * dx + dy * dy
        r2[e] = s
        length[e] = math.sqrt(s)
    dphi = np.empty(mb)
    two_pi = 2.0 * math.pi
    for j in range(mb):
        e1, e2 = s_in[j], s_out[j]
        x1, y1, x2, y2 = d[0, e1], d[1, e1], d[0, e2], d[1, e2]
        phi = math.atan2(x1 * y2 - y1 * x2, x1 * x2 + y1 * y2) - Phi[j]
        # (phi + pi) mod 2 pi - pi, the floored modulo (Python's and NumPy's remainder)
        dphi[j] = (phi + math.pi) % two_pi - math.pi
    return d, r2, length, dphi


@_jit
def energy(u, a, b, s_in, s_out, D0T, Phi, L, k_axial, k_bend):
    """Strain energy U (J) at displacements u (2n,)."""
    d, r2, length, dphi = element_state(u, a, b, s_in, s_out, D0T, Phi)
    ea = 0.0
    for e in range(len(a)):
        x = length[e] - L[e]
        ea += k_axial[e] * (x * x)
    eb = 0.0
    for j in range(len(s_in)):
        eb += k_bend[j] * (dphi[j] * dphi[j])
    return 0.5 * ea + 0.5 * eb


@_jit
def gradient(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend):
    """grad U (2n,, N) at displacements u (2n,)."""
    d, r2, length, dphi = element_state(u, a, b, s_in, s_out, D0T, Phi)
    grad = np.zeros(len(u))
    for e in range(len(a)):
        t = k_axial[e] * (1.0 - L[e] / length[e])
        fx, fy = t * d[0, e], t * d[1, e]
        grad[2 * a[e]] += -fx
        grad[2 * a[e] + 1] += -fy
        grad[2 * b[e]] += fx
        grad[2 * b[e] + 1] += fy
    for j in range(len(s_in)):
        e1, e2 = s_in[j], s_out[j]
        m = k_bend[j] * dphi[j]
        g1x, g1y = -d[1, e1] / r2[e1], d[0, e1] / r2[e1]
        g2x, g2y = -d[1, e2] / r2[e2], d[0, e2] / r2[e2]
        b0x, b0y = g1x * m, g1y * m
        b2x, b2y = g2x * m, g2y * m
        grad[2 * p[j]] += b0x
        grad[2 * p[j] + 1] += b0y
        grad[2 * i[j]] += -b0x - b2x
        grad[2 * i[j] + 1] += -b0y - b2y
        grad[2 * q[j]] += b2x
        grad[2 * q[j] + 1] += b2y
    return grad


@_jit
def hessian_data(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend, scatter, nnz):
    """The Hessian's entries on the sparse pattern (ExactRing._hessian_data): ``scatter[k]`` is
    the pattern entry of term k, terms element by element (segments, then bending nodes), each
    element's block row by row."""
    d, r2, length, dphi = element_state(u, a, b, s_in, s_out, D0T, Phi)
    H = np.zeros(nnz)
    ms, mb = len(a), len(s_in)
    ks = np.empty((2, 2))
    k = 0
    for e in range(ms):
        c = 1.0 - L[e] / length[e]
        for r in range(2):
            for s in range(2):
                v = d[r, e] * d[s, e]
                v = v / r2[e]
                v = v * (1.0 - c)
                if r == s:
                    v = v + c
                ks[r, s] = v * k_axial[e]
        for al in range(2):
            for r in range(2):
                for be in range(2):
                    for s in range(2):
                        v = ks[r, s] if al == be else -ks[r, s]
                        H[scatter[k]] += v
                        k += 1
    bv = np.empty(6)
    mh = np.empty((2, 3))  # m H1, m H2: xx, xy, yy
    blk = np.empty((6, 6))
    for j in range(mb):
        e1, e2 = s_in[j], s_out[j]
        kb = k_bend[j]
        m = kb * dphi[j]
        g1x, g1y = -d[1, e1] / r2[e1], d[0, e1] / r2[e1]
        g2x, g2y = -d[1, e2] / r2[e2], d[0, e2] / r2[e2]
        bv[0], bv[1] = g1x, g1y
        bv[2], bv[3] = -g1x - g2x, -g1y - g2y
        bv[4], bv[5] = g2x, g2y
        for h in range(2):
            e = e1 if h == 0 else e2
            dx, dy = d[0, e], d[1, e]
            inv = 1.0 / (r2[e] * r2[e])
            hxx = 2.0 * dx * dy * inv
            hxy = (dy * dy - dx * dx) * inv
            mh[h, 0], mh[h, 1], mh[h, 2] = m * hxx, m * hxy, m * (-hxx)
        for r in range(6):
            for s in range(6):
                v = (kb * bv[r]) * bv[s]
                br, bs = r // 2, s // 2
                t = (r % 2) + (s % 2)  # 0 xx, 1 xy, 2 yy
                if br == 0 and bs == 0:
                    v = v + (-mh[0, t])
                elif (br == 0 and bs == 1) or (br == 1 and bs == 0):
                    v = v + mh[0, t]
                elif br == 1 and bs == 1:
                    v = v + (mh[1, t] - mh[0, t])
                elif (br == 1 and bs == 2) or (br == 2 and bs == 1):
                    v = v + (-mh[1, t])
                elif br == 2 and bs == 2:
                    v = v + mh[1, t]
                else:
                    v = v + 0.0
                blk[r, s] = v
        for r in range(6):
            for s in range(6):
                H[scatter[k]] += blk[r, s]
                k += 1
    return H


@_jit
def band_factor(H, keep, flat, w, m):
    """LU factors with partial pivoting (LAPACK dgbtf2) of the band of H's free-dof block:
    ``ab`` flat in LAPACK's general band storage (column-major, leading dimension 3 w + 1,
    A[i, j] at ab[j * ld + 2 w + i - j]), 0-based pivots, and info (0, or 1 + the first zero
    pivot's column)."""
    ld = 3 * w + 1
    ab = np.zeros(ld * m)
    for k in range(len(keep)):
        ab[flat[k]] = H[keep[k]]
    piv = np.empty(m, np.int64)
    kv = 2 * w
    info = 0
    ju = 0
    for j in range(m):
        if j + kv < m:
            for r in range(w):
                ab[(j + kv) * ld + r] = 0.0
        km = min(w, m - 1 - j)
        jp = 0
        best = abs(ab[j * ld + kv])
        for r in range(1, km + 1):
            v = abs(ab[j * ld + kv + r])
            if v > best:
                best, jp = v, r
        piv[j] = j + jp
        if ab[j * ld + kv + jp] != 0.0:
            ju = max(ju, min(j + w + jp, m - 1))
            if jp != 0:
                for c in range(j, ju + 1):
                    x = (c * ld) + kv + jp + j - c
                    y = (c * ld) + kv + j - c
                    ab[x], ab[y] = ab[y], ab[x]
            if km > 0:
                recip = 1.0 / ab[j * ld + kv]
                for r in range(1, km + 1):
                    ab[j * ld + kv + r] *= recip
                for c in range(j + 1, ju + 1):
                    yc = ab[c * ld + kv + j - c]
                    if yc != 0.0:
                        for r in range(1, km + 1):
                            ab[c * ld + kv + r + j - c] -= ab[j * ld + kv + r] * yc
        elif info == 0:
            info = j + 1
    return ab, piv, info


@_jit
def band_cholesky(H, keep, flat, w, m):
    """The banded Cholesky factor L (H_ff = L L^T) of the free-dof block from its lower
    triangle, row by row: ``c[i, k] = L[i, i - k]`` (m, w + 1), and whether every pivot was
    positive (else the block is not positive definite and ``c`` is unfinished)."""
    ld = 3 * w + 1
    kv = 2 * w
    c = np.zeros((m, w + 1))
    for k in range(len(keep)):
        col = flat[k] // ld
        row = flat[k] % ld - kv + col
        if row >= col:
            c[row, row - col] = H[keep[k]]
    for i in range(m):
        lo = max(0, i - w)
        for j in range(lo, i + 1):
            s = c[i, i - j]
            for l in range(lo, j):
                s -= c[i, i - l] * c[j, j - l]
            if j < i:
                c[i, i - j] = s / c[j, 0]
            elif s > 0.0 and math.isfinite(s):
                c[i, 0] = math.sqrt(s)
            else:
                return c, False
    return c, True


@_jit
def cholesky_solve(c, w, place, rhs):
    """H_ff^{-1} rhs (rhs in the free dofs' order) from :func:`band_cholesky`'s factor."""
    m = len(rhs)
    y = np.empty(m)
    for k in range(m):
        y[place[k]] = rhs[k]
    for i in range(m):
        s = y[i]
        for l in range(max(0, i - w), i):
            s -= c[i, i - l] * y[l]
        y[i] = s / c[i, 0]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for r in range(i + 1, min(m, i + w + 1)):
            s -= c[r, r - i] * y[r]
        y[i] = s / c[i, 0]
    out = np.empty(m)
    for k in range(m):
        out[k] = y[place[k]]
    return out


@_jit
def tangent_factor(H, keep, flat, w, m):
    """The factors of the free-dof block of the tangent stiffness: Cholesky when it is positive
    definite (a quarter of the LU's work), else the LU with partial pivoting. Returns (c, ab,
    piv, cholesky, info): c the Cholesky factor (or an empty array), ab and piv the LU's (or
    empty), info the LU's zero pivot (0: none)."""
    c, ok = band_cholesky(H, keep, flat, w, m)
    if ok:
        return c, np.zeros(0), np.zeros(0, np.int64), True, 0
    ab, piv, info = band_factor(H, keep, flat, w, m)
    return np.zeros((0, w + 1)), ab, piv, False, info


@_jit
def tangent_solve(c, ab, piv, cholesky, w, place, rhs):
    """H_ff^{-1} rhs from :func:`tangent_factor`'s factors."""
    if cholesky:
        return cholesky_solve(c, w, place, rhs)
    return band_solve(ab, piv, w, place, rhs)


@_jit
def band_solve(ab, piv, w, place, rhs):
    """H_ff^{-1} rhs (rhs in the free dofs' order) from :func:`band_factor`'s factors (dgbtrs:
    the row swaps and unit lower factor column by column, then the banded upper back substitution)."""
    m = len(rhs)
    ld = 3 * w + 1
    kv = 2 * w
    x = np.empty(m)
    for k in range(m):
        x[place[k]] = rhs[k]
    for j in range(m - 1):
        lm = min(w, m - 1 - j)
        l = piv[j]
        if l != j:
            x[l], x[j] = x[j], x[l]
        t = -x[j]
        for r in range(1, lm + 1):
            x[j + r] += ab[j * ld + kv + r] * t
    for j in range(m - 1, -1, -1):
        if x[j] != 0.0:
            x[j] = x[j] / ab[j * ld + kv]
            t = x[j]
            for r in range(j - 1, max(0, j - kv) - 1, -1):
                x[r] -= t * ab[j * ld + kv + r - j]
    out = np.empty(m)
    for k in range(m):
        out[k] = x[place[k]]
    return out


@_jit
def iterate(u, free, G_free, ftol, max_iterations, search, step_tol,
            a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend, scatter, nnz, keep, flat, w, place):
    """Newton's iteration of ExactRing._iterate from u (2n,, its held dofs already at their
    targets), a fresh tangent every iteration, with a backtracking line search on the residual
    norm when ``search``.

    Returns (u, residual norm, iterations, status, H, c, ab, piv, cholesky, factored): status
    CONVERGED, NOT_CONVERGED, STALLED (the line search) or SINGULAR (a zero pivot); H and the
    factors of :func:`tangent_factor` of the last successful factorization (``factored`` whether
    there was one).
    """
    m = len(free)
    u = u.copy()
    grad = gradient(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend)
    r = np.empty(m)
    norm = 0.0
    for k in range(m):
        r[k] = grad[free[k]] - G_free[k]
        norm = _bigger(norm, r[k])
    first = norm
    H_last = np.zeros(nnz)
    c_last = np.zeros((0, w + 1))
    ab_last = np.zeros(0)
    piv_last = np.zeros(0, np.int64)
    chol_last = False
    factored = False
    for it in range(max_iterations):
        if norm <= ftol:
            return u, norm, it, CONVERGED, H_last, c_last, ab_last, piv_last, chol_last, factored
        if not math.isfinite(norm) or norm > 1e6 * max(first, ftol):
            break
        H = hessian_data(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend, scatter, nnz)
        c, ab, piv, chol, info = tangent_factor(H, keep, flat, w, m)
        if info != 0:
            return u, norm, it, SINGULAR, H_last, c_last, ab_last, piv_last, chol_last, factored
        H_last, c_last, ab_last, piv_last, chol_last, factored = H, c, ab, piv, chol, True
        neg = np.empty(m)
        for k in range(m):
            neg[k] = -r[k]
        du = tangent_solve(c, ab, piv, chol, w, place, neg)
        finite, big = True, 0.0
        for k in range(m):
            if not math.isfinite(du[k]):
                finite = False
            big = _bigger(big, du[k])
        if not finite:
            break
        if big <= step_tol:  # converged to round-off
            for k in range(m):
                u[free[k]] += du[k]
            grad = gradient(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend)
            norm = 0.0
            for k in range(m):
                norm = _bigger(norm, grad[free[k]] - G_free[k])
            return u, norm, it + 1, CONVERGED, H_last, c_last, ab_last, piv_last, chol_last, factored
        alpha = 1.0
        r2 = 0.0
        if search:
            for k in range(m):
                r2 += r[k] * r[k]
        r_new = np.empty(m)
        while True:
            trial = u.copy()
            for k in range(m):
                trial[free[k]] += alpha * du[k]
            grad = gradient(trial, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend)
            s2 = 0.0
            for k in range(m):
                r_new[k] = grad[free[k]] - G_free[k]
                s2 += r_new[k] * r_new[k]
            if not search or s2 <= (1.0 - 1e-4 * alpha) ** 2 * r2:
                break
            alpha *= 0.5
            if alpha < 1.0 / 1024:
                return u, norm, it, STALLED, H_last, c_last, ab_last, piv_last, chol_last, factored
        u = trial
        norm = 0.0
        for k in range(m):
            r[k] = r_new[k]
            norm = _bigger(norm, r[k])
    if norm <= ftol:
        return u, norm, max_iterations, CONVERGED, H_last, c_last, ab_last, piv_last, chol_last, factored
    return u, norm, max_iterations, NOT_CONVERGED, H_last, c_last, ab_last, piv_last, chol_last, factored


@_jit
def held_rate(u, fixed, dvalues, free, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend, scatter, nnz,
              keep, flat, w, place, f_entries, f_at, f_cols, h_entries, h_at, h_cols):
    """ExactRing.rate in one call: the tangent H at u, its factors (:func:`tangent_factor`), the
    rate du (2n,) with du[fixed] = dvalues (``fixed`` sorted) from H_ff du_f = -H_fc du_c, and
    the held rows' reaction rates H_c. du (in the order of ``fixed``). The products sum their
    terms in the sparse pattern's order (``f_*``: free rows, held columns; ``h_*``: held rows),
    as ExactRing._product_rows does.

    Returns (du, dR, H, c, ab, piv, cholesky, info); du and dR are empty when info != 0.
    """
    m = len(free)
    H = hessian_data(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend, scatter, nnz)
    c, ab, piv, chol, info = tangent_factor(H, keep, flat, w, m)
    if info != 0:
        return np.zeros(0), np.zeros(0), H, c, ab, piv, chol, info
    du = np.zeros(len(u))
    for k in range(len(fixed)):
        du[fixed[k]] = dvalues[k]
    rhs = np.zeros(m)
    for k in range(len(f_entries)):
        rhs[f_at[k]] += H[f_entries[k]] * du[f_cols[k]]
    for k in range(m):
        rhs[k] = -rhs[k]
    x = tangent_solve(c, ab, piv, chol, w, place, rhs)
    for k in range(m):
        du[free[k]] = x[k]
    dR = np.zeros(len(fixed))
    for k in range(len(h_entries)):
        dR[h_at[k]] += H[h_entries[k]] * du[h_cols[k]]
    return du, dR, H, c, ab, piv, chol, info


@_jit
def predict(u, fixed, target, dG_free, moves, loads, free, H, c, ab, piv, chol, w, place, f_entries, f_at, f_cols):
    """The tangent predictor of ExactRing._newton: u with u[free] += H_ff^{-1} (dG_f - H_fc dc),
    dc = target - u[fixed], from the factors of :func:`tangent_factor` (``moves``: dc is not zero,
    ``loads``: dG is not zero). Returns the new u (its held dofs not yet at ``target``)."""
    m = len(free)
    u = u.copy()
    rhs = np.zeros(m)
    if moves:
        dfull = np.zeros(len(u))
        for k in range(len(fixed)):
            dfull[fixed[k]] = target[k] - u[fixed[k]]
        prod = np.zeros(m)
        for k in range(len(f_entries)):
            prod[f_at[k]] += H[f_entries[k]] * dfull[f_cols[k]]
        for k in range(m):
            rhs[k] -= prod[k]
    if loads:
        for k in range(m):
            rhs[k] += dG_free[k]
    x = tangent_solve(c, ab, piv, chol, w, place, rhs)
    for k in range(m):
        u[free[k]] += x[k]
    return u


#: Status codes of :func:`continuation`.
CONTINUED, TOO_MANY_STEPS, TOO_MANY_HALVINGS = 0, 1, 2


@_jit
def continuation(x0, fixed, values, G, G0, ftol, max_iterations, max_halvings, max_steps, step_tol,
                 free, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend, scatter, nnz, keep, flat, w, place,
                 f_entries, f_at, f_cols, has_factor, H0, c0, ab0, piv0, chol0):
    """ExactRing.equilibrium's continuation loop in one call, step for step the Python loop with
    its ``_newton`` (the tangent predictor from the last factorization for these held dofs, then
    :func:`iterate` without and, if that fails, with the line search), halving a step that fails.

    ``fixed`` is sorted, ``values`` in its order; ``has_factor`` says whether (H0, c0, ab0, piv0,
    chol0) are the last factorization for these held dofs (ExactRing's cached "factor").

    Returns (x, status, newton, steps, residual, done, step, halvings, factored, H, c, ab, piv,
    cholesky): status CONTINUED, TOO_MANY_STEPS or TOO_MANY_HALVINGS; ``factored`` whether a
    factorization was made (H and the factors then the last one, for the cache).
    """
    m = len(free)
    nf = len(fixed)
    x = x0.copy()
    start = np.empty(nf)
    for k in range(nf):
        start[k] = x[fixed[k]]
    N = len(G)
    dGfull = np.empty(N)
    for k in range(N):
        dGfull[k] = G[k] - G0[k]
    done, step = 0.0, 1.0
    newton, steps, halvings = 0, 0, 0
    residual = math.nan
    hasf, factored = has_factor, False
    Hc, cc, abc, pivc, cholc = H0, c0, ab0, piv0, chol0
    target = np.empty(nf)
    G_free = np.empty(m)
    dG_free = np.empty(m)
    empty = np.zeros(0)
    while done < 1.0:
        if steps >= max_steps:
            return x, TOO_MANY_STEPS, newton, steps, residual, done, step, halvings, factored, Hc, cc, abc, pivc, cholc
        step = min(step, 1.0 - done)
        s = done + step
        for k in range(nf):
            target[k] = start[k] + s * (values[k] - start[k])
        for k in range(m):
            G_free[k] = G0[free[k]] + s * dGfull[free[k]]
        # _newton: the prediction
        u = x.copy()
        moves = False
        for k in range(nf):
            if target[k] - u[fixed[k]] != 0.0:
                moves = True
        loads = False
        for k in range(N):
            if step * dGfull[k] != 0.0:
                loads = True
        if moves or loads:
            usable = hasf
            if not hasf:
                Hn = hessian_data(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, k_axial, k_bend, scatter, nnz)
                cn, abn, pivn, choln, info = tangent_factor(Hn, keep, flat, w, m)
                if info == 0:
                    Hc, cc, abc, pivc, cholc = Hn, cn, abn, pivn, choln
                    hasf, factored, usable = True, True, True
            if usable:
                if loads:
                    for k in range(m):
                        dG_free[k] = step * dGfull[free[k]]
                    u = predict(u, fixed, target, dG_free, moves, loads, free, Hc, cc, abc, pivc, cholc, w, place,
                                f_entries, f_at, f_cols)
                else:
                    u = predict(u, fixed, target, empty, moves, loads, free, Hc, cc, abc, pivc, cholc, w, place,
                                f_entries, f_at, f_cols)
        for k in range(nf):
            u[fixed[k]] = target[k]
        # _newton: the correction
        out = iterate(u, free, G_free, ftol, min(max_iterations, 12), False, step_tol, a, b, p, i, q, s_in, s_out,
                      D0T, Phi, L, k_axial, k_bend, scatter, nnz, keep, flat, w, place)
        if out[9]:
            Hc, cc, abc, pivc, cholc = out[4], out[5], out[6], out[7], out[8]
            hasf, factored = True, True
        if out[3] != CONVERGED:
            out = iterate(u, free, G_free, ftol, max_iterations, True, step_tol, a, b, p, i, q, s_in, s_out,
                          D0T, Phi, L, k_axial, k_bend, scatter, nnz, keep, flat, w, place)
            if out[9]:
                Hc, cc, abc, pivc, cholc = out[4], out[5], out[6], out[7], out[8]
                hasf, factored = True, True
        if out[3] != CONVERGED:
            halvings += 1
            if halvings > max_halvings:
                return (x, TOO_MANY_HALVINGS, newton, steps, residual, done, step, halvings, factored, Hc, cc, abc,
                        pivc, cholc)
            step *= 0.5
            continue
        newton += out[2]
        steps += 1
        residual = out[1]
        x = out[0]
        done = done + step
        if halvings == 0:
            step *= 2.0
        halvings = 0
    return x, CONTINUED, newton, steps, residual, done, step, halvings, factored, Hc, cc, abc, pivc, cholc
