"""Solid objects: a plane-stress triangle mesh (Section II of the paper).

The strain energy of the solid is

    U = (E h / (4 (1 + nu))) * integral over S of
        (2 / (1 - nu) * (eps_x^2 + 2 nu eps_x eps_y + eps_y^2) + gamma_xy^2) dx dy,

with h the depth along z. This is plane stress: sigma = lambda* tr(eps) I + 2 mu eps with
lambda* = E nu / (1 - nu^2) and mu = E / (2 (1 + nu)). It is discretized on linear
(constant-strain) triangles, so U = 1/2 u^T K u with K assembled element by element.

The mesh is a quality mesh of the outline made with Triangle. No Steiner point goes on the
boundary, so the first ``nb`` mesh nodes are the outline's nodes in their order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import triangle

from ..constants import GRAVITY
from ..errors import FingerliftError


def default_max_area(outline: np.ndarray) -> float:
    """The area (m^2) of an equilateral triangle whose side is the mean boundary spacing."""
    spacing = np.hypot(*(np.roll(outline, -1, axis=0) - outline).T).mean()
    return float(np.sqrt(3.0) / 4.0 * spacing**2)


def area_switch(max_area: float) -> str:
    """Triangle's switches for a quality mesh with triangles of at most ``max_area`` (m^2).

    Triangle reads the number after ``a`` as plain digits (``a1e-5`` would be read as
    ``a1``), so it is written in fixed point with at least 12 decimals and at least six
    significant digits.
    """
    if not np.isfinite(max_area) or max_area <= 0:
        raise ValueError(f"max_area must be positive and finite, got {max_area!r}")
    decimals = max(12, 6 - int(np.floor(np.log10(max_area))))
    return f"pqYa{max_area:.{decimals}f}"


def triangle_areas(nodes: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed areas (m^2) of the triangles: positive when counter-clockwise."""
    a, b, c = (nodes[triangles[:, k]] for k in range(3))
    ab, ac = b - a, c - a
    return 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])


def boundary_edges(triangles: np.ndarray) -> np.ndarray:
    """Edges (k, 2) that belong to exactly one triangle, each as (smaller, larger) node."""
    edges = np.sort(np.vstack([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    return unique[count == 1]


def mesh_outline(outline: np.ndarray, max_area: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Quality triangle mesh of a CCW outline, keeping the outline as the exact boundary.

    Parameters
    ----------
    outline : (nb, 2) ndarray
        Boundary nodes (m), counter-clockwise, no repeated closing point.
    max_area : float, optional
        Largest triangle area (m^2); default :func:`default_max_area`. Triangle does not
        split the boundary, so next to it the triangles stay about as large as the
        boundary spacing allows (up to :func:`default_max_area`) even when ``max_area``
        is smaller; refine the boundary (more outline nodes) for a uniformly fine mesh.

    Returns
    -------
    nodes : (n, 2) ndarray
        Mesh nodes (m); ``nodes[:nb]`` is ``outline``, unchanged.
    triangles : (m, 3) int ndarray
        Node indices of each triangle, counter-clockwise.
    """
    outline = np.ascontiguousarray(outline, dtype=float)
    nb = len(outline)
    if max_area is None:
        max_area = default_max_area(outline)
    i = np.arange(nb)
    pslg = {"vertices": outline, "segments": np.column_stack([i, (i + 1) % nb])}
    out = triangle.triangulate(pslg, area_switch(max_area))
    nodes, tris = np.asarray(out["vertices"], float), np.asarray(out["triangles"], np.int64)  # CCW triangles
    expected = np.unique(np.sort(pslg["segments"], axis=1), axis=0)
    if not np.array_equal(nodes[:nb], outline) or not np.array_equal(boundary_edges(tris), expected):
        raise FingerliftError("the triangle mesh does not keep the outline as its boundary (is the outline simple?)")
    return nodes, tris


def plane_stress_lame(young: float, poisson: float) -> tuple[float, float]:
    """Plane-stress Lame parameters (Pa): lambda* = E nu / (1 - nu^2), mu = E / (2 (1 + nu))."""
    return young * poisson / (1.0 - poisson**2), young / (2.0 * (1.0 + poisson))


def element_stiffness(corners: np.ndarray, lam: float, mu: float, depth: float) -> np.ndarray:
    """Constant-strain triangle stiffness matrices (m, 6, 6), N/m, dofs x0, y0, x1, y1, x2, y2.

    K_e = depth * A_e * B^T D B with strain (eps_x, eps_y, gamma_xy) = B u_e,
    B = 1/(2 A_e) [[b0, 0, b1, 0, b2, 0], [0, c0, 0, c1, 0, c2], [c0, b0, c1, b1, c2, b2]],
    b_i = y_j - y_k, c_i = x_k - x_j for (i, j, k) cyclic, and
    D = [[lam + 2 mu, lam, 0], [lam, lam + 2 mu, 0], [0, 0, mu]].

    Parameters
    ----------
    corners : (m, 3, 2) ndarray
        Corner positions (m) of each triangle, counter-clockwise.
    lam, mu : float
        Lame parameters (Pa); pass the plane-stress lambda* for plane stress.
    depth : float
        Extent along z (m).
    """
    x, y = corners[:, :, 0], corners[:, :, 1]
    b = np.roll(y, -1, axis=1) - np.roll(y, -2, axis=1)
    c = np.roll(x, -2, axis=1) - np.roll(x, -1, axis=1)
    area = 0.5 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    B = np.zeros((len(corners), 3, 6))
    B[:, 0, 0::2] = b
    B[:, 1, 1::2] = c
    B[:, 2, 0::2] = c
    B[:, 2, 1::2] = b
    B /= (2.0 * area)[:, None, None]
    D = np.array([[lam + 2 * mu, lam, 0.0], [lam, lam + 2 * mu, 0.0], [0.0, 0.0, mu]])
    ke = (depth * area)[:, None, None] * np.einsum("eki,kl,elj->eij", B, D, B, optimize=True)
    return 0.5 * (ke + ke.transpose(0, 2, 1))  # exactly symmetric, not just to round-off


@dataclass(frozen=True)
class SolidObject:
    """A solid plane-stress object: linear triangles over the region inside the outline.

    Parameters
    ----------
    nodes : (n, 2) ndarray
        Reference positions (m) of all mesh nodes, placed on the table; the first
        ``n_boundary`` are the boundary nodes, counter-clockwise.
    triangles : (m, 3) int ndarray
        Node indices of each triangle, counter-clockwise.
    n_boundary : int
        Number of boundary nodes nb.
    young : float
        Young's modulus E (Pa).
    poisson : float
        Poisson's ratio nu.
    density : float
        Density rho (kg/m^3).
    depth : float
        Extent along z, the thickness h of the paper (m).
    """

    nodes: np.ndarray
    triangles: np.ndarray
    n_boundary: int
    young: float
    poisson: float
    density: float
    depth: float

    kind = "solid"

    @classmethod
    def from_outline(
        cls,
        outline: np.ndarray,
        young: float,
        poisson: float,
        density: float,
        depth: float,
        max_area: float | None = None,
    ) -> "SolidObject":
        """Mesh a CCW outline (m) with triangles of at most ``max_area`` (m^2, see :func:`mesh_outline`)."""
        nodes, tris = mesh_outline(outline, max_area)
        return cls(nodes, tris, len(outline), float(young), float(poisson), float(density), float(depth))

    @classmethod
    def from_scenario(cls, scenario) -> "SolidObject":
        o, m = scenario.spec.object, scenario.spec.material
        return cls.from_outline(scenario.outline, m.young, m.poisson, m.density, o.depth, o.max_area)

    # -- geometry -----------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.nodes)

    @property
    def boundary(self) -> np.ndarray:
        """Indices of the boundary nodes, counter-clockwise: ``arange(nb)``."""
        return np.arange(self.n_boundary)

    def triangle_areas(self) -> np.ndarray:
        """Area of each triangle (m^2)."""
        return triangle_areas(self.nodes, self.triangles)

    @property
    def area(self) -> float:
        """Area of the region S (m^2)."""
        return float(self.triangle_areas().sum())

    @property
    def weight(self) -> float:
        """Total weight rho g h S (N)."""
        return self.density * GRAVITY * self.depth * self.area

    @property
    def lame(self) -> tuple[float, float]:
        """Plane-stress Lame parameters (lambda*, mu), Pa."""
        return plane_stress_lame(self.young, self.poisson)

    # -- FEM ----------------------------------------------------------------------
    def element_dofs(self) -> np.ndarray:
        """Global dofs (m, 6) of each triangle: x0, y0, x1, y1, x2, y2."""
        dofs = np.empty((len(self.triangles), 6), dtype=np.int64)
        dofs[:, 0::2] = 2 * self.triangles
        dofs[:, 1::2] = 2 * self.triangles + 1
        return dofs

    def stiffness(self) -> sp.csr_matrix:
        """Stiffness K (2n x 2n, N/m), dof order x0, y0, x1, y1, ...: plane stress, sum of K_e."""
        ke = element_stiffness(self.nodes[self.triangles], *self.lame, self.depth)
        dofs = self.element_dofs()
        rows = np.repeat(dofs, 6, axis=1).ravel()
        cols = np.tile(dofs, (1, 6)).ravel()
        K = sp.coo_matrix((ke.ravel(), (rows, cols)), shape=(2 * self.n, 2 * self.n))
        return K.tocsr()

    def gravity(self) -> np.ndarray:
        """Gravity load G (2n,, N): rho g h A_e / 3 to each vertex of each triangle, along -y."""
        share = np.repeat(self.triangle_areas() / 3.0, 3)
        G = np.zeros(2 * self.n)
        G[1::2] = -self.density * GRAVITY * self.depth * np.bincount(self.triangles.ravel(), share, minlength=self.n)
        return G
