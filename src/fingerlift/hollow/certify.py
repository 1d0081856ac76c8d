"""A verdict for a hollow placement: a certified path, a proof that none exists, or unknown.

The RRT (Section III-D) can only fail to find a path; this module decides. The C-space of a
hollow placement is cut by eight quadratic constraints g_j(Psi) = Psi^T Q_j Psi + b_j . Psi + c_j
(the factorized eqs. 17-18 and the support forces of eq. 19, scaled dimensionless: see
:meth:`~fingerlift.hollow.cspace.HollowCSpace.quadratic_forms`); a state is valid when every
g_j >= -rtol. Translating both fingers along x (V1) changes nothing, so everything lives in
the 3-D planning coordinates q, Psi = U q.

:func:`certify` returns

* ``reachable`` with a polyline from rest to the goal whose every segment passes the exact
  segment test :func:`~fingerlift.hollow.motion.check_segment`;
* ``unreachable`` with a :class:`Certificate`: a tiling of a region around rest by cells, every
  removed cell proven invalid on the whole closed cell, and the start's group of kept cells
  touching neither the region's boundary nor the lift-off line (both support forces zero,
  eq. 19). Then no continuous path of valid states from rest reaches any valid lift-off state,
  however far the fingers move;
* ``unreachable_within`` with a :class:`Certificate` of the bounded claim: the start's group,
  inside the box |q_i| <= R |q_goal|, meets no point of the line there; no path along which the
  fingers stay within ``within_mm`` of rest reaches a valid lift-off state (the box grows by
  :data:`BOX_GROWTH` where the start's valid set reaches its boundary, up to ``max_box``);
* ``unknown`` when the budget (cells, seconds) runs out first, or when a witness reaches a valid
  lift-off state other than the goal.

Certificates are bound to their scenario (the validated dict, the placement, the ring's nodes, a
digest) and re-checked by :mod:`fingerlift.certcheck`, which derives the model itself.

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
   lambda g_j + (1 - lambda) g_k is (then no point of the cell satisfies both); for the bounded
   claim also when it lies outside the box. A cell is *full* when every lower bound is >= -rtol
   (all of it valid), else *mixed*. The allowance includes 1e-8 of every term for the float
   model's difference from the exact one the checker derives.
3. Connectivity: kept cells touching at a face, an edge or a corner are neighbours. The cheapest
   chains of kept cells from the start's cells to the targets (cells the lift-off line may meet;
   for the global claim also the region's boundary cells; fewest mixed cells) are found; their
   mixed cells are split in eight; repeat. No chain: a proof.
4. Witnesses: whenever the cells have tripled, a roadmap over the kept cells (each cell's most
   interior valid point, joined to its neighbours' by the exact segment test, rest and the goal
   to every point they see) is searched for a path; found: reachable. Before any cell, the
   straight segment and two-segment polylines along the start cone's most interior ray are tried.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..certcheck import claim_text, digest
from .goal import least_work_goal
from .motion import check_segment, segments_valid

#: The verdicts of :func:`certify`. ``unreachable``: no valid lift-off state can be reached from rest
#: at all (under the linear model); ``unreachable_within``: none can be reached without the fingers
#: moving farther than ``within_mm`` from rest (a weaker, bounded claim).
REACHABLE, UNREACHABLE, UNREACHABLE_WITHIN, UNKNOWN = "reachable", "unreachable", "unreachable_within", "unknown"
#: Certificate file format (``format`` key).
FORMAT = "fingerlift-certificate/2"
#: The table models the certifier accepts: the paper's two supports, or every ring node a
#: unilateral table contact (certified only where both models coincide).
TABLE_MODELS = ("supports", "nodes")
#: Growth of the box when the start's valid set reaches its boundary.
BOX_GROWTH = 4.0

_FULL, _MIXED, _REMOVED = 0, 1, 2
_EPS = np.finfo(float).eps
#: Relative allowance for the difference between the float model and the exact one (see _Forms).
MODEL_ALLOWANCE = 1e-8
# a cell's 8 children: offsets (0/1 per axis)
_CHILD = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)], dtype=np.int64)
_PAIRS = np.array([(j, k) for j in range(8) for k in range(j + 1, 8)], dtype=np.int64)
_LAMBDAS = np.array([1, 2, 3]) / 4.0


@dataclass(frozen=True)
class CertifyOptions:
    """Options of :func:`certify`.

    Attributes
    ----------
    box : float
        Half-width R of the first box, |q_i| <= R |q_goal| (planning coordinates, a multiple of
        |q_goal|, dimensionless). The default 3 contains the planner's sampling box (centre
        q_goal / 2, half-width ``sample_scale`` = 1.5 times |q_goal|).
    max_box : float
        Where the start's valid set reaches the box's boundary, the box grows by
        :data:`BOX_GROWTH` up to this half-width (a multiple of |q_goal|); beyond it the verdict
        is at best ``unreachable_within``.
    grow_cells : int
        Budget of the larger boxes: once a bounded proof stands, at most this many more cells
        (count) are spent looking for a proof in larger boxes; then the bounded proof is final.
    max_cells : int
        Budget: cells created (count, over every box), the search stops with ``unknown`` beyond it.
    max_seconds : float
        Budget: wall-clock seconds.
    start_level : int
        The first grid has 2^start_level cells per axis.
    max_level : int
        Cells are never split below 2^-max_level of the box.
    witness_tries : int
        At most this many witness roadmaps are built (each when the cells have tripled).
    max_split : int
        At most this many cells (count) are split per round (the cheapest chain's, then the largest).
    """

    box: float = 3.0
    max_box: float = 48.0
    grow_cells: int = 16_384
    max_cells: int = 200_000
    max_seconds: float = 20.0
    start_level: int = 2
    max_level: int = 40
    witness_tries: int = 40
    max_split: int = 2048

    def __post_init__(self):
        if not self.box > 0 or self.max_cells < 1 or not self.max_seconds > 0:
            raise ValueError("box, max_cells and max_seconds must be positive")
        if not self.max_box >= self.box:
            raise ValueError("max_box must be at least box")
        if not 0 <= self.start_level <= self.max_level <= 60:
            raise ValueError("need 0 <= start_level <= max_level <= 60")


@dataclass
class Certificate:
    """What an ``unreachable`` or ``unreachable_within`` verdict rests on, for an independent checker.

    Attributes
    ----------
    verdict : str
        ``unreachable`` (the start's kept cells reach neither the region's boundary nor the
        lift-off line) or ``unreachable_within`` (they may reach the boundary, not the line).
    U : (4, 3) ndarray
        Psi = U q (planning coordinates).
    P : (3, 3) ndarray
        q = P w: the cells are dyadic cubes of w in [-1, 1]^3.
    model : dict
        The reduced model the constraints are built from (eqs. 4, 15, 16, 19): ``C1`` (4, 4) N/m,
        ``C2`` (2, 4) N/m, ``J`` (2,) N, ``n`` (2, 2) m, ``L`` (4, 4) (rows: the normals' x, y of
        finger 1, then finger 2), ``weight`` W (N), ``mu``, ``kappa``, and ``scale`` (2,): the
        floats 1 / (|n_i| W) (1/(m N)) that scale the cone constraints.
    rtol : float
        A state is valid when every scaled constraint is >= -rtol.
    box : float
        R: the cube |q_i| <= R |q_goal| lies inside the region q = P w, |w_i| <= 1.
    half_width : float
        R |q_goal| (m), rounded up.
    q_goal : (3,) ndarray
        The least-work goal in planning coordinates (m); the start is q = 0.
    kept : (k, 4) int ndarray
        Kept cells (level, i, j, k): w_a in [-1 + 2 i_a / 2^level, -1 + 2 (i_a + 1) / 2^level].
        :func:`cell_boxes` gives their centres and half-widths.
    removed : (r, 4) int ndarray
        Removed cells.
    proofs : (r, 3) ndarray
        Per removed cell (j, k, lambda): lambda g_j + (1 - lambda) g_k < -rtol on the whole
        cell (k = j, lambda = 1 for a single constraint).
    scenario : dict or None
        The validated scenario (:meth:`fingerlift.scenario.Scenario.to_dict`) the placement is of.
    placement : dict
        ``fingers``, ``supports`` (node indices) and ``nodes`` (the ring's node count).
    nodes : (n, 2) ndarray
        The ring's nodes as placed on the table (m): what the checker derives the model from.
    table : str
        The table model (:data:`TABLE_MODELS`).
    heights : (m, 5) ndarray or None
        For the ``nodes`` table model: per node that is no support, (node, h0, s) with its linear
        height above the table h0 + s . q (m, s (3,) per m of q), >= 0 on every kept cell of the
        start's group (then both table models coincide there).
    """

    verdict: str
    U: np.ndarray
    P: np.ndarray
    model: dict
    rtol: float
    box: float
    half_width: float
    q_goal: np.ndarray
    kept: np.ndarray
    removed: np.ndarray
    proofs: np.ndarray
    scenario: dict | None = None
    placement: dict | None = None
    table: str = "supports"
    heights: np.ndarray | None = None
    nodes: np.ndarray | None = None
    mechanics: str = "linear"
    full: np.ndarray | None = None  # (k,) bool: kept cells proven valid everywhere (not needed by the checker)

    def to_json(self) -> dict:
        """The compact certificate file's content (floats are exact binary64 values), with its digest."""
        f = lambda a: np.asarray(a, float).tolist()  # noqa: E731
        data = {
            "format": FORMAT, "kind": "hollow", "mechanics": self.mechanics, "table": self.table,
            "verdict": self.verdict,
            "claim": claim_text(self.verdict, self.half_width, self.box),
            "scenario": self.scenario, "placement": self.placement,
            "nodes": None if self.nodes is None else f(self.nodes),
            "model": {k: (f(v) if k not in ("mu", "kappa", "weight") else float(v)) for k, v in self.model.items()},
            "U": f(self.U), "P": f(self.P),
            "rtol": float(self.rtol), "box": float(self.box), "half_width": float(self.half_width),
            "q_goal": f(self.q_goal),
            "kept": np.asarray(self.kept, int).tolist(),
            "kept_full": None if self.full is None else np.flatnonzero(self.full).tolist(),
            "removed": [[*map(int, cell), int(j), int(k), float(lam)]
                        for cell, (j, k, lam) in zip(np.asarray(self.removed).tolist(), np.asarray(self.proofs).tolist())],
            "heights": None if self.heights is None else [[int(r[0]), *map(float, r[1:])] for r in self.heights],
        }
        data["digest"] = digest(data)
        return data

    def write(self, path) -> Path:
        """Write the certificate as compact JSON to ``path``."""
        return _write_atomic(path, json.dumps(self.to_json(), separators=(",", ":"), allow_nan=False) + "\n")


def _write_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file and a rename: a killed run never leaves half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@dataclass
class Verdict:
    """The result of :func:`certify`.

    Attributes
    ----------
    verdict : str
        ``reachable``, ``unreachable``, ``unreachable_within`` or ``unknown``.
    reason : str
        One sentence: what was found or proven, or why unknown.
    path : (k, 4) ndarray or None
        For ``reachable``: the witness polyline in Psi (m), rest first, the exact goal last.
    certificate : Certificate or None
        For ``unreachable`` and ``unreachable_within``.
    box : float
        R, the (last) box half-width in |q_goal|.
    cells : int
        Cells created by the search (count).
    seconds : float
        Wall-clock time (s).
    rtol : float
    within_mm : float or None
        For ``unreachable_within``: the fingers' travel (mm; the Euclidean norm of the finger
        displacements with the common x-translation removed, |q|) within which no valid lift-off
        state can be reached.
    final : bool
        Whether a larger budget could change the verdict (False: it could).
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
    within_mm: float | None = None
    final: bool = True

    def summary(self) -> dict:
        """The plan.json ``certificate`` entry: verdict, box, cells, seconds (and the reason)."""
        return {"verdict": self.verdict, "box": float(self.box), "cells": int(self.cells),
                "seconds": float(self.seconds), "rtol": float(self.rtol), "reason": self.reason,
                "within_mm": None if self.within_mm is None else float(self.within_mm),
                "witness_segments": None if self.path is None else int(len(self.path) - 1)}


def cell_boxes(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n, 3) and half-widths (n,) in w of cells given as rows (level, i, j, k)."""
    cells = np.asarray(cells, np.int64).reshape(-1, 4)
    h = np.ldexp(1.0, -cells[:, 0])
    return -1.0 + (2 * cells[:, 1:] + 1) * h[:, None], h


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


class _Forms:
    """Bounds of the eight constraints on cells of w, vectorized (step 2 of the module doc)."""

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
        status = np.full(n, _MIXED, np.int8)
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
        status[single] = _REMOVED
        sure = lo >= -self.rtol + allow
        self.cone_full = ~single & sure[:, :6].all(axis=1)  # the six cone constraints hold on the whole cell
        full = ~single & sure.all(axis=1)
        status[full] = _FULL
        rest = np.flatnonzero(~single & ~full)
        if len(rest):
            self._combinations(rest, g, p, a, off, lo, up, status, proofs, allow)
        return status, proofs

    def _combinations(self, rest, g, p, a, off, lo, up, status, proofs, allow_cells):
        """Try lambda g_j + (1 - lambda) g_k < -rtol on the whole cell for pairs that both may fail."""
        r = self.rtol
        cand = lo[rest] < -r  # (m, 8): constraints not surely satisfied
        gr = g[rest]
        jj, kk = _PAIRS[:, 0], _PAIRS[:, 1]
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
        status[c] = _REMOVED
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
            status[out] = _REMOVED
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


# -- the search ---------------------------------------------------------------------------
def _touch(lev_a, ijk_a, lev_b, ijk_b) -> np.ndarray:
    """Whether closed dyadic cells (level, ijk) a[n] and b[n] intersect (faces, edges, corners)."""
    level = np.maximum(lev_a, lev_b)
    sa, sb = (level - lev_a)[:, None], (level - lev_b)[:, None]
    alo, blo = ijk_a << sa, ijk_b << sb
    ahi, bhi = alo + (np.int64(1) << sa), blo + (np.int64(1) << sb)
    return np.all((alo <= bhi) & (blo <= ahi), axis=1)


class _Octree:
    """Leaves of an octree over w in [-1, 1]^3 and the touching graph of the kept ones.

    Cell n is the cube of level lev[n] and integer position ijk[n]: w_a in
    [-1 + 2 ijk_a / 2^lev, -1 + 2 (ijk_a + 1) / 2^lev]. Edges join kept leaves whose closed cubes
    intersect; they are kept as arrays (u < v) with an alive flag, and when a cell is split its
    children's edges are found among its siblings and its neighbours' (children), vectorized.
    """

    def __init__(self, forms: _Forms, level: int):
        self.forms = forms
        n = 1 << level
        ijk = np.array(np.meshgrid(*(np.arange(n),) * 3, indexing="ij")).reshape(3, -1).T.astype(np.int64)
        self.lev = np.full(len(ijk), level, np.int64)
        self.ijk = ijk
        self.status, self.proofs = self._classify(self.lev, ijk)
        self.edge, self.line, self.line_in, self.lift, self.lift_in, self.out = self._flags(self.lev, ijk)
        self.leaf = np.ones(len(ijk), bool)
        # the uniform grid's 13 forward neighbour offsets (of 26)
        off = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                        if (a, b, c) > (0, 0, 0)], dtype=np.int64)
        nb = ijk[:, None, :] + off[None]
        ok = np.all((nb >= 0) & (nb < n), axis=2)
        u = np.repeat(np.arange(len(ijk)), len(off)).reshape(len(ijk), len(off))[ok]
        v = (nb[..., 0] * n * n + nb[..., 1] * n + nb[..., 2])[ok]
        keep = (self.status[u] != _REMOVED) & (self.status[v] != _REMOVED)
        self.eu, self.ev = u[keep], v[keep]
        self.alive = np.ones(len(self.eu), bool)
        self.witness_cache = {"pt": np.zeros((0, 4)), "state": np.zeros(0, np.int8)}  # see _roadmap_witness

    @property
    def created(self) -> int:
        return len(self.lev)

    def _classify(self, lev, ijk):
        m, h = self.geometry(lev, ijk)
        return self.forms.classify_cells(m, h)

    def _flags(self, lev, ijk):
        """Per cell: whether it touches the boundary of [-1, 1]^3, and whether the lift-off line may meet it."""
        top = (np.int64(1) << lev) - 1
        edge = np.any((ijk == 0) | (ijk == top[:, None]), axis=1)
        # a cell of the line whose cone constraints hold throughout holds a valid lift-off state
        # (its part with both support forces >= 0 is convex, valid, and holds the line's points)
        cone_full = self.forms.cone_full
        m, h = self.geometry(lev, ijk)
        line, line_in = self.forms.meets_line(m, h), self.forms.meets_line(m, h, bounded=True)
        return edge, line, line_in, line & cone_full, line_in & cone_full, self.forms.outside(m, h)

    @staticmethod
    def geometry(lev, ijk):
        h = np.ldexp(1.0, -lev)  # half-width 2^-level in w (the box is 2 wide)
        return -1.0 + (2 * ijk + 1) * h[:, None], h

    def kept_leaves(self) -> np.ndarray:
        return np.flatnonzero(self.leaf & (self.status != _REMOVED))

    def containing(self, w: np.ndarray, slack: float = 0.0) -> np.ndarray:
        """Kept leaves whose closed cell contains w (within ``slack`` in w)."""
        ids = self.kept_leaves()
        m, h = self.geometry(self.lev[ids], self.ijk[ids])
        return ids[np.all(np.abs(w[None] - m) <= h[:, None] + slack, axis=1)]

    def graph(self, cost: np.ndarray, drop: np.ndarray | None = None):
        """The touching graph, symmetric CSR, an edge weighing the mean of its ends' costs; cells
        where ``drop`` is set have no edges."""
        from scipy.sparse import csr_matrix

        u, v = self.eu[self.alive], self.ev[self.alive]
        if drop is not None:
            keep = ~(drop[u] | drop[v])
            u, v = u[keep], v[keep]
        rows, cols = np.concatenate([u, v]), np.concatenate([v, u])
        order = np.argsort(rows, kind="stable")
        n = len(self.lev)
        indptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
        data = 0.5 * (cost[rows] + cost[cols])[order]
        return csr_matrix((data, cols[order], indptr), shape=(n, n))

    def split(self, cells: np.ndarray) -> None:
        """Split kept leaves in eight; their children inherit the touching graph."""
        cells = np.asarray(cells, np.int64)
        first = len(self.lev)
        lev = np.repeat(self.lev[cells] + 1, 8)
        ijk = (2 * self.ijk[cells][:, None, :] + _CHILD[None]).reshape(-1, 3)
        status, proofs = self._classify(lev, ijk)
        self.lev = np.concatenate([self.lev, lev])
        self.ijk = np.concatenate([self.ijk, ijk])
        self.status = np.concatenate([self.status, status])
        self.proofs = np.concatenate([self.proofs, proofs])
        for name, flag in zip(("edge", "line", "line_in", "lift", "lift_in", "out"), self._flags(lev, ijk)):
            setattr(self, name, np.concatenate([getattr(self, name), flag]))
        self.leaf = np.concatenate([self.leaf, np.ones(len(lev), bool)])
        self.leaf[cells] = False
        rank = np.full(len(self.lev), -1, np.int64)
        rank[cells] = np.arange(len(cells))
        # edges at the split cells die; their other ends (or those ends' children) inherit them
        hit = self.alive & ((rank[self.eu] >= 0) | (rank[self.ev] >= 0))
        u, v = self.eu[hit], self.ev[hit]
        self.alive[hit] = False
        su, sv = rank[u] >= 0, rank[v] >= 0
        # orient one-sided edges as (split cell, other)
        a = np.where(su, u, v)[su ^ sv]
        b = np.where(su, v, u)[su ^ sv]
        ch = np.arange(8)
        kids = lambda c: first + 8 * rank[c]
        new_u, new_v = [], []
        if len(a):
            cu = (kids(a)[:, None] + ch[None]).ravel()
            cv = np.repeat(b, 8)
            new_u.append(cu)
            new_v.append(cv)
        both = su & sv
        if both.any():
            ku, kv = kids(u[both]), kids(v[both])
            cu = np.repeat(ku[:, None] + ch[None], 8, axis=1).ravel()
            cv = np.tile(kv[:, None] + ch[None], (1, 8)).ravel()
            new_u.append(cu)
            new_v.append(cv)
        jj, kk = _PAIRS[:, 0], _PAIRS[:, 1]
        base = first + 8 * np.arange(len(cells))
        new_u.append((base[:, None] + jj[None]).ravel())  # siblings: all share the parent's centre
        new_v.append((base[:, None] + kk[None]).ravel())
        nu, nv = np.concatenate(new_u), np.concatenate(new_v)
        ok = (self.status[nu] != _REMOVED) & (self.status[nv] != _REMOVED)
        nu, nv = nu[ok], nv[ok]
        t = _touch(self.lev[nu], self.ijk[nu], self.lev[nv], self.ijk[nv])
        nu, nv = nu[t], nv[t]
        if (~self.alive).sum() > len(self.alive) // 2:  # compact
            self.eu, self.ev = self.eu[self.alive], self.ev[self.alive]
            self.alive = self.alive[self.alive]
        self.eu = np.concatenate([self.eu, nu])
        self.ev = np.concatenate([self.ev, nv])
        self.alive = np.concatenate([self.alive, np.ones(len(nu), bool)])


#: Cost of passing a cell: mixed cells need refining; full ones count a little (fewest cells).
_COST = np.array([1e-3, 1.0, 0.0])


def _chains(tree: _Octree, starts: np.ndarray, goals: np.ndarray, drop: np.ndarray | None = None):
    """The cheapest chains of touching kept cells from a start cell to a goal cell.

    Returns (chain, on): one cheapest chain (cell ids, start first) and the mask of cells on any
    chain of that cost (those worth refining); (None, None) when no chain exists.
    """
    from scipy.sparse.csgraph import dijkstra

    # a chain's cost: its cells' costs, the two ends' halved (edges weigh the mean of their ends)
    G = tree.graph(np.where(tree.lift, _COST[_FULL], _COST[tree.status]), drop)
    ds, pred, _ = dijkstra(G, indices=starts, min_only=True, return_predecessors=True)
    best_goal = goals[np.argmin(ds[goals])]
    if not np.isfinite(ds[best_goal]):
        return None, None
    dg = dijkstra(G, indices=goals, min_only=True)
    on = ds + dg <= ds[best_goal] * (1 + 1e-9) + 1e-12  # on some cheapest chain
    chain, u = [], int(best_goal)
    while u >= 0:
        chain.append(u)
        u = int(pred[u])
    return chain[::-1], on


def _reached(tree: _Octree, chain, glob: bool = True) -> str | None:
    """Whether a chain of cells (start first) suggests the start's valid set reaches a target:
    every cell after the leading mixed ones (around rest, where every cone constraint vanishes
    and the valid set may be thin at every scale) is valid throughout, and the chain ends in a
    cell of the line whose cone constraints hold throughout ("line") or on the region's boundary
    ("edge"). A decision of where to search only, never part of a proof.
    """
    status = tree.status[np.asarray(chain, np.int64)]
    full = np.flatnonzero(status == _FULL)
    end = chain[-1]
    if len(chain) > 1 and (not len(full) or not np.all(status[full[0]:-1] == _FULL)):
        return None
    if (tree.lift if glob else tree.lift_in)[end]:
        return "line"
    if glob and tree.edge[end] and tree.status[end] == _FULL:
        return "edge"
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


def _lift_off_witness(space, tree: _Octree, T: np.ndarray, goal_psi: np.ndarray, bounded: bool = False
                      ) -> np.ndarray | None:
    """:func:`_roadmap_witness` to any valid lift-off state: the roadmap searched towards the cells
    of the line whose cone constraints hold throughout, its last point joined to the line's point
    in that cell (both ends have support forces >= 0 and the cell is cone-valid, so the segment
    is valid; it is tested exactly anyway). ``bounded``: only cells meeting the line inside the
    box. The polyline, ending on the line, or None."""
    wc, d = tree.forms.line
    ids = np.flatnonzero(tree.leaf & (tree.lift_in if bounded else tree.lift))
    if not len(ids):
        return None
    m, h = tree.geometry(tree.lev[ids], tree.ijk[ids])
    # the line's point nearest each cell's centre (in w), then clipped into the cell
    beta = ((m - wc) @ d) / (d @ d)
    x = np.clip(wc + beta[:, None] * d, m - h[:, None], m + h[:, None])
    beta = ((x - wc) @ d) / (d @ d)
    ends = (wc + beta[:, None] * d) @ T.T
    ok = (space.constraints(ends) >= -space.rtol).all(axis=1)
    if not ok.any():
        return None
    target = np.full(len(tree.lev), -1, np.int64)
    target[ids[ok]] = np.flatnonzero(ok)
    return _roadmap_witness(space, tree, T, goal_psi, (target, ends))


def _roadmap_witness(space, tree: _Octree, T: np.ndarray, goal_psi: np.ndarray, lift=None) -> np.ndarray | None:
    """A polyline over the whole tree, every segment exactly valid, or None.

    With ``lift`` = (target (cells,) int, ends (t, 4)): a node of a cell whose target is >= 0 is
    also an end, joined to its lift-off state ``ends[target]`` when that segment is valid.

    Each kept leaf contributes its most interior valid candidate point (centre, children's
    centres, points near the corners); touching cells' points are joined when the segment between
    them is exactly valid, rest to every point it sees, every point to the goal when it sees it.
    The graph is searched breadth first from rest, testing the segments (batched exact tests)
    only as the search reaches them, one frontier at a time: the goal is found exactly when it is
    connected to rest in the whole graph, at the cost of the segments of rest's part alone (where
    no path exists, rest's part is small). The chain of hops found is shortcut.
    """
    from scipy.sparse import csr_matrix

    ids = tree.kept_leaves()
    # each cell's point and whether rest sees it never change: computed once per cell, over all tries
    cache = tree.witness_cache
    if len(cache["pt"]) < len(tree.lev):
        grow = len(tree.lev) - len(cache["pt"])
        cache["pt"] = np.concatenate([cache["pt"], np.zeros((grow, 4))])
        cache["state"] = np.concatenate([cache["state"], np.full(grow, -1, np.int8)])  # -1: not computed
    todo = ids[cache["state"][ids] < 0]
    if len(todo):
        m, h = tree.geometry(tree.lev[todo], tree.ijk[todo])
        offs = np.vstack([np.zeros(3), 0.5 * (2 * _CHILD - 1), 0.9 * (2 * _CHILD - 1)])
        psi = ((m[:, None] + h[:, None, None] * offs[None]).reshape(-1, 3) @ T.T).reshape(len(todo), len(offs), 4)
        slack = space.constraints(psi).min(axis=-1)
        best = np.argmax(slack, axis=1)
        ok = slack[np.arange(len(todo)), best] >= 0
        cache["pt"][todo] = psi[np.arange(len(todo)), best]
        cache["state"][todo] = 0  # 0: no valid point, 1: a point rest does not see, 2: a point rest sees
        sees = np.zeros(len(todo), bool)
        sees[ok] = segments_valid(space, np.zeros((int(ok.sum()), 4)), cache["pt"][todo[ok]])
        cache["state"][todo[ok]] = np.where(sees[ok], 2, 1)
    state = cache["state"][ids]
    has = state > 0
    node = np.full(len(tree.lev), -1, np.int64)
    node[ids[has]] = np.arange(int(has.sum()))
    pts = cache["pt"][ids[has]]
    seen_rest = state[has] == 2
    n = len(pts)
    if n == 0:
        return None
    u, v = node[tree.eu[tree.alive]], node[tree.ev[tree.alive]]
    keep = (u >= 0) & (v >= 0)
    u, v = u[keep], v[keep]
    adj = csr_matrix((np.ones(2 * len(u), np.int8), (np.concatenate([u, v]), np.concatenate([v, u]))), shape=(n, n))
    adj.sum_duplicates()
    pred = np.full(n, -2, np.int64)  # -2 unseen, -1 joined to rest, else the previous node
    pred[seen_rest] = -1
    frontier = np.flatnonzero(seen_rest)
    last = -1
    end_psi = goal_psi
    cell_of = ids[has]
    while len(frontier):
        to_goal = segments_valid(space, pts[frontier], np.broadcast_to(goal_psi, (len(frontier), 4)))
        if to_goal.any():
            last = int(frontier[np.argmax(to_goal)])
            break
        if lift is not None:
            tgt = lift[0][cell_of[frontier]]
            at = np.flatnonzero(tgt >= 0)
            if len(at):
                okl = segments_valid(space, pts[frontier[at]], lift[1][tgt[at]])
                if okl.any():
                    i = int(np.argmax(okl))
                    last, end_psi = int(frontier[at[i]]), lift[1][tgt[at[i]]]
                    break
        # the frontier's touching neighbours not reached yet, each edge tested once
        starts, ends = adj.indptr[frontier], adj.indptr[frontier + 1]
        counts = ends - starts
        src = np.repeat(frontier, counts)
        dst = adj.indices[np.repeat(ends - counts.cumsum(), counts) + np.arange(counts.sum())] if len(src) else src
        new = pred[dst] == -2
        src, dst = src[new], dst[new]
        ok = segments_valid(space, pts[src], pts[dst]) if len(src) else np.zeros(0, bool)
        src, dst = src[ok], dst[ok]
        dst, first = np.unique(dst, return_index=True)  # the first valid edge reaching each new node
        pred[dst] = src[first]
        frontier = dst
    if last < 0:
        return None
    chain, i = [end_psi], last
    while i >= 0:
        chain.append(pts[i])
        i = int(pred[i])
    chain.append(np.zeros(4))
    path = np.array(chain[::-1])
    if not _polyline_valid(space, path):  # the batched and the scalar test agree; be sure
        return None
    return _shortcut(space, path)


_GLOBAL, _WITHIN = "global", "within"


class Certifier:
    """A resumable :func:`certify`: :meth:`run` searches until a verdict or its cell budget, and a
    later :meth:`run` with a larger budget continues where the last one stopped.

    The search is deterministic (no random numbers, no clock unless ``max_seconds`` is finite), so
    runs with budgets n_1 < n_2 < ... of one Certifier take exactly the steps of one run with the
    last budget and end with its verdict. A sweep uses this to decide most unreachable placements
    with a small budget before any RRT trial, and to finish the others only when every trial failed.

    The search (docs/certificates.md) separates the start's kept cells from two targets: cells the
    lift-off line may meet, and cells on the boundary of the region. Separated from both: no valid
    lift-off state can be reached at all (``unreachable``). When a chain of cells proven valid
    reaches the boundary, the start's valid set leaves the region: the search then separates it
    from the line alone (``unreachable_within`` the region) and grows the box by
    :data:`BOX_GROWTH` up to ``max_box``, a fresh search in each.

    Parameters
    ----------
    space : HollowCSpace
        The placement's C-space (linear mechanics).
    goal : Goal, optional
        Its :func:`~fingerlift.hollow.goal.least_work_goal` (computed when omitted).
    options : CertifyOptions, optional
    scenario : dict, optional
        The validated scenario (:meth:`~fingerlift.scenario.Scenario.to_dict`) the placement is
        of, written into the certificate (the checker refuses certificates without one).
    table : str
        The table model (:data:`TABLE_MODELS`): ``supports`` (the paper's two support nodes) or
        ``nodes`` (every node a unilateral table contact). Under ``nodes`` a proof stands only
        when every other node's linear height stays >= 0 on every kept cell of the start's
        group (there the two models coincide); else the verdict is ``unknown``.
    """

    def __init__(self, space, goal=None, options: CertifyOptions | None = None, scenario: dict | None = None,
                 table: str = "supports"):
        if table not in TABLE_MODELS:
            raise ValueError(f"table must be one of {TABLE_MODELS}, not {table!r}")
        self.space, self.opts = space, options or CertifyOptions()
        self.scenario, self.table = scenario, table
        self.seconds = 0.0  # wall time spent in runs so far (s)
        self.verdict: Verdict | None = None  # set once final
        self.within: Verdict | None = None  # the widest unreachable_within proven so far
        self.lift_witness: str | None = None  # a witness path to a valid lift-off state beyond the box
        self.tree = None
        self.last: Verdict | None = None  # the verdict of the last run
        self.spent_cells = 0  # cells of the boxes left behind
        t0 = time.perf_counter()
        self.goal = least_work_goal(space) if goal is None else goal
        self.box = float(self.opts.box)
        self._base = dict(rtol=float(space.rtol))
        try:
            self._start()
        finally:
            self.seconds += time.perf_counter() - t0

    def _stop(self, verdict, reason, final=True, **kw) -> Verdict:
        return Verdict(verdict, reason, box=self.box, final=final, **self._base, **kw)

    def _start(self) -> None:
        space, goal = self.space, self.goal
        if not goal.feasible:
            self.verdict = self._stop(UNKNOWN, f"no goal: {goal.reason}")
            return
        goal_psi = self.goal_psi = np.asarray(goal.psi, float)
        witness = _cheap_witness(space, goal_psi)
        if witness is not None:
            self.verdict = self._stop(REACHABLE, f"a witness path of {len(witness) - 1} exactly valid segment(s)",
                                      path=witness, found_by="straight" if len(witness) == 2 else "cone")
            return
        if space.lift_off_line[0] is None:
            self.verdict = self._stop(UNKNOWN, "not certifiable: C2 is rank deficient, the lift-off states are no line")
            return
        self.q_goal = space.U.T @ goal_psi
        self._new_box(self.box)

    def _new_box(self, box: float) -> None:
        """A fresh search in the box |q_i| <= box |q_goal| (its region q = P w, |w_i| <= 1)."""
        space, opts = self.space, self.opts
        if self.tree is not None:
            self.spent_cells += self.tree.created
        self.box, self.tree, self.phase = float(box), None, _GLOBAL
        try:
            self.P, self.half = cell_coordinates(space, self.q_goal, box)
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            self.verdict = self._stop(UNKNOWN, f"not certifiable: {exc}")
            return
        U = space.U
        Q, b, c = space.quadratic_forms
        self.T = U @ self.P
        forms = _Forms(*transformed_forms(Q, b, self.T, c), space.rtol)
        forms.sizes = term_sizes(space, self.T)
        psi_c, v2 = space.lift_off_line
        forms.line = (np.linalg.solve(self.P, U.T @ psi_c), np.linalg.solve(self.P, U.T @ v2))
        forms.line_slack = 1e-8 * (1.0 + np.abs(forms.line[0]).max())
        forms.cube_beta = _cube_beta(U.T @ psi_c, U.T @ v2, self.half)
        forms.Pq, forms.rq = self.P, self.half
        self.w_goal = np.linalg.solve(self.P, self.q_goal)
        tree = self.tree = _Octree(forms, opts.start_level)
        self.tries, self.next_try = 0, 0
        self.lift_tries, self.next_lift = 0, 0
        self.slack = 1e-9 * (1 + np.abs(self.w_goal).max())
        # the start's own cells first: split those the line may meet while they are mixed
        while True:
            starts = tree.containing(np.zeros(3))
            hit = starts[tree.line[starts] & (tree.status[starts] == _MIXED) & (tree.lev[starts] < opts.max_level)]
            if not len(hit):
                break
            tree.split(hit)

    @property
    def cells(self) -> int:
        """Cells created so far (count, every box)."""
        return self.spent_cells + (0 if self.tree is None else self.tree.created)

    def run(self, max_cells: int | None = None) -> Verdict:
        """Search on until a final verdict, ``max_cells`` cells (default: the options') or the options'
        ``max_seconds`` (counted over all runs). A final verdict is returned again unchanged."""
        if self.verdict is not None or self.tree is None:
            self.last = self.verdict
            return self._stamp(self.verdict)
        t0 = time.perf_counter()
        try:
            v = self._search(self.opts.max_cells if max_cells is None else int(max_cells), t0)
        finally:
            self.seconds += time.perf_counter() - t0
        if v.final:
            self.verdict = v
        self.last = v
        return self._stamp(v)

    def _stamp(self, v: Verdict) -> Verdict:
        v.cells, v.seconds = self.cells, self.seconds
        return v

    def _exhausted(self, why: str) -> Verdict:
        """Out of budget: the widest bounded proof so far, else unknown (not final either way)."""
        if self.within is not None:
            w = self.within
            return Verdict(w.verdict, f"{w.reason}; {why} in a box of {self.box:g} |q_goal|", certificate=w.certificate,
                           box=w.box, rtol=w.rtol, within_mm=w.within_mm, final=False)
        return self._stop(UNKNOWN, why, final=False)

    def _search(self, max_cells: int, t0: float) -> Verdict:
        space, opts = self.space, self.opts
        spent = self.seconds
        while True:
            tree = self.tree
            starts = tree.containing(np.zeros(3))
            if not len(starts):  # rest is valid: cannot happen; be honest rather than claim a proof
                return self._stop(UNKNOWN, "rest lies in no kept cell")
            kept = tree.kept_leaves()
            glob = self.phase == _GLOBAL
            aim = (tree.line[kept] | tree.edge[kept]) if glob else tree.line_in[kept] & ~tree.out[kept]
            targets = kept[aim]
            drop = None if glob else tree.out  # a path inside the box never enters a cell outside it
            chain, on = _chains(tree, starts, targets, drop) if len(targets) else (None, None)
            if chain is None:
                proven = self._proof()
                if proven is not None:
                    return proven
                continue  # a larger box
            if self.tries < opts.witness_tries and tree.created >= self.next_try:
                self.tries += 1
                self.next_try = 3 * tree.created
                path = _roadmap_witness(space, tree, self.T, self.goal_psi)
                if path is not None:
                    return self._stop(REACHABLE, f"a witness path of {len(path) - 1} exactly valid segments through "
                                      f"{len(chain)} cells", path=path, found_by="cells")
            reached = _reached(tree, chain, glob)
            if reached == "line" and self.lift_tries < opts.witness_tries and tree.created >= self.next_lift:
                # cells proven valid (but those near rest) join rest to a valid lift-off state: look for a witness
                self.lift_tries += 1
                self.next_lift = 2 * tree.created
                path = _lift_off_witness(space, tree, self.T, self.goal_psi, bounded=not glob)
                if path is not None:
                    if np.array_equal(path[-1], self.goal_psi):
                        return self._stop(REACHABLE, f"a witness path of {len(path) - 1} exactly valid segments",
                                          path=path, found_by="cells")
                    far = 1e3 * float(np.abs(path @ space.U).max())
                    self.lift_witness = (f"a witness path of {len(path) - 1} exactly valid segments reaches a valid "
                                         f"lift-off state other than the least-work goal, the fingers moving up to "
                                         f"{far:.4g} mm ({far / (1e3 * space.size):.2g} ring sizes)")
                    if far <= 1e3 * self.half:  # inside the box: no bounded proof either
                        return self._stop(UNKNOWN, f"not unreachable: {self.lift_witness}")
                    self.phase = _WITHIN  # no global proof can exist; a bounded one may
                    continue
            if reached == "edge":  # the start's valid set reaches the boundary: no global proof in this box
                self.phase = _WITHIN
                continue
            lift = tree.lift if glob else tree.lift_in
            can = np.flatnonzero(on & tree.leaf & (tree.status == _MIXED) & ~lift & (tree.lev < opts.max_level))
            if len(can) > opts.max_split:  # a plateau of equally cheap chains: the found chain and the largest cells
                chain_mixed = [u for u in chain if tree.status[u] == _MIXED and tree.lev[u] < opts.max_level]
                big = can[np.argsort(tree.lev[can], kind="stable")[:opts.max_split]]
                can = np.union1d(big, np.asarray(chain_mixed, np.int64))
            if not len(can):
                return self._exhausted(f"budget exhausted: cells at the finest level ({opts.max_level}) on every chain")
            if self.cells + 8 * len(can) > max_cells:
                return self._exhausted(f"budget exhausted: {self.cells} cells (max_cells {max_cells})")
            if spent + time.perf_counter() - t0 > opts.max_seconds:
                return self._exhausted(f"budget exhausted: {opts.max_seconds:g} s")
            if self.within is not None and self.cells + 8 * len(can) > self.within_cells + opts.grow_cells:
                w = self.within
                w.reason += (f"; in a box of {self.box:g} |q_goal| the search did not decide within "
                             f"{opts.grow_cells} more cells")
                return w
            tree.split(can)

    def _proof(self) -> Verdict | None:
        """No chain to the targets of this phase: the verdict it proves (final), or None after
        recording an ``unreachable_within`` and growing the box."""
        tree, space = self.tree, self.space
        heights = None
        if self.table == "nodes":
            heights, low = _heights_on_start_group(space, tree, self.P, None if self.phase == _GLOBAL else tree.out)
            if low is not None:
                return self._stop(UNKNOWN, f"not certifiable: under the 'nodes' table model node {low} may reach below "
                                  f"the table on the start's cells, where the two table models differ")
        if self.phase == _GLOBAL:
            cert = _certificate(self, UNREACHABLE, heights)
            return self._stop(UNREACHABLE, "no path exists: the start's valid set reaches no valid lift-off state "
                              f"and does not leave a bounded region (linear model, rtol {space.rtol:g})",
                              certificate=cert)
        within_mm = 1e3 * self.half
        cert = _certificate(self, UNREACHABLE_WITHIN, heights)
        size = space.size
        self.within = self._stop(
            UNREACHABLE_WITHIN,
            f"unreachable within {within_mm:.4g} mm: no path of valid states from rest reaches a valid lift-off "
            f"state while the fingers stay within {within_mm:.4g} mm of rest ({self.half / size:.2g} ring sizes, "
            f"{self.box:g} |q_goal|; displacements of that size are where the linear model's small-displacement "
            f"assumption fails)", certificate=cert, within_mm=within_mm)
        self.within_cells = self.cells
        if self.lift_witness is not None:  # a valid lift-off state is reachable farther: a larger box cannot help
            self.within.reason += f"; farther, {self.lift_witness}"
            return self.within
        nxt = self.box * BOX_GROWTH
        if nxt > self.opts.max_box * (1 + 1e-12):
            self.within.reason += (f"; the start's valid set reaches the boundary of the largest region tried "
                                   f"({self.box:g} |q_goal|)")
            return self.within
        self._new_box(nxt)
        if self.verdict is not None:  # the larger box is not certifiable: the bounded proof stands
            self.verdict = None
            return self.within
        return None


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


def _cube_beta(qc: np.ndarray, mq: np.ndarray, r: float) -> tuple[float, float]:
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


def _heights_on_start_group(space, tree: _Octree, P: np.ndarray, drop: np.ndarray | None = None):
    """The linear heights above the table of every node but the supports, and the first node whose
    height may be negative on a kept cell of the start's group (None when none).

    Height of node k: y_k + u_ky(rest) - y_table + (S Psi)_{2k+1} (m, S the response with the
    supports held), affine in q; its minimum over a cell is exact up to rounding, which is
    allowed for by 64 eps times the terms and 1e-12 of the ring's size.
    """
    from scipy.sparse.csgraph import breadth_first_order

    sup = list(space.supports)
    rest = space.nodes + space.rest_displacement
    table_y = float(np.mean(rest[sup, 1]))
    nodes = np.array([k for k in range(len(rest)) if k not in sup])
    h0 = rest[nodes, 1] - table_y
    s_q = space.response[2 * nodes + 1] @ space.U  # (m, 3): per m of q
    heights = np.column_stack([nodes, h0, s_q])
    # the start's group of kept leaves
    kept = tree.kept_leaves()
    starts = tree.containing(np.zeros(3))
    G = tree.graph(np.ones(len(tree.lev)), drop)
    group = set()
    for s0 in starts.tolist():
        if s0 not in group:
            group.update(breadth_first_order(G, s0, directed=False, return_predecessors=False).tolist())
    if drop is not None:
        kept = kept[~drop[kept]]
    ids = np.array(sorted(group & set(kept.tolist())), np.int64)
    m, h = tree.geometry(tree.lev[ids], tree.ijk[ids])
    s_w = s_q @ P  # (nodes, 3)
    low = h0[None] + m @ s_w.T - h[:, None] * np.abs(s_w).sum(axis=1)[None]
    allow = 64 * _EPS * (np.abs(h0)[None] + np.abs(s_w).sum(axis=1)[None]) + 1e-12 * space.size
    bad = np.flatnonzero((low < allow).any(axis=0))
    return heights, (None if not len(bad) else int(nodes[bad[0]]))


def certify(space, goal=None, options: CertifyOptions | None = None, scenario: dict | None = None,
            table: str = "supports") -> Verdict:
    """Decide whether a valid lift-off state of a hollow placement is reachable from rest (see the module doc).

    Parameters
    ----------
    space : HollowCSpace
        The placement's C-space (linear mechanics).
    goal : Goal, optional
        Its :func:`~fingerlift.hollow.goal.least_work_goal` (computed when omitted).
    options : CertifyOptions, optional
    scenario : dict, optional
        The validated scenario, bound into the certificate.
    table : str
        The table model, ``supports`` or ``nodes`` (:class:`Certifier`).

    Returns
    -------
    Verdict
    """
    return Certifier(space, goal, options, scenario, table).run()


def reduced_model(space) -> dict:
    """The reduced model a certificate's constraints are built from (see :class:`Certificate`)."""
    return {"C1": space.C1.copy(), "C2": space.C2.copy(), "J": space.J.copy(), "n": space.n.copy(),
            "L": space.L.reshape(4, 4).copy(), "weight": float(space.weight), "mu": float(space.mu),
            "kappa": float(space.kappa), "scale": 1.0 / (space.normal_scale * space.weight)}


def _certificate(cz: "Certifier", verdict: str, heights) -> Certificate:
    space, tree = cz.space, cz.tree
    leaves = np.flatnonzero(tree.leaf)
    gone = tree.status[leaves] == _REMOVED
    proofs = tree.proofs[leaves[gone]]
    rem = leaves[gone]
    if verdict == UNREACHABLE_WITHIN:  # cells outside the box: removed with the proof (-1, axis, sign)
        out = leaves[~gone & tree.out[leaves]]
        m, h = tree.geometry(tree.lev[out], tree.ijk[out])
        qc, qr = m @ cz.P.T, h[:, None] * np.abs(cz.P).sum(axis=1)[None]
        r = cz.half * (1 + 1e-9)
        above, below = qc - qr > r, qc + qr < -r
        axis = np.argmax(above | below, axis=1)
        sign = np.where(above[np.arange(len(out)), axis], 1.0, -1.0)
        rem = np.concatenate([rem, out])
        proofs = np.concatenate([proofs, np.column_stack([np.full(len(out), -1.0), axis, sign])])
        gone = gone | tree.out[leaves]
    kept = leaves[~gone]
    cells = lambda ids: np.column_stack([tree.lev[ids], tree.ijk[ids]])  # noqa: E731
    placement = {"fingers": [int(f) for f in space.fingers], "supports": [int(x) for x in space.supports],
                 "nodes": int(len(space.nodes))}
    return Certificate(verdict, space.U.copy(), cz.P.copy(), reduced_model(space), float(space.rtol), float(cz.box),
                       float(cz.half), cz.q_goal.copy(), cells(kept), cells(rem), proofs,
                       scenario=cz.scenario, placement=placement, table=cz.table,
                       heights=heights if cz.table == "nodes" else None, nodes=np.asarray(space.nodes, float).copy(),
                       full=tree.status[kept] == _FULL)


# -- scenarios, sweeps ----------------------------------------------------------------------
def not_certifiable_reason(scenario, table: str = "supports") -> str | None:
    """Why a scenario's placement cannot be certified, or None when it can.

    Only hollow (2-D ring) objects under the linear model have a C-space cut by quadratics (the
    factorized eqs. 17-18 and eq. 19) that cells can bound rigorously. A solid's contact set
    changes with the state (Section IV: the C-space is only estimated, per state, by an event
    driven contact solve), a 3-D object's contact is a solid's, and the geometrically exact
    (nonlinear) model's forces are the solution of a nonlinear equilibrium, not polynomials of
    Psi: none has closed-form bounds on a cell. ``table`` is the table model handed down
    (:data:`TABLE_MODELS`); any other is refused.
    """
    kind = scenario.kind
    if kind != "hollow":
        what = "a 3-D object's" if "3d" in str(kind) else "a solid's"
        return (f"not certifiable: {what} C-space comes from a contact solve per state, with no closed-form "
                "bounds on a cell")
    model = getattr(getattr(scenario.spec, "mechanics", None), "model", "linear")
    if model != "linear":
        return (f"not certifiable: under the {model} model the forces solve a nonlinear equilibrium and are not "
                f"polynomials of Psi, so no cell bound is rigorous")
    if table not in TABLE_MODELS:
        return f"not certifiable: the table model {table!r} is none of {', '.join(TABLE_MODELS)}"
    return None


def certify_scenario(scenario, options: CertifyOptions | None = None, table: str | None = None):
    """Build the scenario's placement and certify it, the certificate bound to the scenario.
    ``table`` is the table model (:data:`TABLE_MODELS`), by default the scenario's
    ``[mechanics] table``. Returns (verdict, space, goal); space and goal are None when the
    scenario is not certifiable."""
    if table is None:
        table = scenario.spec.mechanics.table
    why = not_certifiable_reason(scenario, table)
    if why is not None:
        return Verdict(UNKNOWN, why, box=(options or CertifyOptions()).box), None, None
    from .cspace import HollowCSpace

    g = scenario.spec.grasp
    space = HollowCSpace.build(scenario.build_object(), scenario.finger_nodes, scenario.support_nodes, g.mu, g.kappa)
    goal = least_work_goal(space)
    return certify(space, goal, options, scenario.to_dict(), table), space, goal


def placement_verdict(space, goal, planned: bool, straight: bool = False,
                      options: CertifyOptions | None = None, certifier: Certifier | None = None
                      ) -> tuple[str, str, str]:
    """One row of a sweep's ``verdicts`` table for a placement that is not excluded.

    Parameters
    ----------
    space, goal : HollowCSpace and its least-work Goal (feasible)
    planned : bool
        Some trial of the sweep planned it.
    straight : bool
        The straight squeeze from rest to the goal is valid.
    options : CertifyOptions, optional
        The certifier's options (its ``max_cells`` is the budget).
    certifier : Certifier, optional
        A :class:`Certifier` of this space and goal that already ran with a smaller budget (a
        sweep's pre-pass): it is continued up to ``options.max_cells`` rather than started afresh,
        which gives the same verdict (the search is deterministic).

    Returns
    -------
    (verdict, found_by, detail)
        ('planned', 'straight' or 'rrt', ...) when planned; else the certifier's:
        ('planned', 'certificate', ...) for a witness, ('unreachable', 'certificate', proof),
        ('unreachable_within', 'certificate', the bounded proof with its range in mm) or
        ('unknown', 'certificate', why). A planned placement is never 'unreachable' nor
        'unreachable_within'.
    """
    if planned:
        return "planned", "straight" if straight else "rrt", "planned by the sweep's trials"
    if certifier is None:
        certifier = Certifier(space, goal, options)
    v = certifier.run((options or CertifyOptions()).max_cells)
    if v.verdict == REACHABLE:
        return "planned", "certificate", f"{v.reason} ({v.cells} cells, {v.seconds:.3g} s)"
    if v.verdict in (UNREACHABLE, UNREACHABLE_WITHIN):
        return v.verdict, "certificate", f"{v.reason}; {v.cells} cells, {v.seconds:.3g} s"
    return "unknown", "certificate", v.reason


def write_outcome(verdict: Verdict, out_dir) -> list[Path]:
    """Write ``out_dir/summary.json`` (the verdict) and, with a proof, ``out_dir/certificate.json``;
    for ``reachable`` the witness is in the summary. Returns the files written."""
    out_dir = Path(out_dir)
    summary = verdict.summary()
    summary["found_by"] = verdict.found_by
    summary["witness"] = None if verdict.path is None else np.asarray(verdict.path, float).tolist()
    files = []
    if verdict.certificate is not None:
        files.append(verdict.certificate.write(out_dir / "certificate.json"))
    else:
        (out_dir / "certificate.json").unlink(missing_ok=True)  # never leave an earlier run's proof beside this verdict
    files.append(_write_atomic(out_dir / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n"))
    return files


def classify_cells(space, q_goal: np.ndarray, cells: np.ndarray, box: float = 3.0):
    """The search's verdict on arbitrary cells (rows level, i, j, k) of the box around ``q_goal``.

    Returns (status, proofs, P, half_width): status (n,) of "removed", "full" or "mixed" (see the
    module doc), the proofs as in :class:`Certificate`, and q = P w with the box |q_i| <= half_width.
    For tests and diagnostics.
    """
    P, half = cell_coordinates(space, q_goal, box)
    Q, b, c = space.quadratic_forms
    forms = _Forms(*transformed_forms(Q, b, space.U @ P, c), space.rtol)
    forms.P, forms.r = P, half
    m, h = cell_boxes(cells)
    status, proofs = forms.classify_cells(m, h)
    return np.array(["full", "mixed", "removed"])[status], proofs, P, half


def cell_bounds(space, q_goal: np.ndarray, cells: np.ndarray, box: float = 3.0):
    """Lower and upper bounds (n, 8) of the eight constraints on cells (rows level, i, j, k), and P
    (q = P w). For tests and diagnostics: :func:`classify_cells` decides from these."""
    P, _ = cell_coordinates(space, q_goal, box)
    Q, b, c = space.quadratic_forms
    forms = _Forms(*transformed_forms(Q, b, space.U @ P, c), space.rtol)
    m, h = cell_boxes(cells)
    lo, up = forms.bounds(*forms.parts(m, h))
    return lo, up, P
