"""Volume meshes for the engines: a 2-D triangle mesh extruded along z into tetrahedra.

A 2-D object of depth w lives in the 3-D frame x horizontal, y up, z the depth axis, at
-w/2 <= z <= w/2. Each triangle becomes a prism per layer, split into three tetrahedra by the
rule that depends on the global node numbers only (the lowest-numbered vertex of the triangle
first), so that neighbouring prisms split their shared quadrilateral face along the same
diagonal and the mesh is conforming. A 3-D object's own tetrahedral mesh (nodes (n, 3),
elements (m, 4) or (m, 10), vertices first) enters as a :class:`TetMesh` directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TetMesh:
    """A tetrahedral mesh.

    Attributes
    ----------
    nodes : (n, 3) ndarray
        Node positions (m).
    elements : (m, 4) or (m, 10) int ndarray
        Node indices per tetrahedron, the four vertices first, positively oriented.
    """

    nodes: np.ndarray
    elements: np.ndarray

    @property
    def tets(self) -> np.ndarray:
        """(m, 4): the vertices of every element (a quadratic element's corners)."""
        return self.elements[:, :4]

    def volumes(self) -> np.ndarray:
        """Signed volume of every tetrahedron (m^3), > 0 when positively oriented."""
        p = self.nodes[self.tets]
        return np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) / 6.0

    def surface(self) -> np.ndarray:
        """(k, 3) boundary triangles (faces of exactly one tetrahedron), outward-oriented."""
        t = self.tets
        faces = np.concatenate([t[:, [1, 2, 3]], t[:, [0, 3, 2]], t[:, [0, 1, 3]], t[:, [0, 2, 1]]])
        key = np.sort(faces, axis=1)
        _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        return faces[counts[inverse.ravel()] == 1]


def oriented(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """``tets`` with the last two vertices swapped where the volume is negative."""
    tets = np.array(tets, dtype=np.int64)
    p = nodes[tets]
    vol = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])
    neg = vol < 0
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    return tets


def extrude(nodes2d: np.ndarray, triangles: np.ndarray, depth: float, layers: int = 1) -> TetMesh:
    """Extrude a 2-D triangle mesh along z into a conforming tetrahedral mesh.

    Parameters
    ----------
    nodes2d : (n, 2) ndarray
        Node positions (m) in the x-y plane.
    triangles : (m, 3) int ndarray
    depth : float
        Extent along z (m); the mesh spans -depth/2 <= z <= depth/2.
    layers : int
        Prisms through the depth.

    Returns
    -------
    TetMesh
        ``(layers + 1) n`` nodes (layer ``j`` holds nodes ``j n ... (j + 1) n - 1``) and
        ``3 layers m`` tetrahedra; their volumes sum to ``depth`` times the area.
    """
    nodes2d = np.asarray(nodes2d, float)
    n = len(nodes2d)
    zs = np.linspace(-0.5 * depth, 0.5 * depth, layers + 1)
    nodes = np.concatenate([np.column_stack([nodes2d, np.full(n, z)]) for z in zs])
    tri = np.sort(np.asarray(triangles, np.int64), axis=1)  # v0 < v1 < v2: the conforming split
    v0, v1, v2 = tri.T
    tets = []
    for j in range(layers):
        b, t = j * n, (j + 1) * n
        tets += [np.column_stack([v0 + b, v1 + b, v2 + b, v0 + t]),
                 np.column_stack([v1 + b, v2 + b, v0 + t, v1 + t]),
                 np.column_stack([v2 + b, v0 + t, v1 + t, v2 + t])]
    return TetMesh(nodes, oriented(nodes, np.concatenate(tets)))



def annulus(centre: np.ndarray, wall: float, across: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A closed wall of thickness ``wall`` about a counter-clockwise centre line, as triangles.

    Parameters
    ----------
    centre : (n, 2) ndarray
        The wall's centre line (m), counter-clockwise.
    wall : float
        Thickness h (m): the nodes are offset by -h/2 ... h/2 along each node's outward normal
        (the normal of the chord through its two neighbours).
    across : int
        Element rows through the thickness.

    Returns
    -------
    nodes : ((across + 1) n, 2) ndarray
        Row ``j`` (j = 0 the inner face) holds nodes ``j n ... (j + 1) n - 1``.
    triangles : (2 across n, 3) int ndarray
        Counter-clockwise.
    """
    centre = np.asarray(centre, float)
    n = len(centre)
    tangent = np.roll(centre, -1, axis=0) - np.roll(centre, 1, axis=0)
    outward = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    offsets = np.linspace(-0.5 * wall, 0.5 * wall, across + 1)
    nodes = np.concatenate([centre + o * outward for o in offsets])
    i = np.arange(n)
    tris = []
    for j in range(across):
        a, b = j * n + i, j * n + (i + 1) % n  # inner row: node i and i + 1
        c, d = a + n, b + n  # the row outside it
        tris += [np.column_stack([a, b, d]), np.column_stack([a, d, c])]
    return nodes, np.concatenate(tris)


def tube(centre: np.ndarray, wall: float, depth: float, across: int = 1, layers: int = 1) -> TetMesh:
    """A ring's thin-walled tube: :func:`annulus` extruded to ``depth`` (:func:`extrude`)."""
    nodes, tris = annulus(centre, wall, across)
    return extrude(nodes, tris, depth, layers)
