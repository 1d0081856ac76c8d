"""Linear elastic tetrahedral solids in 3-D: stiffness K, gravity load G and the condensation
onto the surface nodes that can touch a fingertip or the table (Section II, eqs. (1)-(4), in 3-D).

The frame is the 2-D one extended by depth: x horizontal, y up (gravity along -y), z depth; the
table is the plane y = 0. A :class:`Solid3D` holds first-order (4-node) or second-order (10-node)
tetrahedra; its dof order is x0, y0, z0, x1, ... (node-interleaved, 3n dofs). K and G are
assembled with scikit-fem (``ElementVector(ElementTetP1/P2)``, ``linear_elasticity``), so
the element integrals are not written here; K has the six rigid-body null vectors
(:func:`rigid_modes3d`).

Second-order tetrahedra have straight edges: the mid-edge nodes lie halfway along each edge
(sub-parametric geometry), which is exact for flat faces and second order for curved ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..constants import GRAVITY
from .mechanics import Condensation


def tet_volumes(nodes: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """Signed volumes (m^3) of the tetrahedra from their first four (vertex) indices; > 0 when
    positively oriented, i.e. (p1 - p0) x (p2 - p0) . (p3 - p0) > 0."""
    p = nodes[elements[:, :4]]
    a, b, c = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
    return np.einsum("ij,ij->i", np.cross(a, b), c) / 6.0


def orient_tets(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """The (m, 4) vertex tetrahedra with vertices 1 and 2 swapped where the volume is negative."""
    tets = np.array(tets, dtype=np.int64, copy=True)
    neg = tet_volumes(nodes, tets) < 0
    tets[neg, 1], tets[neg, 2] = tets[neg, 2], tets[neg, 1].copy()
    return tets


def boundary_triangles(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """The faces belonging to one tetrahedron only, oriented outward (right-hand rule), (k, 3)."""
    faces = np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 3, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 1]]])
    opposite = np.concatenate([tets[:, 0], tets[:, 1], tets[:, 2], tets[:, 3]])
    key = np.sort(faces, axis=1)
    _, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = count[inv.ravel()] == 1
    faces, opposite = faces[once], opposite[once]
    p = nodes[faces]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    inward = np.einsum("ij,ij->i", normal, nodes[opposite] - p[:, 0]) > 0
    faces[inward] = faces[inward][:, [0, 2, 1]]
    return faces


def settle(vertices: np.ndarray, tets: np.ndarray, max_turns: int = 100) -> np.ndarray:
    """The vertices turned rigidly about the centre of mass until the object rests stably on
    a horizontal facet of its convex hull: the facet through which the vertical line down from
    the centre of mass leaves the hull is turned to face -y, and again, until that facet
    already faces -y (within 1e-12 rad; a faceted body rolls onto a face). A flat bottom is
    left as it is; a round one turns by about the angle between neighbouring surface
    triangles. The centre of mass stays where it was."""
    from scipy.spatial import ConvexHull

    vol = tet_volumes(vertices, tets)
    com = (vol[:, None] * vertices[tets].mean(axis=1)).sum(axis=0) / vol.sum()
    p = vertices - com
    down = np.array([0.0, -1.0, 0.0])
    for _ in range(max_turns):
        hull = ConvexHull(p)
        n, d = hull.equations[:, :3], hull.equations[:, 3]
        below = n[:, 1] < 0
        t = np.where(below, d / np.where(below, n[:, 1], 1.0), np.inf)  # the line -t e_y meets n.x + d = 0
        f = int(np.argmin(np.where(t > 0, t, np.inf)))
        axis = np.cross(n[f], down)
        s, c = np.linalg.norm(axis), float(n[f] @ down)
        if s <= 1e-12 and c > 0:
            break
        axis /= s
        ang = np.arctan2(s, c)
        Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(ang) * Kx + (1 - np.cos(ang)) * Kx @ Kx  # Rodrigues: R n = down
        p = p @ R.T
    return p + com


def rigid_modes3d(nodes: np.ndarray) -> np.ndarray:
    """The six rigid-body displacements (3n x 6): translations along x, y, z, then rotations
    about the x, y and z axes through the nodes' centroid; columns orthonormal."""
    n = len(nodes)
    c = nodes - nodes.mean(axis=0)
    V = np.zeros((n, 3, 6))
    for k in range(3):
        V[:, k, k] = 1.0
    for k in range(3):  # rotation about axis k: omega x r
        omega = np.zeros(3)
        omega[k] = 1.0
        V[:, :, 3 + k] = np.cross(omega, c)
    V = V.reshape(3 * n, 6)
    q, _ = np.linalg.qr(V)
    return q


@dataclass(frozen=True, eq=False)
class Solid3D:
    """A linear elastic tetrahedral solid placed on the table (min y = 0).

    Attributes
    ----------
    nodes : (n, 3) ndarray
        Reference node positions (m); for ``order = 2`` the vertices come first, then the
        mid-edge nodes.
    elements : (m, 4) or (m, 10) int ndarray
        Node indices of each tetrahedron, vertices first, positively oriented
        (:func:`tet_volumes` > 0); for P2 the six edge nodes follow, on the edges (0, 1), (1, 2),
        (0, 2), (0, 3), (1, 3), (2, 3) (scikit-fem's order).
    surface : (k, 3) int ndarray
        Boundary triangles (corner node indices), outward by the right-hand rule.
    young, poisson, density : float
        Young's modulus (Pa), Poisson's ratio, density (kg/m^3).
    order : int
        1 (4-node) or 2 (10-node tetrahedra).
    """

    nodes: np.ndarray
    elements: np.ndarray
    surface: np.ndarray
    young: float
    poisson: float
    density: float
    order: int
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_tets(cls, vertices: np.ndarray, tets: np.ndarray, young: float, poisson: float, density: float,
                  order: int = 1, lift: bool = True) -> "Solid3D":
        """The solid on a tetrahedral mesh of its vertices (m) and (m, 4) vertex indices.

        Unused vertices are dropped, the tetrahedra positively oriented, the mid-edge nodes
        added for ``order = 2`` and, with ``lift``, the mesh placed on the table: turned
        (:func:`settle`) onto the facet of its convex hull below its centre of mass and moved
        up so that min y = 0.
        """
        if order not in (1, 2):
            raise ValueError("order must be 1 or 2")
        vertices = np.asarray(vertices, float)
        tets = np.asarray(tets, np.int64)
        used, tets = np.unique(tets, return_inverse=True)
        vertices, tets = vertices[used], tets.reshape(-1, 4)
        tets = orient_tets(vertices, tets)
        if lift:
            vertices = settle(vertices, tets)
            vertices = vertices - np.array([0.0, vertices[:, 1].min(), 0.0])
        surface = boundary_triangles(vertices, tets)
        if order == 1:
            return cls(vertices, tets, surface, float(young), float(poisson), float(density), 1)
        basis = _scalar_basis(vertices, tets, 2)
        elements = np.ascontiguousarray(basis.element_dofs.T)
        nodes = np.ascontiguousarray(basis.doflocs.T)
        return cls(nodes, elements, surface, float(young), float(poisson), float(density), 2)

    # -- geometry ---------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of nodes."""
        return len(self.nodes)

    @property
    def n_vertices(self) -> int:
        """Number of tetrahedron vertices (the first nodes)."""
        return int(self.elements[:, :4].max()) + 1

    @property
    def size(self) -> float:
        """Largest extent of the reference shape (m)."""
        return float(np.ptp(self.nodes, axis=0).max())

    @cached_property
    def volume(self) -> float:
        """Volume (m^3)."""
        return float(tet_volumes(self.nodes, self.elements).sum())

    @property
    def weight(self) -> float:
        """rho g V (N)."""
        return self.density * GRAVITY * self.volume

    def surface_nodes(self) -> np.ndarray:
        """Indices of every node on the boundary, sorted (for P2 the mid-edge nodes of the
        boundary triangles' edges too)."""
        if "surface_nodes" not in self._cache:
            corners = np.unique(self.surface)
            if self.order == 1:
                self._cache["surface_nodes"] = corners
            else:
                basis = self._basis_scalar()
                facets = basis.mesh.boundary_facets()
                self._cache["surface_nodes"] = np.unique(basis.get_dofs(facets).flatten())
        return self._cache["surface_nodes"]

    # -- assembly (scikit-fem) --------------------------------------------------------
    def _basis_scalar(self):
        if "basis" not in self._cache:
            nv = self.n_vertices
            self._cache["basis"] = _scalar_basis(self.nodes[:nv], self.elements[:, :4], self.order)
        return self._cache["basis"]

    def _vector_basis(self):
        """The vector basis with the quadrature exact for K and G: degree 2 (order - 1) for
        the strains' products, degree ``order`` for the load (1 point for P1, 4 for P2)."""
        from skfem import Basis, ElementVector

        if "vbasis" not in self._cache:
            scalar = self._basis_scalar()
            self._cache["vbasis"] = Basis(scalar.mesh, ElementVector(scalar.elem), intorder=self.order)
        return self._cache["vbasis"]

    def _dof_map(self, vbasis) -> np.ndarray:
        """scikit-fem's vector dof of each of our dofs 3 i + c (node i, component c)."""
        if self.order == 1:
            return vbasis.nodal_dofs.T.ravel()
        return np.concatenate([vbasis.nodal_dofs.T, vbasis.edge_dofs.T]).ravel()

    def stiffness(self) -> sp.csr_matrix:
        """K (3n x 3n, N/m): isotropic linear elasticity, dof order x0, y0, z0, x1, ..."""
        if "K" not in self._cache:
            from skfem import asm
            from skfem.models.elasticity import lame_parameters, linear_elasticity

            vb = self._vector_basis()
            K = asm(linear_elasticity(*lame_parameters(self.young, self.poisson)), vb).tocsr()
            p = self._dof_map(vb)
            K = K[p][:, p].tocsr()
            K = 0.5 * (K + K.T)
            self._cache["K"] = K.tocsr()
        return self._cache["K"]

    def gravity(self) -> np.ndarray:
        """G (3n,): the consistent nodal load (N) of the body force rho g along -y; sums to the weight."""
        if "G" not in self._cache:
            from skfem import LinearForm, asm

            rho_g = self.density * GRAVITY

            @LinearForm
            def body(v, w):
                return -rho_g * v[1]

            vb = self._vector_basis()
            self._cache["G"] = asm(body, vb)[self._dof_map(vb)]
        return self._cache["G"]

    def condense(self, nodes) -> Condensation:
        """The paper's condensation (Section II) onto every dof of ``nodes`` (3 per node, in
        node order): :func:`condense` of K and G."""
        return condense(self.stiffness(), self.gravity(), node_dofs(nodes))


def condense(K: sp.spmatrix, G: np.ndarray, dofs) -> Condensation:
    """Static condensation of K u = F + G onto the dofs c, the others load-free (eq. (3) as
    F_c = C u_c + F_0, C = K_cc - K_ci K_ii^{-1} K_ic, F_0 = K_ci K_ii^{-1} G_i - G_c).

    K_ii is factorized once (sparse LU, SuperLU, in its symmetric mode: a minimum-degree
    ordering of K_ii + K_ii^T and diagonal pivots, as K_ii is symmetric positive definite;
    less fill than the default column ordering on tetrahedral meshes) and solved one column
    of K_ic at a time (SuperLU's many-column solve was much slower on these matrices). K_ii is regular
    when the dofs c hold the six rigid-body modes (for instance all dofs of three nodes not on
    one line). Returns a :class:`~fingerlift.fem.mechanics.Condensation`.
    """
    import scipy.sparse.linalg as spla

    from .mechanics import complement_dofs

    K = sp.csr_matrix(K)
    dofs = np.asarray(dofs, dtype=np.int64)
    free = complement_dofs(K.shape[0], dofs)
    K_if = K[free]
    lu = spla.splu(K_if[:, free].tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options=dict(SymmetricMode=True))
    K_ic = K_if[:, dofs].tocsc()
    X = np.empty((len(free), len(dofs)))
    for j in range(len(dofs)):
        X[:, j] = lu.solve(K_ic[:, j].toarray().ravel())
    g = lu.solve(np.ascontiguousarray(G[free]))
    C = K[dofs][:, dofs].toarray() - np.asarray(K_ic.T @ X)
    C = 0.5 * (C + C.T)
    F0 = K_ic.T @ g - G[dofs]
    return Condensation(dofs, free, C, F0, X, g, K.shape[0])


def node_dofs(nodes) -> np.ndarray:
    """The dofs 3 i, 3 i + 1, 3 i + 2 of each node i, in node order."""
    nodes = np.asarray(nodes, dtype=np.int64)
    return (3 * nodes[:, None] + np.arange(3)).ravel()


def _scalar_basis(vertices: np.ndarray, tets: np.ndarray, order: int):
    from skfem import Basis, ElementTetP1, ElementTetP2, MeshTet

    mesh = MeshTet(np.ascontiguousarray(vertices.T), np.ascontiguousarray(tets.T), sort_t=False)
    return Basis(mesh, ElementTetP1() if order == 1 else ElementTetP2(), intorder=order)
