"""The eight constraints in cell coordinates and their rigorous bounds on a cell (steps 1 and 2 of
:mod:`fingerlift.hollow.certify`)."""

from __future__ import annotations

import numpy as np

from . import kernels

#: A cell's status: valid throughout, possibly partly valid, proven invalid throughout.
FULL, MIXED, REMOVED = 0, 1, 2
_EPS = np.finfo(float).eps
#: Relative allowance for the difference between the float model and the exact one (see CellForms).
MODEL_ALLOWANCE = 1e-8
# a cell's 8 children: offsets (0/1 per axis)
CHILD = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)], dtype=np.int64)
PAIRS = np.array([(j, k) for j in range(8) for k in range(j + 1, 8)], dtype=np.int64)
_LAMBDAS = np.array([1, 2, 3]) / 4.0


def cell_boxes(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n, 3) and half-widths (n,) in w of cells given as rows (level, i, j, k)."""
    cells = np.asarray(cells, np.int64).reshape(-1, 4)
    h = np.ldexp(1.0, -cells[:, 0])
    return -1.0 + (2 * cells[:, 1:] + 1) * h[:, None], h




def cell_coordinates(space, q_goal: np.ndarray, box: float) -> tuple[np.ndarray, float]:
    """P (3, 3) with q = P w and the box's half-width R |q_goal| (m), rounded up.

    z = A q with A = U^T C1 U (N/m): the finger forces of eq. (16) in planning coordinates; the box
    |q_i| <= r maps into |z_i| <= r sum_k |A_ik|, widened by 1e-6 so that the float inverse's
    error (the condition number times eps) is covered; w = z / W.
    """
    U = space.U
    A = U.T @ space.C1 @ U
    r = float(box) * float(np.linalg.norm(q_goal)) * (1 + 1e-12)
    W = r * np.abs(A).sum(axis=1) * (1 + 1e-6)
    P = np.linalg.inv(A) * W[None, :]
    # the box must lie inside P [-1, 1]^3: |P^-1 q|_inf <= 1 for |q|_inf <= r
    if not np.all(np.abs(np.linalg.inv(P)).sum(axis=1) * r <= 1 - 1e-9):
        raise ArithmeticError("the force coordinates are too ill-conditioned for the box")
    return P, r


def transformed_forms(Q: np.ndarray, b: np.ndarray, T: np.ndarray, c: np.ndarray):
    """The constraints in w (Psi = T w): Q_w = T^T Q T, b_w = T^T b, c, and a bound on their rounding.

    Returns Q_w (8, 3, 3), b_w (8, 3), c (8,) and err (8,): |computed - exact| of the constraint's value
    is at most err_j anywhere in |w_i| <= 1 (each product of n terms is within n eps of exact
    relative to the sum of absolute terms; 64 eps covers the two products and the symmetrization).
    """
    Qw = np.einsum("ai,jab,bk->jik", T, Q, T)
    Qw = 0.5 * (Qw + Qw.transpose(0, 2, 1))
    bw = b @ T
    aT = np.abs(T)
    err = 64 * _EPS * (np.einsum("ai,jab,bk->j", aT, np.abs(Q), aT) + (np.abs(b) @ aT).sum(axis=1))
    return Qw, bw, np.asarray(c, float), err


class CellForms:
    """Bounds of the eight constraints on cells of w, vectorized (step 2 of :mod:`fingerlift.hollow.certify`)."""

    def __init__(self, Qw, bw, c, err, rtol):
        self.Q, self.b, self.c, self.rtol = Qw, bw, np.asarray(c, float), float(rtol)
        self.diag = np.einsum("jii->ji", Qw)  # (8, 3)
        self.off = np.abs(Qw).sum(axis=(1, 2)) - np.abs(self.diag).sum(axis=1)  # sum_{i != k} |Q_ik|
        # rounding of the bound's own evaluation: every term is at most the magnitude below (|w| <= 1)
        mag = np.abs(Qw).sum(axis=(1, 2)) + np.abs(bw).sum(axis=1) + np.abs(self.c)
        self.allow = err + 64 * _EPS * mag
        # the checker derives the model from the scenario itself, exactly; the float model this one
        # is built from agrees with it to about 1e-10 of its size (the FEM solves' rounding): 1e-8 of
        # every term's size on the cell more keeps the proofs valid for the exact model
        self.sizes = (np.abs(Qw).sum(axis=(1, 2)), np.abs(bw).sum(axis=1), np.abs(self.c))  # see term_sizes

    def cell_allow(self, m: np.ndarray, h: np.ndarray) -> np.ndarray:
        """The rounding allowance (n, 8) of each constraint on cells: the forms' own rounding and
        MODEL_ALLOWANCE of the size its terms can reach there (|w_i| <= max |m_i| + h)."""
        r = (np.abs(m).max(axis=1) + h)[:, None]
        sq, sb, sc = self.sizes
        return self.allow[None] + MODEL_ALLOWANCE * (sq[None] * r * r + sb[None] * r + sc[None])

    def parts(self, m: np.ndarray, h: np.ndarray):
        """g(m) (n, 8), h p (n, 8, 3), h^2 diag (n, 8, 3), h^2 off (n, 8) for centres m and half-widths h."""
        Qm = np.einsum("jik,nk->nji", self.Q, m)  # (n, 8, 3)
        g = np.einsum("nji,ni->nj", Qm, m) + m @ self.b.T + self.c
        p = (2 * Qm + self.b[None]) * h[:, None, None]
        h2 = (h * h)[:, None]
        return g, p, self.diag[None] * h2[..., None], self.off[None] * h2

    @staticmethod
    def bounds(g, p, a, off):
        """Lower and upper bounds from :meth:`parts` (any matching leading shape)."""
        ap = np.abs(p)
        with np.errstate(divide="ignore", invalid="ignore"):
            vert = -p * p / (4 * a)  # the vertex value of a u^2 + p u
        # max of a u^2 + p u on [-1, 1]: a + |p|, unless a < 0 and the vertex is inside
        up = np.where((a < 0) & (ap < -2 * a), vert, a + ap)
        lo = np.where((a > 0) & (ap < 2 * a), vert, a - ap)
        return g + lo.sum(axis=-1) - off, g + up.sum(axis=-1) + off

    @staticmethod
    def upper(g, p, a, off):
        """The upper bound of :meth:`bounds` alone (the same arithmetic)."""
        ap = np.abs(p)
        with np.errstate(divide="ignore", invalid="ignore"):
            vert = -p * p / (4 * a)
        up = np.where((a < 0) & (ap < -2 * a), vert, a + ap)
        return g + up.sum(axis=-1) + off

    def classify(self, m: np.ndarray, h: np.ndarray):
        """Status (n,) and proofs (n, 3) of cells with centres m (n, 3) and half-widths h (n,)."""
        n = len(m)
        status = np.full(n, MIXED, np.int8)
        proofs = np.zeros((n, 3))
        self.cone_full = np.zeros(n, bool)
        if n == 0:
            return status, proofs
        g, p, a, off = self.parts(m, h)
        lo, up = self.bounds(g, p, a, off)
        allow = self.cell_allow(m, h)
        floor = -self.rtol - allow
        dead = up < floor  # (n, 8)
        single = dead.any(axis=1)
        j = np.argmax(dead, axis=1)
        proofs[single] = np.column_stack([j, j, np.ones(n)])[single]
        status[single] = REMOVED
        sure = lo >= -self.rtol + allow
        self.cone_full = ~single & sure[:, :6].all(axis=1)  # the six cone constraints hold on the whole cell
        full = ~single & sure.all(axis=1)
        status[full] = FULL
        rest = np.flatnonzero(~single & ~full)
        if len(rest):
            self._combinations(rest, g, p, a, off, lo, up, status, proofs, allow)
        return status, proofs

    def _combinations(self, rest, g, p, a, off, lo, up, status, proofs, allow_cells):
        """Try lambda g_j + (1 - lambda) g_k < -rtol on the whole cell for pairs that both may fail."""
        r = self.rtol
        if kernels.ENABLED:  # the same arithmetic, compiled (kernels.py)
            c, j, k, lam = kernels.get().combinations(np.asarray(rest, np.int64), g, p, a, off, lo, up, allow_cells,
                                                      r, PAIRS, _LAMBDAS)
            status[c] = REMOVED
            proofs[c] = np.column_stack([j, k, lam])
            return
        cand = lo[rest] < -r  # (m, 8): constraints not surely satisfied
        gr = g[rest]
        jj, kk = PAIRS[:, 0], PAIRS[:, 1]
        # any combination is at least min(g_j, g_k) at the centre: unless one of them is < -rtol there,
        # no lambda can succeed (a filter only: it skips pairs the test below would reject)
        use = cand[:, jj] & cand[:, kk] & (np.minimum(gr[:, jj], gr[:, kk]) < -r)  # (m, 28)
        rows, pairs = np.nonzero(use)
        if not len(rows):
            return
        cells = rest[rows]
        j, k = jj[pairs], kk[pairs]
        nc = g.shape[1]
        fj, fk = cells * nc + j, cells * nc + k  # flat indices of (cell, constraint)
        gf, lof, upf, offf = g.ravel(), lo.ravel(), up.ravel(), off.ravel()
        pf, af = p.reshape(-1, p.shape[-1]), a.reshape(-1, a.shape[-1])
        s_j = np.maximum(upf[fj] - lof[fj], 1e-300)
        s_k = np.maximum(upf[fk] - lof[fk], 1e-300)
        lam = _LAMBDAS[None, :] / s_j[:, None]
        lam = lam / (lam + (1 - _LAMBDAS[None, :]) / s_k[:, None])  # (t, L): weights of the normalized pair
        mu = 1.0 - lam
        gc = lam * gf[fj][:, None] + mu * gf[fk][:, None]
        # the bound is at least the combination's centre value: only (row, lambda) where that is < -rtol
        # can succeed (a filter only; those kept are tested exactly as before), one lambda at a time
        ok = np.zeros(lam.shape, bool)
        for L in range(lam.shape[1]):
            t = np.flatnonzero(gc[:, L] < -r)
            if not len(t):
                continue
            x, y, tj, tk = lam[t, L], mu[t, L], fj[t], fk[t]
            gx = gc[t, L]
            pc = x[:, None] * pf[tj] + y[:, None] * pf[tk]
            ac = x[:, None] * af[tj] + y[:, None] * af[tk]
            # cross terms: |lambda Q_j + (1 - lambda) Q_k|_ik <= lambda |Q_j|_ik + (1 - lambda) |Q_k|_ik
            offc = x * offf[tj] + y * offf[tk]
            upc = self.upper(gx, pc, ac, offc)
            ct = cells[t]
            allow = x * allow_cells[ct, j[t]] + y * allow_cells[ct, k[t]] + 64 * _EPS * (
                np.abs(gx) + np.abs(pc).sum(-1) + np.abs(ac).sum(-1) + offc)
            ok[t, L] = upc + allow < -r
        hit = ok.any(axis=1)
        if not hit.any():
            return
        best = np.argmax(ok, axis=1)
        t = np.flatnonzero(hit)
        first = np.unique(cells[t], return_index=True)[1]  # the first pair (in order) that removes the cell
        t = t[first]
        c = cells[t]
        status[c] = REMOVED
        proofs[c] = np.column_stack([j[t], k[t], lam[t, best[t]]])

    def classify_cells(self, m, h):
        """:meth:`classify`, after removing the cells outside the proven box.

        The claim is about paths inside |q_i| <= r, q = P w: a cell on which some (P w)_i > r
        (or < -r) everywhere holds no state of such a path. It is removed with the proof
        (-1, i, +-1). (P w)_i ranges over (P m)_i +- h sum_k |P_ik| exactly; 1e-9 covers rounding.
        """
        status, proofs = self.classify(m, h)
        if self.P is not None:
            qc, qr = m @ self.P.T, h[:, None] * np.abs(self.P).sum(axis=1)[None]
            r = self.r * (1 + 1e-9)
            above, below = qc - qr > r, qc + qr < -r
            out = (above | below).any(axis=1)
            axis = np.argmax(above | below, axis=1)
            sign = np.where(above[np.arange(len(m)), axis], 1.0, -1.0)
            status[out] = REMOVED
            proofs[out] = np.column_stack([np.full(len(m), -1.0), axis, sign])[out]
        return status, proofs

    def meets_line(self, m: np.ndarray, h: np.ndarray, bounded: bool = False) -> np.ndarray:
        """Whether the lift-off line w_c + beta d (:attr:`line`) may meet the closed cells (n,) of
        centres m and half-widths h: each cell widened by :attr:`line_slack` (over-approximated, so
        that the checker's exact line meets no cell this calls clear). ``bounded``: only the
        line's part inside the box |q_i| <= r (beta in :attr:`cube_beta`, widened likewise)."""
        wc, d = self.line
        s = self.line_slack
        lo, hi = np.full(len(m), -np.inf), np.full(len(m), np.inf)
        if bounded:
            lo[:], hi[:] = self.cube_beta
        ok = np.ones(len(m), bool)
        for i in range(3):
            a, b = m[:, i] - h - s - wc[i], m[:, i] + h + s - wc[i]
            if d[i] != 0:
                t1, t2 = a / d[i], b / d[i]
                lo, hi = np.maximum(lo, np.minimum(t1, t2)), np.minimum(hi, np.maximum(t1, t2))
            else:
                ok &= (a <= 0) & (b >= 0)
        return ok & (lo <= hi)

    def outside(self, m: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Whether cells lie entirely outside the box |q_i| <= r (q = :attr:`Pq` w, r = :attr:`rq`):
        (q)_i ranges over (Pq m)_i +- h sum_k |Pq_ik| exactly; 1e-9 of r covers rounding. Such a
        cell holds no state of a path inside the box (the ``unreachable_within`` claim)."""
        if self.Pq is None:
            return np.zeros(len(m), bool)
        qc, qr = m @ self.Pq.T, h[:, None] * np.abs(self.Pq).sum(axis=1)[None]
        r = self.rq * (1 + 1e-9)
        return ((qc - qr > r) | (qc + qr < -r)).any(axis=1)

    #: The box of the bounded claim: q = Pq w, |q_i| <= rq (None: no cell is outside).
    Pq, rq = None, 0.0
    #: q = P w and the box's half-width r (set by :func:`classify_cells`' callers; None: no box test).
    P, r = None, 0.0
    #: The lift-off line in w, (w_c, d), and the slack (in w) by which cells are widened to meet it;
    #: the range of beta (widened) where the line lies in the box |q_i| <= r.
    line, line_slack, cube_beta = None, 0.0, (-np.inf, np.inf)



def term_sizes(space, T: np.ndarray):
    """Upper bounds of the size of every constraint's terms in w (Psi = T w), from the sizes of
    its ingredients: per constraint (sq, sb, sc) with |quadratic part| <= sq |w|_inf^2, |linear
    part| <= sb |w|_inf, |constant| <= sc.

    Each of the float model's numbers (C1, L, n, C2, J) is off the exact model by a fraction of
    its family's largest entry (about 1e-10: the FEM solves' rounding); a cone constraint sums
    four products f_a a_b weighted by at most (k, k, 1, 1), so its terms are at most
    (2 k + 2) s_i max|C1| max|L| (quadratic) and (2 k + 2) s_i max|C1| max|n| (linear) per unit
    Psi, and the supports' max|C2| / W and |J| / W. The allowance MODEL_ALLOWANCE of these (not of
    the constraint's own coefficients, which may cancel) covers the model's error.
    """
    c1, l4, nn = np.abs(space.C1).max(), np.abs(space.L).max(), np.abs(space.n).max()
    scale, k = 1.0 / (space.normal_scale * space.weight), space.k
    t1 = np.abs(T).sum()  # |Psi|_1 <= t1 |w|_inf, summed over every component
    sq, sb, sc = np.zeros(8), np.zeros(8), np.zeros(8)
    for i in range(2):
        sq[3 * i:3 * i + 3] = (2 * k + 2) * scale[i] * c1 * l4 * 16 * t1 * t1
        sb[3 * i:3 * i + 3] = (2 * k + 2) * scale[i] * c1 * nn * 4 * t1
    sb[6:] = np.abs(space.C2).max() / space.weight * 4 * t1
    sc[6:] = np.abs(space.J) / space.weight
    return sq, sb, sc


def cube_beta(qc: np.ndarray, mq: np.ndarray, r: float) -> tuple[float, float]:
    """The range of beta where qc + beta mq lies in |q_i| <= r, widened by 1e-6 of r's scale."""
    lo, hi = -np.inf, np.inf
    pad = 1e-6 * (r + np.abs(qc).max())
    for c, m in zip(qc, mq):
        if m != 0:
            a, b = (-r - pad - c) / m, (r + pad - c) / m
            lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
        elif abs(c) > r + pad:
            return 1.0, -1.0  # never in the box
    return lo, hi



def classify_cells(space, q_goal: np.ndarray, cells: np.ndarray, box: float = 3.0):
    """The search's verdict on arbitrary cells (rows level, i, j, k) of the box around ``q_goal``.

    Returns (status, proofs, P, half_width): status (n,) of "removed", "full" or "mixed" (see
    :mod:`fingerlift.hollow.certify`), the proofs as in :class:`~fingerlift.hollow.certify.Certificate`,
    and q = P w with the box |q_i| <= half_width. For tests and diagnostics.
    """
    P, half = cell_coordinates(space, q_goal, box)
    Q, b, c = space.quadratic_forms
    forms = CellForms(*transformed_forms(Q, b, space.U @ P, c), space.rtol)
    forms.P, forms.r = P, half
    m, h = cell_boxes(cells)
    status, proofs = forms.classify_cells(m, h)
    return np.array(["full", "mixed", "removed"])[status], proofs, P, half


def cell_bounds(space, q_goal: np.ndarray, cells: np.ndarray, box: float = 3.0):
    """Lower and upper bounds (n, 8) of the eight constraints on cells (rows level, i, j, k), and P
    (q = P w). For tests and diagnostics: :func:`classify_cells` decides from these."""
    P, _ = cell_coordinates(space, q_goal, box)
    Q, b, c = space.quadratic_forms
    forms = CellForms(*transformed_forms(Q, b, space.U @ P, c), space.rtol)
    m, h = cell_boxes(cells)
    lo, up = forms.bounds(*forms.parts(m, h))
    return lo, up, P
