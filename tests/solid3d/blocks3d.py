"""Test objects for the 3-D contact solver (a module, not a conftest.py: the tests' ``from conftest
import`` must find tests/conftest.py): small linear elastic P1 tetrahedral meshes assembled
with scikit-fem here (independent of the package's own 3-D object), with the interface the
contact solver expects (fingerlift.solid3d.model.Solid3DLike)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity

GRAVITY = 9.81


class Block:
    """A linear elastic P1 tetrahedral object made of a tensor mesh (optionally mapped).

    Parameters
    ----------
    x, y, z : 1-D arrays
        Grid lines (m) of ``skfem.MeshTet.init_tensor``.
    young, poisson, density : float
    mapping : callable, optional
        (3, n) -> (3, n), applied to the grid's nodes (e.g. a box turned ellipsoid-like).
    """

    def __init__(self, x, y, z, young=2e5, poisson=0.3, density=200.0, mapping=None):
        m = skfem.MeshTet.init_tensor(np.asarray(x, float), np.asarray(y, float), np.asarray(z, float))
        p = m.p if mapping is None else mapping(m.p)
        self._assemble(skfem.MeshTet(p, m.t), young, poisson, density)

    @classmethod
    def from_mesh(cls, mesh, young=2e5, poisson=0.3, density=200.0) -> "Block":
        """The object of a given ``skfem.MeshTet`` (placed with its lowest node at y = 0)."""
        out = cls.__new__(cls)
        out._assemble(mesh, young, poisson, density)
        return out

    def _assemble(self, m, young, poisson, density):
        p = m.p - np.array([[0.0], [m.p[1].min(), ], [0.0]])
        m = skfem.MeshTet(p, m.t)
        basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
        K = skfem.asm(linear_elasticity(*lame_parameters(young, poisson)), basis)

        @skfem.LinearForm
        def weight(v, w):
            return -density * GRAVITY * v[1]

        G = skfem.asm(weight, basis)
        # the solver's dof order x0, y0, z0, x1, ...
        order = basis.nodal_dofs.T.ravel()  # new dof 3 i + d <- old dof nodal_dofs[d, i]
        perm = sp.csr_matrix((np.ones(len(order)), (np.arange(len(order)), order)), shape=(len(order),) * 2)
        self._K = (perm @ K @ perm.T).tocsr()
        self._G = G[order]
        self.nodes = m.p.T.copy()
        self.elements = m.t.T.copy()
        self.surface = outward_surface(self.nodes, self.elements, m)
        self.size = float(np.ptp(self.nodes, axis=0).max())
        self.weight = float(-self._G[1::3].sum())
        self.young, self.poisson, self.density = young, poisson, density

    def stiffness(self):
        return self._K

    def gravity(self):
        return self._G

    def surface_nodes(self):
        return np.unique(self.surface)


def outward_surface(nodes, elements, mesh) -> np.ndarray:
    """Boundary triangles of the tetrahedral mesh, turned so that their normals point out."""
    bf = mesh.boundary_facets()
    tri = mesh.facets[:, bf].T.copy()
    el = mesh.f2t[0, bf]
    # the element's fourth vertex lies inside
    opp = np.array([np.setdiff1d(elements[e], t)[0] for e, t in zip(el, tri)])
    P = nodes
    nrm = np.cross(P[tri[:, 1]] - P[tri[:, 0]], P[tri[:, 2]] - P[tri[:, 0]])
    inward = np.einsum("ki,ki->k", nrm, P[opp] - P[tri[:, 0]]) > 0
    tri[inward] = tri[inward][:, [0, 2, 1]]
    return tri


def graded(lo: float, hi: float, n: int, at: float, ratio: float) -> np.ndarray:
    """n + 1 grid lines on [lo, hi] graded toward ``at`` (the cell next to it 1 / ratio of the
    farthest)."""
    s = np.linspace(-1.0, 1.0, 2 * n + 1)
    s = np.sign(s) * np.abs(s) ** np.log(ratio) ** 0.5 if ratio > 1 else s
    x = np.interp(s, [-1.0, 0.0, 1.0], [lo, at, hi])
    x = np.unique(np.round(x, 15))
    return x[:: max(1, len(x) // (n + 1))] if len(x) > 2 * n + 2 else x


def ellipsoid_map(semi):
    """The cube [-1, 1]^3 onto the ellipsoid with semi-axes ``semi`` (a smooth bijection)."""
    a = np.asarray(semi, float)[:, None]

    def f(p):
        c = 2.0 * (p - p.min(axis=1, keepdims=True)) / np.ptp(p, axis=1, keepdims=True) - 1.0
        x, y, z = c
        s = np.vstack([x * np.sqrt(1 - y**2 / 2 - z**2 / 2 + y**2 * z**2 / 3),
                       y * np.sqrt(1 - z**2 / 2 - x**2 / 2 + z**2 * x**2 / 3),
                       z * np.sqrt(1 - x**2 / 2 - y**2 / 2 + x**2 * y**2 / 3)])
        return a * s

    return f


@pytest.fixture(scope="session")
def small_box():
    """A 6 x 4 x 4 cm sponge-like box, 5 x 4 x 4 cells."""
    return Block(np.linspace(-0.03, 0.03, 6), np.linspace(0, 0.04, 5), np.linspace(-0.02, 0.02, 5))
