"""Geometrically exact mechanics of a ring (or an open chain) of line segments.

The discrete strain energy is the one of :class:`~fingerlift.fem.ring.RingObject` (Section II of
the paper, U = (E w h / 2) * integral of (eps^2 + h^2/12 zeta^2) ds), with exact kinematics
instead of its linearization about the reference shape:

    U(x) = sum_e (E A / 2 L_e) (l_e - L_e)^2  +  sum_i (E I / 2 s_i) (phi_i - Phi_i)^2,

with l_e = |x_b - x_a| the current length of segment e (reference L_e), phi_i the current
turning angle at node i, atan2 of the cross and dot products of the directions of its two
segments (reference Phi_i), and s_i = (L_{i-1} + L_i) / 2 from the reference. E A = E w h,
E I = E w h^3 / 12. The load is dead: gravity G (N) does the work G . u, u = x - X, so the total
potential is Pi = U - G . u, and an equilibrium solves grad U = G + F with F the
reactions at held dofs (external forces on the object, N).

U is invariant under every finite rigid motion (lengths and turning angles are); its Hessian
at the reference is exactly the linear stiffness K of ``ring.py`` (the linear energy
1/2 u^T K u is what this U becomes for small u, and is invariant only to first order).

The state is the displacement u = x - X (m), so that round-off scales with u, not with x.
Equilibria come from Newton's method (full steps, then a residual line search if they fail),
started from a warm state by the tangent predictor, with load stepping (continuation: the step
towards the target is halved when Newton fails). The gradient and the sparse Hessian are
assembled by vectorized numpy from the per-element blocks, computed one contiguous vector per
component over all elements, and every entry sums its elements' terms in a fixed order (that of
an element-by-element assembly, so the floats do not depend on how the arithmetic is grouped);
the Hessian restricted to the free dofs is banded in the node order 0, n-1, 1, n-2, ...
(bandwidth 9 dofs for a ring) and solved by LAPACK's banded LU.

The ring's rest state on the table is :mod:`fingerlift.fem.exact_rest`, its states held by two
fingers on unilateral supports :mod:`fingerlift.fem.exact_grasp`; both use this module's public
interface only (:meth:`ExactRing.equilibrium_sorted` and :meth:`ExactRing.rate_sorted` for a
held set whose sorted order the caller keeps).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.linalg import lapack

from ..errors import ExactSolveError
from . import exact_kernels as kernels
from ..geometry import ROT90, polygon_is_simple

#: Newton converges when the largest residual force is below this fraction of the load scale.
FORCE_RTOL = 1e-9
#: Newton also stops when its correction moves no node by more than this fraction of the size
#: (the residual then is at its round-off floor, which for a stiff, lightly loaded chain can
#: exceed FORCE_RTOL times the load).
STEP_RTOL = 1e-12


_EYE2 = np.eye(2)
_SIGN2 = np.array([[1.0, -1.0], [-1.0, 1.0]])  # a segment's two nodes


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _theta_hessians(d: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """The Hessians of the direction angle theta(d) = atan2(d_y, d_x) of vectors d (2, m), as
    their entries (3, m): xx, xy, yy.

    grad theta = ROT90 d / |d|^2; its derivative is [[2 dx dy, dy^2 - dx^2], [dy^2 - dx^2, -2 dx dy]] / |d|^4.
    """
    dx, dy = d
    inv = 1.0 / (r2 * r2)
    H = np.empty((3, len(r2)))
    np.multiply(2.0 * dx * dy, inv, out=H[0])
    np.multiply(dy * dy - dx * dx, inv, out=H[1])
    np.negative(H[0], out=H[2])
    return H


@dataclass(eq=False)
class ExactRing:
    """The geometrically exact energy of a chain of segments (closed ring by default).

    Parameters
    ----------
    nodes : (n, 2) ndarray
        Reference node positions X (m); counter-clockwise for a ring.
    axial : float
        E A (N).
    bending : float
        E I (N m^2).
    load : (2n,) ndarray
        Dead load G (N), dof order x0, y0, x1, y1, ...
    closed : bool
        A ring (segment n-1 joins node n-1 to node 0, every node bends) or an open chain
        (segments i -> i+1 for i < n-1, bending at the interior nodes 1 .. n-2).
    """

    nodes: np.ndarray
    axial: float
    bending: float
    load: np.ndarray
    closed: bool = True
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        X = np.asarray(self.nodes, float)
        self.nodes = X
        n = len(X)
        self.load = np.asarray(self.load, float)
        if self.load.shape != (2 * n,):
            raise ValueError(f"load must have {2 * n} entries")
        i = np.arange(n if self.closed else n - 1)
        self._a, self._b = i, (i + 1) % n  # segment e runs from node a to node b
        if self.closed:
            self._p, self._i, self._q = (np.arange(n) - 1) % n, np.arange(n), (np.arange(n) + 1) % n
            self._s_in, self._s_out = (np.arange(n) - 1) % n, np.arange(n)
        else:
            j = np.arange(1, n - 1)
            self._p, self._i, self._q = j - 1, j, j + 1
            self._s_in, self._s_out = j - 1, j
        d = X[self._b] - X[self._a]
        self._D0 = d
        self._D0T = np.ascontiguousarray(d.T)
        self._size = float(np.ptp(X, axis=0).max())
        self.L = np.hypot(d[:, 0], d[:, 1])  # reference lengths (m)
        self.Phi = self._turning(self._D0T)  # reference turning angles (rad)
        self.s = 0.5 * (self.L[self._s_in] + self.L[self._s_out])  # node lengths (m)
        self.k_axial = self.axial / self.L  # N/m
        self.k_bend = self.bending / self.s  # N m
        # sparse pattern: a 4 x 4 block per segment, a 6 x 6 block per bending node
        dof = lambda nodes: np.column_stack([2 * nodes, 2 * nodes + 1])
        ds = np.hstack([dof(self._a), dof(self._b)])
        db = np.hstack([dof(self._p), dof(self._i), dof(self._q)])
        rows = np.concatenate([np.repeat(ds, 4, axis=1).ravel(), np.repeat(db, 6, axis=1).ravel()])
        cols = np.concatenate([np.tile(ds, (1, 4)).ravel(), np.tile(db, (1, 6)).ravel()])
        N = 2 * n
        key = rows * N + cols
        uniq, self._scatter = np.unique(key, return_inverse=True)
        self._rows, self._cols = uniq // N, uniq % N
        counts = np.bincount(self._rows, minlength=N)
        self._indptr = np.concatenate([[0], np.cumsum(counts)])
        self._ds, self._db = ds, db
        self._grad_dofs = np.concatenate([ds.ravel(), db.ravel()])
        # a node order in which the ring's matrices are banded: 0, n-1, 1, n-2, ... for a ring
        # (every element couples nodes at most 4 places apart), the natural one for a chain
        if self.closed:
            k = np.arange(n)
            place = np.where(k <= n // 2, 2 * k, 2 * (n - k) - 1)
        else:
            place = np.arange(n)
        self._dof_place = np.column_stack([2 * place, 2 * place + 1]).ravel()  # dof -> banded position
        self._plans()
        # the compiled kernels' arguments (fingerlift.fem.exact_kernels)
        ints = lambda a: np.ascontiguousarray(a, dtype=np.int64)
        flts = lambda a: np.ascontiguousarray(a, dtype=float)
        self._kern = (ints(self._a), ints(self._b), ints(self._p), ints(self._i), ints(self._q), ints(self._s_in),
                      ints(self._s_out), flts(self._D0T), flts(self.Phi), flts(self.L), flts(self.k_axial),
                      flts(self.k_bend))
        self._kern_scatter = ints(self._scatter)

    def _plans(self) -> None:
        """Where every term of the gradient and of the Hessian sits in the arrays that compute them.

        The terms are computed components first (one contiguous vector per component over all
        elements: :meth:`_gradient`, :meth:`_block_values`), then gathered into the element order
        of the sparse pattern (segments first, then bending nodes; in each element's block row by
        row) and summed per entry by ``np.bincount`` over ``_grad_dofs`` and ``_scatter``, which
        adds them in that order: every entry is the same floating-point number as in an assembly
        element by element. ``_grad_where[k]`` and ``_hess_where[k]`` are the places of term k.
        """
        ms, mb = len(self._a), len(self._p)
        # gradient terms, V = [-f_x, -f_y, f_x, f_y (ms each), g1_x, g1_y, mid_x, mid_y, g2_x, g2_y (mb each)]
        seg = np.arange(4)[None, :] * ms + np.arange(ms)[:, None]  # segment e's [-f, f] terms
        bend = 4 * ms + np.arange(6)[None, :] * mb + np.arange(mb)[:, None]  # node j's [g1, mid, g2]
        where = np.concatenate([seg.ravel(), bend.ravel()])
        self._grad_where = where
        # Hessian terms, V = [Ks (2, 2, ms), -Ks (2, 2, ms), B (6, 6, mb)]: the stretching block of
        # segment e is SIGN2[alpha, beta] Ks_e on its nodes alpha, beta (a sign flip is exact)
        e, al, i, be, j = np.meshgrid(np.arange(ms), *(np.arange(2),) * 4, indexing="ij")
        ks = (i * 2 + j) * ms + e
        s_where = np.where(_SIGN2[al, be] > 0, ks, 4 * ms + ks).reshape(-1)
        k, r, c = np.meshgrid(np.arange(mb), np.arange(6), np.arange(6), indexing="ij")
        where = np.concatenate([s_where, (8 * ms + (r * 6 + c) * mb + k).reshape(-1)])
        self._hess_where = where
        # the bending blocks' d^2 phi terms: for each entry (r, c) of the 6 x 6 block ((p, i, q) x
        # (x, y)) its row of [0, mH1, mH2, mH2 - mH1, -mH1, -mH2] (each three rows: xx, xy, yy)
        sub = np.array([[1, 2], [2, 3]])  # (x, y) x (x, y) -> xx, xy, yy
        table = [[9, 0, None], [0, 6, 12], [None, 12, 3]]  # -mH1, mH1, 0 / mH1, mH2 - mH1, -mH2 / 0, -mH2, mH2
        rows = np.zeros(36, np.intp)
        for r in range(6):
            for c in range(6):
                pick = table[r // 2][c // 2]
                if pick is not None:
                    rows[6 * r + c] = pick + sub[r % 2, c % 2]
        self._corr_rows = rows

    @classmethod
    def from_object(cls, obj) -> ExactRing:
        """The exact ring of a :class:`~fingerlift.ring.RingObject` (its E A, E I and gravity G)."""
        return cls(obj.nodes, obj.axial_stiffness, obj.bending_stiffness, obj.gravity())

    # -- kinematics ------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.nodes)

    @property
    def weight(self) -> float:
        """The load's scale |sum G_y| (N), or its largest entry if the load has no net y part
        (kept for the load array it was computed from: the load is not changed after construction)."""
        hit = self.__dict__.get("_weight_of_load")
        if hit is None or hit[0] is not self.load:
            w = abs(float(self.load[1::2].sum()))
            hit = self._weight_of_load = (self.load, w if w > 0 else float(np.abs(self.load).max(initial=0.0)))
        return hit[1]

    @property
    def size(self) -> float:
        """Largest extent of the reference shape (m)."""
        return self._size

    def _turning(self, d: np.ndarray) -> np.ndarray:
        """Turning angles (rad) at the bending nodes from the segment vectors d (2, ms), components first."""
        d1, d2 = self._incoming(d), self._outgoing(d)
        cross, dot = d1 * d2[::-1], d1 * d2  # (x1 y2, y1 x2), (x1 x2, y1 y2)
        return np.arctan2(cross[0] - cross[1], dot[0] + dot[1])

    def _incoming(self, a: np.ndarray) -> np.ndarray:
        """a[..., s_in]: a segment quantity (last axis) at every bending node's incoming segment."""
        if self.closed:  # s_in = i - 1 (mod n)
            return np.concatenate((a[..., -1:], a[..., :-1]), axis=-1)
        return a[..., :-1]  # s_in = j - 1, j = 1 .. n - 2

    def _outgoing(self, a: np.ndarray) -> np.ndarray:
        """a[..., s_out]: the same at every bending node's outgoing segment."""
        return a if self.closed else a[..., 1:]  # s_out = i (ring), j (chain)

    def _segment_ends(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a[a_e], a[b_e]): a node quantity at every segment's first and second node."""
        if self.closed:  # b = a + 1 (mod n)
            return a, np.concatenate((a[1:], a[:1]))
        return a[:-1], a[1:]

    def _kinematics(self, u: np.ndarray):
        return self._state(u)[0]

    def _state(self, u: np.ndarray):
        """(kinematics, memo) at u: the memo keeps what is derived at u (the direction rates, the
        gradient) while u is the last state asked for (Newton asks for several things at one u)."""
        u = np.asarray(u, float).reshape(-1, 2)
        last = self._cache.get("kinematics")
        if last is not None and last[0].shape == u.shape and (last[0] == u).all():
            return last[1], last[2]
        out = self._kinematics_of(u)
        memo = {}
        self._cache["kinematics"] = (u.copy(), out, memo)
        return out, memo

    def _kinematics_of(self, u: np.ndarray):
        """(u, d, r2, l, dphi): the segment vectors d (2, ms; components first), |d|^2, the
        lengths and the turning angles' changes at displacements u (n, 2)."""
        ua, ub = self._segment_ends(u)
        d = self._D0T + (ub - ua).T  # from displacements: round-off relative to u, not to x
        sq = d * d
        r2 = sq[0] + sq[1]
        length = np.sqrt(r2)
        dphi = _wrap(self._turning(d) - self.Phi)
        return u, d, r2, length, dphi

    @staticmethod
    def _direction_rates(kin, memo) -> np.ndarray:
        """grad theta of every segment (2, ms; 1/m, components first): ROT90 d / |d|^2 (once per state)."""
        g = memo.get("g")
        if g is None:
            _, d, r2, _, _ = kin
            g = np.empty_like(d)
            np.negative(d[1], out=g[0])
            g[1] = d[0]
            g /= r2
            memo["g"] = g
        return g

    def lengths(self, u) -> np.ndarray:
        """Current segment lengths l_e (m) at displacements u."""
        return self._kinematics(u)[3]

    def turning_angles(self, u) -> np.ndarray:
        """Current turning angles phi_i (rad) at the bending nodes."""
        return _wrap(self._kinematics(u)[4] + self.Phi)

    # -- energy ----------------------------------------------------------------------
    def energy(self, u) -> float:
        """Strain energy U (J) at nodal displacements u ((n, 2) or (2n,), m; positions X + u)."""
        if kernels.ENABLED:
            a, b, _, _, _, s_in, s_out, D0T, Phi, L, ka, kb = self._kern
            return float(kernels.get().energy(self._flat(u), a, b, s_in, s_out, D0T, Phi, L, ka, kb))
        _, _, _, length, dphi = self._kinematics(u)
        return float(0.5 * (self.k_axial @ (length - self.L) ** 2) + 0.5 * (self.k_bend @ dphi**2))

    def potential(self, u, load: np.ndarray | None = None) -> float:
        """Total potential Pi = U - G . u (J) under the dead load G (or ``load``)."""
        G = self.load if load is None else load
        return self.energy(u) - float(G @ np.ravel(u))

    def gradient(self, u) -> np.ndarray:
        """grad U (2n,, N) at displacements u: the internal forces at every dof."""
        return self._gradient(u).copy()

    def _gradient(self, u) -> np.ndarray:
        """:meth:`gradient`, computed once per state (read only: it is kept for the next call)."""
        if kernels.ENABLED:
            grad = kernels.get().gradient(self._flat(u), *self._kern)
            grad.flags.writeable = False
            return grad
        kin, memo = self._state(u)
        grad = memo.get("gradient")
        if grad is None:
            _, d, _, length, dphi = kin
            ms, mb = len(length), len(dphi)
            V = np.empty(4 * ms + 6 * mb)
            f = V[2 * ms:4 * ms].reshape(2, ms)
            np.multiply(self.k_axial * (1.0 - self.L / length), d, out=f)  # tension times tangent
            np.negative(V[2 * ms:4 * ms], out=V[:2 * ms])
            g = self._direction_rates(kin, memo)  # grad theta of every segment
            m = self.k_bend * dphi
            b = V[4 * ms:].reshape(3, 2, mb)
            np.multiply(self._incoming(g), m, out=b[0])
            np.multiply(self._outgoing(g), m, out=b[2])
            np.negative(b[0], out=b[1])
            b[1] -= b[2]  # -g1 - g2
            grad = memo["gradient"] = np.bincount(self._grad_dofs, V.take(self._grad_where), 2 * self.n)
            grad.flags.writeable = False
        return grad

    def _block_values(self, u) -> np.ndarray:
        """The entries of every element's Hessian block: [Ks, -Ks, B] (see :meth:`_plans`),
        components first.

        Stretching: (E A / L_e) [t t^T + (1 - L_e / l_e)(I - t t^T)] = Ks_e on the pattern
        [[1, -1], [-1, 1]] of the segment's two nodes. Bending: (E I / s_i) (b b^T + dphi
        d^2 phi) with b = d phi / d(x_p, x_i, x_q) and phi = theta(d_2) - theta(d_1), so
        d^2 phi has the blocks [[-H1, H1, 0], [H1, H2 - H1, -H2], [0, -H2, H2]] (H1, H2 the
        Hessians of the incoming and outgoing directions' angles).
        """
        kin, memo = self._state(u)
        _, d, r2, length, dphi = kin
        ms, mb = len(length), len(dphi)
        V = np.empty(8 * ms + 36 * mb)
        c = 1.0 - self.L / length
        Ks = V[:4 * ms].reshape(2, 2, ms)
        np.multiply(d[:, None, :], d[None, :, :], out=Ks)
        Ks /= r2
        Ks *= 1.0 - c  # (1 - c) t t^T
        Ks[0, 0] += c
        Ks[1, 1] += c
        Ks *= self.k_axial
        np.negative(V[:4 * ms], out=V[4 * ms:8 * ms])
        g = self._direction_rates(kin, memo)
        g1, g2 = self._incoming(g), self._outgoing(g)
        b = np.concatenate([g1, -g1 - g2, g2])  # d phi / d (x_p, x_i, x_q), (6, mb)
        kb, m = self.k_bend, self.k_bend * dphi
        B = V[8 * ms:].reshape(36, mb)
        np.multiply((kb * b)[:, None, :], b[None, :, :], out=B.reshape(6, 6, mb))
        H = _theta_hessians(d, r2)  # (3, ms): H_xx, H_xy, H_yy of every segment's angle
        mH1 = m * self._incoming(H)
        mH2 = m * self._outgoing(H)
        terms = np.concatenate([np.zeros((1, mb)), mH1, mH2, mH2 - mH1, -mH1, -mH2])
        B += terms.take(self._corr_rows, axis=0)  # b - x is b + (-x), bit for bit
        return V

    def hessian(self, u) -> sp.csr_matrix:
        """The tangent stiffness d^2 U / du^2 (2n x 2n, N/m) at displacements u, sparse CSR."""
        N = 2 * self.n
        return sp.csr_matrix((self._hessian_data(u), self._cols, self._indptr), shape=(N, N))

    def _hessian_data(self, u) -> np.ndarray:
        """The Hessian's entries on its sparse pattern (rows ``_rows``, columns ``_cols``)."""
        if kernels.ENABLED:
            return kernels.get().hessian_data(self._flat(u), *self._kern, self._kern_scatter, len(self._rows))
        return np.bincount(self._scatter, self._block_values(u).take(self._hess_where), len(self._rows))

    # -- equilibria ------------------------------------------------------------------
    def _free_pattern(self, fixed: np.ndarray):
        """The Hessian restricted to the dofs not in ``fixed``, as a banded matrix: the free dofs,
        the entries of the sparse pattern that land in the band, their flat places in LAPACK's
        general band storage, the bandwidth, the same for the upper form; and for the products
        with a motion of the held dofs only (:meth:`_held_product`): the entries in held columns
        and free rows with their free rows' places, and the entries in held rows with their rows'
        places in ``fixed`` (cached per set of held dofs)."""
        key = fixed.tobytes()
        hit = self._cache.get(key)
        if hit is None:
            N = 2 * self.n
            mask = np.ones(N, bool)
            mask[fixed] = False
            free = np.flatnonzero(mask)
            order = free[np.argsort(self._dof_place[free], kind="stable")]  # free dofs in banded order
            pos = np.full(N, -1)
            pos[order] = np.arange(len(order))
            keep = np.flatnonzero(mask[self._rows] & mask[self._cols])
            i, j = pos[self._rows[keep]], pos[self._cols[keep]]
            w = int(np.abs(i - j).max()) if len(keep) else 0
            m = len(free)
            # ab[2 w + i - j, j] = A[i, j] (general band, l = u = w, w more rows for the LU's fill),
            # as a flat place in Fortran order
            flat_f = j * (3 * w + 1) + 2 * w + i - j
            upper = i <= j
            flat_u = (w + i[upper] - j[upper]) * m + j[upper]  # the upper form, for eig_banded
            held = ~mask
            cols_held = np.flatnonzero(held[self._cols] & mask[self._rows])
            at_free = np.cumsum(mask) - 1  # dof -> its place among the free dofs
            at_held = np.full(N, -1)
            at_held[fixed] = np.arange(len(fixed))
            rows_held = np.flatnonzero(held[self._rows])
            hit = (free, order, pos[free], keep, flat_f, w, keep[upper], flat_u,
                   cols_held, at_free[self._rows[cols_held]], self._cols[cols_held],
                   rows_held, at_held[self._rows[rows_held]], self._cols[rows_held])
            if len(self._cache) > 32:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def _factor(self, u, fixed: np.ndarray):
        """The tangent stiffness at u (its entries on the sparse pattern) and the LU factors
        (LAPACK gbtrf) of its band on the free dofs: (H, factors). Raises ExactSolveError when
        the band is singular. The compiled path (:mod:`fingerlift.fem.exact_kernels`) factors by
        banded Cholesky where the band is positive definite, else by the same LU."""
        H = self._hessian_data(u)
        free, _, place, keep, flat, w = self._free_pattern(fixed)[:6]
        if kernels.ENABLED:
            c, ab, piv, chol, info = kernels.get().tangent_factor(H, keep, flat, w, len(free))
            if info != 0:
                raise ExactSolveError("singular tangent stiffness")
            factors = ("compiled", c, ab, piv, chol, w, place)
            self._cache["factor"] = (fixed.tobytes(), H, factors)
            return H, factors
        ab = np.zeros((3 * w + 1, len(free)), order="F")  # w extra rows for the pivoting's fill
        ab.ravel(order="F")[flat] = H.take(keep)  # ab[2 w + i - j, j] = A[i, j]; Fortran order: no copy
        lu, piv, info = lapack.dgbtrf(ab, w, w, overwrite_ab=True)
        if info != 0:
            raise ExactSolveError("singular tangent stiffness")
        self._cache["factor"] = (fixed.tobytes(), H, (lu, piv, w, place))  # for the next prediction
        return H, (lu, piv, w, place)

    def _product_rows(self, H: np.ndarray, fixed: np.ndarray, dv: np.ndarray, rows: str) -> np.ndarray:
        """Rows of the product H dv (H the Hessian's entries on the sparse pattern, dv (2n,)):
        the free rows (``rows="free"``, in the free dofs' order) of a dv that is zero on the free
        dofs, or the held rows (``"held"``, in the order of the sorted ``fixed``) of any dv.

        Each row's terms are summed in the pattern's order, as ``np.bincount(rows, H * dv[cols])``
        over the whole pattern sums them; the terms left out, H_ij * 0 in free rows, change no sum
        that starts at 0 (H finite).
        """
        pattern = self._free_pattern(fixed)
        if rows == "free":
            entries, at, cols, size = pattern[8], pattern[9], pattern[10], len(pattern[0])
        else:
            entries, at, cols, size = pattern[11], pattern[12], pattern[13], len(fixed)
        return np.bincount(at, H.take(entries) * dv.take(cols), size)

    @staticmethod
    def _solve(factors, rhs: np.ndarray) -> np.ndarray:
        """H_ff^{-1} rhs (rhs in the free dofs' order) from :meth:`_factor`'s factors."""
        if isinstance(factors[0], str):  # the compiled kernels' factors
            return kernels.get().tangent_solve(*factors[1:], np.ascontiguousarray(rhs, float))
        lu, piv, w, place = factors
        b = np.empty_like(rhs)
        b[place] = rhs
        y, _ = lapack.dgbtrs(lu, w, w, b, piv)
        return y[place]

    def equilibrium(self, u0, fixed, values, *, load: np.ndarray | None = None, load0: np.ndarray | None = None,
                    tol: float = FORCE_RTOL, max_iterations: int = 40, max_halvings: int = 12,
                    max_steps: int = 2000):
        """Equilibrium grad U = G + F with u[fixed] = values, from the equilibrium u0.

        Continuation from u0 (an equilibrium for its own values of the fixed dofs and for the
        load ``load0``, the same load by default) to ``values`` and ``load``, both ramped
        linearly in one continuation parameter: each step predicts by the tangent
        (the linearization at the last equilibrium: H_ff du_f = -H_fc du_c), then corrects by
        Newton's method with a backtracking line search on the residual norm. A step that does
        not converge is halved, up to ``max_halvings`` times in a row.

        Parameters
        ----------
        u0 : (n, 2) or (2n,) ndarray
            Start displacements (m), in equilibrium for u0[fixed] (or near it).
        fixed : int array
            Held dofs.
        values : array
            Their target displacements (m).
        load : (2n,) ndarray, optional
            Dead load (N); the object's G by default.
        load0 : (2n,) ndarray, optional
            The load u0 is in equilibrium with (load stepping from it); ``load`` by default.
        tol : float
            Convergence: max |grad Pi| over the free dofs below ``tol`` times the load scale.

        Returns
        -------
        u : (2n,) ndarray
            Equilibrium displacements (m).
        reactions : (len(fixed),) ndarray
            External forces at the held dofs (N): grad U - G there.
        info : dict
            ``newton`` (total iterations), ``steps`` (continuation steps), ``residual`` (N).

        Raises
        ------
        ExactSolveError
            When a step cannot be completed after ``max_halvings`` halvings.
        """
        G = self.load if load is None else np.asarray(load, float)
        G0 = G if load0 is None else np.asarray(load0, float)
        fixed = np.asarray(fixed, dtype=np.intp)
        order = np.argsort(fixed)
        back = np.empty_like(order)
        back[order] = np.arange(len(order))
        x, reactions, info = self.equilibrium_sorted(u0, fixed[order], np.asarray(values, float)[order], G, G0, tol,
                                                     max_iterations, max_halvings, max_steps)
        return x, reactions[back], info

    def _load_scale(self, G: np.ndarray) -> float:
        """Newton's force scale for the load G (N): max(sum |G|, weight, 1e-300), kept for the
        ring's own load (which is not changed after construction)."""
        if G is self.load:
            hit = self.__dict__.get("_scale_of_load")
            if hit is None or hit[0] is not G:
                hit = self._scale_of_load = (G, max(float(np.abs(G).sum()), self.weight, 1e-300))
            return hit[1]
        return max(float(np.abs(G).sum()), self.weight, 1e-300)

    def equilibrium_sorted(self, u0, fixed, values, G, G0, tol, max_iterations, max_halvings, max_steps):
        """:meth:`equilibrium` with the held dofs already sorted: no sorting, no defaults.

        For a caller that holds the same dofs many times (a grasp's contact set) and keeps their
        sorted order once, instead of :meth:`equilibrium`'s argsort on every call; the floats are
        those of :meth:`equilibrium`.

        Parameters
        ----------
        u0 : (n, 2) or (2n,) ndarray
            Start displacements (m), in equilibrium for u0[fixed] under ``G0`` (or near it).
        fixed : (k,) intp ndarray
            Held dofs, sorted ascending, no repeats.
        values : (k,) ndarray
            Their target displacements (m), in the order of ``fixed``.
        G : (2n,) ndarray
            Target dead load (N), for example the ring's ``load``.
        G0 : (2n,) ndarray
            The load u0 is in equilibrium with (N); ``G`` itself for no load stepping.
        tol : float
            Convergence: max |grad Pi| over the free dofs below ``tol`` times the load scale
            (dimensionless; :data:`FORCE_RTOL` is :meth:`equilibrium`'s default).
        max_iterations, max_halvings, max_steps : int
            Newton iterations per step, halvings of a step in a row, continuation steps
            (:meth:`equilibrium`'s defaults: 40, 12, 2000).

        Returns
        -------
        u : (2n,) ndarray
            Equilibrium displacements (m).
        reactions : (k,) ndarray
            External forces at the held dofs (N), in the order of ``fixed``.
        info : dict
            ``newton`` (total iterations), ``steps`` (continuation steps), ``residual`` (N).

        Raises
        ------
        ExactSolveError
            When a step cannot be completed after ``max_halvings`` halvings, or after
            ``max_steps`` steps.
        """
        ftol = tol * self._load_scale(G)
        x = np.asarray(u0, float).ravel().copy()
        if kernels.ENABLED:
            got = self._continue_compiled(x, fixed, values, G, G0, ftol, max_iterations, max_halvings, max_steps)
            if got is not None:
                x, info = got
                return x, self._gradient(x)[fixed] - G[fixed], info
        start = x[fixed].copy()
        done, step, info = 0.0, 1.0, {"newton": 0, "steps": 0, "residual": np.nan}
        halvings = 0
        while done < 1.0:
            if info["steps"] >= max_steps:
                raise ExactSolveError(f"no equilibrium found in {max_steps} continuation steps "
                                      f"({100 * done:.3g} % of the way)")
            step = min(step, 1.0 - done)
            target = start + (done + step) * (values - start)
            G_step = G0 + (done + step) * (G - G0)
            try:
                x_new, res, its = self._newton(x, fixed, target, G_step, ftol, max_iterations, step * (G - G0))
            except ExactSolveError:
                halvings += 1
                if halvings > max_halvings:
                    raise ExactSolveError(
                        f"no equilibrium found: Newton failed {halvings} times in a row at "
                        f"{100 * done:.3g} % of the continuation to the prescribed positions and load (step {step:.3g})") from None
                step *= 0.5
                continue
            info["newton"] += its
            info["steps"] += 1
            info["residual"] = res
            x, done = x_new, done + step
            if halvings == 0:
                step *= 2.0
            halvings = 0
        return x, self._gradient(x)[fixed] - G[fixed], info

    def _continue_compiled(self, x, fixed, values, G, G0, ftol, max_iterations, max_halvings, max_steps):
        """The continuation loop of :meth:`equilibrium` in one compiled call
        (:func:`fingerlift.fem.exact_kernels_jit.continuation`: the same steps, predictions, Newton
        iterations and halvings, the same floats); (x, info), or None when the cached tangent is
        the NumPy path's (the Python loop then runs). Raises ExactSolveError as the loop does."""
        pat = self._free_pattern(fixed)  # as the loop's first _newton does (it may clear the caches)
        last = self._cache.get("factor")
        has = last is not None and last[0] == fixed.tobytes()
        if has and not isinstance(last[2][0], str):
            return None
        jit = kernels.get()
        free, place, keep, flat, w = pat[0], pat[2], pat[3], pat[4], pat[5]
        if has:
            H0, (_, c0, ab0, piv0, chol0, _, _) = last[1], last[2]
        else:
            H0, c0, ab0, piv0, chol0 = np.zeros(0), np.zeros((0, w + 1)), np.zeros(0), np.zeros(0, np.int64), False
        out = jit.continuation(x, fixed, np.ascontiguousarray(values, float), np.ascontiguousarray(G, float),
                               np.ascontiguousarray(G0, float), float(ftol), int(max_iterations), int(max_halvings),
                               int(max_steps), STEP_RTOL * self.size, free, *self._kern, self._kern_scatter,
                               len(self._rows), keep, flat, w, place, *pat[8:11], bool(has), H0, c0, ab0, piv0,
                               bool(chol0))
        x, status, newton, steps, residual, done, step, halvings, factored, H, c, ab, piv, chol = out
        if factored:  # the last tangent, for the next prediction (as _factor and _iterate keep it)
            self._cache["factor"] = (fixed.tobytes(), H, ("compiled", c, ab, piv, chol, w, place))
        if status == jit.TOO_MANY_STEPS:
            raise ExactSolveError(f"no equilibrium found in {max_steps} continuation steps "
                                  f"({100 * done:.3g} % of the way)")
        if status == jit.TOO_MANY_HALVINGS:
            raise ExactSolveError(
                f"no equilibrium found: Newton failed {halvings} times in a row at "
                f"{100 * done:.3g} % of the continuation to the prescribed positions and load (step {step:.3g})")
        return x, {"newton": int(newton), "steps": int(steps), "residual": float(residual)}

    def _newton(self, u, fixed, target, G, ftol, max_iterations, dG=None):
        """One continuation step from the equilibrium u to u[fixed] = target.

        A tangent predicts (H_ff du_f = dG_f - H_fc du_c, dG the load's increment; the tangent
        of the last Newton iteration for the same held dofs, near u, else the one at u), then
        Newton corrects with a fresh tangent every iteration: plain full steps first and, if
        they do not converge, again from the prediction with a backtracking line search on the
        residual norm. Returns (u, residual, iterations).
        """
        u = u.copy()
        free = self._free_pattern(fixed)[0]
        dc = target - u[fixed]
        moves, loads = bool(np.any(dc)), dG is not None and bool(np.any(dG))
        if moves or loads:
            last = self._cache.get("factor")
            try:
                H, factors = last[1:] if last is not None and last[0] == fixed.tobytes() else self._factor(u, fixed)
            except ExactSolveError:  # singular tangent: no prediction
                factors = None
            if factors is not None and isinstance(factors[0], str):  # the compiled kernels' factors
                pat = self._free_pattern(fixed)
                u = kernels.get().predict(u, fixed, np.ascontiguousarray(target, float),
                                          np.ascontiguousarray(dG[free], float) if loads else np.zeros(0), moves, loads,
                                          free, H, *factors[1:], *pat[8:11])
            elif factors is not None:
                rhs = np.zeros(len(free))
                if moves:
                    dfull = np.zeros_like(u)
                    dfull[fixed] = dc
                    rhs -= self._product_rows(H, fixed, dfull, "free")
                if loads:
                    rhs += dG[free]
                u[free] += self._solve(factors, rhs)
        u[fixed] = target
        try:
            return self._iterate(u, fixed, G, ftol, min(max_iterations, 12), False)
        except ExactSolveError:
            return self._iterate(u, fixed, G, ftol, max_iterations, True)

    def _iterate(self, u, fixed, G, ftol, max_iterations, search):
        if kernels.ENABLED:
            return self._iterate_compiled(u, fixed, G, ftol, max_iterations, search)
        free = self._free_pattern(fixed)[0]
        G_free = G[free]
        r = self._gradient(u)[free] - G_free
        norm = float(np.abs(r).max()) if len(r) else 0.0
        first = norm
        for it in range(max_iterations):
            if norm <= ftol:
                return u, norm, it
            if not np.isfinite(norm) or norm > 1e6 * max(first, ftol):
                break
            du = self._solve(self._factor(u, fixed)[1], -r)
            if not np.all(np.isfinite(du)):
                break
            if np.abs(du).max() <= STEP_RTOL * self.size:  # converged to round-off
                u = u.copy()
                u[free] += du
                return u, float(np.abs(self._gradient(u)[free] - G_free).max()), it + 1
            alpha, r2 = 1.0, float(r @ r) if search else 0.0
            while True:
                trial = u.copy()
                trial[free] += alpha * du
                r_new = self._gradient(trial)[free] - G_free
                if not search or float(r_new @ r_new) <= (1.0 - 1e-4 * alpha) ** 2 * r2:
                    break
                alpha *= 0.5
                if alpha < 1.0 / 1024:
                    raise ExactSolveError(f"Newton's line search stalled (residual {norm:.3g} N)")
            u, r = trial, r_new
            norm = float(np.abs(r).max())
        if norm <= ftol:
            return u, norm, max_iterations
        raise ExactSolveError(f"Newton did not converge (residual {norm:.3g} N)")

    def _iterate_compiled(self, u, fixed, G, ftol, max_iterations, search):
        """:meth:`_iterate` by the compiled kernel (:func:`fingerlift.fem.exact_kernels_jit.iterate`)."""
        free, _, place, keep, flat, w = self._free_pattern(fixed)[:6]
        jit = kernels.get()
        out = jit.iterate(self._flat(u), free, np.ascontiguousarray(G[free], float), float(ftol), int(max_iterations),
                              bool(search), STEP_RTOL * self.size, *self._kern, self._kern_scatter, len(self._rows),
                              keep, flat, w, place)
        u, norm, its, status, H, c, ab, piv, chol, factored = out
        if factored:  # the last tangent, for the next prediction (as _factor keeps it)
            self._cache["factor"] = (fixed.tobytes(), H, ("compiled", c, ab, piv, chol, w, place))
        if status == jit.CONVERGED:
            return u, norm, its
        if status == jit.SINGULAR:
            raise ExactSolveError("singular tangent stiffness")
        if status == jit.STALLED:
            raise ExactSolveError(f"Newton's line search stalled (residual {norm:.3g} N)")
        raise ExactSolveError(f"Newton did not converge (residual {norm:.3g} N)")

    @staticmethod
    def _flat(u) -> np.ndarray:
        """u as a contiguous float vector (2n,) for the kernels."""
        return np.ascontiguousarray(np.asarray(u, float).ravel())

    def rate(self, u, fixed, dvalues) -> tuple[np.ndarray, np.ndarray]:
        """The tangent of the equilibrium path at the equilibrium u: the rate du (2n,) when the held
        dofs ``fixed`` move at rates ``dvalues`` (the load held), and the rates of their reactions.

        Differentiating grad U(u) - G = F (F zero on the free dofs) gives H_ff du_f = -H_fc du_c
        and dF_c = H_cf du_f + H_cc du_c, H the tangent stiffness at u (the predictor of
        :meth:`equilibrium`).

        Returns
        -------
        du : (2n,) ndarray
            Displacement rate (m per unit of the path parameter).
        dreactions : (len(fixed),) ndarray
            Reaction rates (N per unit), in the order of ``fixed``.
        """
        u = np.asarray(u, float).ravel()
        fixed = np.asarray(fixed, dtype=np.intp)
        order = np.argsort(fixed)
        back = np.empty_like(order)
        back[order] = np.arange(len(order))
        du, dR = self.rate_sorted(u, fixed[order], np.asarray(dvalues, float)[order])
        return du, dR[back]

    def rate_sorted(self, u, fs, dvalues) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`rate` with the held dofs already sorted (no sorting; the floats of :meth:`rate`).

        Parameters
        ----------
        u : (n, 2) or (2n,) ndarray
            An equilibrium's displacements (m).
        fs : (k,) intp ndarray
            Held dofs, sorted ascending, no repeats.
        dvalues : (k,) ndarray
            Their rates (m per unit of the path parameter), in the order of ``fs``.

        Returns
        -------
        du : (2n,) ndarray
            Displacement rate (m per unit of the path parameter).
        dreactions : (k,) ndarray
            Reaction rates (N per unit), in the order of ``fs``.

        Raises
        ------
        ExactSolveError
            When the tangent stiffness restricted to the free dofs is singular.
        """
        u = np.asarray(u, float).ravel()
        if kernels.ENABLED:  # the same in one compiled call
            pat = self._free_pattern(fs)
            du, dR, H, c, ab, piv, chol, info = kernels.get().held_rate(
                self._flat(u), fs, np.ascontiguousarray(dvalues), pat[0], *self._kern,
                self._kern_scatter, len(self._rows), pat[3], pat[4], pat[5], pat[2], *pat[8:14])
            if info != 0:
                raise ExactSolveError("singular tangent stiffness")
            self._cache["factor"] = (fs.tobytes(), H, ("compiled", c, ab, piv, chol, pat[5], pat[2]))
            return du, dR
        H, factors = self._factor(u, fs)
        free = self._free_pattern(fs)[0]
        du = np.zeros_like(u)
        du[fs] = dvalues
        rhs = -self._product_rows(H, fs, du, "free")
        du[free] = self._solve(factors, rhs)
        dR = np.empty_like(u)
        dR[fs] = self._product_rows(H, fs, du, "held")
        return du, dR[fs]

    def tangent_eigenvalues(self, u, fixed, k: int | None = None) -> np.ndarray:
        """The ``k`` lowest (all by default) eigenvalues (N/m, ascending) of the tangent stiffness
        at u restricted to the dofs not in ``fixed`` (symmetric band eigensolver)."""
        fixed = np.asarray(fixed, dtype=np.intp)
        H = self.hessian(u)
        free, _, _, _, _, w, keep_u, flat_u = self._free_pattern(fixed)[:8]
        ab = np.zeros((w + 1, len(free)))
        ab.flat[flat_u] = H.data[keep_u]
        if k is None:
            return la.eig_banded(ab, eigvals_only=True, check_finite=False)
        return la.eig_banded(ab, eigvals_only=True, select="i", select_range=(0, k - 1), check_finite=False)

    def normals(self, u, nodes) -> np.ndarray:
        """Inward normals (m, unnormalized) at ``nodes``: ROT90 of next minus previous neighbour
        in the current configuration (eq. 15's definition)."""
        u = np.asarray(u, float).reshape(-1, 2)
        nodes = np.asarray(nodes)
        n = self.n
        nxt, prv = (nodes + 1) % n, (nodes - 1) % n
        # the positions X + u of the two neighbours only (the same sums as of the whole ring)
        return ((self.nodes[nxt] + u[nxt]) - (self.nodes[prv] + u[prv])) @ ROT90.T

    def self_intersecting(self, u) -> bool:
        """Whether the ring at displacements u crosses or touches itself."""
        return not polygon_is_simple(self.nodes + np.asarray(u, float).reshape(-1, 2))
