"""Solid objects: a plane-stress triangle mesh (Section II of the paper).

The strain energy of the solid is

    U = (E h / (4 (1 + nu))) * integral over S of
        (2 / (1 - nu) * (eps_x^2 + 2 nu eps_x eps_y + eps_y^2) + gamma_xy^2) dx dy,

with h the depth along z. This is plane stress: sigma = lambda* tr(eps) I + 2 mu eps with
lambda* = E nu / (1 - nu^2) and mu = E / (2 (1 + nu)). It is discretized on linear
(constant-strain) triangles, so U = 1/2 u^T K u with K assembled element by element.

The mesh is a quality mesh of the outline made with Triangle. No Steiner point goes on the
boundary, so the first ``nb`` mesh nodes are the outline's nodes in their order.

Graded meshes (Section IV's area contact). A rounded fingertip meets the solid in a patch
whose half-width is about the plane Hertz value :func:`hertz_half_width`; to resolve it
the boundary spacing must be a fraction of it there, while elsewhere it may stay coarse.
:func:`graded_outline` places the boundary nodes along the true shape with a spacing that is
fine (``2 a / patch_nodes``) within ``extent * a`` of each contact point (the fingers' and
the table's), then grows linearly with the distance up to the coarse spacing; Triangle's
quality bound (no angle below 20 degrees) grades the interior triangles from those small
boundary edges to the coarse ``max_area`` by itself. The boundary condensation of
:mod:`fingerlift.solid.contact` makes the cost of a contact event depend on the boundary
size only, so the interior refinement is paid once, in one sparse factorization.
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


def mesh_outline(outline: np.ndarray, max_area: float | None = None, size=None) -> tuple[np.ndarray, np.ndarray]:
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
    size : callable, optional
        Target edge length (m) at points (k, 2) -> (k,): the mesh is refined (Triangle's
        ``r`` switch, up to three passes) until every triangle is at most the equilateral
        area of the target at its centroid (and ``max_area``). Used by graded meshes
        (:meth:`Grading.spacing_at`).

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
    for _ in range(3 if size is not None else 0):
        corners = np.asarray(out["vertices"], float)[np.asarray(out["triangles"])]
        target = np.minimum(np.sqrt(3.0) / 4.0 * np.asarray(size(corners.mean(axis=1)), float) ** 2, max_area)
        if np.all(triangle_areas(np.asarray(out["vertices"], float), np.asarray(out["triangles"])) <= target * 1.01):
            break
        out = triangle.triangulate({"vertices": out["vertices"], "segments": out["segments"],
                                    "triangles": out["triangles"], "triangle_max_area": target}, "rpqYa")
    nodes, tris = np.asarray(out["vertices"], float), np.asarray(out["triangles"], np.int64)  # CCW triangles
    expected = np.unique(np.sort(pslg["segments"], axis=1), axis=0)
    if not np.array_equal(nodes[:nb], outline) or not np.array_equal(boundary_edges(tris), expected):
        raise FingerliftError("the triangle mesh does not keep the outline as its boundary (is the outline simple?)")
    return nodes, tris


def hertz_half_width(load: float, radius: float, young: float, depth: float) -> float:
    """Plane Hertz contact half-width (m) of a rigid cylinder on a plane-stress body.

    a = sqrt(4 P R* / (pi E*)) with P = load / depth the load per unit depth (N/m), R* the
    effective radius (1/R* = 1/R_finger + 1/R_object) and E* = E for plane stress against a
    rigid indenter (Johnson, Contact Mechanics, eq. 4.43 with E* = E). The pressure is then
    p(x) = p0 sqrt(1 - x^2 / a^2), p0 = 2 P / (pi a).

    Parameters
    ----------
    load : float
        Normal force (N) on the whole depth.
    radius : float
        Effective radius R* (m).
    young : float
        Young's modulus E (Pa).
    depth : float
        Extent along z (m).
    """
    return float(np.sqrt(4.0 * (load / depth) * radius / (np.pi * young)))


def effective_radius(finger_radius: float, curvature: float, size: float) -> float:
    """R* (m) of a fingertip of radius ``finger_radius`` on an outline of ``curvature`` (1/m,
    positive where convex): 1/R* = 1/R + curvature, at most ``size`` (a concave outline that
    the fingertip nearly fits, or a flat one against the table, with ``finger_radius = inf``)."""
    inv = (0.0 if not np.isfinite(finger_radius) else 1.0 / finger_radius) + curvature
    return float(size) if inv <= 1.0 / size else float(1.0 / inv)


def outline_curvature(points: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Curvature (1/m, positive convex) of a closed CCW polyline at the nodes ``at``: the
    inverse circumradius of each node and its two neighbours, signed by the turn."""
    a, b, c = points[(at - 1) % len(points)], points[at], points[(at + 1) % len(points)]
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    prod = np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ca, axis=1)
    return 2.0 * cross / np.maximum(prod, 1e-300)


@dataclass(frozen=True)
class Grading:
    """How :func:`graded_outline` refines the boundary toward the contact points.

    Attributes
    ----------
    points : (k, 2) ndarray
        Contact points (m), on or next to the outline: they become boundary nodes.
    half_widths : (k,) ndarray
        Expected patch half-width a (m) at each point (:func:`hertz_half_width`).
    patch_nodes : float
        Boundary spacing near a point is 2 a / patch_nodes.
    extent : float
        The fine spacing holds within extent * a (arc length) of each point.
    growth : float
        Beyond, the spacing grows by ``growth`` metres per metre of arc length.
    coarse : float
        Largest spacing (m), far from every point.
    """

    points: np.ndarray
    half_widths: np.ndarray
    patch_nodes: float = 8.0
    extent: float = 3.0
    growth: float = 0.25
    coarse: float = np.inf

    def spacing_at(self, xy: np.ndarray) -> np.ndarray:
        """Target edge length (m) at points (k, 2) of the plane, from the straight distance to
        the contact points: min over k of h_k + growth * max(0, d - extent a_k), at most coarse."""
        xy = np.atleast_2d(xy)
        d = np.hypot(*(xy[:, None, :] - np.atleast_2d(self.points)[None, :, :]).transpose(2, 0, 1))
        w = self.extent * np.asarray(self.half_widths, float)
        h = self.fine_spacing()[None, :] + self.growth * np.maximum(d - w[None, :], 0.0)
        return np.minimum(h.min(axis=1), self.coarse)

    def fine_spacing(self) -> np.ndarray:
        """Spacing (m) at each point: 2 a / patch_nodes, at most the coarse spacing."""
        return np.minimum(2.0 * np.asarray(self.half_widths, float) / self.patch_nodes, self.coarse)


def _arc(points: np.ndarray) -> tuple[np.ndarray, float]:
    seg = np.hypot(*(np.roll(points, -1, axis=0) - points).T)
    return np.concatenate([[0.0], np.cumsum(seg)]), float(seg.sum())


def project_on_outline(points: np.ndarray, p: np.ndarray) -> float:
    """Arc length (m, from ``points[0]``) of the point of the closed polyline nearest ``p``."""
    a = points
    b = np.roll(points, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    d = np.hypot(*(a + t[:, None] * ab - p).T)
    k = int(np.argmin(d))
    s, _ = _arc(points)
    return float(s[k] + t[k] * np.hypot(*ab[k]))


def graded_outline(shape: np.ndarray, grading: Grading, corners=()) -> tuple[np.ndarray, np.ndarray]:
    """Boundary nodes along a closed CCW polyline, graded toward contact points.

    The spacing is h(s) = min over points k of (h_k + growth * max(0, d_k(s) - extent a_k)),
    at most ``grading.coarse``, with d_k the arc distance to point k and h_k its fine spacing.
    Every contact point and every corner becomes a node; between two consecutive fixed
    nodes the nodes sit at equal steps of the integral of ds / h (rounded to whole steps).

    Parameters
    ----------
    shape : (m, 2) ndarray
        The true outline, densely sampled (m), counter-clockwise; nodes are interpolated on it.
    grading : Grading
    corners : indices into ``shape`` that must be nodes (a polygon's vertices).

    Returns
    -------
    nodes : (nb, 2) ndarray
        The boundary nodes, counter-clockwise, starting at the first fixed node.
    fixed : (k,) int ndarray
        Index in ``nodes`` of each contact point of ``grading.points``.
    """
    shape = np.asarray(shape, float)
    s_shape, L = _arc(shape)
    s_pts = np.array([project_on_outline(shape, p) for p in np.atleast_2d(grading.points)])
    h_pts = grading.fine_spacing()
    w_pts = grading.extent * np.asarray(grading.half_widths, float)
    fixed_s = np.unique(np.round(np.concatenate([s_pts, s_shape[np.asarray(corners, int)]]) / L, 12) * L % L)
    # the spacing on a fine grid of arc length
    m = int(min(2_000_000, max(20_000, 20 * L / max(h_pts.min(), 1e-12))))
    grid = np.linspace(0.0, L, m + 1)
    h = np.full_like(grid, grading.coarse)
    for sk, hk, wk in zip(s_pts, h_pts, w_pts):
        d = np.abs(grid - sk)
        d = np.minimum(d, L - d)
        h = np.minimum(h, hk + grading.growth * np.maximum(d - wk, 0.0))
    density = 1.0 / h
    count = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(grid))])
    out = []
    ends = np.append(fixed_s, fixed_s[0] + L)
    for s0, s1 in zip(ends[:-1], ends[1:]):
        c0 = np.interp(s0, grid, count) if s0 <= L else count[-1] + np.interp(s0 - L, grid, count)
        c1 = np.interp(s1, grid, count) if s1 <= L else count[-1] + np.interp(s1 - L, grid, count)
        k = max(1, int(round(c1 - c0)))
        targets = c0 + (c1 - c0) * np.arange(k) / k
        cc = np.concatenate([count, count[-1] + count[1:]])
        gg = np.concatenate([grid, L + grid[1:]])
        out.append(np.interp(targets, cc, gg) % L)
    s_nodes = np.concatenate(out)
    s_nodes[0] = fixed_s[0]  # exact
    closed = np.vstack([shape, shape[:1]])
    nodes = np.column_stack([np.interp(s_nodes, s_shape, closed[:, 0]), np.interp(s_nodes, s_shape, closed[:, 1])])
    fixed = np.array([int(np.argmin(np.minimum(np.abs(s_nodes - sk), L - np.abs(s_nodes - sk)))) for sk in s_pts])
    return nodes, fixed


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
        size=None,
    ) -> "SolidObject":
        """Mesh a CCW outline (m) with triangles of at most ``max_area`` (m^2) and, if given,
        of the target edge length ``size(points)`` (m; see :func:`mesh_outline`)."""
        nodes, tris = mesh_outline(outline, max_area, size)
        return cls(nodes, tris, len(outline), float(young), float(poisson), float(density), float(depth))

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
