"""The linear ring held by two fingers with every node a unilateral, frictionless table contact.

``[mechanics] table = "nodes"`` (docs/table-contact.md). The paper's model holds two support
nodes on the table and lets every other node pass through it; here every node i but the two
finger nodes (whose heights the fingers prescribe) has a gap and a table force,

    g_i = y_i + u_{y,i} >= 0,   lambda_i >= 0,   lambda_i g_i = 0,

and the table, frictionless, gives no force along x.

The fingers held
----------------
A state Psi (m) displaces the two finger nodes from the rest state (the ring at rest on the
table with the contact set it really has, :func:`~fingerlift.fem.rest.table_rest`). With the
four finger dofs c held, K_ff is regular (four dofs over-pin the three rigid modes) and the
state is linear in Psi and in the table forces (superposition about the rest state, eq. 1):

    u = u_r + S Psi + Phi_y (lambda - lambda_r),
    g = g_r + S_y Psi + Phi_yy (lambda - lambda_r),
    F_c = C_f Psi + T (lambda - lambda_r),

S the response to unit finger displacements (no table), Phi_y the displacements under unit
upward loads at the nodes' y dofs, C_f = (K S)_c and T = (K Phi_y)_c the finger forces these
take (N), lambda_r the rest state's table forces (at rest the fingers carry nothing). Phi_yy is
symmetric positive definite, so for every Psi the complementarity problem above has exactly
one solution (a linear complementarity problem with a P-matrix). On a fixed contact set A the
solution is affine in Psi,

    Phi_AA lambda_A = (Phi_yy lambda_r)_A - g_{r,A} - S_{yA} Psi,

and so are every gap and finger force; the deformed normal at a finger (eq. 15) is affine in
the displacements and so in Psi too. The frictionless table cannot hold the ring along x:
translating both fingers along x (V1) translates the ring rigidly, changing no force.

Validity and the segment check
------------------------------
A state is valid when both finger forces lie in their narrowed cones (the three constraints of
:mod:`fingerlift.hollow.cspace`, eq. 18 factorized), every node is on or above the table (gap
>= -rtol times the size), every table force pushes (>= -rtol times the weight) and the finger
nodes themselves are not below the table. Along a segment Psi(t) = a + t d the contact set
changes where a table force or a gap, affine in t on each set, reaches zero: the roots of
known functions. :meth:`TableSpace.check_segment` follows the segment piece by piece; on each
piece the set is *verified* at both ends (forces of A and gaps of the others all >= -tol there,
which for affine functions holds over the whole piece: the set is the problem's solution
throughout), and the cone constraints, quadratics in t on that piece, are certified exactly as
in :mod:`fingerlift.hollow.motion`. The object lifts off when the set is empty.

The least-work goal
-------------------
Off the table (A empty) the state is affine in Psi everywhere, and a lift-off state is one with
every gap >= 0. The work the fingers do is the change of the potential energy (the frictionless
table does no work), a quadratic in Psi. Lowering the ring lowers it, so its least value on
the lift-off states lies where nodes just touch; with two nodes i, j touching (g_i = g_j = 0)
the states form a line, like the paper's lift-off line (eq. 20), and on it the work and every
constraint are quadratics in beta: :func:`fingerlift.hollow.goal.minimize_on_line` finds the
least-work valid point exactly. :meth:`TableSpace.goal` takes the best over the pairs of
lower-hull nodes (pairs whose lower bound, from the gaps alone, cannot beat the best found
are skipped). A goal where only one node touches, held there by a cone constraint, is not
searched (docs/table-contact.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import nnls

from ..fem.rest import SolidRest, ring_table_rest
from ..geometry import ROT90
from ..scenario import Friction
from .cspace import RTOL
from .goal import Goal, minimize_on_line, valid_beta
from .motion import SegmentCheck, first_root_01

#: contact-set decisions: a table force below FORCE_TOL W or a gap below GAP_TOL size is zero
FORCE_TOL = 1e-10
GAP_TOL = 1e-10
#: look-ahead (a fraction of the segment) at which the contact set leaving a breakpoint is found
LOOKAHEAD = 1e-7
#: most pieces one segment is followed through (then it is certified only up to there)
MAX_PIECES_PER_NODE = 8
_U = np.array([[1 / math.sqrt(2), 0.0, 0.0], [0.0, 1.0, 0.0], [-1 / math.sqrt(2), 0.0, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class TableState:
    """One state of :class:`TableSpace`.

    Attributes
    ----------
    psi : (4,) ndarray
        Finger displacements from rest (m).
    contacts : (k,) int ndarray
        Nodes on the table (their force > 0 or their gap 0), sorted.
    table_forces : (n,) ndarray
        Upward table force on every node (N), zero off the table.
    gaps : (n,) ndarray
        Height of every node above the table (m).
    finger_forces : (2, 2) ndarray
        Forces of the fingers on the ring (N).
    normals : (2, 2) ndarray
        Deformed inward normals at the fingers (m, unnormalized, eq. 15).
    constraints : (6,) ndarray
        The scaled cone constraints (as :meth:`HollowCSpace.constraints`' first six).
    """

    psi: np.ndarray
    contacts: np.ndarray
    table_forces: np.ndarray
    gaps: np.ndarray
    finger_forces: np.ndarray
    normals: np.ndarray
    constraints: np.ndarray

    @property
    def lifted(self) -> bool:
        """No node carries a table force."""
        return len(self.contacts) == 0


@dataclass(eq=False)
class TableSpace:
    """The ring's C-space with every node a unilateral table contact (module docstring).

    Build it with :meth:`TableSpace.build`. States are Psi (4,) in metres, as in
    :class:`~fingerlift.hollow.cspace.HollowCSpace`; planning coordinates q with Psi = U q.
    """

    friction: Friction
    weight: float
    size: float
    fingers: tuple[int, int]
    nodes: np.ndarray
    rest: SolidRest
    cand: np.ndarray  # (m,) the nodes that can touch the table (all but the fingers)
    S: np.ndarray  # (2n, 4)
    Phi: np.ndarray  # (2n, m)
    Cf: np.ndarray  # (4, 4)
    T: np.ndarray  # (4, m)
    g_r: np.ndarray  # (m,) rest gaps
    lam_r: np.ndarray  # (m,) rest table forces
    n0: np.ndarray  # (2, 2) rest normals at the fingers
    K: object = field(repr=False)
    G: np.ndarray = field(repr=False)
    rtol: float = RTOL

    @classmethod
    def build(cls, obj, fingers, friction: Friction, rest: SolidRest | None = None,
              rtol: float = RTOL) -> "TableSpace":
        """Hold the ring at its fingers and prepare the affine model (module docstring).

        ``friction``: the fingertips' mu and kappa, one :class:`~fingerlift.scenario.Friction`;
        ``rest``: :func:`ring_table_rest` of ``obj`` when already known.
        """
        if not isinstance(friction, Friction):  # a bare mu would fail far from here
            raise TypeError(f"friction must be a Friction(mu, kappa), not {type(friction).__name__}")
        K, G = sp.csr_matrix(obj.stiffness()), obj.gravity()
        nodes = np.asarray(obj.nodes, float)
        n = len(nodes)
        rest = ring_table_rest(obj) if rest is None else rest
        f1, f2 = (int(f) for f in fingers)
        c = np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1])
        cand = np.setdiff1d(np.arange(n), [f1, f2])
        free = np.setdiff1d(np.arange(2 * n), c)
        lu = spla.splu(K[free][:, free].tocsc())
        S = np.zeros((2 * n, 4))
        S[c] = np.eye(4)
        S[free] = -lu.solve(K[free][:, c].toarray())
        Phi = np.zeros((2 * n, len(cand)))
        pos = np.full(2 * n, -1)
        pos[free] = np.arange(len(free))
        E = np.zeros((len(free), len(cand)))
        E[pos[2 * cand + 1], np.arange(len(cand))] = 1.0
        Phi[free] = lu.solve(E)
        Cf, T = np.asarray(K[c] @ S), np.asarray(K[c] @ Phi)
        u_r = rest.displacement
        lam_full = np.zeros(n)
        lam_full[rest.table_nodes] = rest.table_forces
        deformed = nodes + u_r
        rest_normals = (np.roll(deformed, -1, axis=0) - np.roll(deformed, 1, axis=0)) @ ROT90.T
        return cls(friction, float(-G.sum()), float(np.ptp(nodes, axis=0).max()), (f1, f2), nodes,
                   rest, cand, S, Phi, 0.5 * (Cf + Cf.T), T, deformed[cand, 1], lam_full[cand],
                   rest_normals[[f1, f2]], K, G, rtol)

    # -- pieces of the model ----------------------------------------------------------
    @property
    def U(self) -> np.ndarray:
        """Planning basis, as :attr:`HollowCSpace.U`."""
        return _U

    @property
    def mu(self) -> float:
        """Finger friction coefficient (``friction.mu``)."""
        return self.friction.mu

    @property
    def kappa(self) -> float:
        """Safety factor on the cone (``friction.kappa``)."""
        return self.friction.kappa

    @property
    def k(self) -> float:
        return self.friction.narrowed

    @cached_property
    def Phi_yy(self) -> np.ndarray:
        P = self.Phi[2 * self.cand + 1]
        return 0.5 * (P + P.T)

    @cached_property
    def _q0(self) -> np.ndarray:
        """Gaps at Psi = 0 with every table force zero: g_r - Phi_yy lambda_r (m)."""
        return self.g_r - self.Phi_yy @ self.lam_r

    @cached_property
    def _Sy(self) -> np.ndarray:
        return self.S[2 * self.cand + 1]

    @cached_property
    def _neighbours(self) -> np.ndarray:
        """Rows (8,) of the dofs of the fingers' neighbours: (f1+1, f2+1, f1-1, f2-1), x and y each."""
        n = len(self.nodes)
        f1, f2 = self.fingers
        nb = [(f1 + 1) % n, (f2 + 1) % n, (f1 - 1) % n, (f2 - 1) % n]
        return np.array([[2 * i, 2 * i + 1] for i in nb]).ravel()

    @cached_property
    def _finger_y(self) -> np.ndarray:
        """Finger nodes' heights at rest (m)."""
        return (self.nodes + self.rest.displacement)[list(self.fingers), 1]

    @cached_property
    def _affine_cache(self) -> dict:
        return {}

    def affine(self, active: np.ndarray) -> dict:
        """Everything as (constant, slope) in Psi on the contact set ``active`` (bool over the
        candidates): table forces of A, gaps of all candidates, finger forces and normal changes
        (kept for the last few hundred sets: a motion meets the same sets again and again)."""
        key = np.packbits(active).tobytes()
        cache = self._affine_cache
        if key not in cache:
            if len(cache) > 512:
                cache.clear()
            cache[key] = self._affine(np.flatnonzero(active))
        return cache[key]

    def _affine(self, A: np.ndarray) -> dict:
        Phi_yy, Sy = self.Phi_yy, self._Sy
        if len(A):
            cho = la.cho_factor(Phi_yy[np.ix_(A, A)])
            lam0 = la.cho_solve(cho, (Phi_yy[A] @ self.lam_r) - self.g_r[A])
            lam1 = -la.cho_solve(cho, Sy[A])
        else:
            lam0, lam1 = np.zeros(0), np.zeros((0, 4))
        dlam0 = -self.lam_r.copy()
        dlam0[A] += lam0  # lambda - lambda_r at Psi = 0
        g0 = self.g_r + Phi_yy @ dlam0
        g1 = Sy + Phi_yy[:, A] @ lam1
        F0 = self.T @ dlam0
        F1 = self.Cf + self.T[:, A] @ lam1
        nb = self._neighbours
        du0 = self.Phi[nb] @ dlam0
        du1 = self.S[nb] + self.Phi[nb][:, A] @ lam1
        d0 = (du0[:4] - du0[4:]).reshape(2, 2) @ ROT90.T  # ROT90 (du_{f+1} - du_{f-1})
        d1 = np.einsum("ij,kjl->kil", ROT90, (du1[:4] - du1[4:]).reshape(2, 2, 4))
        return {"A": A, "lam": (lam0, lam1), "gap": (g0, g1), "force": (F0, F1), "normal": (self.n0 + d0, d1)}

    # -- the complementarity problem -----------------------------------------------
    def contact_set(self, psi: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
        """The contact set (bool over the candidates) solving the complementarity problem at ``psi``.

        A primal-dual active-set iteration from ``start`` (default: the rest set); when it does
        not settle in 30 steps, the problem is solved as the equivalent non-negative least squares
        (Phi_yy = L L^T: minimize |L^T lambda + L^-1 q|, lambda >= 0) and the set read off.
        """
        psi = np.asarray(psi, float)
        q = self._q0 + self._Sy @ psi
        ftol, gtol = FORCE_TOL * self.weight, GAP_TOL * self.size
        active = (self.lam_r > 0) if start is None else start.copy()
        Phi_yy = self.Phi_yy
        for _ in range(30):
            A = np.flatnonzero(active)
            lam = np.zeros(len(q))
            if len(A):
                lam[A] = la.solve(Phi_yy[np.ix_(A, A)], -q[A], assume_a="pos")
            g = q + Phi_yy @ lam
            pull, pen = active & (lam < -ftol), ~active & (g < -gtol)
            if not pull.any() and not pen.any():
                return active
            active = (active & ~pull) | pen
        L = la.cholesky(Phi_yy, lower=True)
        lam, _ = nnls(L.T, -la.solve_triangular(L, q, lower=True), maxiter=50 * len(q))
        return lam > ftol

    def state(self, psi: np.ndarray, start: np.ndarray | None = None) -> TableState:
        """The state at ``psi`` (4,) with its contact set (:meth:`contact_set`)."""
        psi = np.asarray(psi, float)
        m = self.affine(self.contact_set(psi, start))
        A = m["A"]
        lam = np.zeros(len(self.cand))
        lam[A] = m["lam"][0] + m["lam"][1] @ psi
        gaps = np.zeros(len(self.nodes))
        gaps[self.cand] = m["gap"][0] + m["gap"][1] @ psi
        gaps[list(self.fingers)] = self._finger_y + psi[[1, 3]]
        forces = np.zeros(len(self.nodes))
        forces[self.cand] = lam
        F = (m["force"][0] + m["force"][1] @ psi).reshape(2, 2)
        a = m["normal"][0] + m["normal"][1] @ psi
        on = self.cand[(lam > FORCE_TOL * self.weight) | (np.abs(gaps[self.cand]) <= GAP_TOL * self.size)
                       & np.isin(np.arange(len(self.cand)), A)]
        return TableState(psi, np.sort(on), forces, gaps, F, a, self._cones(F, a))

    def _cones(self, F: np.ndarray, a: np.ndarray) -> np.ndarray:
        dot = (F * a).sum(axis=-1)
        crs = F[..., 0] * a[..., 1] - F[..., 1] * a[..., 0]
        s = 1.0 / (np.hypot(self.n0[:, 0], self.n0[:, 1]) * self.weight)
        k = self.k
        return np.stack([s * (k * dot - crs), s * (k * dot + crs), s * dot], axis=-1).ravel()

    def is_valid(self, psi: np.ndarray) -> bool:
        """Both finger forces in their narrowed cones, no node below the table, no table force pulling."""
        st = self.state(psi)
        return bool(st.constraints.min() >= -self.rtol and st.gaps.min() >= -self.rtol * self.size
                    and st.table_forces.min() >= -self.rtol * self.weight)

    # -- segments ----------------------------------------------------------------------
    def check_segment(self, a: np.ndarray, b: np.ndarray) -> SegmentCheck:
        """Certify the straight motion Psi(t) = a + t (b - a), t in [0, 1], piece by piece.

        Guarantee: when ``valid`` is True, on every piece [t_k, t_k+1] the contact set used solves
        the complementarity problem to within FORCE_TOL of the weight and GAP_TOL of the size
        (checked at t_k; the forces and gaps are affine in t there and the piece ends where the
        first falling one reaches -tol), every finger's cone
        constraints are >= -rtol on the whole piece (exact minimum of a quadratic), no node is
        lower than -rtol times the size and the finger nodes stay above the table. A failing
        segment reports the first t where a constraint drops below -rtol (``constraint``: 0-5 the
        cones, 6 a finger node below the table), or, where the contact set could not be verified
        (a degenerate breakpoint) or the pieces exceed MAX_PIECES_PER_NODE per node, the t up
        to which it is certified, with ``constraint`` 7: nothing beyond it is claimed.
        """
        a, b = np.asarray(a, float), np.asarray(b, float)
        d = b - a
        if not np.isfinite(a).all() or not np.isfinite(d).all():
            return SegmentCheck(False, 0.0, 7)
        ftol, gtol, rtol = FORCE_TOL * self.weight, GAP_TOL * self.size, self.rtol
        t0, active = 0.0, None
        for _ in range(MAX_PIECES_PER_NODE * len(self.cand) + 2):
            active = self._leaving_set(a, d, t0, active)
            if active is None:
                return SegmentCheck(False, t0, 7)
            m = self.affine(active)
            A = m["A"]
            pa = a + t0 * d
            l0, l1 = m["lam"][0] + m["lam"][1] @ pa, m["lam"][1] @ d  # along t - t0
            g0, g1 = m["gap"][0] + m["gap"][1] @ pa, m["gap"][1] @ d
            off = np.ones(len(self.cand), bool)
            off[A] = False
            g0, g1 = g0[off], g1[off]
            if (l0 < -ftol).any() or (g0 < -gtol).any():
                return SegmentCheck(False, t0, 7)
            ends = [1.0 - t0]  # the piece ends where a force or gap, falling, reaches -tol
            for v0, v1, tol in ((l0, l1, ftol), (g0, g1, gtol)):
                down = v1 < 0
                if down.any():
                    ends.append(float(np.min((v0[down] + tol) / -v1[down])))
            h = max(min(ends), 0.0)
            t1 = min(1.0, t0 + h)
            bad = self._piece_violation(m, pa, d, t1 - t0)
            if bad is not None:
                s, j = bad
                return SegmentCheck(False, t0 + s * (t1 - t0), j)
            if t1 >= 1.0:
                return SegmentCheck(True, 1.0, -1)
            t0 = t1
        return SegmentCheck(False, t0, 7)

    def _leaving_set(self, a, d, t0, previous):
        """The contact set on [t0, t0 + LOOKAHEAD]: solved just after t0, verified at t0."""
        for h in (LOOKAHEAD, 1e-3 * LOOKAHEAD):
            t = min(1.0, t0 + h)
            active = self.contact_set(a + t * d, previous)
            m = self.affine(active)
            p = a + t0 * d
            lam = m["lam"][0] + m["lam"][1] @ p
            gap = m["gap"][0] + m["gap"][1] @ p
            off = ~active
            if not (lam < -FORCE_TOL * self.weight).any() and not (gap[off] < -GAP_TOL * self.size).any():
                return active
        return None

    def _piece_violation(self, m: dict, pa: np.ndarray, d: np.ndarray, length: float):
        """First s in [0, 1] (and the constraint) where a cone or finger height fails on a + (t0 + s L) d."""
        F0, F1 = m["force"]
        N0, N1 = m["normal"]
        f_a, f_d = (F0 + F1 @ pa).reshape(2, 2), length * (F1 @ d).reshape(2, 2)
        a_a, a_d = N0 + N1 @ pa, length * (N1 @ d)
        s = 1.0 / (np.hypot(self.n0[:, 0], self.n0[:, 1]) * self.weight)
        polys = []
        for i in (0, 1):
            fx, fy, ax, ay = f_a[i, 0], f_a[i, 1], a_a[i, 0], a_a[i, 1]
            gx, gy, bx, by = f_d[i, 0], f_d[i, 1], a_d[i, 0], a_d[i, 1]
            dot = (fx * ax + fy * ay, fx * bx + fy * by + gx * ax + gy * ay, gx * bx + gy * by)
            crs = (fx * ay - fy * ax, fx * by - fy * bx + gx * ay - gy * ax, gx * by - gy * bx)
            polys += [[s[i] * (self.k * p - q) for p, q in zip(dot, crs)],
                      [s[i] * (self.k * p + q) for p, q in zip(dot, crs)], [s[i] * p for p in dot]]
        for k_ in (0, 1):
            y0 = (self._finger_y[k_] + pa[2 * k_ + 1]) / self.size
            polys.append([y0, length * d[2 * k_ + 1] / self.size, 0.0])
        best, which = math.inf, None
        for j, (c0, c1, c2) in enumerate(polys):
            end = c0 + c1 + c2
            low = min(c0, end)
            if c2 > 0 and 0 < -c1 / (2 * c2) < 1:
                tv = -c1 / (2 * c2)
                low = min(low, c0 + tv * (c1 + tv * c2))
            if low >= -self.rtol:
                continue
            t = 0.0 if c0 < -self.rtol else first_root_01(c0 + self.rtol, c1, c2)
            t = 0.0 if t != t else t
            if t < best:
                best, which = t, min(j, 6)
        return None if which is None else (best, which)

    # -- the goal ------------------------------------------------------------------------
    def lower_nodes(self) -> np.ndarray:
        """Candidate indices (into ``cand``) that may be the last to leave the table: the lower half
        of the rest shape (a squeezed flat bottom bulges down from anywhere on it)."""
        y = (self.nodes + self.rest.displacement)[self.cand, 1]
        return np.flatnonzero(y <= y.min() + 0.5 * np.ptp(y))

    def candidate_pairs(self) -> np.ndarray:
        """Pairs (i, j) of :meth:`lower_nodes`, i < j (candidate indices)."""
        low = self.lower_nodes()
        i, j = np.triu_indices(len(low), 1)
        return np.column_stack([low[i], low[j]])

    @cached_property
    def _work_coefficients(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Work (J) off the table as w0 + w1 . Psi + 1/2 Psi^T Cf Psi: the potential energy change."""
        e = -self.Phi @ self.lam_r  # du at Psi = 0 with the table forces removed
        Fr = np.zeros(len(self.G))
        Fr[2 * self.cand + 1] = self.lam_r
        Ke = self.K @ e
        return float(Fr @ e + 0.5 * e @ Ke), self.S.T @ (Fr + Ke), self.Cf

    def goal(self) -> Goal:
        """The least-work lift-off state with one or two nodes touching (module docstring).

        Returned as a :class:`~fingerlift.hollow.goal.Goal`; ``psi_c`` and ``v2`` are the best
        pair's line (point and unit direction in Psi; with one node touching the goal itself and
        zeros, ``beta`` 0), ``active`` the touching nodes.
        """
        off = self.affine(np.zeros(len(self.cand), bool))
        (g0, g1), (F0, F1), (N0, N1) = off["gap"], off["force"], off["normal"]
        U = self.U
        R = g1 @ U  # (m, 3) gap rows in q
        w0, w1, H = self._work_coefficients
        pairs = self.candidate_pairs()
        if len(pairs) == 0:
            return Goal(False, None, None, None, [], [], "no lift-off line: fewer than two nodes can touch",
                        np.full(4, np.nan), np.full(4, np.nan))
        ri, rj = R[pairs[:, 0]], R[pairs[:, 1]]
        mvec = np.cross(ri, rj)
        norm = np.linalg.norm(mvec, axis=1)
        ok = norm > 1e-12 * np.linalg.norm(ri, axis=1) * np.linalg.norm(rj, axis=1)
        pairs, ri, rj, mvec, norm = pairs[ok], ri[ok], rj[ok], mvec[ok], norm[ok]
        mvec = mvec / norm[:, None]
        # least-norm q0 on g_i = g_j = 0: q0 = M^T (M M^T)^-1 (-g0_i, -g0_j)
        Mrows = np.stack([ri, rj], axis=1)  # (P, 2, 3)
        rhs = -np.stack([g0[pairs[:, 0]], g0[pairs[:, 1]]], axis=1)
        gram = Mrows @ Mrows.transpose(0, 2, 1)
        q0 = np.einsum("pij,pi->pj", Mrows, np.linalg.solve(gram, rhs[..., None])[..., 0])
        # gaps along each line: b0 + beta b1 >= 0 (a lower bound on the work from them alone)
        b0 = g0 + q0 @ R.T
        b1 = mvec @ R.T
        tol = -self.rtol * self.size
        lo = np.where(b1 > 0, (tol - b0) / np.where(b1 > 0, b1, 1), -np.inf).max(axis=1)
        hi = np.where(b1 < 0, (tol - b0) / np.where(b1 < 0, b1, -1), np.inf).min(axis=1)
        infeasible = ((np.abs(b1) == 0) & (b0 < tol)).any(axis=1) | (lo > hi)
        Hq = U.T @ H @ U
        c2 = 0.5 * np.einsum("pi,ij,pj->p", mvec, Hq, mvec)
        wq = U.T @ w1
        c1 = mvec @ wq + np.einsum("pi,ij,pj->p", q0, Hq, mvec)
        c0 = w0 + q0 @ wq + 0.5 * np.einsum("pi,ij,pj->p", q0, Hq, q0)
        with np.errstate(divide="ignore", invalid="ignore"):
            vertex = np.where(c2 > 0, -c1 / (2 * c2), np.nan)
        bstar = np.clip(vertex, lo, hi)
        bound = c0 + bstar * (c1 + bstar * c2)
        bound[infeasible | ~(c2 > 0) | ~np.isfinite(bound)] = np.inf
        best = self._face_goal(g0, R, w0, w1, H)
        for p in np.argsort(bound):
            if not np.isfinite(bound[p]) or (best is not None and bound[p] >= best[0]):
                break
            psi0, v = U @ q0[p], U @ mvec[p]
            poly = self._line_polynomials(psi0, v, F0, F1, N0, N1, b0[p], b1[p])
            beta, intervals = minimize_on_line(poly, np.array([c0[p], c1[p], c2[p]]), self.rtol)
            if beta is None:
                continue
            beta = valid_beta(self.is_valid, psi0, v, beta, intervals)
            if beta is None:
                continue
            work = float(c0[p] + beta * (c1[p] + beta * c2[p]))
            if best is None or work < best[0]:
                best = (work, [int(x) for x in self.cand[pairs[p]]], beta, intervals, psi0, v)
        if best is None:
            return Goal(False, None, None, None, [], [],
                        f"no lift-off state with two nodes touching keeps both finger forces inside their friction "
                        f"cones and every node above the table (kappa*mu = {self.k:.4g})", np.full(4, np.nan),
                        np.full(4, np.nan))
        work, touching, beta, intervals, psi0, v = best
        psi = psi0 + beta * v
        return Goal(True, psi, beta, work, intervals, touching, None, psi0, v)

    def _face_goal(self, g0, R, w0, w1, H):
        """The best valid least-work state with one node i touching, g_i = 0 (a plane in q): on it
        the work is a quadratic whose least-norm minimizer (a rotation about i above the centre of
        gravity is neutral) is tried for every lower node. As :meth:`goal`'s best tuple, or None."""
        U = self.U
        Hq, wq = U.T @ H @ U, U.T @ w1
        best = None
        for i in self.lower_nodes().tolist():
            r = R[i]
            rr = float(r @ r)
            if rr == 0.0:
                continue
            q0 = -g0[i] * r / rr
            B = la.null_space(r[None, :])  # (3, 2) orthonormal basis of the plane
            Hz, bz = B.T @ Hq @ B, B.T @ (wq + Hq @ q0)
            z = -np.linalg.pinv(Hz, rcond=1e-9, hermitian=True) @ bz
            q = q0 + B @ z
            if (g0 + R @ q).min() < -self.rtol * self.size:
                continue
            psi = U @ q
            work = float(w0 + w1 @ psi + 0.5 * psi @ H @ psi)
            if (best is None or work < best[0]) and self.is_valid(psi):
                best = (work, [int(self.cand[i])], 0.0, [], psi, np.zeros(4))
        return best

    def _line_polynomials(self, psi0, v, F0, F1, N0, N1, b0, b1) -> np.ndarray:
        """Constraints along Psi0 + beta v off the table: six cones (quadratics), every gap and
        the finger heights (linear), scaled by (|n_i| W) and the size."""
        fa, fd = (F0 + F1 @ psi0).reshape(2, 2), (F1 @ v).reshape(2, 2)
        aa, ad = N0 + N1 @ psi0, N1 @ v
        s = 1.0 / (np.hypot(self.n0[:, 0], self.n0[:, 1]) * self.weight)
        rows = []
        for i in (0, 1):
            dot = (fa[i] @ aa[i], fa[i] @ ad[i] + fd[i] @ aa[i], fd[i] @ ad[i])
            crs = (fa[i, 0] * aa[i, 1] - fa[i, 1] * aa[i, 0],
                   fa[i, 0] * ad[i, 1] - fa[i, 1] * ad[i, 0] + fd[i, 0] * aa[i, 1] - fd[i, 1] * aa[i, 0],
                   fd[i, 0] * ad[i, 1] - fd[i, 1] * ad[i, 0])
            rows += [[s[i] * (self.k * p - q) for p, q in zip(dot, crs)],
                     [s[i] * (self.k * p + q) for p, q in zip(dot, crs)], [s[i] * p for p in dot]]
        gaps = np.column_stack([b0, b1, np.zeros_like(b0)]) / self.size
        fy = np.array([[(self._finger_y[k] + psi0[2 * k + 1]) / self.size, v[2 * k + 1] / self.size, 0.0]
                       for k in (0, 1)])
        return np.vstack([np.array(rows), gaps, fy])



class TableMotionValidator:
    """:class:`~fingerlift.hollow.planner.HollowMotionValidator`'s interface over
    :meth:`TableSpace.check_segment`: motions in planning coordinates q (Psi = U q), a failing one
    cut back to ``backoff`` of its certified part."""

    def __init__(self, table: TableSpace, backoff: float = 0.9):
        self.table = table
        self.backoff = backoff
        self.tests = 0

    def _check(self, qa, qb) -> SegmentCheck:
        U = self.table.U
        return self.table.check_segment(U @ np.asarray(qa, float), U @ np.asarray(qb, float))

    def valid(self, qa, qb) -> bool:
        self.tests += 1
        return self._check(qa, qb).valid

    def check_motion(self, qa, qb) -> tuple[bool, float]:
        self.tests += 1
        r = self._check(qa, qb)
        return r.valid, min(float(r.t_exit), 1.0)

    def _fraction(self, qa, qb) -> float:
        r = self._check(qa, qb)
        return 1.0 if r.valid else self.backoff * float(r.t_exit)

    def extend_many(self, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        return np.array([self._fraction(a, b) for a, b in zip(qa, qb)])

    def extend(self, payload, qa, qb):
        return self._fraction(qa, qb), None
