"""A verdict for a hollow placement: a certified path, a proof that none exists, or unknown.

The RRT (Section III-D) can only fail to find a path; this module decides. The C-space of a
hollow placement is cut by eight quadratic constraints g_j(Psi) = Psi^T Q_j Psi + b_j . Psi + c_j
(the factorized eqs. 17-18 and the support forces of eq. 19, scaled dimensionless: see
:meth:`~fingerlift.cspace.HollowCSpace.quadratic_forms`); a state is valid when every
g_j >= -rtol. Translating both fingers along x (V1) changes nothing, so everything lives in
the 3-D planning coordinates q, Psi = U q.

:func:`certify` returns

* ``reachable`` with a polyline from rest to the goal whose every segment passes the exact
  segment test :func:`~fingerlift.motion.check_segment`;
* ``unreachable`` with a :class:`Certificate`: a tiling of a box around rest by cells, every
  removed cell proven invalid on the whole closed cell, and the kept cells around the start and
  around the goal in groups that do not touch. Then no continuous path of valid states from rest
  to the goal stays inside the box (|q_i| <= R |q_goal|, R = 3 by default: it contains the
  planner's sampling box, so no seed and no budget can succeed);
* ``unknown`` when the budget (cells, seconds) runs out first.

Method (docs/certificates.md has the soundness argument step by step):

1. Cell coordinates. With the force map A = U^T C1 U (finger forces per unit q, eq. 16) the
   thin valid cone at rest becomes wide in z = A q. The box |q_i| <= R |q_goal| maps into a box
   of half-widths W_i in z; cells live in normalized w = z / W in [-1, 1]^3, q = P w with
   P = A^-1 diag(W). Each constraint becomes a quadratic in w, with a bound on the rounding of
   that change of coordinates.
2. Bounds on a cell (centre m, half-width h): g(m + h u) = g(m) + h p . u + h^2 u^T Q u with
   p = 2 Q m + b; each coordinate's part a_i u_i^2 + p_i u_i is bounded exactly on [-1, 1] and
   the cross terms by |Q_ik| h^2. A cell is removed when some g_j is < -rtol on the whole cell
   (upper bound plus rounding allowance), or when a convex combination
   lambda g_j + (1 - lambda) g_k is (then no point of the cell satisfies both). A cell is *full*
   when every lower bound is >= -rtol (all of it valid), else *mixed*.
3. Connectivity: kept cells touching at a face, an edge or a corner are neighbours. The shortest
   chain of kept cells from the start's cells to the goal's cells (fewest mixed cells) is found;
   its mixed cells are split in eight; repeat. No chain: unreachable. A chain through full cells:
   a witness polyline through it is tried with the exact segment test.
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..goal import least_work_goal
from ..motion import check_segment

#: The verdicts of :func:`certify`.
REACHABLE, UNREACHABLE, UNKNOWN = "reachable", "unreachable", "unknown"
#: Certificate file format (``format`` key).
FORMAT = "fingerlift-certificate/1"

_FULL, _MIXED, _REMOVED = 0, 1, 2
_EPS = np.finfo(float).eps
# a cell's 8 children: offsets (0/1 per axis)
_CHILD = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)], dtype=np.int64)
_PAIRS = np.array([(j, k) for j in range(8) for k in range(j + 1, 8)], dtype=np.int64)
_LAMBDAS = np.array([1, 2, 3, 4, 5, 6, 7]) / 8.0


@dataclass(frozen=True)
class CertifyOptions:
    """Options of :func:`certify`.

    Attributes
    ----------
    box : float
        Half-width R of the proven box |q_i| <= R |q_goal| (planning coordinates, a multiple of
        |q_goal|, dimensionless). The default 3 contains the planner's sampling box (centre
        q_goal / 2, half-width ``sample_scale`` = 1.5 times |q_goal|).
    max_cells : int
        Budget: cells created (count), the search stops with ``unknown`` beyond it.
    max_seconds : float
        Budget: wall-clock seconds.
    start_level : int
        The first grid has 2^start_level cells per axis.
    max_level : int
        Cells are never split below 2^-max_level of the box.
    witness_tries : int
        At most this many witness polylines are tried through chains of cells.
    """

    box: float = 3.0
    max_cells: int = 200_000
    max_seconds: float = 20.0
    start_level: int = 2
    max_level: int = 40
    witness_tries: int = 40

    def __post_init__(self):
        if not self.box > 0 or self.max_cells < 1 or not self.max_seconds > 0:
            raise ValueError("box, max_cells and max_seconds must be positive")
        if not 0 <= self.start_level <= self.max_level <= 60:
            raise ValueError("need 0 <= start_level <= max_level <= 60")


@dataclass
class Certificate:
    """What an ``unreachable`` verdict rests on, in a form an independent checker re-verifies.

    Attributes
    ----------
    U : (4, 3) ndarray
        Psi = U q (planning coordinates).
    P : (3, 3) ndarray
        q = P w: the cells are dyadic cubes of w in [-1, 1]^3.
    Q, b, c : (8, 4, 4), (8, 4), (8,) ndarrays
        The constraints g_j(Psi) = Psi^T Q_j Psi + b_j . Psi + c_j (dimensionless).
    rtol : float
        A state is valid when every g_j >= -rtol.
    box : float
        R: the proven box is |q_i| <= R |q_goal|.
    half_width : float
        R |q_goal| (m), rounded up.
    q_goal : (3,) ndarray
        The goal in planning coordinates (m); the start is q = 0.
    kept : (k, 4) int ndarray
        Kept cells (level, i, j, k): w_a in [-1 + 2 i_a / 2^level, -1 + 2 (i_a + 1) / 2^level].
    removed : (r, 4) int ndarray
        Removed cells.
    proofs : (r, 3) ndarray
        Per removed cell (j, k, lambda): lambda g_j + (1 - lambda) g_k < -rtol on the whole
        cell (k = j, lambda = 1 for a single constraint).
    """

    U: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    b: np.ndarray
    c: np.ndarray
    rtol: float
    box: float
    half_width: float
    q_goal: np.ndarray
    kept: np.ndarray
    removed: np.ndarray
    proofs: np.ndarray
    model: str = "linear"

    def to_json(self) -> dict:
        """The compact certificate file's content (floats are exact binary64 values)."""
        f = lambda a: np.asarray(a, float).tolist()  # noqa: E731
        return {
            "format": FORMAT, "model": self.model,
            "claim": (f"no continuous path of valid states (every constraint >= -rtol) from q = 0 to q_goal "
                      f"inside |q_i| <= {self.box:g} |q_goal|, Psi = U q"),
            "U": f(self.U), "P": f(self.P), "Q": f(self.Q), "b": f(self.b), "c": f(self.c),
            "rtol": float(self.rtol), "box": float(self.box), "half_width": float(self.half_width),
            "q_goal": f(self.q_goal),
            "kept": np.asarray(self.kept, int).tolist(),
            "removed": [[*map(int, cell), int(j), int(k), float(lam)]
                        for cell, (j, k, lam) in zip(np.asarray(self.removed).tolist(), np.asarray(self.proofs).tolist())],
        }

    def write(self, path) -> Path:
        """Write the certificate as compact JSON to ``path``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_json(), separators=(",", ":"), allow_nan=False) + "\n", encoding="utf-8")
        return path


@dataclass
class Verdict:
    """The result of :func:`certify`.

    Attributes
    ----------
    verdict : str
        ``reachable``, ``unreachable`` or ``unknown``.
    reason : str
        One sentence: what was found or proven, or why unknown.
    path : (k, 4) ndarray or None
        For ``reachable``: the witness polyline in Psi (m), rest first, the exact goal last.
    certificate : Certificate or None
        For ``unreachable``.
    box : float
        R, the box half-width in |q_goal|.
    cells : int
        Cells created by the search (count).
    seconds : float
        Wall-clock time (s).
    rtol : float
    """

    verdict: str
    reason: str
    path: np.ndarray | None = None
    certificate: Certificate | None = None
    box: float = 0.0
    cells: int = 0
    seconds: float = 0.0
    rtol: float = 0.0
    found_by: str | None = None

    def summary(self) -> dict:
        """The plan.json ``certificate`` entry: verdict, box, cells, seconds (and the reason)."""
        return {"verdict": self.verdict, "box": float(self.box), "cells": int(self.cells),
                "seconds": float(self.seconds), "rtol": float(self.rtol), "reason": self.reason,
                "witness_segments": None if self.path is None else int(len(self.path) - 1)}


# -- the constraints in cell coordinates --------------------------------------------------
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


def transformed_forms(Q: np.ndarray, b: np.ndarray, T: np.ndarray):
    """The constraints in w (Psi = T w): Q_w = T^T Q T, b_w = T^T b, and a bound on their rounding.

    Returns Q_w (8, 3, 3), b_w (8, 3) and err (8,): |computed - exact| of the constraint's value
    is at most err_j anywhere in |w_i| <= 1 (each product of n terms is within n eps of exact
    relative to the sum of absolute terms; 64 eps covers the two products and the symmetrization).
    """
    Qw = np.einsum("ai,jab,bk->jik", T, Q, T)
    Qw = 0.5 * (Qw + Qw.transpose(0, 2, 1))
    bw = b @ T
    aT = np.abs(T)
    err = 64 * _EPS * (np.einsum("ai,jab,bk->j", aT, np.abs(Q), aT) + (np.abs(b) @ aT).sum(axis=1))
    return Qw, bw, err


class _Forms:
    """Bounds of the eight constraints on cells of w, vectorized (step 2 of the module doc)."""

    def __init__(self, Qw, bw, c, err, rtol):
        self.Q, self.b, self.c, self.rtol = Qw, bw, np.asarray(c, float), float(rtol)
        self.diag = np.einsum("jii->ji", Qw)  # (8, 3)
        self.off = np.abs(Qw).sum(axis=(1, 2)) - np.abs(self.diag).sum(axis=1)  # sum_{i != k} |Q_ik|
        # rounding of the bound's own evaluation: every term is at most the magnitude below (|w| <= 1)
        mag = np.abs(Qw).sum(axis=(1, 2)) + np.abs(bw).sum(axis=1) + np.abs(self.c)
        self.allow = err + 64 * _EPS * mag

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

    def classify(self, m: np.ndarray, h: np.ndarray):
        """Status (n,) and proofs (n, 3) of cells with centres m (n, 3) and half-widths h (n,)."""
        n = len(m)
        status = np.full(n, _MIXED, np.int8)
        proofs = np.zeros((n, 3))
        if n == 0:
            return status, proofs
        g, p, a, off = self.parts(m, h)
        lo, up = self.bounds(g, p, a, off)
        floor = -self.rtol - self.allow[None]
        dead = up < floor  # (n, 8)
        single = dead.any(axis=1)
        j = np.argmax(dead, axis=1)
        proofs[single] = np.column_stack([j, j, np.ones(n)])[single]
        status[single] = _REMOVED
        full = ~single & (lo >= -self.rtol + self.allow[None]).all(axis=1)
        status[full] = _FULL
        rest = np.flatnonzero(~single & ~full)
        if len(rest):
            self._combinations(rest, g, p, a, off, lo, up, status, proofs)
        return status, proofs

    def _combinations(self, rest, g, p, a, off, lo, up, status, proofs):
        """Try lambda g_j + (1 - lambda) g_k < -rtol on the whole cell for pairs that both may fail."""
        r = self.rtol
        cand = lo[rest] < -r  # (m, 8): constraints not surely satisfied
        jj, kk = _PAIRS[:, 0], _PAIRS[:, 1]
        use = cand[:, jj] & cand[:, kk]  # (m, 28)
        rows, pairs = np.nonzero(use)
        if not len(rows):
            return
        cells = rest[rows]
        j, k = jj[pairs], kk[pairs]
        s_j = np.maximum(up[cells, j] - lo[cells, j], 1e-300)
        s_k = np.maximum(up[cells, k] - lo[cells, k], 1e-300)
        lam = _LAMBDAS[None, :] / s_j[:, None]
        lam = lam / (lam + (1 - _LAMBDAS[None, :]) / s_k[:, None])  # (t, L): weights of the normalized pair
        mu = 1.0 - lam
        comb = lambda x: lam[..., None] * x[cells, j][:, None] + mu[..., None] * x[cells, k][:, None]  # noqa: E731
        gc = lam * g[cells, j][:, None] + mu * g[cells, k][:, None]
        pc, ac = comb(p), comb(a)
        # cross terms: |lambda Q_j + (1 - lambda) Q_k| per entry, times h^2
        Qj, Qk = self.Q[j], self.Q[k]  # (t, 3, 3)
        Qc = np.abs(lam[..., None, None] * Qj[:, None] + mu[..., None, None] * Qk[:, None])
        offc = (Qc.sum(axis=(-1, -2)) - np.einsum("tlii->tli", Qc).sum(axis=-1))
        offc = offc * self._h2[cells][:, None]
        _, upc = self.bounds(gc, pc, ac, offc)
        allow = lam * self.allow[j][:, None] + mu * self.allow[k][:, None] + 64 * _EPS * (
            np.abs(gc) + np.abs(pc).sum(-1) + np.abs(ac).sum(-1) + offc)
        ok = upc + allow < -r  # (t, L)
        hit = ok.any(axis=1)
        if not hit.any():
            return
        best = np.argmax(ok, axis=1)
        t = np.flatnonzero(hit)
        cells_hit = cells[t]
        first = np.unique(cells_hit, return_index=True)[1]
        t = t[first]
        c = cells[t]
        status[c] = _REMOVED
        proofs[c] = np.column_stack([j[t], k[t], lam[t, best[t]]])

    def classify_cells(self, m, h):
        self._h2 = h * h
        return self.classify(m, h)


# -- the search ---------------------------------------------------------------------------
class _Octree:
    """Leaves of an octree over w in [-1, 1]^3 with the touching graph of the kept ones."""

    def __init__(self, forms: _Forms, max_level: int):
        self.forms, self.max_level = forms, max_level
        self.lev = np.empty(0, np.int64)
        self.ijk = np.empty((0, 3), np.int64)
        self.status = np.empty(0, np.int8)
        self.proofs = np.empty((0, 3))
        self.leaf = np.empty(0, bool)
        self.adj: list[set] = []
        self.created = 0

    def geometry(self, lev, ijk):
        h = np.ldexp(1.0, -lev.astype(np.int64))  # half-width 2^-level in w (the box is 2 wide)
        m = -1.0 + (2 * ijk + 1) * h[:, None]
        return m, h

    def add(self, lev, ijk) -> np.ndarray:
        m, h = self.geometry(lev, ijk)
        status, proofs = self.forms.classify_cells(m, h)
        first = len(self.lev)
        self.lev = np.concatenate([self.lev, lev])
        self.ijk = np.concatenate([self.ijk, ijk])
        self.status = np.concatenate([self.status, status])
        self.proofs = np.concatenate([self.proofs, proofs])
        self.leaf = np.concatenate([self.leaf, np.ones(len(lev), bool)])
        self.adj.extend(set() for _ in range(len(lev)))
        self.created += len(lev)
        return np.arange(first, first + len(lev))

    def intervals(self, ids, level):
        """Integer extents [lo, hi] (ids, 3) at a common level."""
        shift = level - self.lev[ids]
        lo = self.ijk[ids] << shift[:, None]
        return lo, lo + (np.int64(1) << shift)[:, None]

    def touching(self, a_ids, b_ids) -> np.ndarray:
        """(len(a), len(b)) bool: closed cells intersect (faces, edges, corners)."""
        level = int(max(self.lev[a_ids].max(), self.lev[b_ids].max()))
        alo, ahi = self.intervals(a_ids, level)
        blo, bhi = self.intervals(b_ids, level)
        return np.all((alo[:, None] <= bhi[None]) & (blo[None] <= ahi[:, None]), axis=-1)

    def link(self, ids):
        """Neighbour sets of kept cells among ``ids`` (a fresh uniform grid)."""
        kept = ids[self.status[ids] != _REMOVED]
        if len(kept) == 0:
            return
        T = self.touching(kept, kept)
        for a, row in zip(kept.tolist(), T):
            s = self.adj[a]
            s.update(kept[row].tolist())
            s.discard(a)

    def split(self, cells: list[int]) -> None:
        """Split kept cells in eight; children inherit the touching graph."""
        cells = np.asarray(cells, np.int64)
        lev = np.repeat(self.lev[cells] + 1, 8)
        ijk = (2 * self.ijk[cells][:, None, :] + _CHILD[None]).reshape(-1, 3)
        kids = self.add(lev, ijk).reshape(-1, 8)
        self.leaf[cells] = False
        for c, ch in zip(cells.tolist(), kids):
            old = self.adj[c]
            self.adj[c] = set()
            for nb in old:
                self.adj[nb].discard(c)
            keep = ch[self.status[ch] != _REMOVED]
            if not len(keep):
                continue
            ks = keep.tolist()
            for a in ks:  # siblings all share the parent's centre
                self.adj[a].update(ks)
                self.adj[a].discard(a)
            if old:
                nbs = np.fromiter(old, np.int64, len(old))
                T = self.touching(keep, nbs)
                for a, row in zip(ks, T):
                    hits = nbs[row].tolist()
                    self.adj[a].update(hits)
                    for nb in hits:
                        self.adj[nb].add(a)

    def containing(self, w: np.ndarray, slack: float = 0.0) -> list[int]:
        """Kept leaves whose closed cell contains w (within ``slack`` in w)."""
        ids = np.flatnonzero(self.leaf & (self.status != _REMOVED))
        m, h = self.geometry(self.lev[ids], self.ijk[ids])
        inside = np.all(np.abs(w[None] - m) <= h[:, None] + slack, axis=1)
        return ids[inside].tolist()


def _chain(tree: _Octree, starts: list[int], goals: set[int]) -> list[int] | None:
    """Fewest-mixed-cells chain of touching kept cells from a start cell to a goal cell (0-1 BFS)."""
    status = tree.status
    dist = {s: int(status[s] == _MIXED) for s in starts}
    prev = {s: -1 for s in starts}
    dq = deque(sorted(starts, key=dist.get))
    done = set()
    while dq:
        u = dq.popleft()
        if u in done:
            continue
        done.add(u)
        if u in goals:
            out = []
            while u >= 0:
                out.append(u)
                u = prev[u]
            return out[::-1]
        du = dist[u]
        for v in tree.adj[u]:
            w = int(status[v] == _MIXED)
            nd = du + w
            if nd < dist.get(v, 1 << 60):
                dist[v] = nd
                prev[v] = u
                if w:
                    dq.append(v)
                else:
                    dq.appendleft(v)
    return None


def _polyline_valid(space, pts: np.ndarray) -> bool:
    return all(check_segment(space, a, b).valid for a, b in zip(pts[:-1], pts[1:]))


def _shortcut(space, pts: np.ndarray) -> np.ndarray:
    """Greedy: from each kept point jump to the farthest later point with a valid segment."""
    out, i, n = [0], 0, len(pts)
    while i < n - 1:
        for j in range(n - 1, i, -1):
            if j == i + 1 or check_segment(space, pts[i], pts[j]).valid:
                out.append(j)
                i = j
                break
    return pts[out]


def _cheap_witness(space, goal_psi: np.ndarray) -> np.ndarray | None:
    """The straight segment, then two-segment polylines through the start cone's most interior ray."""
    zero = np.zeros(4)
    if check_segment(space, zero, goal_psi).valid:
        return np.array([zero, goal_psi])
    q0, margin = space.start_cone()
    if not margin > space.rtol:
        return None
    scale = float(np.linalg.norm(space.U.T @ goal_psi))
    for s in (0.02, 0.1, 0.3, 0.6, 1.0):
        mid = space.U @ (q0 * s * scale)
        if check_segment(space, zero, mid).valid and check_segment(space, mid, goal_psi).valid:
            return np.array([zero, mid, goal_psi])
    return None


def _chain_witness(space, tree: _Octree, chain: list[int], T: np.ndarray, goal_psi: np.ndarray) -> np.ndarray | None:
    """A polyline through the chain: rest, the centres of consecutive cells' common parts, the goal."""
    lev, ijk = tree.lev[chain], tree.ijk[chain]
    level = int(lev.max())
    lo, hi = tree.intervals(np.asarray(chain), level)
    scale = 2.0 ** (-level)
    pts_w = []
    for a in range(len(chain) - 1):
        mid = 0.5 * (np.maximum(lo[a], lo[a + 1]) + np.minimum(hi[a], hi[a + 1]))
        pts_w.append(-1.0 + 2.0 * mid * scale)
        if a + 1 < len(chain) - 1:
            pts_w.append(-1.0 + (lo[a + 1] + hi[a + 1]) * scale)  # the next cell's centre
    pts = [np.zeros(4)] + [T @ w for w in pts_w] + [goal_psi]
    pts = np.array(pts)
    # drop points that are invalid states (mixed cells' centres), keep the ends
    ok = np.concatenate([[True], space.is_valid(pts[1:-1]), [True]])
    pts = pts[ok]
    if not _polyline_valid(space, pts):
        pts = _shortcut_or_none(space, pts)
        if pts is None:
            return None
    return _shortcut(space, pts)


def _shortcut_or_none(space, pts):
    """Repair a polyline with invalid segments by jumping over points: greedy farthest valid."""
    out, i, n = [0], 0, len(pts)
    while i < n - 1:
        for j in range(n - 1, i, -1):
            if check_segment(space, pts[i], pts[j]).valid:
                out.append(j)
                i = j
                break
        else:
            return None
    return pts[out]


def certify(space, goal=None, options: CertifyOptions | None = None) -> Verdict:
    """Decide whether the goal of a hollow placement is reachable from rest (see the module doc).

    Parameters
    ----------
    space : HollowCSpace
        The placement's C-space (linear mechanics).
    goal : Goal, optional
        Its :func:`~fingerlift.goal.least_work_goal` (computed when omitted).
    options : CertifyOptions, optional

    Returns
    -------
    Verdict
    """
    opts = options or CertifyOptions()
    t0 = time.perf_counter()
    goal = least_work_goal(space) if goal is None else goal
    base = dict(box=float(opts.box), rtol=float(space.rtol))
    if not goal.feasible:
        return Verdict(UNKNOWN, f"no goal: {goal.reason}", seconds=time.perf_counter() - t0, **base)
    goal_psi = np.asarray(goal.psi, float)
    witness = _cheap_witness(space, goal_psi)
    if witness is not None:
        return Verdict(REACHABLE, f"a witness path of {len(witness) - 1} exactly valid segment(s)", path=witness,
                       seconds=time.perf_counter() - t0, found_by="straight" if len(witness) == 2 else "cone", **base)
    U = space.U
    q_goal = U.T @ goal_psi
    try:
        P, half = cell_coordinates(space, q_goal, opts.box)
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        return Verdict(UNKNOWN, f"not certifiable: {exc}", seconds=time.perf_counter() - t0, **base)
    Q, b, c = space.quadratic_forms
    T = U @ P
    forms = _Forms(*transformed_forms(Q, b, T), c, space.rtol)
    w_goal = np.linalg.solve(P, q_goal)
    tree = _Octree(forms, opts.max_level)
    L = opts.start_level
    n = 1 << L
    grid = np.array(np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")).reshape(3, -1).T
    tree.link(tree.add(np.full(len(grid), L, np.int64), grid.astype(np.int64)))
    tries = 0
    slack = 1e-9 * (1 + np.abs(w_goal).max())

    def stop(verdict, reason, **kw):
        return Verdict(verdict, reason, cells=tree.created, seconds=time.perf_counter() - t0, **base, **kw)

    while True:
        starts = tree.containing(np.zeros(3))
        goals = set(tree.containing(w_goal, slack))
        if not goals:  # cannot happen for a valid goal inside the box: be honest rather than claim a proof
            return stop(UNKNOWN, "the goal lies in no kept cell (outside the box or invalid)")
        chain = _chain(tree, starts, goals) if starts else None
        if chain is None:
            cert = _certificate(space, tree, P, half, q_goal, opts)
            return stop(UNREACHABLE, f"no path exists: no continuous path of valid states from rest to the goal "
                        f"inside |q_i| <= {opts.box:g} |q_goal| (rtol {space.rtol:g}, linear model)",
                        certificate=cert)
        mixed = [u for u in chain if tree.status[u] == _MIXED]
        inner_mixed = [u for u in mixed if u not in goals and u not in starts]
        if tries < opts.witness_tries and len(inner_mixed) <= 2:
            tries += 1
            path = _chain_witness(space, tree, chain, T, goal_psi)
            if path is not None:
                return stop(REACHABLE, f"a witness path of {len(path) - 1} exactly valid segments through "
                            f"{len(chain)} cells", path=path, found_by="cells")
        can = [u for u in mixed if tree.lev[u] < opts.max_level]
        if not can:
            return stop(UNKNOWN, f"budget exhausted: cells at the finest level ({opts.max_level}) on every chain")
        if tree.created + 8 * len(can) > opts.max_cells:
            return stop(UNKNOWN, f"budget exhausted: {tree.created} cells (max_cells {opts.max_cells})")
        if time.perf_counter() - t0 > opts.max_seconds:
            return stop(UNKNOWN, f"budget exhausted: {opts.max_seconds:g} s")
        tree.split(can)


def _certificate(space, tree: _Octree, P, half, q_goal, opts) -> Certificate:
    Q, b, c = space.quadratic_forms
    leaves = np.flatnonzero(tree.leaf)
    rem = leaves[tree.status[leaves] == _REMOVED]
    kept = leaves[tree.status[leaves] != _REMOVED]
    cells = lambda ids: np.column_stack([tree.lev[ids], tree.ijk[ids]])  # noqa: E731
    return Certificate(space.U.copy(), P, Q.copy(), b.copy(), c.copy(), float(space.rtol), float(opts.box),
                       float(half), q_goal.copy(), cells(kept), cells(rem), tree.proofs[rem])
