"""Hollow objects: a closed ring of line segments (Section II of the paper).

The strain energy of the ring is

    U = (E w h / 2) * integral over the centre line of (eps^2 + h^2/12 * zeta^2) ds,

with w the depth, h the wall thickness, eps the elongation and zeta the change of
curvature. It is discretized with the elongation constant on each segment and the change
of curvature lumped at each node as the change of the turning angle over the node's
length s_i = (l_{i-1} + l_i) / 2. Both are linear in the displacements, so U = 1/2 u^T K u.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..constants import GRAVITY
from ..geometry import ROT90


@dataclass(frozen=True)
class RingObject:
    """A ring of ``n`` nodes around the centre line of the wall.

    Parameters
    ----------
    nodes : (n, 2) ndarray
        Reference node positions (m), counter-clockwise, placed on the table.
    young : float
        Young's modulus E (Pa).
    density : float
        Density rho (kg/m^3).
    wall : float
        In-plane wall thickness h (m).
    depth : float
        Extent along z, the ring's width w (m).
    """

    nodes: np.ndarray
    young: float
    density: float
    wall: float
    depth: float

    kind = "hollow"

    # -- geometry -----------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.nodes)

    def segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment i runs from node i to node i+1: lengths (m), unit tangents, unit normals.

        The normals are the tangents turned by +90 degrees: inward for a CCW ring.
        """
        d = np.roll(self.nodes, -1, axis=0) - self.nodes
        length = np.hypot(d[:, 0], d[:, 1])
        t = d / length[:, None]
        return length, t, t @ ROT90.T

    @property
    def length(self) -> float:
        """Length L of the centre line (m)."""
        return float(self.segments()[0].sum())

    @property
    def axial_stiffness(self) -> float:
        """E A = E w h (N)."""
        return self.young * self.depth * self.wall

    @property
    def bending_stiffness(self) -> float:
        """E I = E w h^3 / 12 (N m^2)."""
        return self.young * self.depth * self.wall**3 / 12.0

    @property
    def weight(self) -> float:
        """Total weight rho g w h L (N)."""
        return self.density * GRAVITY * self.depth * self.wall * self.length

    # -- FEM ----------------------------------------------------------------------
    def stiffness(self) -> sp.csr_matrix:
        """Stiffness K (2n x 2n, N/m), dof order x0, y0, x1, y1, ...

        Stretching: K_e = (E A / l_e) b b^T with b = (-t_e, t_e) on the segment's ends.
        Bending at node i (neighbours p = i-1, q = i+1): the turning angle changes by
        dphi = n_2.(u_q - u_i)/l_2 - n_1.(u_i - u_p)/l_1, and K_i = (E I / s_i) b b^T.
        """
        n = self.n
        length, t, nrm = self.segments()
        i = np.arange(n)
        j = (i + 1) % n
        # stretching, one 4-vector b per segment on dofs (i, j)
        b_s = np.hstack([-t, t])
        dofs_s = np.column_stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1])
        k_s = self.axial_stiffness / length
        # bending, one 6-vector per node on dofs (p, i, q)
        p = (i - 1) % n
        l1, n1 = length[p], nrm[p]  # segment p -> i
        l2, n2 = length, nrm  # segment i -> q
        b_b = np.hstack([n1 / l1[:, None], -n2 / l2[:, None] - n1 / l1[:, None], n2 / l2[:, None]])
        dofs_b = np.column_stack([2 * p, 2 * p + 1, 2 * i, 2 * i + 1, 2 * j, 2 * j + 1])
        k_b = self.bending_stiffness / (0.5 * (l1 + l2))
        rows, cols, vals = [], [], []
        for b, dofs, k in ((b_s, dofs_s, k_s), (b_b, dofs_b, k_b)):
            ke = k[:, None, None] * b[:, :, None] * b[:, None, :]
            rows.append(np.repeat(dofs, dofs.shape[1], axis=1).ravel())
            cols.append(np.tile(dofs, (1, dofs.shape[1])).ravel())
            vals.append(ke.ravel())
        K = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(2 * n, 2 * n))
        return K.tocsr()

    def gravity(self) -> np.ndarray:
        """Gravity load G (2n,, N): rho g w h times half of each adjacent segment, along -y."""
        length = self.segments()[0]
        share = 0.5 * (length + np.roll(length, 1))
        G = np.zeros(2 * self.n)
        G[1::2] = -self.density * GRAVITY * self.depth * self.wall * share
        return G
