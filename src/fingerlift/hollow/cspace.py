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
:mod:`fingerlift.hollow.motion` certifies exactly.

Every constraint is scaled to be dimensionless: cone terms by |n_i| W and support forces by
W, with W the object's weight, so one relative tolerance serves every object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from ..fem.mechanics import Condensation, PinnedFlexibility, solve_small
from ..fem.rest import RingRest, ring_rest
from ..geometry import ROT90
from ..scenario import Friction

#: Relative tolerance of every constraint (in units of the weight times |n_i|).
RTOL = 1e-9
#: C2 counts as rank deficient when its smaller singular value is below this fraction of the larger.
RANK_RTOL = 1e-10

# the products f_a a_b of quadratic_forms: rows of C1 (force components) and of L, n (normal
# components) for ab = xx, yy, xy, yx of finger 1, then of finger 2
_FORCE_ROW = np.array([0, 1, 0, 1, 2, 3, 2, 3])
_NORMAL_ROW = np.array([0, 1, 1, 0, 2, 3, 3, 2])
_SQRT_HALF = 1.0 / math.sqrt(2.0)  # U's x-squeeze entries
_U = np.array([[_SQRT_HALF, 0.0, 0.0], [0.0, 1.0, 0.0], [-_SQRT_HALF, 0.0, 0.0], [0.0, 0.0, 1.0]])
_U.flags.writeable = False


def _cross(a: list, b: list) -> list:
    """a x b of two 3-vectors given as lists of floats."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a: list, b: list) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of a x b for (..., 2) arrays."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@dataclass(frozen=True)
class PreparedRing:
    """What every placement on one ring shares: K (N/m), G (N), the resting state and the
    flexibility of the ring held at its supports.

    Build it once with :meth:`PreparedRing.of` and pass it to :meth:`HollowCSpace.build`; then
    each placement costs only 4 x 4 and 5 x 5 dense algebra.

    Attributes
    ----------
    flexibility : PinnedFlexibility or None
        Phi = K_ff^{-1} with the supports' y and the first support's x pinned (the rest
        state's gauge), and the pins' reactions by statics. None: every placement condenses
        K afresh (:func:`condensed_model`).
    rest_normals : (n, 2) ndarray or None
        Every node's inward normal at rest (m, unnormalized, eq. 15), :func:`rest_normals`.
    table_forces : (2,) ndarray
        J, the supports' share of the weight (N), by statics (needs the flexibility).
    """

    K: object
    G: np.ndarray
    rest: RingRest
    supports: tuple[int, int]
    weight: float
    size: float
    flexibility: PinnedFlexibility | None = field(default=None, repr=False)
    rest_normals: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def of(cls, obj, supports, dense: bool | None = None) -> "PreparedRing":
        """Everything placement-independent; ``dense``: invert the flexibility (the default up to
        :attr:`PinnedFlexibility.DENSE_MAX_DOFS` dofs; False for a single placement)."""
        K, G = obj.stiffness(), obj.gravity()
        s1, s2 = (int(s) for s in supports)
        flex = PinnedFlexibility.of(K, obj.nodes, [2 * s1 + 1, 2 * s2 + 1, 2 * s1], dense)  # ring_rest's pins
        rest = ring_rest(K, G, supports, flex)  # the same factorization
        return cls(K, G, rest, (s1, s2), float(-G.sum()), float(np.ptp(obj.nodes, axis=0).max()), flex,
                   rest_normals(obj.nodes, rest.displacement))

    @cached_property
    def table_forces(self) -> np.ndarray:
        """J (2,): the supports' upward forces at rest (N), by statics: B G (eq. 2)."""
        return self.flexibility.reactions[:, :2].T @ self.G


def rest_normals(nodes: np.ndarray, displacement: np.ndarray) -> np.ndarray:
    """Inward normals (m, unnormalized) of every node at rest, from its deformed neighbours (eq. 15's n_i).

    n_i = ROT90 ((p_i+1 + delta_i+1) - (p_i-1 + delta_i-1)), inward for a counter-clockwise ring.
    """
    deformed = nodes + displacement
    return (np.roll(deformed, -1, axis=0) - np.roll(deformed, 1, axis=0)) @ ROT90.T


def condensed_model(pre: PreparedRing, fingers) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C, J and the response of eq. (4) by condensing K onto the six contact dofs afresh.

    The reference construction (a sparse LU of K with the six contact dofs removed, per
    placement) that :func:`held_model` is checked against; also the fallback for a finger on a
    support or both fingers on one node.

    Returns
    -------
    C : (6, 6) ndarray
        Reduced stiffness (N/m) on (f1x, f1y, f2x, f2y, s1y, s2y).
    J : (2,) ndarray
        Support forces at rest (N).
    S : (2n, 4) ndarray
        du/dPsi with the supports held (m/m).
    """
    (f1, f2), (s1, s2) = fingers, pre.supports
    dofs = np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1])
    cond = Condensation.of(pre.K, pre.G, dofs)
    # forces at rest from the condensed model: (0, 0, 0, 0, f'_1, f'_2) (eq. 4)
    F_rest = cond.forces(pre.rest.displacement.ravel()[dofs])
    return cond.C, F_rest[4:].copy(), cond.response()[:, :4]


# [[A, e], [e^T, 0]] with e = (1, 0, 1, 0) (both fingers translated along x); A is set per placement
_BORDERED = np.zeros((5, 5))
_BORDERED[4, :4] = _BORDERED[:4, 4] = (1.0, 0.0, 1.0, 0.0)
# right-hand sides (Psi, 0) = (W, 0) with W = (I_4, B^T); B^T is set per placement
_RHS = np.zeros((5, 6))
_RHS[:4, :4] = np.eye(4)


def held_model(pre: PreparedRing, fingers) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C, J and the response of eq. (4) from the prepared flexibility, in 4 x 4 and 5 x 5 algebra.

    With the supports' y held and the first support's x pinned, finger forces F_c (N) displace
    the fingers by A F_c, A = Phi_cc (m/N). The frictionless table does not hold x: the ring
    may also translate by a (m) along x, and then no x force acts but the fingers',

        Psi = A F_c + a e,   e^T F_c = 0,   e = (1, 0, 1, 0),

    a bordered system, [[A, e], [e^T, 0]] (F_c, a) = (Psi, 0), whose solution gives
    F_c = C1 Psi (eq. 16) and a = h^T Psi. The supports react by statics, F_sy = B F_c
    (eq. 2); a support displacement Delta_sy moves the ring rigidly, and relative to that
    motion the fingers are displaced by B^T Delta_sy. Hence (eq. 4)

        C = W^T C1 W,   W = (I_4, B^T):   C2 = B C1,   C3 = B C1 B^T,

    and solving the bordered system for Psi = W at once gives C1 W, the finger rows of C.
    J = B G is the supports' share of the weight (statics again: at rest the fingers carry
    nothing), and the response to Psi with the supports held is Phi_:c C1 + (x translation) h^T.

    Returns
    -------
    As :func:`condensed_model`.
    """
    f1, f2 = fingers
    c = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1]
    flex = pre.flexibility
    Phi_c = flex.columns(c)  # (2n, 4): displacements under unit finger forces
    bordered, rhs = _BORDERED.copy(), _RHS.copy()
    bordered[:4, :4] = Phi_c[c]
    Bt = flex.reactions[c, :2]  # (4, 2) = B^T: support forces per unit finger force (eq. 2)
    rhs[:4, 4:] = Bt
    X = solve_small(bordered, rhs)  # (5, 6): rows F_c (C1 W) and a (h^T W) per unit (Psi, Delta_sy)
    C = np.empty((6, 6))
    C[:4], C[4:] = X[:4], Bt.T @ X[:4]  # eq. (4): (C1 W; B C1 W)
    C = 0.5 * (C + C.T)
    S = Phi_c @ C[:4, :4]
    S[0::2] += X[4, :4]  # the x translation moves every node
    return C, pre.table_forces.copy(), S


@lru_cache(maxsize=8)
def _candidate_combinations(m: int) -> tuple[np.ndarray, int, int]:
    """The linear part of :meth:`HollowCSpace.start_cone`'s candidates for m unit rows A.

    Rows of ``P @ A``: the rows a_j, the pair sums a_j + a_k (j < k), then for every triple
    j < k < l (lexicographic) the differences a_j - a_k and, after them, a_j - a_l. Returns
    P and the numbers of single-or-pair rows and of triples.
    """
    eye = np.eye(m)
    j, k = np.triu_indices(m, 1)
    trip = np.array([(a, b, c) for a in range(m) for b in range(a + 1, m) for c in range(b + 1, m)], dtype=int)
    trip = trip.reshape(-1, 3)
    P = np.vstack([eye, eye[j] + eye[k], eye[trip[:, 0]] - eye[trip[:, 1]], eye[trip[:, 0]] - eye[trip[:, 2]]])
    return P, m + len(j), len(trip)


_NEXT, _AFTER = [1, 2, 0], [2, 0, 1]  # (a x b)_i = a_{i+1} b_{i+2} - a_{i+2} b_{i+1}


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

    friction: Friction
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
    def build(cls, obj, fingers, supports, friction: Friction, rtol: float = RTOL,
              prepared: "PreparedRing | None" = None, *, reference: bool = False) -> "HollowCSpace":
        """Condense the ring onto its six contact dofs and linearize the finger normals.

        Parameters
        ----------
        obj : RingObject
            The ring (CCW nodes).
        fingers, supports : pairs of int
            Node indices of the finger contacts and of the table supports.
        friction : Friction
            The fingertips' friction coefficient mu and safety factor kappa (0 < kappa <= 1: forces
            must stay within atan(kappa mu) of the normal), one :class:`~fingerlift.scenario.Friction`.
        prepared : PreparedRing, optional
            The object's K, G, resting state and flexibility, when many placements share them
            (without it, one is built for this placement, its flexibility left factorized).
        reference : bool
            Condense K afresh for this placement (:func:`condensed_model`, a sparse LU per
            placement) instead of using the prepared flexibility (:func:`held_model`); the two
            agree to round-off.
        """
        if not isinstance(friction, Friction):  # a bare mu would fail far from here
            raise TypeError(f"friction must be a Friction(mu, kappa), not {type(friction).__name__}")
        pre = prepared if prepared is not None else PreparedRing.of(obj, supports, dense=False)  # one placement
        if tuple(pre.supports) != tuple(supports):
            raise ValueError("prepared for other supports")
        f1, f2 = (int(i) for i in fingers)
        s1, s2 = (int(i) for i in supports)
        distinct = len({f1, f2, s1, s2}) == 4
        model = held_model if distinct and pre.flexibility is not None and not reference else condensed_model
        C, J, S = model(pre, (f1, f2))
        n_nodes = len(obj.nodes)
        every = pre.rest_normals if pre.rest_normals is not None else rest_normals(obj.nodes, pre.rest.displacement)
        normals = every[[f1, f2]]  # eq. (15)
        S3 = S.reshape(n_nodes, 2, 4)
        ends = S3[[(f1 + 1) % n_nodes, (f2 + 1) % n_nodes, (f1 - 1) % n_nodes, (f2 - 1) % n_nodes]]
        L = ROT90 @ (ends[:2] - ends[2:])  # (2, 2, 4): how each normal turns with Psi (eq. 15)
        return cls(
            friction=friction, weight=pre.weight, size=pre.size,
            fingers=(f1, f2), supports=(s1, s2), nodes=obj.nodes,
            rest_displacement=pre.rest.displacement, C=C, J=J, n=normals, L=L,
            response=S, rtol=rtol,
        )

    @classmethod
    def placed(cls, obj, placement, grasp, prepared: "PreparedRing | None" = None) -> "HollowCSpace":
        """The space of ``obj`` at a :class:`~fingerlift.scenario.Placement` (fingers, supports) under a
        :class:`~fingerlift.scenario.Grasp` (mu, kappa): the values handed down, for :meth:`build`."""
        return cls.build(obj, placement.fingers, placement.supports, grasp.friction, prepared=prepared)

    @classmethod
    def of(cls, scenario, prepared: "PreparedRing | None" = None) -> "HollowCSpace":
        """The space of a hollow scenario's placement (its ring, fingers, supports, mu and kappa)."""
        return cls.placed(scenario.build_object(), scenario.placement, scenario.grasp, prepared)

    # -- friction -----------------------------------------------------------------
    @property
    def mu(self) -> float:
        """Finger friction coefficient (``friction.mu``)."""
        return self.friction.mu

    @property
    def kappa(self) -> float:
        """Safety factor on the cone (``friction.kappa``)."""
        return self.friction.kappa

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

    @property
    def V2(self) -> np.ndarray:
        """Unit vector spanning null(C2) together with V1 (eq. 19), oriented to lift (see :attr:`lift_off_line`)."""
        return self.lift_off_line[1]

    @cached_property
    def lift_off_line(self) -> tuple[np.ndarray | None, np.ndarray]:
        """(Psi_c, V2) of eq. (20): the lift-off states with alpha = 0 are Psi_c + beta V2.

        C2 V1 = 0, so both lie in V1's complement, Psi = U q, where C2 Psi = C2 U q. With the
        rows r1, r2 of C2 U (2 x 3), m = r1 x r2 spans the rest of null(C2): V2 = U m / |m|
        (Gram-Schmidt of null(C2) against V1, in closed form), its sign chosen so that both
        fingers rise. Psi_c = -C2^T (C2 C2^T)^{-1} J is the least-norm solution of
        C2 Psi = -J (eq. 19), in the plane of the rows: q_c = -(J_1 r2 x m + J_2 m x r1) / |m|^2.

        |m| = s1 s2, the product of the singular values of C2 U; when s2 < RANK_RTOL s1, C2 is
        rank deficient: Psi_c is None, and V2 (not unique then) comes from :meth:`_V2_svd`.
        """
        h = _SQRT_HALF
        (a0, a1, a2, a3), (b0, b1, b2, b3) = self.C2.tolist()
        r1, r2 = [a0 * h - a2 * h, a1, a3], [b0 * h - b2 * h, b1, b3]  # rows of C2 U
        m = _cross(r1, r2)
        m2 = _dot(m, m)
        trace = _dot(r1, r1) + _dot(r2, r2)  # s1^2 + s2^2
        s1_sq = 0.5 * (trace + math.sqrt(max(trace * trace - 4.0 * m2, 0.0)))
        if not math.sqrt(m2) > RANK_RTOL * s1_sq:
            return None, self._V2_svd()
        sign = -1.0 if m[1] + m[2] < 0 or (m[1] + m[2] == 0 and m[0] < 0) else 1.0  # psi_3y + psi_4y > 0
        q2 = [x * (sign / math.sqrt(m2)) for x in m]
        J1, J2 = self.J.tolist()
        q_c = [-(J1 * x + J2 * y) / m2 for x, y in zip(_cross(r2, m), _cross(m, r1))]
        in_U = lambda q: np.array([q[0] * h, q[1], -q[0] * h, q[2]])  # Psi = U q  # noqa: E731
        return in_U(q_c), in_U(q2)

    @cached_property
    def lift_off_polynomials(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The work and the cone constraints along the lift-off line Psi(beta) = Psi_c + beta V2.

        Along the line the forces f_i = R_i Psi (eq. 16) and the normals a_i = n_i + L_i Psi
        (eq. 15) are linear in beta, f = f0 + beta f1 and a = a0 + beta a1, so a.f and
        f x a = f_x a_y - f_y a_x are quadratics in beta, and so is every cone constraint
        (k a.f -+ f x a, a.f) / (|n_i| W) (eqs. 22, 23, as factorized in :meth:`quadratic_forms`).
        Along the straight motion t Psi(beta) from rest their slopes in t are linear in beta
        (:meth:`cone_slopes`). (Plain floats: a few dozen numbers.)

        Returns
        -------
        work : (3,) ndarray
            The work 1/2 Psi^T C1 Psi (J) at Psi(beta) is work . (1, beta, beta^2) (eq. 21).
        values : (6, 3) ndarray
            Cone constraint j at Psi(beta) is values[j] . (1, beta, beta^2) (scaled as
            :meth:`constraints`).
        slopes : (6, 2) ndarray
            Its slope in t along t Psi(beta) is slopes[j] . (1, beta).

        None when C2 is rank deficient (no lift-off line).
        """
        psi_c, v2 = self.lift_off_line
        if psi_c is None:
            return None
        X = np.array([psi_c, v2])
        (F0, F1), (D0, D1) = (X @ self.C1).tolist(), (X @ self._L4.T).tolist()  # C1 Psi, L Psi (C1 symmetric)
        k, values = self.k, []
        for i, ((nx, ny), s) in enumerate(zip(self.n.tolist(), (1.0 / (self.normal_scale * self.weight)).tolist())):
            fx0, fy0, fx1, fy1 = F0[2 * i], F0[2 * i + 1], F1[2 * i], F1[2 * i + 1]
            ax0, ay0, ax1, ay1 = nx + D0[2 * i], ny + D0[2 * i + 1], D1[2 * i], D1[2 * i + 1]
            dot = (ax0 * fx0 + ay0 * fy0, ax0 * fx1 + ay0 * fy1 + ax1 * fx0 + ay1 * fy0, ax1 * fx1 + ay1 * fy1)
            crs = (fx0 * ay0 - fy0 * ax0, fx0 * ay1 - fy0 * ax1 + fx1 * ay0 - fy1 * ax0, fx1 * ay1 - fy1 * ax1)
            values += [[s * (k * d - c) for d, c in zip(dot, crs)], [s * (k * d + c) for d, c in zip(dot, crs)],
                       [s * d for d in dot]]  # k a.f - f x a, k a.f + f x a, a.f
        (pp, pv), (_, vv) = (X @ np.array([F0, F1]).T).tolist()  # Psi_c C1 Psi_c, Psi_c C1 V2, V2 C1 V2
        return np.array([0.5 * pp, pv, 0.5 * vv]), np.array(values), np.array(self._cone_rows(list(zip(F0, F1))))

    def _V2_svd(self) -> np.ndarray:
        """V2 by an SVD of C2: the null space's basis with V1 removed; of the two residuals the
        longer (they are parallel) is normalized, oriented as in :attr:`lift_off_line`."""
        _, _, vt = np.linalg.svd(self.C2)
        null = vt[2:].T  # (4, 2), contains V1
        rest = null - np.outer(self.V1, self.V1 @ null)
        v = rest[:, int(np.argmax(np.linalg.norm(rest, axis=0)))]
        v = v / np.linalg.norm(v)
        return -v if v[1] + v[3] < 0 or (v[1] + v[3] == 0 and v[0] < 0) else v

    @property
    def U(self) -> np.ndarray:
        """Orthonormal basis of V1's complement: x-squeeze (1, 0, -1, 0)/sqrt 2, psi_3y, psi_4y
        (the same read-only array for every space)."""
        return _U

    @property
    def k(self) -> float:
        """Slope of the narrowed cone, tan of its half angle: kappa mu."""
        return self.friction.narrowed

    @cached_property
    def normal_scale(self) -> np.ndarray:
        """|n_i| (m), (2,)."""
        return np.array([math.sqrt(x * x + y * y) for x, y in self.n.tolist()])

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
        psi = np.asarray(psi, float)
        if psi.ndim == 1:
            return 0.5 * (psi @ (self.C1 @ psi))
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
        Componentwise a.f = f_x a_x + f_y a_y and f x a = f_x a_y - f_y a_x: each cone constraint
        (k a.f - f x a, k a.f + f x a, a.f) weighs the four products f_a a_b of its finger by
        (k, k, -1, 1), (k, k, 1, -1), (1, 1, 0, 0) for ab = xx, yy, xy, yx.

        Returns
        -------
        Q : (8, 4, 4) ndarray
            Symmetric quadratic parts.
        b : (8, 4) ndarray
            Linear parts.
        c : (8,) ndarray
            Constants (zero for the cones: the forces vanish at rest).
        """
        # f_a a_b = (R_a Psi)(n_b + L_b Psi) = Psi^T R_a^T L_b Psi + n_b R_a . Psi for the force and
        # normal components a, b of one finger; a.f and f x a combine four of these products
        Ln = np.empty((4, 5))
        Ln[:, :4], Ln[:, 4] = self._L4, self.n.ravel()
        products = (self.C1[_FORCE_ROW][:, :, None] * Ln[_NORMAL_ROW][:, None, :]).reshape(8, 20)
        s = 1.0 / (self.normal_scale * self.weight)
        mix = np.array([[self.k, self.k, -1.0, 1.0], [self.k, self.k, 1.0, -1.0], [1.0, 1.0, 0.0, 0.0]])
        T = np.zeros((6, 8))  # constraint 3i + j of finger i from its four products, over |n_i| W
        T[:3, :4], T[3:, 4:] = s[0] * mix, s[1] * mix
        Y = (T @ products).reshape(6, 4, 5)
        Q, b, c = np.zeros((8, 4, 4)), np.zeros((8, 4)), np.zeros(8)
        Q[:6] = 0.5 * (Y[:, :, :4] + Y[:, :, :4].transpose(0, 2, 1))
        b[:6] = Y[:, :, 4]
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
            return np.column_stack((Qa @ a + b @ a + c, 2.0 * (Qd @ a) + b @ d, Qd @ d))
        else:
            c0 = np.einsum("...jk,...k->...j", Qa, a) + a @ b.T + c
            c1 = 2.0 * np.einsum("...jk,...k->...j", Qd, a) + d @ b.T
            c2 = np.einsum("...jk,...k->...j", Qd, d)
        return np.stack(np.broadcast_arrays(c0, c1, c2), axis=-1)

    # -- the start --------------------------------------------------------------------
    def cone_slopes(self, D: np.ndarray) -> np.ndarray:
        """Slopes b_j . d (6, m) of the six cone constraints along the motions t d from rest, for
        the columns d of D (4, m), scaled as :meth:`constraints`.

        At rest the forces vanish and the normals are n_i, so to first order in t the force is
        f = t R_i d (eq. 16) and a.f, f x a start as t n_i . f, t f x n_i: the constraints start
        as t (k n.f -+ f x n, n.f) / (|n_i| W), the linear parts b_j of :meth:`quadratic_forms`.
        """
        return np.array(self._cone_rows((self.C1 @ D).tolist()))

    def _cone_rows(self, F: list) -> list:
        """:meth:`cone_slopes` for the finger forces F (4 rows f1x, f1y, f2x, f2y of m values), in
        plain floats (a few dozen numbers: numpy's per-call cost would dominate)."""
        k, out = self.k, []
        for (nx, ny), s, fxs, fys in zip(self.n.tolist(), (1.0 / (self.normal_scale * self.weight)).tolist(),
                                         F[0::2], F[1::2]):
            dot = [nx * fx + ny * fy for fx, fy in zip(fxs, fys)]
            crs = [fx * ny - fy * nx for fx, fy in zip(fxs, fys)]
            out += [[s * (k * d - c) for d, c in zip(dot, crs)], [s * (k * d + c) for d, c in zip(dot, crs)],
                    [s * d for d in dot]]
        return out

    def start_cone(self) -> tuple[np.ndarray, float]:
        """The most interior direction of the C-space's tangent cone at rest.

        At Psi = 0 every finger force vanishes, so along Psi = t U q each cone constraint starts as
        t (A_j . q), A_j = b_j U: valid motions from rest form the polyhedral cone {q : A q >= 0},
        often thin. Its most interior unit direction maximizes s(q) = min_j A_j . q / |A_j| over
        |q| = 1. The maximizer of this max-min on the sphere has one, two or three constraints
        equal and active, so it is among the rows a_j, the bisectors a_j + a_k and the directions
        +-(a_j - a_k) x (a_j - a_l); all are evaluated at once. s <= 0 means the start is
        isolated: no path, straight or curved, leaves it. A comes from :meth:`cone_slopes`,
        without the quadratic forms, and the candidates' linear combinations of the rows are one
        product with a matrix built once per number of constraints (tests compare a plain
        implementation). Computed once per space (a sweep's trials share it).

        Returns
        -------
        q : (3,) ndarray
            Unit direction in planning coordinates (Psi = U q).
        margin : float
            The cosine margin of the least-satisfied constraint at q (<= 0: the start is isolated).
        """
        q, margin = self._start_cone
        return q.copy(), margin

    @cached_property
    def _start_cone(self) -> tuple[np.ndarray, float]:
        rows = self.cone_slopes(self.U).tolist()  # A_j = b_j U
        norms = [math.sqrt(_dot(a, a)) for a in rows]
        floor = 1e-12 * max(norms)  # constraints that vanish to first order impose nothing here
        A = np.array([[x / size for x in a] for a, size in zip(rows, norms) if size > floor]).reshape(-1, 3)
        P, n_single, n_trip = _candidate_combinations(len(A))
        Y = P @ A  # rows a_j, a_j + a_k, a_j - a_k, a_j - a_l
        Yn, Ya = Y[:, _NEXT], Y[:, _AFTER]
        d1, d2 = slice(n_single, n_single + n_trip), slice(n_single + n_trip, None)
        ray = Yn[d1] * Ya[d2] - Ya[d1] * Yn[d2]  # (a_j - a_k) x (a_j - a_l)
        q = np.concatenate((Y[:n_single], ray, -ray))
        size = np.sqrt((q * q).sum(axis=1))
        good = size > 1e-12
        q = q / size[:, None] if good.all() else q[good] / size[good, None]  # unit candidates (|a_j| = 1: no scale)
        scores = (q @ A.T).min(axis=1)
        best = int(np.argmax(scores))
        return q[best].copy(), float(scores[best])

    # -- placement of the fingers -------------------------------------------------
    def finger_positions(self, psi: np.ndarray) -> np.ndarray:
        """Positions (m) of the finger contacts at Psi, shape (..., 2, 2)."""
        base = self.nodes[list(self.fingers)] + self.rest_displacement[list(self.fingers)]
        return base + np.reshape(psi, np.shape(psi)[:-1] + (2, 2))

    def shape(self, psi: np.ndarray) -> np.ndarray:
        """Deformed node positions (n, 2) at state Psi, from the condensed response."""
        return self.nodes + self.rest_displacement + (self.response @ psi).reshape(-1, 2)
