"""The configuration space of a hollow object (Section III-B of the paper).

A state Psi = (psi_3x, psi_3y, psi_4x, psi_4y) is the displacement (m) of the two finger
contacts from the resting state. With the supports held on the table:

    F_c  = C1 Psi                       finger forces (eq. 4, 16: f_i = R_i Psi)
    F_sy = C2 Psi + J                   support forces, J those at rest (eq. 19)
    a_i  = n_i + L_i Psi                deformed inward normal, unnormalized (eq. 15)

A state is valid when, for both fingers, the force lies in the friction cone narrowed by
kappa (eq. 14) and both support forces are >= 0 (the table cannot pull). Eq. (18) together
with (17) factorizes: with k = kappa mu,

    cos(angle(f, a)) >= 1 / sqrt(1 + k^2)  and  a.f >= 0
    <=>  k (a.f) - (f x a) >= 0  and  k (a.f) + (f x a) >= 0  and  a.f >= 0,

three constraints that are quadratic in Psi (eq. 18 is their product, a quartic). Along a
segment Psi(t) = Psi_a + t d every constraint is therefore a quadratic in t, which is what
:mod:`fingerlift.motion` certifies exactly.

Every constraint is scaled to be dimensionless: cone terms by |n_i| W and support forces by
W, with W the object's weight, so one relative tolerance serves every object.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .geometry import ROT90
from .mechanics import Condensation, RingRest, ring_rest

#: Relative tolerance of every constraint (in units of the weight times |n_i|).
RTOL = 1e-9


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of a x b for (..., 2) arrays."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@dataclass(frozen=True)
class PreparedRing:
    """What every placement on one ring shares: K (N/m), G (N), and the resting state.

    Build it once with :meth:`PreparedRing.of` and pass it to :meth:`HollowCSpace.build`.
    """

    K: object
    G: np.ndarray
    rest: RingRest
    supports: tuple[int, int]
    weight: float
    size: float

    @classmethod
    def of(cls, obj, supports) -> "PreparedRing":
        K, G = obj.stiffness(), obj.gravity()
        return cls(K, G, ring_rest(K, G, supports), tuple(int(s) for s in supports), float(-G.sum()),
                   float(np.ptp(obj.nodes, axis=0).max()))


@dataclass(eq=False)
class HollowCSpace:
    """The reduced model of a ring held by two fingers on two supports.

    Build it with :meth:`HollowCSpace.build`. Finger order is the scenario's.

    Attributes
    ----------
    C : (6, 6) ndarray
        Reduced stiffness (N/m) on the dofs (f1x, f1y, f2x, f2y, s1y, s2y), eq. (4).
    C1, C2 : (4, 4) and (2, 4) ndarrays
        Its finger and support blocks.
    J : (2,) ndarray
        Support forces at rest (N), upward.
    R : (2, 2, 4) ndarray
        ``R[k] @ Psi`` is finger k's force (N), eq. (16).
    n : (2, 2) ndarray
        Inward normals at the fingers at rest, from the deformed neighbours (m), eq. (15).
    L : (2, 2, 4) ndarray
        ``n[k] + L[k] @ Psi`` is finger k's deformed normal (m), eq. (15).
    V1, V2 : (4,) ndarrays
        Unit null vectors of C2: V1 = (1, 0, 1, 0)/sqrt 2 (translating both fingers along x),
        V2 orthogonal to it (eq. 19).
    U : (4, 3) ndarray
        Orthonormal basis of the 3-D space orthogonal to V1, where planning happens.
    """

    mu: float
    kappa: float
    weight: float
    size: float
    fingers: tuple[int, int]
    supports: tuple[int, int]
    nodes: np.ndarray
    rest_displacement: np.ndarray
    C: np.ndarray
    J: np.ndarray
    n: np.ndarray
    L: np.ndarray
    response: np.ndarray = field(repr=False)  # (2n, 4): du/dPsi with supports held
    rtol: float = RTOL

    # -- construction -------------------------------------------------------------
    @classmethod
    def build(cls, obj, fingers, supports, mu: float, kappa: float, rtol: float = RTOL,
              prepared: "PreparedRing | None" = None) -> "HollowCSpace":
        """Condense the ring onto its six contact dofs and linearize the finger normals.

        Parameters
        ----------
        obj : RingObject
            The ring (CCW nodes).
        fingers, supports : pairs of int
            Node indices of the finger contacts and of the table supports.
        mu : float
            Friction coefficient between fingers and object.
        kappa : float
            Safety factor, 0 < kappa <= 1: forces must stay within atan(kappa mu) of the normal.
        prepared : PreparedRing, optional
            The object's K, G and resting state, when many placements share them.
        """
        pre = prepared if prepared is not None else PreparedRing.of(obj, supports)
        if tuple(pre.supports) != tuple(supports):
            raise ValueError("prepared for other supports")
        K, G, rest = pre.K, pre.G, pre.rest
        f1, f2 = fingers
        s1, s2 = supports
        dofs = np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1])
        cond = Condensation.of(K, G, dofs)
        u0 = rest.displacement.ravel()
        # forces at rest from the condensed model: (0, 0, 0, 0, f'_1, f'_2) (eq. 4)
        F_rest = cond.forces(u0[dofs])
        S = cond.response()[:, :4]  # supports held: dDelta / dPsi
        n_nodes = len(obj.nodes)
        deformed = obj.nodes + rest.displacement
        normals, Ls = [], []
        for i in fingers:
            nxt, prv = (i + 1) % n_nodes, (i - 1) % n_nodes
            normals.append(ROT90 @ (deformed[nxt] - deformed[prv]))  # eq. (15), inward for CCW
            Ls.append(ROT90 @ (S[2 * nxt : 2 * nxt + 2] - S[2 * prv : 2 * prv + 2]))
        return cls(
            mu=float(mu), kappa=float(kappa), weight=pre.weight, size=pre.size,
            fingers=(int(f1), int(f2)), supports=(int(s1), int(s2)), nodes=obj.nodes,
            rest_displacement=rest.displacement, C=cond.C, J=F_rest[4:].copy(), n=np.array(normals), L=np.array(Ls),
            response=S, rtol=rtol,
        )

    # -- blocks -------------------------------------------------------------------
    @cached_property
    def C1(self) -> np.ndarray:
        return self.C[:4, :4].copy()

    @cached_property
    def C2(self) -> np.ndarray:
        return self.C[4:, :4].copy()

    @cached_property
    def R(self) -> np.ndarray:
        return self.C1.reshape(2, 2, 4)

    @property
    def V1(self) -> np.ndarray:
        return np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(2.0)

    @cached_property
    def V2(self) -> np.ndarray:
        """Unit vector spanning null(C2) together with V1 (eq. 19), oriented to lift.

        Gram-Schmidt: the null space's basis with V1 removed; of the two residuals the longer
        (they are parallel) is normalized, with its sign chosen so that both fingers rise.
        """
        _, _, vt = np.linalg.svd(self.C2)
        null = vt[2:].T  # (4, 2), contains V1
        rest = null - np.outer(self.V1, self.V1 @ null)
        v = rest[:, int(np.argmax(np.linalg.norm(rest, axis=0)))]
        v = v / np.linalg.norm(v)
        return -v if v[1] + v[3] < 0 or (v[1] + v[3] == 0 and v[0] < 0) else v

    @cached_property
    def U(self) -> np.ndarray:
        """Orthonormal basis of V1's complement: x-squeeze (1, 0, -1, 0)/sqrt 2, psi_3y, psi_4y."""
        U = np.zeros((4, 3))
        U[[0, 2], 0] = np.array([1.0, -1.0]) / np.sqrt(2.0)
        U[1, 1] = U[3, 2] = 1.0
        return U

    @property
    def k(self) -> float:
        """Slope of the narrowed cone, tan of its half angle: kappa mu."""
        return self.kappa * self.mu

    @cached_property
    def normal_scale(self) -> np.ndarray:
        return np.linalg.norm(self.n, axis=1)

    # -- states (batched over leading axes of psi) ---------------------------------
    @cached_property
    def _L4(self) -> np.ndarray:
        return self.L.reshape(4, 4)  # rows: finger 1 normal x, y, finger 2 normal x, y

    def finger_forces(self, psi: np.ndarray) -> np.ndarray:
        """Finger forces f_i = R_i Psi (N), shape (..., 2, 2), eq. (16)."""
        psi = np.asarray(psi, float)
        return (psi @ self.C1.T).reshape(psi.shape[:-1] + (2, 2))

    def support_forces(self, psi: np.ndarray) -> np.ndarray:
        """Upward support forces F_sy = C2 Psi + J (N), shape (..., 2), eq. (19)."""
        return np.asarray(psi, float) @ self.C2.T + self.J

    def normals(self, psi: np.ndarray) -> np.ndarray:
        """Deformed inward normals n_i + L_i Psi (m, unnormalized), shape (..., 2, 2), eq. (15)."""
        psi = np.asarray(psi, float)
        return self.n + (psi @ self._L4.T).reshape(psi.shape[:-1] + (2, 2))

    def work(self, psi: np.ndarray) -> np.ndarray:
        """Work done by the fingers from rest to Psi: 1/2 Psi^T C1 Psi (J), eq. (21)."""
        return 0.5 * np.einsum("...i,ij,...j->...", psi, self.C1, psi)

    @cached_property
    def _M(self) -> np.ndarray:
        """(8, 4): Psi -> (f_1, f_2, L_1 Psi, L_2 Psi), forces and normal changes in one product."""
        return np.vstack([self.C1, self._L4])

    def dot_cross(self, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f_i . a_i, f_i x a_i) for both fingers (N m), each of shape (..., 2)."""
        A = np.asarray(psi, float) @ self._M.T
        shape = A.shape[:-1] + (2, 2)
        f, a = A[..., :4].reshape(shape), A[..., 4:].reshape(shape) + self.n
        return (f[..., 0] * a[..., 0] + f[..., 1] * a[..., 1]), (f[..., 0] * a[..., 1] - f[..., 1] * a[..., 0])

    def angles(self, psi: np.ndarray) -> np.ndarray:
        """Signed angle theta_i between force and normal (rad), shape (..., 2).

        theta_i = atan2(f_i x N_i, f_i . N_i); for a pushing force this is the paper's
        arcsin(f_i x N_i / |f_i|). Zero where the force vanishes.
        """
        dot, crs = self.dot_cross(psi)
        return np.arctan2(crs, dot)

    def cone_margin(self, psi: np.ndarray) -> np.ndarray:
        """Angle (rad) from each finger force to the edge of its narrowed cone (>= 0 inside)."""
        return np.arctan(self.k) - np.abs(self.angles(psi))

    def vulnerability(self, psi: np.ndarray) -> np.ndarray:
        """D = (|theta_3|, |theta_4|) / theta_mu, theta_mu = atan mu (Section III-D)."""
        return np.abs(self.angles(psi)) / np.arctan(self.mu) if self.mu > 0 else np.full(np.shape(psi)[:-1] + (2,), np.inf)

    @cached_property
    def quadratic_forms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The eight constraints as g_j(Psi) = Psi^T Q_j Psi + b_j . Psi + c_j, scaled.

        With f = R Psi and a = n + L Psi, a.f = n^T R Psi + Psi^T L^T R Psi and
        f x a = f^T J a = n^T J^T R Psi + Psi^T R^T J L Psi (J the 90-degree rotation's transpose), so
        every cone constraint is a quadratic form plus a linear term; the support forces are affine.

        Returns
        -------
        Q : (8, 4, 4) ndarray
            Symmetric quadratic parts.
        b : (8, 4) ndarray
            Linear parts.
        c : (8,) ndarray
            Constants (zero for the cones: the forces vanish at rest).
        """
        J = np.array([[0.0, 1.0], [-1.0, 0.0]])  # f x a = f^T J a
        Q, b, c = np.zeros((8, 4, 4)), np.zeros((8, 4)), np.zeros(8)
        sym = lambda m: 0.5 * (m + m.T)  # noqa: E731
        for k in range(2):
            R, L, n = self.R[k], self.L[k], self.n[k]
            Qd, bd = sym(L.T @ R), R.T @ n  # a.f
            Qx, bx = sym(R.T @ J @ L), R.T @ (J @ n)  # f x a
            s = 1.0 / (self.normal_scale[k] * self.weight)
            for j, (Qj, bj) in enumerate(((self.k * Qd - Qx, self.k * bd - bx), (self.k * Qd + Qx, self.k * bd + bx),
                                          (Qd, bd))):
                Q[3 * k + j], b[3 * k + j] = s * Qj, s * bj
        b[6:], c[6:] = self.C2 / self.weight, self.J / self.weight
        return Q, b, c

    def constraints(self, psi: np.ndarray) -> np.ndarray:
        """The eight scaled constraint values (..., 8); the state is valid when all are >= -rtol.

        Order: for finger 1 then 2, (k a.f - f x a, k a.f + f x a, a.f) / (|n_i| W), then
        the two support forces / W.
        """
        Q, b, c = self.quadratic_forms
        psi = np.asarray(psi, float)
        Qp = (psi @ Q.reshape(32, 4).T).reshape(psi.shape[:-1] + (8, 4))
        return np.einsum("...jk,...k->...j", Qp, psi) + psi @ b.T + c

    def is_valid(self, psi: np.ndarray) -> np.ndarray:
        """Validity of one state (4,) or many (..., 4): bool or bool array."""
        return np.all(self.constraints(psi) >= -self.rtol, axis=-1)

    def constraint_polynomials(self, a: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Coefficients of the constraints along Psi(t) = a + t d, shape (..., 8, 3).

        ``out[..., j, :] = (c0, c1, c2)`` with constraint j equal to c0 + c1 t + c2 t^2 (the
        same scaling as :meth:`constraints`): c0 = g_j(a), c1 = 2 a^T Q_j d + b_j . d,
        c2 = d^T Q_j d. Batched over leading axes of ``a`` and ``d``.
        """
        Q, b, c = self.quadratic_forms
        a, d = np.asarray(a, float), np.asarray(d, float)
        Q2 = Q.reshape(32, 4).T
        Qa = (a @ Q2).reshape(a.shape[:-1] + (8, 4))
        Qd = (d @ Q2).reshape(d.shape[:-1] + (8, 4))
        if a.ndim == 1 and d.ndim == 1:  # one segment: plain matrix-vector products
            c0, c1, c2 = Qa @ a + b @ a + c, 2.0 * (Qd @ a) + b @ d, Qd @ d
        else:
            c0 = np.einsum("...jk,...k->...j", Qa, a) + a @ b.T + c
            c1 = 2.0 * np.einsum("...jk,...k->...j", Qd, a) + d @ b.T
            c2 = np.einsum("...jk,...k->...j", Qd, d)
        return np.stack(np.broadcast_arrays(c0, c1, c2), axis=-1)

    # -- placement of the fingers -------------------------------------------------
    def finger_positions(self, psi: np.ndarray) -> np.ndarray:
        """Positions (m) of the finger contacts at Psi, shape (..., 2, 2)."""
        base = self.nodes[list(self.fingers)] + self.rest_displacement[list(self.fingers)]
        return base + np.reshape(psi, np.shape(psi)[:-1] + (2, 2))

    def shape(self, psi: np.ndarray) -> np.ndarray:
        """Deformed node positions (n, 2) at state Psi, from the condensed response."""
        return self.nodes + self.rest_displacement + (self.response @ psi).reshape(-1, 2)
