"""Geometrically exact plane stress on the solid's linear triangles (total Lagrangian).

The linear model of :mod:`fingerlift.fem.solid` (Section II of the paper, U = 1/2 u^T K u) is
the small-displacement limit of a hyperelastic solid. This module keeps the same mesh, depth h
and Lame parameters and drops the linearization of the kinematics:

    F = I + grad u,    E = (F^T F - I) / 2                (deformation gradient, Green-Lagrange strain)
    W(E) = lambda*/2 (tr E)^2 + mu E:E                     (St. Venant-Kirchhoff, plane stress)
    S = dW/dE = lambda* tr(E) I + 2 mu E,   P = F S         (second and first Piola-Kirchhoff stress)
    U(u) = h * integral over the reference region of W dA

with lambda* = E nu / (1 - nu^2) and mu = E / (2 (1 + nu)), the plane-stress pair of
:func:`fingerlift.fem.solid.plane_stress_lame`.

Why St. Venant-Kirchhoff and not neo-Hookean: SVK is quadratic in E, so the plane-stress
condition S_33 = 0 of the 3D law (E_33 = -lambda (E_11 + E_22) / (lambda + 2 mu)) condenses
exactly and in closed form into the 2D law above with lambda* = 2 mu lambda / (lambda + 2 mu)
= E nu / (1 - nu^2): the 2D energy *is* the 3D SVK energy of a plane-stress sheet, with no
local thickness iteration (which a compressible neo-Hookean sheet needs), and its Hessian at
u = 0 is the paper's linear plane-stress K exactly (``tangent(0) == SolidObject.stiffness()``).
SVK is energetically exact under finite rigid rotations (E = 0 for F = R), which is the
defect of the linear model it removes. Its known weakness (loss of ellipticity under
compression below a stretch of 1/sqrt(3)) lies far outside the few-percent strains of the
objects fingerlift grasps; :func:`deformation_gradients` lets callers watch det F.

On linear triangles F is constant per element, so every integral is the element value times
h A_e, and the internal force and the consistent tangent are closed forms, vectorized over
the elements below:

    f_int[a, i] = h A_e P_iJ g_aJ,
    K_t[(a, i), (b, k)] = h A_e g_aJ A_iJkL g_bL,
    A_iJkL = delta_ik S_JL + lambda* F_iJ F_kL + mu ((F F^T)_ik delta_JL + F_iL F_kJ),

with g_a = grad N_a the reference gradients of the linear shape functions. The same forms
in scikit-fem's notation (:func:`skfem_forms`) read like the equations above; the tests
assemble them with scikit-fem and check the kernel against them.

Equilibria (:func:`solve_equilibrium`): f_int(u) = f_ext + F_c with three kinds of
constraints, which are what the solid's contact modes need:

* fixed dofs (u_d = value, any reaction),
* sliders: a node on a rigid circle |x - c| = R whose external force is F_n (n + rho t)
  (n = (x - c) / R, t = rot90 n, rho = mu sigma for Coulomb slip; rho = 0 frictionless),
  parametrized by its angle theta on the circle,
* segment contacts: a point of a boundary segment (i, i2) held by a rigid circle (centre c,
  radius R). With the current ends x_i, x_i2, e = x_i2 - x_i, L = |e|, the segment's unit
  normal n = rot90(e) / L and t = rot90(n), the contact point at the coordinate xi is

      p(xi) = (1 - xi) x_i + xi x_i2                                           (X1)

  and its force f on the object is shared by the segment's linear shape functions,

      F_i += (1 - xi) f,    F_i2 += xi f.                                      (X2)

  STICK (``seg_slip`` False): xi is fixed and the material point p(xi) is carried rigidly
  by the circle at the fixed offset r from its centre, f free (two multipliers f_x, f_y):

      g = p(xi) - c - r = 0.                                                   (X3)

  SLIP (``seg_slip`` True): the segment stays tangent to the circle at p(xi), xi free, and
  the force has the prescribed ratio rho (rho = mu sigma for Coulomb slip; unknowns xi, F_n):

      g = p(xi) - R n - c = 0,    f = F_n (n + rho t).                           (X4)

  (X4)'s normal component is the gap (x_i - c) . n - R = 0, its tangential one puts p(xi)
  at the foot of the centre on the segment's line;
* every other dof load-free.

Newton's method on the reduced unknowns (free dofs, slider angles, segment multipliers) with
a backtracking line
search (on the energy slope, :func:`_newton`), and load stepping when a full Newton solve
fails: the Newton homotopy R_tau(z) - (1 - tau) R_0(z_0) = 0, tau from 0 to 1 in adaptive
steps, with the prescribed displacements also stepped from the guess's values to theirs.
From the reference state (z_0 = 0) this is exactly incremental loading, f_int(u) = tau f_ext
with u_d = tau * value.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ExactSolveError
from .solid import plane_stress_lame

#: Newton converges when the largest residual is below this fraction of the load scale.
RESIDUAL_TOL = 1e-10
MAX_NEWTON = 25
#: Smallest load step (fraction of the whole) of the continuation before giving up.
MIN_LOAD_STEP = 1e-4
#: Line search: accept a step whose energy slope is at most this fraction of the initial one.
LS_SLOPE = 0.5
LS_ITERATIONS = 8
LS_MIN_STEP = 0.05
#: Depth of the Anderson acceleration of :class:`BoundaryChord`.
ANDERSON_DEPTH = 4


# -- the element kernel ---------------------------------------------------------------------------
def shape_gradients(nodes: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference gradients g_a = grad N_a (m, 3, 2), 1/m, and areas A_e (m,), m^2, of linear triangles."""
    X = nodes[triangles]  # (m, 3, 2)
    x, y = X[:, :, 0], X[:, :, 1]
    b = np.roll(y, -1, axis=1) - np.roll(y, -2, axis=1)  # y_j - y_k
    c = np.roll(x, -2, axis=1) - np.roll(x, -1, axis=1)  # x_k - x_j
    area = 0.5 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    return np.stack([b, c], axis=2) / (2.0 * area)[:, None, None], area


@dataclass(eq=False)
class ExactSolid:
    """St. Venant-Kirchhoff plane stress on a :class:`~fingerlift.fem.solid.SolidObject`'s mesh.

    Build it with :meth:`ExactSolid.of`. Displacements u are (2n,) in the dof order of the
    linear model (x0, y0, x1, y1, ...), metres; forces in newtons; energies in joules.
    """

    nodes: np.ndarray
    triangles: np.ndarray
    lam: float  # plane-stress lambda* (Pa)
    mu: float  # shear modulus (Pa)
    depth: float  # h (m)
    grads: np.ndarray = field(repr=False)  # (m, 3, 2)
    volume: np.ndarray = field(repr=False)  # h A_e (m,), m^3
    dofs: np.ndarray = field(repr=False)  # (m, 6)
    _rows: np.ndarray = field(repr=False)
    _cols: np.ndarray = field(repr=False)

    @classmethod
    def of(cls, obj) -> ExactSolid:
        """The exact counterpart of ``obj`` (same mesh, E, nu, depth)."""
        return cls.from_mesh(obj.nodes, obj.triangles, obj.young, obj.poisson, obj.depth)

    @classmethod
    def from_mesh(cls, nodes, triangles, young: float, poisson: float, depth: float) -> ExactSolid:
        nodes = np.asarray(nodes, float)
        triangles = np.asarray(triangles, np.int64)
        g, area = shape_gradients(nodes, triangles)
        if np.any(area <= 0):
            raise ValueError("every triangle must be counter-clockwise with positive area")
        dofs = np.empty((len(triangles), 6), np.int64)
        dofs[:, 0::2], dofs[:, 1::2] = 2 * triangles, 2 * triangles + 1
        lam, mu = plane_stress_lame(young, poisson)
        rows = np.repeat(dofs, 6, axis=1).ravel()
        cols = np.tile(dofs, (1, 6)).ravel()
        return cls(nodes, triangles, float(lam), float(mu), float(depth), g, depth * area, dofs, rows, cols)

    @property
    def n_dofs(self) -> int:
        return 2 * len(self.nodes)

    # kinematics and stress, per element
    def deformation_gradients(self, u: np.ndarray) -> np.ndarray:
        """F = I + grad u (m, 2, 2) of every triangle: F_iJ = delta_iJ + sum_a u_ai g_aJ."""
        ue = np.asarray(u, float).reshape(-1, 2)[self.triangles]  # (m, 3, 2)
        return np.eye(2) + np.einsum("eai,eaJ->eiJ", ue, self.grads)

    def _stress(self, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Green-Lagrange strain E and second Piola-Kirchhoff stress S (m, 2, 2) of each F."""
        E = 0.5 * (np.matmul(F.transpose(0, 2, 1), F) - np.eye(2))
        trE = E[:, 0, 0] + E[:, 1, 1]
        S = self.lam * trE[:, None, None] * np.eye(2) + 2.0 * self.mu * E
        return E, S

    def energy(self, u: np.ndarray) -> float:
        """Strain energy U(u) = sum_e h A_e (lambda*/2 (tr E)^2 + mu E:E), J."""
        E, _ = self._stress(self.deformation_gradients(u))
        trE = E[:, 0, 0] + E[:, 1, 1]
        W = 0.5 * self.lam * trE**2 + self.mu * np.einsum("eIJ,eIJ->e", E, E)
        return float(self.volume @ W)

    def _strain_operator(self, F: np.ndarray) -> np.ndarray:
        """B (m, 3, 6): the variation (dE_11, dE_22, 2 dE_12) = B du_e of the Green strain,
        B[0, (a, i)] = F_i1 g_a1, B[1, (a, i)] = F_i2 g_a2, B[2, (a, i)] = F_i1 g_a2 + F_i2 g_a1."""
        g = self.grads
        B = np.empty((len(F), 3, 3, 2))  # (e, row, a, i)
        B[:, 0] = g[:, :, 0, None] * F[:, None, :, 0]
        B[:, 1] = g[:, :, 1, None] * F[:, None, :, 1]
        B[:, 2] = g[:, :, 1, None] * F[:, None, :, 0] + g[:, :, 0, None] * F[:, None, :, 1]
        return B.reshape(-1, 3, 6)

    def internal_force(self, u: np.ndarray) -> np.ndarray:
        """f_int = dU/du (2n,), N: f_int[a, i] = sum_e h A_e (F S)_iJ g_aJ (component by component)."""
        U = np.asarray(u, float).reshape(-1, 2)
        ux, uy = U[self.triangles, 0], U[self.triangles, 1]  # (m, 3)
        gx, gy = self.grads[:, :, 0], self.grads[:, :, 1]
        F11, F12 = 1.0 + np.sum(ux * gx, 1), np.sum(ux * gy, 1)
        F21, F22 = np.sum(uy * gx, 1), 1.0 + np.sum(uy * gy, 1)
        E11 = 0.5 * (F11 * F11 + F21 * F21 - 1.0)
        E22 = 0.5 * (F12 * F12 + F22 * F22 - 1.0)
        E12 = 0.5 * (F11 * F12 + F21 * F22)
        lt = self.lam * (E11 + E22)
        S11, S22, S12 = lt + 2 * self.mu * E11, lt + 2 * self.mu * E22, 2 * self.mu * E12
        V = self.volume
        P11, P12 = V * (F11 * S11 + F12 * S12), V * (F11 * S12 + F12 * S22)
        P21, P22 = V * (F21 * S11 + F22 * S12), V * (F21 * S12 + F22 * S22)
        fe = np.empty((len(V), 3, 2))
        fe[:, :, 0] = P11[:, None] * gx + P12[:, None] * gy
        fe[:, :, 1] = P21[:, None] * gx + P22[:, None] * gy
        return np.bincount(self.dofs.ravel(), fe.reshape(-1), minlength=self.n_dofs)

    def element_tangents(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element tangents (m, 6, 6), N/m, and internal forces (m, 6), N, at ``u``.

        K_e = h A_e (B^T D B + G), the material part with the plane-stress matrix
        D = [[lambda* + 2 mu, lambda*, 0], [lambda*, lambda* + 2 mu, 0], [0, 0, mu]] and the
        geometric part G[(a, i), (b, k)] = delta_ik g_a . S g_b: this is
        g_aJ A_iJkL g_bL of the module docstring. f_e = h A_e B^T (S_11, S_22, S_12).
        """
        F = self.deformation_gradients(u)
        _, S = self._stress(F)
        B = self._strain_operator(F)
        lam, mu = self.lam, self.mu
        D = np.array([[lam + 2 * mu, lam, 0.0], [lam, lam + 2 * mu, 0.0], [0.0, 0.0, mu]])
        Bt = B.transpose(0, 2, 1)
        K = np.matmul(Bt, np.matmul(D, B))
        gSg = np.matmul(self.grads, np.matmul(S, self.grads.transpose(0, 2, 1)))  # (e, a, b)
        K[:, 0::2, 0::2] += gSg
        K[:, 1::2, 1::2] += gSg
        K *= self.volume[:, None, None]
        s = np.stack([S[:, 0, 0], S[:, 1, 1], S[:, 0, 1]], axis=1)
        fe = self.volume[:, None] * np.matmul(Bt, s[:, :, None])[:, :, 0]
        return 0.5 * (K + K.transpose(0, 2, 1)), fe

    def tangent(self, u: np.ndarray) -> sp.csr_matrix:
        """Consistent tangent stiffness K_t(u) = d f_int / du (2n x 2n, sparse), N/m."""
        return self.tangent_and_force(u)[0]

    def tangent_and_force(self, u: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
        """(K_t(u), f_int(u)) with one pass over the elements."""
        ke, fe = self.element_tangents(u)
        slot, indices, indptr = self._pattern
        data = np.bincount(slot, ke.ravel(), minlength=len(indices))
        K = sp.csr_matrix((data, indices, indptr), shape=(self.n_dofs, self.n_dofs))
        f = np.bincount(self.dofs.ravel(), fe.ravel(), minlength=self.n_dofs)
        return K, f

    @cached_property
    def _pattern(self):
        """The CSR pattern of K and the slot of every element entry in it (assembly by bincount)."""
        key = self._rows * self.n_dofs + self._cols
        uniq, slot = np.unique(key, return_inverse=True)
        rows, cols = np.divmod(uniq, self.n_dofs)
        indptr = np.searchsorted(rows, np.arange(self.n_dofs + 1))
        return slot.ravel(), cols.astype(np.int32), indptr.astype(np.int32)

    def jacobians(self, u: np.ndarray) -> np.ndarray:
        """det F (m,) of every triangle: <= 0 means an inverted element."""
        U = np.asarray(u, float).reshape(-1, 2)
        ux, uy = U[self.triangles, 0], U[self.triangles, 1]
        gx, gy = self.grads[:, :, 0], self.grads[:, :, 1]
        return ((1.0 + np.sum(ux * gx, 1)) * (1.0 + np.sum(uy * gy, 1))
                - np.sum(ux * gy, 1) * np.sum(uy * gx, 1))


def skfem_forms(lam: float, mu: float, depth: float):
    """The same energy, residual and tangent as scikit-fem forms (for ``ElementVector(ElementTriP1())``).

    Returns ``(energy, residual, tangent)``: a Functional, a LinearForm and a BilinearForm of
    the displacement field ``w["u"]`` (m), reading like the module docstring:
    U = h int W(E), r(v) = h int P : grad v, K_t(du, v) = h int (grad du S + F dS) : grad v.
    """
    from skfem import BilinearForm, Functional, LinearForm
    from skfem.helpers import ddot, grad, identity, mul, trace, transpose

    def kinematics(w):
        F = grad(w["u"]) + identity(grad(w["u"]))
        I = identity(F)
        E = 0.5 * (mul(transpose(F), F) - I)
        S = lam * trace(E) * I + 2.0 * mu * E
        return F, E, S, I

    @Functional
    def energy(w):
        _, E, _, _ = kinematics(w)
        return depth * (0.5 * lam * trace(E) ** 2 + mu * ddot(E, E))

    @LinearForm
    def residual(v, w):
        F, _, S, _ = kinematics(w)
        return depth * ddot(mul(F, S), grad(v))

    @BilinearForm
    def tangent(du, v, w):
        F, _, S, I = kinematics(w)
        dE = 0.5 * (mul(transpose(grad(du)), F) + mul(transpose(F), grad(du)))
        dS = lam * trace(dE) * I + 2.0 * mu * dE
        return depth * ddot(mul(grad(du), S) + mul(F, dS), grad(v))

    return energy, residual, tangent


# -- constrained equilibria ------------------------------------------------------------------------
def rot90(v: np.ndarray) -> np.ndarray:
    """Rotate (..., 2) vectors by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


@dataclass
class Constraints:
    """Kinematic constraints of an equilibrium (see the module docstring).

    Attributes
    ----------
    fixed : (k,) int array
        Prescribed dofs.
    values : (k,) ndarray
        Their displacements (m).
    sliders : (s,) int array
        Nodes on rigid circles.
    centres : (s, 2) ndarray
        Circle centres (m).
    radius : float or (s,) ndarray
        Circle radii R (m).
    rho : (s,) ndarray
        Force ratio: the external force on slider i is F_n (n + rho_i t), t = rot90 n.
    seg_nodes : (k, 2) int array
        Segment contacts (module docstring, eqs. X1-X4): the end nodes (i, i2) of each contact
        segment, in the outline's counter-clockwise order (so that rot90(x_i2 - x_i) points
        into the object).
    seg_centres : (k, 2) ndarray
        Their circles' centres (m).
    seg_radius : float or (k,) ndarray
        Their circles' radii R (m).
    seg_xi : (k,) ndarray
        STICK: the carried material point's coordinate; SLIP: the starting coordinate.
    seg_slip : (k,) bool array
        True for SLIP (eq. X4), False for STICK (eq. X3).
    seg_offset : (k, 2) ndarray
        STICK: the carried point's offset r from its centre (m); ignored for SLIP.
    seg_rho : (k,) ndarray
        SLIP: the force ratio rho of eq. (X4); ignored for STICK.
    seg_force : (k, 2) ndarray
        Starting guess of the segment contact forces f (N), default zero (the solved ones are
        :attr:`Equilibrium.seg_forces`).
    """

    fixed: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sliders: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    radius: object = 0.0
    rho: np.ndarray = field(default_factory=lambda: np.zeros(0))
    seg_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    seg_centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    seg_radius: object = 0.0
    seg_xi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    seg_slip: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    seg_offset: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    seg_rho: np.ndarray = field(default_factory=lambda: np.zeros(0))
    seg_force: np.ndarray | None = None

    def __post_init__(self):
        self.fixed = np.asarray(self.fixed, np.int64).ravel()
        self.values = np.asarray(self.values, float).ravel()
        self.sliders = np.asarray(self.sliders, np.int64).ravel()
        self.centres = np.asarray(self.centres, float).reshape(-1, 2)
        self.radius = np.broadcast_to(np.asarray(self.radius, float), self.sliders.shape).copy()
        self.rho = np.broadcast_to(np.asarray(self.rho, float), self.sliders.shape).copy()
        if len(self.values) != len(self.fixed) or len(self.centres) != len(self.sliders):
            raise ValueError("constraint arrays of different lengths")
        self.seg_nodes = np.asarray(self.seg_nodes, np.int64).reshape(-1, 2)
        k = len(self.seg_nodes)
        self.seg_centres = np.asarray(self.seg_centres, float).reshape(-1, 2)
        self.seg_radius = np.broadcast_to(np.asarray(self.seg_radius, float), (k,)).copy()
        self.seg_xi = np.broadcast_to(np.asarray(self.seg_xi, float), (k,)).copy()
        self.seg_slip = np.broadcast_to(np.asarray(self.seg_slip, bool), (k,)).copy()
        self.seg_offset = np.broadcast_to(np.asarray(self.seg_offset, float).reshape(-1, 2), (k, 2)).copy()
        self.seg_rho = np.broadcast_to(np.asarray(self.seg_rho, float), (k,)).copy()
        self.seg_force = (np.zeros((k, 2)) if self.seg_force is None
                          else np.broadcast_to(np.asarray(self.seg_force, float).reshape(-1, 2), (k, 2)).copy())
        if len(self.seg_centres) != k:
            raise ValueError("constraint arrays of different lengths")

    @property
    def n_segments(self) -> int:
        return len(self.seg_nodes)


def segment_constraints(cons: Constraints, x: np.ndarray, lam: np.ndarray):
    """Residuals and forces of the segment contacts (module docstring, eqs. X1-X4).

    Parameters
    ----------
    cons : Constraints
    x : (n, 2) ndarray
        Current node positions X + u (m).
    lam : (k, 2) ndarray
        The segment unknowns: STICK (f_x, f_y) in N; SLIP (xi, F_n), F_n in N.

    Returns
    -------
    g : (k, 2) ndarray
        Constraint residuals (m): p(xi) - c - r (X3) or p(xi) - R n - c (X4).
    f : (k, 2) ndarray
        Contact forces on the object (N).
    xi : (k,) ndarray
        Contact point coordinates.
    n, t : (k, 2) ndarrays
        The segments' unit normals (into the object) and tangents t = rot90 n.
    e : (k, 2) ndarray, L : (k,) ndarray
        Segment vectors x_i2 - x_i (m) and lengths (m).
    """
    i, i2 = cons.seg_nodes[:, 0], cons.seg_nodes[:, 1]
    e = x[i2] - x[i]
    L = np.linalg.norm(e, axis=1)
    n = rot90(e) / np.maximum(L, 1e-300)[:, None]
    t = rot90(n)
    slip = cons.seg_slip
    xi = np.where(slip, lam[:, 0], cons.seg_xi)
    p = x[i] + xi[:, None] * e
    g = np.where(slip[:, None], p - cons.seg_radius[:, None] * n, p - cons.seg_offset) - cons.seg_centres
    f = np.where(slip[:, None], lam[:, 1:2] * (n + cons.seg_rho[:, None] * t), lam)
    return g, f, xi, n, t, e, L


@dataclass
class Equilibrium:
    """A solved equilibrium.

    Attributes
    ----------
    u : (2n,) ndarray
        Displacements (m).
    reaction : (2n,) ndarray
        External constraint forces F_c = f_int(u) - f_ext (N); zero (to the tolerance) off the
        fixed dofs and sliders.
    residual : float
        Largest unbalanced force on the unknowns (N).
    iterations : int
        Newton iterations in all (over every load step).
    load_steps : int
        Load steps of the continuation (1: a plain Newton solve sufficed).
    seg_forces : (k, 2) ndarray
        The segment contacts' forces f (N); their shares (X2) are part of ``reaction``.
    seg_xi : (k,) ndarray
        The segment contact points' coordinates.
    """

    u: np.ndarray
    reaction: np.ndarray
    residual: float
    iterations: int
    load_steps: int
    seg_forces: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    seg_xi: np.ndarray = field(default_factory=lambda: np.zeros(0))


class _Reduced:
    """The reduced unknowns z = (u at the free dofs, slider angles, segment unknowns) and the map z -> u.

    The segment unknowns are two per segment contact (:func:`segment_constraints`): STICK
    (f_x, f_y), SLIP (xi, F_n). Their rows of the reduced residual are the constraints (X3),
    (X4) times the stiffness scale k_c = (lambda* + 2 mu) h (N/m), so that every row is a force
    (N) and one tolerance judges them all; the equilibrium rows carry the shares (X2) of their
    forces: R = W^T (f_int - f_ext - F_seg), F_seg the shares.
    """

    def __init__(self, model: ExactSolid, cons: Constraints):
        n = model.n_dofs
        self.model, self.cons = model, cons
        slide_dofs = np.concatenate([2 * cons.sliders, 2 * cons.sliders + 1]).astype(np.int64)
        taken = np.zeros(n, bool)
        taken[cons.fixed] = True
        if np.any(taken[slide_dofs]) or len(np.unique(cons.sliders)) != len(cons.sliders):
            raise ValueError("a dof is both fixed and on a slider, or a slider is given twice")
        taken[slide_dofs] = True
        self.free = np.flatnonzero(~taken)
        self.nf, self.ns, self.nk = len(self.free), len(cons.sliders), cons.n_segments
        self.kc = (model.lam + 2.0 * model.mu) * model.depth  # N/m: the constraint rows' scale

    def u_of(self, z: np.ndarray) -> np.ndarray:
        c, m = self.cons, self.model
        u = np.zeros(m.n_dofs)
        u[self.free] = z[: self.nf]
        u[c.fixed] = c.values
        if self.ns:
            th = z[self.nf: self.nf + self.ns]
            x = c.centres + c.radius[:, None] * np.column_stack([np.cos(th), np.sin(th)])
            i = c.sliders
            u[2 * i], u[2 * i + 1] = x[:, 0] - m.nodes[i, 0], x[:, 1] - m.nodes[i, 1]
        return u

    def lam_of(self, z: np.ndarray) -> np.ndarray:
        """The segment unknowns (k, 2) in z."""
        return z[self.nf + self.ns:].reshape(-1, 2)

    def z_of(self, u: np.ndarray) -> np.ndarray:
        """Unknowns of a displacement guess: slider angles from the nodes' directions to the
        centres, segment unknowns from ``cons.seg_force`` and ``cons.seg_xi``."""
        c = self.cons
        x = self.model.nodes[c.sliders] + np.asarray(u).reshape(-1, 2)[c.sliders]
        q = x - c.centres
        lam = c.seg_force.copy()
        if self.nk and np.any(c.seg_slip):
            xs = self.model.nodes + np.asarray(u).reshape(-1, 2)
            _, _, _, n, _, _, _ = segment_constraints(c, xs, lam)
            lam[c.seg_slip] = np.column_stack([c.seg_xi, np.sum(c.seg_force * n, axis=1)])[c.seg_slip]
        return np.concatenate([np.asarray(u)[self.free], np.arctan2(q[:, 1], q[:, 0]), lam.ravel()])

    def segments(self, z: np.ndarray, u: np.ndarray | None = None):
        """:func:`segment_constraints` at z, and the shares F_seg (2n,) of eq. (X2), N."""
        u = self.u_of(z) if u is None else u
        x = self.model.nodes + u.reshape(-1, 2)
        g, f, xi, n, t, e, L = segment_constraints(self.cons, x, self.lam_of(z))
        F = np.zeros(self.model.n_dofs)
        i, i2 = self.cons.seg_nodes[:, 0], self.cons.seg_nodes[:, 1]
        for d in range(2):
            np.add.at(F, 2 * i + d, (1.0 - xi) * f[:, d])
            np.add.at(F, 2 * i2 + d, xi * f[:, d])
        return (g, f, xi, n, t, e, L), F

    def residual(self, z: np.ndarray, f_ext: np.ndarray, jacobian: bool):
        """Reduced residual R(z) (N) and, if asked, its Jacobian dR/dz (sparse).

        Also returns u and the reaction f_int - f_ext (N, the segment shares included)."""
        c, nf, ns, nk = self.cons, self.nf, self.ns, self.nk
        u = self.u_of(z)
        if jacobian:
            K, f = self.model.tangent_and_force(u)
        else:
            K, f = None, self.model.internal_force(u)
        r = f - f_ext
        if nk:
            (g, fs, xi, ns_, ts, e, L), Fseg = self.segments(z, u)
            re = r - Fseg
        else:
            re = r
        th = z[nf: nf + ns]
        nrm = np.column_stack([np.cos(th), np.sin(th)])
        t = rot90(nrm)
        w = t - c.rho[:, None] * nrm  # (t - rho n) . F = 0 for F = F_n (n + rho t)
        rs = re.reshape(-1, 2)[c.sliders]
        R = np.concatenate([re[self.free], np.sum(w * rs, axis=1)] + ([self.kc * g.ravel()] if nk else []))
        if not jacobian:
            return R, u, r, None
        n, Nu = self.model.n_dofs, nf + ns
        i = c.sliders
        cols = np.r_[np.arange(nf), np.repeat(np.arange(nf, Nu), 2)]
        rows = np.r_[self.free, np.column_stack([2 * i, 2 * i + 1]).ravel()]
        Q = sp.csr_matrix((np.r_[np.ones(nf), (c.radius[:, None] * t).ravel()], (rows, cols)), shape=(n, Nu))
        W = sp.csr_matrix((np.r_[np.ones(nf), w.ravel()], (rows, cols)), shape=(n, Nu))
        if nk:
            dFu, dFl, Gu, Gl = self._segment_jacobians(xi, fs, ns_, ts, e, L, self.lam_of(z))
            K = K - dFu
        J = (W.T @ (K @ Q)).tocsr()
        if ns:  # d w / d theta = -n - rho t
            dw = -nrm - c.rho[:, None] * t
            J = J + sp.csr_matrix((np.sum(dw * rs, axis=1), (np.arange(nf, Nu), np.arange(nf, Nu))), shape=(Nu, Nu))
        if nk:
            J = sp.bmat([[J, -(W.T @ dFl)], [self.kc * (Gu @ Q), self.kc * Gl]], format="csr")
        return R, u, r, J

    def _segment_jacobians(self, xi, f, n, t, e, L, lam):
        """Derivatives of the shares F_seg (X2) and of the constraints g (X3, X4).

        With dn = (1/L) t n^T de and dt = -(1/L) n n^T de (de = du_i2 - du_i):

        * STICK: dF_i / df = (1 - xi) I, dF_i2 / df = xi I; dg / du_i = (1 - xi) I,
          dg / du_i2 = xi I;
        * SLIP, w = n + rho t, dw = (1/L) (t - rho n) n^T de: dF_i / du_i2 = -dF_i / du_i
          = (1 - xi) F_n dw/de, dF_i2 / du_i2 = -dF_i2 / du_i = xi F_n dw/de;
          dF / dxi = F_n (-w, w), dF / dF_n = ((1 - xi) w, xi w);
          dg / du_i = (1 - xi) I + (R/L) t n^T, dg / du_i2 = xi I - (R/L) t n^T, dg / dxi = e.

        Returns (dF/du (2n, 2n), dF/dlam (2n, 2k), dg/du (2k, 2n), dg/dlam (2k, 2k)), sparse.
        """
        c, ndof, k = self.cons, self.model.n_dofs, self.nk
        i, i2 = c.seg_nodes[:, 0], c.seg_nodes[:, 1]
        slip = c.seg_slip
        rho = c.seg_rho
        R = c.seg_radius
        I2 = np.eye(2)
        uu, ul, gu, gl = ([], [], []), ([], [], []), ([], [], []), ([], [], [])

        def put(lists, r0, c0, block):
            for a in range(block.shape[0]):
                for b in range(block.shape[1]):
                    if block[a, b] != 0.0:
                        lists[0].append(r0 + a)
                        lists[1].append(c0 + b)
                        lists[2].append(block[a, b])

        for q in range(k):
            a, b, x_ = 2 * i[q], 2 * i2[q], float(xi[q])
            col = 2 * q
            if not slip[q]:
                put(ul, a, col, (1 - x_) * I2)
                put(ul, b, col, x_ * I2)
                put(gu, col, a, (1 - x_) * I2)
                put(gu, col, b, x_ * I2)
                continue
            Fn = float(lam[q, 1])
            w = n[q] + rho[q] * t[q]
            dw = np.outer(t[q] - rho[q] * n[q], n[q]) / L[q]
            put(uu, a, a, -(1 - x_) * Fn * dw)
            put(uu, a, b, (1 - x_) * Fn * dw)
            put(uu, b, a, -x_ * Fn * dw)
            put(uu, b, b, x_ * Fn * dw)
            put(ul, a, col, np.column_stack([-Fn * w, (1 - x_) * w]))
            put(ul, b, col, np.column_stack([Fn * w, x_ * w]))
            tn = (R[q] / L[q]) * np.outer(t[q], n[q])
            put(gu, col, a, (1 - x_) * I2 + tn)
            put(gu, col, b, x_ * I2 - tn)
            put(gl, col, col, np.column_stack([e[q], np.zeros(2)]))
        def mk(lists, shape):
            return sp.csr_matrix((lists[2], (lists[0], lists[1])), shape=shape)

        return (mk(uu, (ndof, ndof)), mk(ul, (ndof, 2 * k)), mk(gu, (2 * k, ndof)), mk(gl, (2 * k, 2 * k)))

    def equilibrium(self, z, f_ext, iterations, steps) -> Equilibrium:
        R, u, r, _ = self.residual(z, f_ext, False)
        if self.nk:
            (_, fs, xi, _, _, _, _), _ = self.segments(z, u)
        else:
            fs, xi = np.zeros((0, 2)), np.zeros(0)
        return Equilibrium(u, r, float(np.abs(R).max(initial=0.0)), iterations, steps, fs, xi)


def solve_equilibrium(model: ExactSolid, cons: Constraints, f_ext: np.ndarray, guess: np.ndarray | None = None,
                      scale: float | None = None, max_newton: int = MAX_NEWTON,
                      rtol: float = RESIDUAL_TOL) -> Equilibrium:
    """Equilibrium f_int(u) = f_ext + F_c under ``cons`` (module docstring).

    Parameters
    ----------
    model : ExactSolid
    cons : Constraints
    f_ext : (2n,) ndarray
        Dead external load (N), e.g. gravity.
    guess : (2n,) ndarray, optional
        Starting displacements (m); default zero (the reference). Slider angles start from
        the directions of the guessed node positions to their centres.
    scale : float, optional
        Force scale (N) of the convergence test (rtol * scale); default the largest of
        |f_ext| summed, the largest internal force at the guess and the largest residual at
        the guess with the prescribed displacements applied.
    max_newton : int
        Newton iterations per load step.
    rtol : float
        Convergence: largest residual <= rtol * scale.

    Raises
    ------
    ExactSolveError
        No convergence even with load steps down to MIN_LOAD_STEP.
    """
    f_ext = np.asarray(f_ext, float)
    u0 = np.zeros(model.n_dofs) if guess is None else np.asarray(guess, float).ravel()
    v0 = u0[cons.fixed]

    def at(tau: float) -> _Reduced:  # the prescribed displacements are stepped with the load
        return _Reduced(model, replace(cons, values=v0 + tau * (cons.values - v0)))

    red = at(0.0)
    z0 = red.z_of(u0)
    R0, _, _, _ = red.residual(z0, f_ext, False)
    if scale is None:  # the load, or the forces the prescribed displacements cause
        R1 = at(1.0).residual(z0, f_ext, False)[0]
        scale = max(float(np.abs(f_ext).sum()), float(np.abs(model.internal_force(u0)).max()),
                    float(np.abs(R1).max(initial=0.0)), 1e-300)
    tol = rtol * scale
    total_iter, steps = 0, 0
    z, tau, h = z0, 0.0, 1.0
    while True:
        target = min(1.0, tau + h)
        shift = (1.0 - target) * R0
        red = at(target)
        z_new, ok, it = _newton(red, z, f_ext, shift, tol, max_newton)
        total_iter += it
        if ok:
            z, tau, steps = z_new, target, steps + 1
            if tau >= 1.0:
                break
            h = min(2.0 * h, 1.0 - tau)
        else:
            h *= 0.5
            if h < MIN_LOAD_STEP:
                raise ExactSolveError(f"no exact equilibrium: Newton fails below a load step of {MIN_LOAD_STEP:g}"
                                      f" (reached {tau:.3g} of the load)")
    return red.equilibrium(z, f_ext, total_iter, steps)


def _newton(red: _Reduced, z: np.ndarray, f_ext: np.ndarray, shift: np.ndarray, tol: float, max_iter: int):
    """Newton with a line search on the energy slope s(a) = dz . R(z + a dz).

    For a conservative system s is the derivative of the potential along the Newton
    direction; the step a is accepted when |s(a)| <= LS_SLOPE |s(0)| (a regula falsi on s
    between 0 and 1 otherwise), which, unlike a residual-norm merit, does not stall a stiff
    structure (a slender beam) whose full Newton step raises the residual on the way to
    convergence. With friction (rho != 0) and with segment contacts (whose multiplier rows
    make the system a saddle point) the same slope is used as a heuristic; the load stepping
    of :func:`solve_equilibrium` catches what it misses.
    """
    R, _, _, J = red.residual(z, f_ext, True)
    R = R - shift
    for it in range(1, max_iter + 1):
        if np.abs(R).max(initial=0.0) <= tol:
            return z, True, it - 1
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", spla.MatrixRankWarning)
                dz = spla.spsolve(J.tocsc(), -R)
        except RuntimeError:
            return z, False, it
        if not np.all(np.isfinite(dz)):
            return z, False, it
        s0 = float(dz @ R)
        Rt, _, _, Jt = red.residual(z + dz, f_ext, True)
        Rt = Rt - shift
        s1 = float(dz @ Rt)
        a = 1.0
        if s0 < 0.0 and s1 > -LS_SLOPE * s0 and np.abs(Rt).max() > tol:  # overshoot: regula falsi on s(a)
            lo, s_lo, hi, s_hi = 0.0, s0, 1.0, s1
            for _ in range(LS_ITERATIONS):
                a = lo - s_lo * (hi - lo) / (s_hi - s_lo)
                Ra = red.residual(z + a * dz, f_ext, False)[0] - shift
                sa = float(dz @ Ra)
                if abs(sa) <= LS_SLOPE * abs(s0):
                    break
                if sa > 0.0:
                    hi, s_hi = a, sa
                else:
                    lo, s_lo = a, sa
            a = max(a, LS_MIN_STEP)
            Rt, _, _, Jt = red.residual(z + a * dz, f_ext, True)
            Rt = Rt - shift
        if not np.all(np.isfinite(Rt)):
            return z, False, it
        z, R, J = z + a * dz, Rt, Jt
    return z, bool(np.abs(R).max(initial=0.0) <= tol), max_iter


# -- the fast path: a chord iteration on the reference stiffness condensed onto the boundary -------
class BoundaryChord:
    """Equilibria whose constraints touch only the first ``nb`` nodes, by a chord (modified
    Newton) iteration with the reference tangent K_0 = K_t(0) (the linear K) condensed once
    onto those nodes.

    With the interior dofs I load-free but for the dead load, a correction du solves
    K_0 du = -r + F_c: du_I = -K_II^{-1} r_I - X du_b with X = K_II^{-1} K_Ib, and on the
    boundary S du_b = -(r_b - K_bI K_II^{-1} r_I) + F_c with S = K_bb - K_bI X (both computed
    once, one sparse factorization of K_II). The boundary correction is reduced to the free
    boundary dofs and the slider angles exactly as in :func:`solve_equilibrium`
    (du_b = Q dz, rows projected by W), a small dense solve. Each iteration costs one
    internal-force evaluation, two triangular solves and an (m x m) dense solve, m the
    boundary unknowns (its matrix W^T S Q is formed and factorized once per solve, at the
    guess's slider angles), and contracts the error by about |K_0^{-1} (K_t - K_0)|: the strains
    and rotations, a few percent for the states of a plan. It gives up (returns None) when
    the residual stops contracting; callers then use :func:`solve_equilibrium`.
    """

    def __init__(self, model: ExactSolid, nb: int, u_ref: np.ndarray | None = None):
        self.model, self.nb = model, int(nb)
        n = model.n_dofs
        b, I = np.arange(2 * nb), np.arange(2 * nb, n)
        K0 = model.tangent(np.zeros(n) if u_ref is None else np.asarray(u_ref, float).ravel())
        self.lu = spla.splu(K0[I][:, I].tocsc())
        self.K_Ib = K0[I][:, b].toarray()
        self.X = self.lu.solve(self.K_Ib)
        S = K0[b][:, b].toarray() - self.K_Ib.T @ self.X
        self.S = 0.5 * (S + S.T)

    def solve(self, cons: Constraints, f_ext: np.ndarray, guess: np.ndarray, scale: float,
              max_iter: int = 30, rtol: float = RESIDUAL_TOL) -> Equilibrium | None:
        """The equilibrium of :func:`solve_equilibrium` from ``guess``, or None if the chord stalls.

        The chord steps are Anderson-accelerated (depth ANDERSON_DEPTH): the next iterate is the
        combination of the last chord updates that minimizes the linearized update, which turns
        the chord's linear contraction (about 0.1 per step next to a point-like finger contact,
        where the local strains are largest) into a few iterations.

        Segment contacts (eqs. X1-X4) add their unknowns to the boundary's: the chord matrix is

            [ W^T (S - dF_seg/du) Q    -W^T dF_seg/dlam ]
            [ k_c dg/du Q               k_c dg/dlam      ]

        at the guess (the derivatives of :meth:`_Reduced._segment_jacobians`), the right-hand
        side the current reduced residual with the interior condensed out.
        """
        nb2 = 2 * self.nb
        red = _Reduced(self.model, cons)
        if (np.any(cons.fixed >= nb2) or np.any(cons.sliders >= self.nb)
                or np.any(cons.seg_nodes >= self.nb)):
            raise ValueError("BoundaryChord: constraints must touch only the boundary nodes")
        nf, ns, nk = red.nf, red.ns, red.nk
        fb = np.flatnonzero(red.free < nb2)  # positions in z of the free boundary dofs
        fi = np.flatnonzero(red.free >= nb2)  # ... of the interior dofs (all of them, in order)
        cols_b = red.free[fb]
        i = cons.sliders
        z = red.z_of(guess)
        tol = rtol * scale
        errs = []
        Zs, Fs = [], []  # Anderson history: iterates and their chord updates
        for it in range(max_iter + 1):
            R, u, r, _ = red.residual(z, f_ext, False)
            err = float(np.abs(R).max(initial=0.0))
            if err <= tol:
                return red.equilibrium(z, f_ext, it, 1)
            if not np.isfinite(err) or (len(errs) >= 3 and err > 0.5 * errs[-3]):
                return None  # not halved in three iterations: stalled
            errs.append(err)
            if nk:  # the equilibrium rows carry the segment shares (X2)
                (g, *_), Fseg = red.segments(z, u)
                r = r - Fseg
            y = self.lu.solve(r[nb2:])
            rt = r[:nb2] - self.K_Ib.T @ y
            if it == 0:  # the chord matrix, at the guess's slider angles, factorized once
                th = z[nf: nf + ns]
                nrm = np.column_stack([np.cos(th), np.sin(th)])
                t = rot90(nrm)
                w = t - cons.rho[:, None] * nrm
                m = len(fb) + ns
                Q = np.zeros((nb2, m))
                W = np.zeros((nb2, m))
                Q[cols_b, np.arange(len(fb))] = W[cols_b, np.arange(len(fb))] = 1.0
                k = len(fb) + np.arange(ns)
                for d in range(2):
                    Q[2 * i + d, k] = cons.radius * t[:, d]
                    W[2 * i + d, k] = w[:, d]
                A = W.T @ self.S @ Q
                if nk:
                    (_, fs, xi, sn, st, se, sL), _ = red.segments(z, u)
                    dFu, dFl, Gu, Gl = red._segment_jacobians(xi, fs, sn, st, se, sL, red.lam_of(z))
                    dFu = dFu[:nb2][:, :nb2].toarray()
                    A = np.block([[A - W.T @ dFu @ Q, -(W.T @ dFl[:nb2].toarray())],
                                  [red.kc * (Gu[:, :nb2].toarray() @ Q), red.kc * Gl.toarray()]])
                if not np.all(np.isfinite(A)):
                    return None
                lu_A = la.lu_factor(A, check_finite=False)
                piv = np.abs(np.diag(lu_A[0]))
                if piv.min(initial=np.inf) <= 1e-13 * piv.max(initial=0.0):  # the constraints do not hold the object
                    return None
            # the right-hand side with the current slider rows (t - rho n) . r, which define R
            th = z[nf: nf + ns]
            nrm = np.column_stack([np.cos(th), np.sin(th)])
            w_now = rot90(nrm) - cons.rho[:, None] * nrm
            parts = [rt[cols_b], np.sum(w_now * rt.reshape(-1, 2)[i], axis=1)]
            if nk:
                parts.append(red.kc * g.ravel())
            dzb = la.lu_solve(lu_A, -np.concatenate(parts), check_finite=False)
            dub = Q @ dzb[:m]
            dz = np.empty_like(z)
            dz[fi] = -y - self.X @ dub
            dz[fb] = dzb[: len(fb)]
            dz[nf:] = dzb[len(fb):]
            Zs.append(z)
            Fs.append(dz)
            if len(Zs) > ANDERSON_DEPTH + 1:
                Zs.pop(0)
                Fs.pop(0)
            if len(Zs) > 1:  # z+ = sum_k a_k (z_k + dz_k), sum a_k = 1, minimizing |sum a_k dz_k|
                dF = np.column_stack([Fs[k + 1] - Fs[k] for k in range(len(Fs) - 1)])
                gam, *_ = np.linalg.lstsq(dF, dz, rcond=None)
                dG = np.column_stack([(Zs[k + 1] + Fs[k + 1]) - (Zs[k] + Fs[k]) for k in range(len(Zs) - 1)])
                z = z + dz - dG @ gam
            else:
                z = z + dz
        return None
