"""Static equilibrium K u = F + G: rigid-body modes, constrained solves and the
reduced stiffness (Section II, equations (1)-(4)).

Everything here works on any FEM object with a sparse stiffness K (2n x 2n) that has the
three rigid-body null vectors, and a gravity load G. Forces are external forces on the
object (N); displacements are in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack


def rigid_modes(nodes: np.ndarray) -> np.ndarray:
    """The three rigid-body displacements (2n x 3): x-translation, y-translation, rotation.

    Columns are orthonormal; the rotation is about the centroid of the nodes.
    """
    n = len(nodes)
    c = nodes - nodes.mean(axis=0)
    V = np.zeros((2 * n, 3))
    V[0::2, 0] = 1.0
    V[1::2, 1] = 1.0
    V[0::2, 2] = -c[:, 1]
    V[1::2, 2] = c[:, 0]
    return V / np.linalg.norm(V, axis=0)


def complement_dofs(n_dofs: int, dofs: np.ndarray) -> np.ndarray:
    """The dofs 0 .. n_dofs - 1 that are not in ``dofs``, ascending."""
    mask = np.ones(n_dofs, bool)
    mask[dofs] = False
    return np.flatnonzero(mask)


@dataclass
class Condensation:
    """Static condensation of K u = F + G onto prescribed dofs c (the contact dofs).

    With every other dof i load-free, u_i = K_ii^{-1} (G_i - K_ic u_c) and the contact
    forces are

        F_c = C u_c + F_0,   C = K_cc - K_ci K_ii^{-1} K_ic,   F_0 = K_ci K_ii^{-1} G_i - G_c,

    which is equation (3) of the paper without its eigen-decomposition. K_ii is factorized
    once (sparse LU); it is regular as soon as the contact dofs pin the three rigid-body
    modes.

    Attributes
    ----------
    dofs : (m,) int array
        The contact dofs c.
    C : (m, m) ndarray
        Reduced stiffness (N/m), symmetric positive semi-definite; the rigid-body modes
        restricted to c are its null vectors (Lemma 1: rank 3 for a ring's six contact dofs).
    F0 : (m,) ndarray
        Contact forces (N) when every contact dof is at zero displacement.
    """

    dofs: np.ndarray
    free: np.ndarray
    C: np.ndarray
    F0: np.ndarray
    X: np.ndarray  # K_ii^{-1} K_ic, (n_free, m)
    g: np.ndarray  # K_ii^{-1} G_i, (n_free,)
    n_dofs: int

    @classmethod
    def of(cls, K: sp.spmatrix, G: np.ndarray, dofs) -> "Condensation":
        K = sp.csr_matrix(K)
        dofs = np.asarray(dofs, dtype=int)
        free = complement_dofs(K.shape[0], dofs)
        K_if = K[free]
        lu = spla.splu(K_if[:, free].tocsc())
        K_ic = K_if[:, dofs].tocsc()  # sparse: only the contacts' neighbours couple to them
        X = lu.solve(K_ic.toarray())
        g = lu.solve(G[free])
        K_cc = K[dofs][:, dofs].toarray()
        C = K_cc - np.asarray(K_ic.T @ X)
        C = 0.5 * (C + C.T)
        F0 = K_ic.T @ g - G[dofs]
        return cls(dofs, free, C, F0, X, g, K.shape[0])

    def forces(self, u_c: np.ndarray) -> np.ndarray:
        """Contact forces F_c (N) for contact displacements u_c (m); batched over leading axes."""
        return u_c @ self.C.T + self.F0

    def displacement(self, u_c: np.ndarray) -> np.ndarray:
        """Full displacement u (2n,) in equilibrium with the contact displacements u_c."""
        u = np.empty(self.n_dofs)
        u[self.dofs] = u_c
        u[self.free] = self.g - self.X @ u_c
        return u

    def response(self) -> np.ndarray:
        """du/du_c (2n x m): how every dof follows a unit displacement of each contact dof."""
        R = np.zeros((self.n_dofs, len(self.dofs)))
        R[self.dofs] = np.eye(len(self.dofs))
        R[self.free] = -self.X
        return R


@dataclass(frozen=True, eq=False)
class PinnedFlexibility:
    """The flexibility of an object held at three dofs P that pin its rigid-body modes.

    Three pins that hold the three rigid-body modes are statically determinate: with u_P = 0
    the stiffness K_ff of the other dofs is regular (positive definite), and a load F on the
    free dofs gives

        u = Phi F,   F_P = B F,   Phi = K_ff^{-1},   B = -(N_P^T)^{-1} N^T,

    the reactions F_P (external forces at the pins) following from the equilibrium of the
    rigid-body modes N alone, 0 = N^T (F + F_P) (eq. 2). Phi is embedded in the full dof
    numbering with zero rows and columns at P. K_ff is factorized (sparse LU) and, for many
    loads on a small object, also inverted once (the columns of Phi then are a slice);
    both give the same digits.

    Attributes
    ----------
    pinned : (3,) int array
        The pinned dofs P.
    reactions : (2n, 3) ndarray
        B^T: row j holds the pins' reactions (N) to a unit load (N) at dof j.
    """

    pinned: np.ndarray
    reactions: np.ndarray
    _dense: np.ndarray | None  # Phi^T (2n x 2n, m/N; row j the response to a unit load at dof j), or None
    _lu: object  # sparse LU of K_ff
    _position: np.ndarray  # dof -> row of K_ff (-1 at the pins)

    #: Largest number of dofs for which Phi is inverted by default (8 bytes * DENSE_MAX_DOFS^2, 72 MB).
    DENSE_MAX_DOFS = 3000

    @classmethod
    def of(cls, K: sp.spmatrix, nodes: np.ndarray, pinned, dense: bool | None = None) -> "PinnedFlexibility":
        """Factorize K_ff once (sparse LU) and, if ``dense``, invert it.

        ``dense`` defaults to up to :attr:`DENSE_MAX_DOFS` dofs; the inverse costs about 2n
        solves once and pays off from a few dozen loads on (a sweep), not for one.
        Raises LinAlgError when the pins cannot hold the rigid-body modes (N_P singular), and
        RuntimeError when K_ff is singular.
        """
        K = sp.csr_matrix(K)
        N = K.shape[0]
        pinned = np.asarray(pinned, dtype=int)
        free = complement_dofs(N, pinned)
        position = np.full(N, -1)
        position[free] = np.arange(len(free))
        modes = rigid_modes(nodes)
        B = -np.linalg.solve(modes[pinned].T, modes.T)  # eq. (2): N_P^T F_P = -N^T F
        # K_ff is symmetric positive definite: a symmetric ordering and diagonal pivots make the
        # LU a Cholesky-like L D L^T, one consistent perturbation of K_ff for every column of
        # Phi (threshold pivoting would perturb each column differently, and the bordered
        # inverse in HollowCSpace amplifies that inconsistency up to 1e-7)
        lu = spla.splu(K[free][:, free].tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        if (N <= cls.DENSE_MAX_DOFS) if dense is None else dense:
            # by the sparse LU, not a dense LAPACK inverse: its digits do not depend on the number
            # of BLAS threads (a sweep gives the same in every worker); one load at a time, so
            # each column has the digits that columns() of a factorized-only flexibility gives
            Phi_t = np.zeros((N, N))  # row j: Phi[:, j]
            Phi_t[free[:, None], free] = [cls._unit_solve(lu, len(free), j) for j in range(len(free))]
            return cls(pinned, B.T.copy(), Phi_t, lu, position)
        return cls(pinned, B.T.copy(), None, lu, position)

    @staticmethod
    def _unit_solve(lu, n_free: int, row: int) -> np.ndarray:
        e = np.zeros(n_free)
        e[row] = 1.0
        return lu.solve(e)

    @property
    def n_dofs(self) -> int:
        return len(self._position)

    def solve(self, F: np.ndarray) -> np.ndarray:
        """u = Phi F (2n,, m): the displacements under loads F (2n,, N) on the free dofs, by the LU.

        (Loads at the pins go straight into them and are ignored.)
        """
        u = np.zeros(self.n_dofs)
        u[self._position >= 0] = self._lu.solve(np.asarray(F, float)[self._position >= 0])
        return u

    def columns(self, dofs) -> np.ndarray:
        """Phi[:, dofs] (2n x m, m/N): the displacements under a unit load at each of ``dofs``."""
        dofs = np.asarray(dofs, dtype=int)
        if self._dense is not None:
            return self._dense[dofs].T  # stored by columns: contiguous
        out = np.zeros((self.n_dofs, len(dofs)))
        free = self._position >= 0
        for k, row in enumerate(self._position[dofs].tolist()):
            if row >= 0:  # (a pinned dof does not move)
                out[free, k] = self._unit_solve(self._lu, len(self._position) - len(self.pinned), row)
        return out


def solve_small(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A^{-1} B for a small dense system, by LAPACK's gesv (LU with partial pivoting) directly.

    The same factorization as :func:`numpy.linalg.solve`, without its per-call overhead, which
    dominates for the 5 x 5 systems of a placement. Raises LinAlgError when A is singular.
    """
    _, _, x, info = lapack.dgesv(A, B)
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix" if info > 0 else f"dgesv: illegal argument {-info}")
    return x


def solve_constrained(K: sp.spmatrix, G: np.ndarray, dofs, values) -> tuple[np.ndarray, np.ndarray]:
    """Solve K u = G + F with u[dofs] = values, by Lagrange multipliers.

    This is a direct solve of the saddle-point system [[K, B^T], [B, 0]], independent of
    :class:`Condensation`; it serves as the reference that the reduced matrices are
    checked against.

    Returns
    -------
    u : (2n,) ndarray
        Displacements (m).
    F : (len(dofs),) ndarray
        External (reaction) forces at the constrained dofs (N).
    """
    dofs = np.asarray(dofs, dtype=int)
    K = sp.csr_matrix(K)
    N, m = K.shape[0], len(dofs)
    k = float(np.abs(K.diagonal()).mean())  # constraint rows scaled like K: a well-conditioned pivot
    B = sp.csr_matrix((np.full(m, k), (np.arange(m), dofs)), shape=(m, N))
    A = sp.bmat([[K, B.T], [B, None]], format="csc")
    rhs = np.concatenate([G, k * np.asarray(values, float)])
    x = spla.splu(A).solve(rhs)
    return x[:N], -k * x[N:]


def reduced_stiffness_eigen(K: sp.spmatrix, G: np.ndarray, dofs) -> tuple[np.ndarray, np.ndarray]:
    """The paper's route to the reduced stiffness, equations (1)-(3), by a dense eigen-decomposition.

    Writes u_c = A F_c + N_c b + g_c with A = sum_i v_ic v_ic^T / lambda_i over the 2n - 3
    non-zero eigenpairs, N the three null vectors and 0 = N^T (F + G) (eq. 2); inverting
    the bordered matrix [[A, N_c], [N_c^T, 0]] gives M = [[C, E], [E^T, H]] (eq. 3).
    Dense and O(n^3): for tests on small objects only.

    Returns
    -------
    C : (m, m) ndarray
        Reduced stiffness.
    F0 : (m,) ndarray
        Contact forces at u_c = 0.
    """
    dofs = np.asarray(dofs, dtype=int)
    lam, V = la.eigh(K.toarray())
    V_pos, lam_pos, V_null = V[:, 3:], lam[3:], V[:, :3]
    A = (V_pos[dofs] / lam_pos) @ V_pos[dofs].T
    g = V_pos @ ((V_pos.T @ G) / lam_pos)  # the constant vector g of eq. (1)
    m = len(dofs)
    bordered = np.block([[A, V_null[dofs]], [V_null[dofs].T, np.zeros((3, 3))]])
    M = np.linalg.inv(bordered)
    C = M[:m, :m]
    # (F_c, b) = M (u_c - g_c, -N^T G) (eq. 3): F_c at u_c = 0
    F0 = M[:m] @ np.concatenate([-g[dofs], -V_null.T @ G])
    return 0.5 * (C + C.T), F0
