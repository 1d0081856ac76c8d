"""The 3-D object seen by the contact solver: its compliance on the surface and the fingertips.

The object is any linear elastic tetrahedral model with the interface of :class:`Solid3DLike`
(reference nodes, boundary triangles, stiffness K and gravity load G, both in the dof order
x0, y0, z0, x1, ...). Section II of the paper condenses K onto the contact dofs; in 3-D the
surface has thousands of dofs, so the condensation is built lazily: K is factorized once
(sparse LU) with six dofs pinned, and a column of the compliance

    W = P K_p^{-1} P^T        (m/N; P puts the unpinned dofs back, the pinned ones at zero)

is solved only for a dof a contact actually touches, and kept. For a load f in equilibrium
(V^T f = 0, V the six rigid modes) u = W f solves K u = f, and every solution is u = W f + V a
(eq. 2 of the paper with the rigid amplitudes a): the pinned rows of K u - f vanish because
V^T (K u - f) = 0 and the six pinned rows of V are independent (chosen by a pivoted QR of V^T).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import FingerliftError


class ContactError(FingerliftError, RuntimeError):
    """The quasi-static 3-D contact problem has no (unique) solution along the motion."""


class Solid3DLike(Protocol):
    """What the contact solver needs of a 3-D object (``fingerlift.fem.solid3d.Solid3D``)."""

    nodes: np.ndarray  # (n, 3) reference positions (m), min y = 0
    elements: np.ndarray  # (m, 4) or (m, 10)
    surface: np.ndarray  # (k, 3) boundary triangles (corner nodes), outward-oriented
    size: float  # largest extent (m)
    weight: float  # (N)

    def stiffness(self) -> sp.csr_matrix: ...

    def gravity(self) -> np.ndarray: ...

    def surface_nodes(self) -> np.ndarray: ...


@dataclass(frozen=True)
class Fingertip:
    """A rigid fingertip: a sphere of radius R about its centre c, or, with ``axis`` set, an
    infinite cylinder of radius R about the line through c along the unit vector ``axis``
    (the 2-D fingertip extruded along z for ``axis = (0, 0, 1)``).

    The distance of a point x from the fingertip's core is |q| with q = x - c for the sphere
    and q = (I - a a^T)(x - c) for the cylinder; the point is outside the fingertip when
    |q| >= R.
    """

    radius: float
    axis: tuple | None = None

    def __post_init__(self):
        if not self.radius > 0:
            raise ValueError("fingertip radius must be positive")
        if self.axis is not None:
            a = np.asarray(self.axis, float)
            object.__setattr__(self, "axis", tuple(a / np.linalg.norm(a)))

    def offset(self, x: np.ndarray, c: np.ndarray) -> np.ndarray:
        """q (..., 3): x - c with, for a cylinder, its component along the axis taken off (m)."""
        q = np.asarray(x, float) - c
        if self.axis is not None:
            a = np.asarray(self.axis)
            q = q - (q @ a)[..., None] * a
        return q


def rigid_modes3(nodes: np.ndarray) -> np.ndarray:
    """The six rigid-body displacements (3n, 6) of ``nodes`` (n, 3): three translations and the
    (linearized) rotations about the centroid, orthonormal columns."""
    n = len(nodes)
    c = nodes - nodes.mean(axis=0)
    V = np.zeros((3 * n, 6))
    for k in range(3):
        V[k::3, k] = 1.0
    x, y, z = c.T
    V[1::3, 3], V[2::3, 3] = -z, y  # about x
    V[0::3, 4], V[2::3, 4] = z, -x  # about y
    V[0::3, 5], V[1::3, 5] = -y, x  # about z
    Q, _ = np.linalg.qr(V)
    return Q * np.sign(np.sum(Q * V, axis=0))


def factorize(K: sp.spmatrix):
    """Sparse LU of the symmetric positive definite K (the stiffness with six dofs pinned).

    The minimum-degree ordering of K + K^T with diagonal pivots (SuperLU's symmetric mode): K is
    positive definite, so no pivoting is needed for stability, and keeping the symmetric
    ordering is about ten times faster to factor and three times faster to solve than the default
    threshold pivoting, which reorders the rows (measured on the 5,128-node soft ellipsoid,
    docs/contact3d.md, "Where the time goes").
    """
    return spla.splu(sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                     options=dict(SymmetricMode=True))


@dataclass(eq=False)
class SurfaceCompliance:
    """The object's compliance on its surface dofs, solved column by column on demand.

    Build it with :meth:`SurfaceCompliance.of`.

    Attributes
    ----------
    nodes : (n, 3) ndarray
        Reference node positions (m).
    surface : (k, 3) ints
        Outward-oriented boundary triangles.
    surf_nodes : (ns,) ints
        The nodes of the surface triangles, sorted.
    V : (3n, 6) ndarray
        Orthonormal rigid modes.
    G : (3n,) ndarray
        Gravity load (N).
    uG : (3n,) ndarray
        W G (m): the particular displacement of gravity alone.
    weight, size : float
        Scales of the force and length tolerances (N, m).
    """

    nodes: np.ndarray
    surface: np.ndarray
    surf_nodes: np.ndarray
    V: np.ndarray
    G: np.ndarray
    uG: np.ndarray
    weight: float
    size: float
    free: np.ndarray = field(repr=False)
    lu: object = field(repr=False)
    _row: np.ndarray = field(repr=False)  # global dof -> row in the surface block, -1 elsewhere
    _cols: dict = field(default_factory=dict, repr=False)  # global dof -> column (3 ns,)

    @classmethod
    def of(cls, obj: Solid3DLike) -> "SurfaceCompliance":
        nodes = np.asarray(obj.nodes, float)
        K = sp.csr_matrix(obj.stiffness())
        G = np.asarray(obj.gravity(), float)
        V = rigid_modes3(nodes)
        _, _, piv = la.qr(V.T, pivoting=True, mode="economic")
        pinned = np.sort(piv[:6])
        free = np.setdiff1d(np.arange(3 * len(nodes)), pinned)
        lu = factorize(K[free][:, free])
        surface = np.asarray(obj.surface, np.int64)
        surf_nodes = np.unique(surface)
        row = np.full(3 * len(nodes), -1, np.int64)
        sd = (3 * surf_nodes[:, None] + np.arange(3)).ravel()
        row[sd] = np.arange(len(sd))
        size = float(getattr(obj, "size", np.ptp(nodes, axis=0).max()))
        out = cls(nodes, surface, surf_nodes, V, G, np.zeros(0), float(obj.weight), size, free, lu, row)
        out.uG = out.solve(G)
        return out

    @property
    def n(self) -> int:
        return len(self.nodes)

    def solve(self, f: np.ndarray) -> np.ndarray:
        """W f (3n,) or (3n, k): the displacement with the pinned dofs at zero (m)."""
        f = np.asarray(f, float)
        out = np.zeros(f.shape)
        out[self.free] = self.lu.solve(np.ascontiguousarray(f[self.free]))
        return out

    def surface_dofs(self, nodes) -> np.ndarray:
        return (3 * np.asarray(nodes, np.int64)[:, None] + np.arange(3)).ravel()

    def columns(self, dofs: np.ndarray) -> np.ndarray:
        """W restricted to (every surface dof) x ``dofs`` (3 ns, len(dofs)), solving the missing
        columns in one batch."""
        dofs = np.asarray(dofs, np.int64)
        missing = [int(d) for d in np.unique(dofs) if int(d) not in self._cols]
        if missing:
            E = np.zeros((3 * self.n, len(missing)))
            E[missing, np.arange(len(missing))] = 1.0
            X = self.solve(E)
            sd = self.surface_dofs(self.surf_nodes)
            for k, d in enumerate(missing):
                self._cols[d] = X[sd, k].copy()
        if not len(dofs):
            return np.zeros((3 * len(self.surf_nodes), 0))
        return np.column_stack([self._cols[int(d)] for d in dofs])

    def rows(self, dofs: np.ndarray) -> np.ndarray:
        """Rows of the surface block for global surface ``dofs``."""
        r = self._row[np.asarray(dofs, np.int64)]
        if np.any(r < 0):
            raise ValueError("a contact dof off the surface")
        return r
