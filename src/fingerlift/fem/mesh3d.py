"""Tetrahedral meshes of 3-D objects: primitive shapes and closed surface meshes (scans) filled
by gmsh, with the surface checks a scan needs before it can be meshed.

* :class:`Shape3D` is a primitive (box, ellipsoid, cylinder, capsule, and the cylinder with a
  ``wall``: a cup open at the top) in the table frame (x, z centred on 0, lowest point at
  y = 0), with its signed distance (exact for box, cylinder, capsule and cup; a first-order
  estimate for the ellipsoid, exact at its axes' ends).
* :func:`read_surface` reads an STL (binary or ASCII), OBJ or PLY surface after
  :func:`surface_header` has counted its triangles from the header alone, so that a file too large
  for the stated limits is refused without reading it whole.
* :func:`check_surface` finds what keeps a surface from bounding a solid (holes, edges shared
  by more than two triangles, inconsistent orientation, degenerate or repeated triangles,
  several pieces, an absurd size) and, asked to, repairs what can be repaired.
* :func:`tetrahedralize` meshes either with gmsh (GPL-2.0-or-later, imported only here and
  only when meshing) under a mesh-size function (:class:`SizeField`): ``max_edge``
  everywhere, finer toward the fingertips' and the table's contact points.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ScenarioError

#: surface-mesh file types read, by suffix
SURFACE_SUFFIXES = (".stl", ".obj", ".ply")
#: sane largest extent of an object (m), after ``scale``
SANE_EXTENT = (1e-3, 10.0)


class MeshError(ScenarioError):
    """A surface mesh that does not bound a solid, or that the mesher could not fill."""


# -- primitives ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Shape3D:
    """A primitive solid in the table frame: x and z centred on 0, lowest point at y = 0.

    Attributes
    ----------
    kind : str
        "box", "ellipsoid", "cylinder" or "capsule".
    size : (3,) tuple
        box: full extents along x, y, z; ellipsoid: full axes (m). Unused otherwise.
    radius, length : float
        cylinder and capsule: radius and length along ``axis`` (m; a capsule's length includes
        its two hemispherical ends).
    axis : str
        "x", "y" or "z": the cylinder's or capsule's axis.
    wall : float or None
        cylinder with axis "y" only: a cup, open at the top, with walls and bottom this thick (m).
    """

    kind: str
    size: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.0
    length: float = 0.0
    axis: str = "z"
    wall: float | None = None

    @property
    def extents(self) -> np.ndarray:
        """Full extents along x, y, z (m)."""
        if self.kind in ("box", "ellipsoid"):
            return np.asarray(self.size, float)
        e = np.full(3, 2 * self.radius)
        e["xyz".index(self.axis)] = self.length
        return e

    @property
    def centre(self) -> np.ndarray:
        return np.array([0.0, self.extents[1] / 2, 0.0])

    @property
    def volume(self) -> float:
        """Volume (m^3)."""
        e = self.extents
        if self.kind == "box":
            return float(np.prod(e))
        if self.kind == "ellipsoid":
            return float(math.pi / 6 * np.prod(e))
        r, L = self.radius, self.length
        if self.kind == "capsule":
            return math.pi * r * r * (L - 2 * r) + 4 / 3 * math.pi * r**3
        v = math.pi * r * r * L
        if self.wall is not None:
            v -= math.pi * (r - self.wall) ** 2 * (L - self.wall)
        return v

    def _local(self, p: np.ndarray) -> np.ndarray:
        """Points relative to the centre, the axis turned onto the local z."""
        q = np.atleast_2d(p) - self.centre
        if self.kind in ("cylinder", "capsule"):
            k = "xyz".index(self.axis)
            q = q[:, [(k + 1) % 3, (k + 2) % 3, k]]
        return q

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance (m) of points (k, 3) to the surface: negative inside."""
        q = self._local(np.asarray(p, float))
        if self.kind == "box":
            d = np.abs(q) - self.extents / 2
            return np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)
        if self.kind == "ellipsoid":
            a = self.extents / 2
            k0 = np.linalg.norm(q / a, axis=1)
            k1 = np.linalg.norm(q / a**2, axis=1)
            return np.where(k1 > 0, k0 * (k0 - 1) / np.maximum(k1, 1e-300), -a.min())
        r, L = self.radius, self.length
        rho = np.hypot(q[:, 0], q[:, 1])
        if self.kind == "capsule":
            h = L / 2 - r
            zc = np.clip(q[:, 2], -h, h)
            return np.hypot(rho, q[:, 2] - zc) - r

        def cylinder(rad, z0, z1):
            dr, dz = rho - rad, np.maximum(z0 - q[:, 2], q[:, 2] - z1)
            return np.hypot(np.maximum(dr, 0), np.maximum(dz, 0)) + np.minimum(np.maximum(dr, dz), 0)

        d = cylinder(r, -L / 2, L / 2)
        if self.wall is not None:
            d = np.maximum(d, -cylinder(r - self.wall, -L / 2 + self.wall, L / 2 + r))
        return d

    def curvature_radius(self, point: np.ndarray) -> float:
        """A radius of curvature (m) of the surface near ``point`` for the Hertz estimate of
        the contact size (:class:`SizeField`): inf on flat faces."""
        if self.kind == "box":
            return math.inf
        if self.kind == "ellipsoid":
            a = self.extents / 2
            n = point - self.centre
            k = int(np.argmax(np.abs(n) / a))  # the axis nearest the point: radii a_j^2 / a_k
            others = [j for j in range(3) if j != k]
            return float(math.sqrt(a[others[0]] ** 2 * a[others[1]] ** 2) / a[k])
        q = self._local(point)[0]
        if self.kind == "cylinder" and abs(abs(q[2]) - self.length / 2) < 1e-6 * self.length:
            return math.inf  # on an end face
        return float(self.radius)

    def lowest_points(self) -> np.ndarray:
        """Where the shape touches the table at rest (for the table's mesh grading), (k, 3)."""
        return np.zeros((1, 3))

    def occ(self, occ) -> list[tuple[int, int]]:
        """Build the shape in gmsh's OpenCASCADE kernel; returns its volume entities."""
        e = self.extents
        if self.kind == "box":
            return [(3, occ.addBox(-e[0] / 2, 0, -e[2] / 2, e[0], e[1], e[2]))]
        if self.kind == "ellipsoid":
            tag = occ.addSphere(0, e[1] / 2, 0, 1.0)
            occ.rotate([(3, tag)], 0, e[1] / 2, 0, 1, 0, 0, math.pi / 2)  # its poles on the y axis: one rests on the table
            occ.dilate([(3, tag)], 0, e[1] / 2, 0, e[0] / 2, e[1] / 2, e[2] / 2)
            return [(3, tag)]
        c = self.centre
        d = np.zeros(3)
        k = "xyz".index(self.axis)
        d[k] = 1.0
        r, L = self.radius, self.length
        if self.kind == "capsule":
            h = L / 2 - r
            body = occ.addCylinder(*(c - h * d), *(2 * h * d), r)
            ends = [occ.addSphere(*(c + s * h * d), r) for s in (-1, 1)]
            out, _ = occ.fuse([(3, body)], [(3, t) for t in ends])
            return out
        tag = occ.addCylinder(*(c - L / 2 * d), *(L * d), r)
        if self.wall is None:
            return [(3, tag)]
        w = self.wall
        inner = occ.addCylinder(*(c - (L / 2 - w) * d), *(L * d), r - w)
        out, _ = occ.cut([(3, tag)], [(3, inner)])
        return out


# -- surface files ------------------------------------------------------------------------------
@dataclass(frozen=True)
class SurfaceHeader:
    """What a surface file's header says, before it is read."""

    format: str  # "stl-binary", "stl-ascii", "obj", "ply"
    triangles: int  # triangles (faces) it declares or (OBJ, ASCII STL) counts
    bytes: int


def surface_header(path: Path, max_bytes: int) -> SurfaceHeader:
    """The format and triangle count of a surface file from its header (the whole file is
    scanned in chunks only for OBJ and ASCII STL, which have no count, and only when it is at
    most ``max_bytes`` long). Raises :class:`MeshError` naming the file."""
    src = str(path)
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            head = fh.read(65536)
    except OSError as exc:
        raise MeshError(f"cannot read file ({exc.strerror or exc})", source=src) from None
    suffix = path.suffix.lower()
    if suffix not in SURFACE_SUFFIXES:
        raise MeshError(f"unknown surface-mesh type {suffix!r} (STL, OBJ or PLY)", source=src)
    if suffix == ".stl":
        if size >= 84:
            count = int(np.frombuffer(head[80:84], "<u4")[0])
            if size == 84 + 50 * count:
                return SurfaceHeader("stl-binary", count, size)
        if head.lstrip().startswith(b"solid") and _is_text(head):
            _check_bytes(size, max_bytes, src)
            return SurfaceHeader("stl-ascii", _count(path, rb"facet"), size)
        what = f"its header declares {count:,} triangles ({84 + 50 * count:,} bytes), the file has {size:,}" if size >= 84 \
            else f"{size} bytes"
        raise MeshError(f"not an STL file: not ASCII ('solid ...') and not binary ({what})", source=src)
    if suffix == ".ply":
        if not head.startswith(b"ply") or b"end_header" not in head:
            raise MeshError("not a PLY file (no 'ply' ... 'end_header' header)", source=src)
        text = head[:head.index(b"end_header")].decode("ascii", "replace")
        m = re.search(r"^element\s+face\s+(\d+)", text, flags=re.M)
        if m is None:
            raise MeshError("PLY header declares no faces (a point cloud is no surface)", source=src)
        return SurfaceHeader("ply", int(m.group(1)), size)
    _check_bytes(size, max_bytes, src)
    if not _is_text(head):
        raise MeshError("not an OBJ file (not text)", source=src)
    return SurfaceHeader("obj", _count(path, rb"\nf "), size)


def _is_text(head: bytes) -> bool:
    try:
        head[:4096].decode("ascii")
    except UnicodeDecodeError:
        return False
    return b"\0" not in head


def _check_bytes(size: int, max_bytes: int, src: str) -> None:
    if size > max_bytes:
        from ..errors import LimitError

        raise LimitError(f"{size:,} bytes, above the limit of {max_bytes:,} ([limits] file_bytes; raise it to allow "
                         "this)", key="object.file", source=src)


def _count(path: Path, token: bytes) -> int:
    n = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 22):
            n += chunk.count(token)
    return n


def read_surface(path: Path, header: SurfaceHeader) -> tuple[np.ndarray, np.ndarray]:
    """Points (p, 3) and triangles (k, 3) of a surface file (polygons fan-triangulated),
    read with meshio. Raises :class:`MeshError` naming the file."""
    import meshio

    src = str(path)
    try:
        mesh = meshio.read(path, file_format={"stl-binary": "stl", "stl-ascii": "stl"}.get(header.format, header.format))
    except Exception as exc:  # meshio raises many types on a malformed file
        raise MeshError(f"cannot read the surface mesh ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})",
                        source=src) from None
    tris = []
    for block in mesh.cells:
        data = np.asarray(block.data, np.int64)
        if block.type == "triangle":
            tris.append(data)
        elif block.type in ("quad", "polygon") or block.type.startswith("polygon"):
            tris += [data[:, [0, j, j + 1]] for j in range(1, data.shape[1] - 1)]
        elif block.type not in ("vertex", "line"):
            raise MeshError(f"has {block.type} cells, not a surface of polygons", source=src)
    if not tris:
        raise MeshError("has no triangles", source=src)
    points = np.asarray(mesh.points, float)
    if points.ndim != 2 or points.shape[1] != 3 or not np.isfinite(points).all():
        raise MeshError("points are not finite 3-D coordinates", source=src)
    return points, np.concatenate(tris)


@dataclass
class SurfaceReport:
    """What :func:`check_surface` found and repaired (counts)."""

    merged_points: int = 0
    degenerate: int = 0
    duplicates: int = 0
    flipped: int = 0
    holes_filled: int = 0
    reversed: bool = False
    repairs: list = field(default_factory=list)


def _edges(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directed edges (3k, 2), their undirected ids and the count of triangles per undirected edge."""
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, ids, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return e, ids.ravel(), count


def _where(points: np.ndarray, idx) -> str:
    p = points[int(idx)]
    return f"near ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m"


def check_surface(points: np.ndarray, tris: np.ndarray, source: str, repair: bool = False,
                  key: str = "object.file") -> tuple[np.ndarray, np.ndarray, SurfaceReport]:
    """A closed, manifold, consistently and outward oriented surface of one piece, or an error.

    Points closer than 1e-9 of the size are merged first (STL repeats every corner). Then,
    in order: degenerate and repeated triangles, edges with more than two triangles
    (non-manifold), edges with one (holes), inconsistent orientation, several pieces. With
    ``repair`` the degenerate and repeated triangles are dropped, orientation is made
    consistent and holes are closed by a fan from the centroid of their boundary loop;
    edges with more than two triangles and several pieces cannot be repaired. A surface
    oriented inward throughout is reversed (that is only a convention). Raises
    :class:`MeshError` naming the source and what is wrong, with a place.
    """
    rep = SurfaceReport()
    size = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    if not size > 0:
        raise MeshError("the surface has no extent", key=key, source=source)
    q = np.round((points - points.min(axis=0)) / (1e-9 * size)).astype(np.int64)
    _, first, inv = np.unique(q, axis=0, return_index=True, return_inverse=True)
    rep.merged_points = len(points) - len(first)
    points, tris = points[first], inv.ravel()[tris]

    def fail(msg):
        raise MeshError(msg + ("" if repair else "; repair = true may fix it"), key=key, source=source)

    p = points[tris]
    area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    bad = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 0] == tris[:, 2]) | (area2 <= 1e-14 * size**2)
    if bad.any():
        if not repair:
            fail(f"{int(bad.sum()):,} degenerate (zero-area) triangles, e.g. {_where(points, tris[bad][0, 0])}")
        rep.degenerate = int(bad.sum())
        tris = tris[~bad]
    _, first, count = np.unique(np.sort(tris, axis=1), axis=0, return_index=True, return_counts=True)
    if (count > 1).any():
        if not repair:
            fail(f"{int((count - 1).sum()):,} repeated triangles, e.g. {_where(points, tris[first[count > 1][0], 0])}")
        rep.duplicates = int((count - 1).sum())
        tris = tris[np.sort(first)]
    e, ids, count = _edges(tris)
    if (count > 2).any():
        j = int(np.flatnonzero(count[ids] > 2)[0])
        raise MeshError(f"not manifold: {int((count > 2).sum()):,} edges are shared by more than two triangles, e.g. "
                        f"{_where(points, e[j, 0])}", key=key, source=source)
    if (count == 1).any():
        j = int(np.flatnonzero(count[ids] == 1)[0])
        if not repair:
            fail(f"not closed: {int((count == 1).sum()):,} edges belong to one triangle only (holes), e.g. "
                 f"{_where(points, e[j, 0])}")
        points, tris, rep.holes_filled = _fill_holes(points, tris)
        rep.repairs.append("holes")
    points, tris, flips, pieces = _orient(points, tris)
    if pieces > 1:
        raise MeshError(f"{pieces} separate pieces; one closed surface is one object", key=key, source=source)
    if flips:
        if not repair:
            fail(f"not consistently oriented: {flips:,} triangles face the other way than their neighbours")
        rep.flipped = flips
    p = points[tris]
    volume = float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6)
    if abs(volume) <= 1e-9 * size**3:
        raise MeshError("encloses no volume", key=key, source=source)
    if volume < 0:
        tris, rep.reversed = tris[:, [0, 2, 1]], True
    return points, tris, rep


def _orient(points: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Make neighbours agree (breadth-first from each piece's first triangle, on a closed
    manifold surface); returns the triangles, how many were flipped (the smaller side of each
    disagreement) and the number of pieces."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    k = len(tris)
    e, ids, _ = _edges(tris)
    face = np.tile(np.arange(k), 3)
    order = np.argsort(ids, kind="stable")
    a, b = order[0::2], order[1::2]  # the two half-edges of each undirected edge
    fa, fb = face[a], face[b]
    same = e[a, 0] == e[b, 0]  # both triangles run the edge the same way: they disagree
    adj = sp.coo_matrix((np.where(same, 2, 1), (fa, fb)), shape=(k, k)).tocsr()
    adj = adj + adj.T
    pieces, label = connected_components(adj, directed=False)
    flip = np.zeros(k, bool)
    seen = np.zeros(k, bool)
    for c in range(pieces):
        start = int(np.flatnonzero(label == c)[0])
        nodes, pred = breadth_first_order(adj, start, directed=False, return_predecessors=True)
        for f in nodes[1:]:
            g = pred[f]
            flip[f] = flip[g] ^ (adj[f, g] == 2)
        seen[nodes] = True
    flips = int(min(flip.sum(), k - flip.sum()))
    if flip.sum() > k - flip.sum():
        flip = ~flip
    tris = tris.copy()
    tris[flip] = tris[flip][:, [0, 2, 1]]
    return points, tris, flips, int(pieces)


def _fill_holes(points: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Close each boundary loop by a fan of triangles from a new point at its centroid."""
    e, ids, count = _edges(tris)
    border = e[count[ids] == 1]
    nxt = {int(a): int(b) for a, b in border}
    if len(nxt) != len(border):
        raise MeshError("a hole's boundary touches itself; cannot be closed")
    new_pts, new_tris, holes = [points], [tris], 0
    n = len(points)
    while nxt:
        start = next(iter(nxt))
        loop = [start]
        while (b := nxt.pop(loop[-1])) != start:
            loop.append(b)
        c = points[loop].mean(axis=0)
        new_pts.append(c[None])
        loop = np.array(loop)
        new_tris.append(np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), n)]))  # reverse of the border
        n += 1
        holes += 1
    return np.vstack(new_pts), np.vstack(new_tris), holes


def surface_distance(points: np.ndarray, tris: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points p (q, 3) to a closed outward surface: the distance to the
    nearest triangle, negative inside (generalized winding number above 1/2)."""
    out = np.empty(len(p))
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    for j, x in enumerate(np.atleast_2d(p)):
        d = _point_triangle_distance(x, a, b, c).min()
        A, B, C = a - x, b - x, c - x
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (A, B, C))
        num = np.einsum("ij,ij->i", A, np.cross(B, C))
        den = la * lb * lc + np.einsum("ij,ij->i", A, B) * lc + np.einsum("ij,ij->i", B, C) * la \
            + np.einsum("ij,ij->i", C, A) * lb
        winding = np.arctan2(num, den).sum() / (2 * np.pi)
        out[j] = -d if winding > 0.5 else d
    return out


def _point_triangle_distance(x, a, b, c) -> np.ndarray:
    """Distance from one point to each triangle (a, b, c rows), by the closest-point regions."""
    ab, ac, ap = b - a, c - a, x - a
    n = np.cross(ab, ac)
    nn = np.einsum("ij,ij->i", n, n)
    # barycentric projection on the plane
    v = np.einsum("ij,ij->i", np.cross(ap, ac), n) / nn
    w = np.einsum("ij,ij->i", np.cross(ab, ap), n) / nn
    inside = (v >= 0) & (w >= 0) & (v + w <= 1)
    plane = np.abs(np.einsum("ij,ij->i", ap, n)) / np.sqrt(nn)

    def seg(p0, p1):
        d = p1 - p0
        t = np.clip(np.einsum("ij,ij->i", x - p0, d) / np.einsum("ij,ij->i", d, d), 0, 1)
        return np.linalg.norm(x - (p0 + t[:, None] * d), axis=1)

    edge = np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a))
    return np.where(inside, plane, edge)


# -- meshing --------------------------------------------------------------------------------
@dataclass(frozen=True)
class SizeField:
    """The mesh size (largest tetrahedron edge, m) at a point.

    ``max_edge`` everywhere, finer within ``extent`` of each graded point (the fingertips'
    and the table's contact points), growing by ``growth`` metres per metre beyond:
    h(x) = min(max_edge, min_k fine_k + growth * max(0, |x - p_k| - extent_k)).
    """

    max_edge: float
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    fine: np.ndarray = field(default_factory=lambda: np.zeros(0))
    extent: np.ndarray = field(default_factory=lambda: np.zeros(0))
    growth: float = 0.25

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        h = np.full(len(x), self.max_edge)
        for p, f, e in zip(self.points, self.fine, self.extent):
            r = np.linalg.norm(x - p, axis=1)
            h = np.minimum(h, f + self.growth * np.maximum(r - e, 0.0))
        return h

    def estimated_tets(self, volume: float) -> float:
        """About how many tetrahedra fill ``volume`` (m^3): 7 per cube of the local size (gmsh's
        Delaunay meshes, as measured), integrated over the graded zones' spheres."""
        n = 7.0 * volume / self.max_edge**3
        for f, e in zip(self.fine, self.extent):
            if f >= self.max_edge:
                continue
            r_out = e + (self.max_edge - f) / self.growth  # where the grading reaches max_edge
            rs = np.linspace(0, r_out, 200)
            h = np.minimum(self.max_edge, f + self.growth * np.maximum(rs - e, 0))
            shell = 4 * np.pi * rs**2 * (1 / h**3 - 1 / self.max_edge**3)
            n += 7.0 * 0.5 * float(np.sum((shell[1:] + shell[:-1]) / 2 * np.diff(rs)))  # half a sphere is inside
        return n


def hertz_radius(load: float, radius: float, young: float, poisson: float) -> float:
    """Hertz contact radius a = (3 P R / (4 E*))^(1/3) (m) of a rigid sphere of radius R (m)
    pressed with P (N) on an elastic half-space, E* = E / (1 - nu^2) (Pa)."""
    return float((3 * load * radius * (1 - poisson**2) / (4 * young)) ** (1 / 3))


def tetrahedralize(size_field: SizeField, shape: Shape3D | None = None, surface=None, source: str | None = None,
                   key: str = "object") -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and tetrahedra (m, 4) filling a primitive ``shape`` or a closed
    ``surface`` (points, triangles), by gmsh's Delaunay mesher under ``size_field``.

    A surface is kept as it is (its triangles become the tetrahedra's boundary faces: a scan
    is not re-sampled); only the interior follows the size field. Raises :class:`MeshError`
    when gmsh fails (a self-intersecting surface, typically).
    """
    import gmsh

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add("fingerlift")
        if shape is not None:
            shape.occ(gmsh.model.occ)
            gmsh.model.occ.synchronize()
        else:
            pts, tris = surface
            s = gmsh.model.addDiscreteEntity(2)
            gmsh.model.mesh.addNodes(2, s, np.arange(1, len(pts) + 1), np.asarray(pts, float).ravel())
            gmsh.model.mesh.addElementsByType(s, 2, [], (np.asarray(tris) + 1).ravel())
            loop = gmsh.model.geo.addSurfaceLoop([s])
            gmsh.model.geo.addVolume([loop])
            gmsh.model.geo.synchronize()
        for name, value in (("Mesh.MeshSizeFromPoints", 0), ("Mesh.MeshSizeFromCurvature", 0),
                            ("Mesh.MeshSizeExtendFromBoundary", 0), ("Mesh.MeshSizeMax", size_field.max_edge),
                            ("Mesh.Algorithm3D", 1), ("Mesh.Optimize", 1)):
            gmsh.option.setNumber(name, value)
        gmsh.model.mesh.setSizeCallback(lambda dim, tag, x, y, z, lc: float(size_field(np.array([x, y, z]))[0]))
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:
            raise MeshError(f"the mesher could not fill the surface ({str(exc).splitlines()[0]}); "
                            "is it self-intersecting?", key=key, source=source) from None
        tags, coords, _ = gmsh.model.mesh.getNodes()
        types, _, conn = gmsh.model.mesh.getElements(3)
        if 4 not in list(types):
            raise MeshError("the mesher produced no tetrahedra", key=key, source=source)
        conn = np.asarray(conn[list(types).index(4)], np.int64).reshape(-1, 4)
        index = np.full(int(tags.max()) + 1, -1, np.int64)
        index[tags] = np.arange(len(tags))
        return np.asarray(coords, float).reshape(-1, 3), index[conn]
    finally:
        gmsh.finalize()
