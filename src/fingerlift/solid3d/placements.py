"""Candidate placements on a 3-D object: well-spread surface points and the pairs that can squeeze.

A 3-D object has no outline to take every stride-th node of. Its candidates are instead

Points
    ``N`` (``fingerlift sweep --points``) well-spread surface nodes of the object's mesh, chosen
    by farthest-point sampling among the *admissible* ones: the fingertip placed there, its
    centre at the node plus ``finger_radius`` times the outward node normal (the area-weighted
    mean of the normals of the surface triangles around it), stays above the table (centre
    height at least ``finger_radius``) and, for spherical fingertips, out of the object
    elsewhere (the scenario's own test: its centre at least 0.99 ``finger_radius`` from the
    surface), and the surface is smooth there: no triangle around the node turns its normal
    from the node's by more than :data:`CREASE_ANGLE` degrees (a box's edges and corners are
    left out: a fingertip there has no one contact normal). The first point is the admissible node farthest from their centroid; each next
    one is the admissible node farthest from the points chosen so far (the lowest node index
    on a tie). The choice depends only on the mesh, so it is deterministic, and it is a prefix:
    the first k of N points are the k points of a sweep with ``--points k`` (finger index i is
    the same point whatever N is). It is well spread: every two chosen points lie at least
    as far apart as any admissible node lies from its nearest chosen point (the covering
    radius), the property of farthest-point sampling that tests/sweep/test_sweep3d.py checks.
Pairs
    Candidate points i < j form a placement (finger 1 at i, finger 2 at j) when the line
    between them could squeeze the object: it makes at most ``angle`` degrees
    (``fingerlift sweep --angle``, default :data:`fingerlift.sweep.layout3d.DEFAULT_ANGLE`) with the inward normal at
    both points, (x_j - x_i) . (-n_i) >= cos(angle) |x_j - x_i| and (x_i - x_j) . (-n_j) >=
    cos(angle) |x_j - x_i|: the two points lie roughly opposite across the object. This
    chooses which placements to sweep (as the stride does in 2-D); it excludes nothing, and a
    placement it takes may still fail. The default is wider than the friction cone of the
    shipped examples (atan 0.8 = 38.7 degrees) and, on a box, leaves out pairs on two faces at
    right angles (their line makes 45 degrees with both normals at best).

Mirror pairs
    With ``fingerlift sweep --pairs mirror-x`` (or ``mirror-z``) the placements are instead the
    pairs (p, mirror(p)) across the object's symmetry plane x = 0 (or z = 0; the object is centred
    on x = z = 0): ``N`` well-spread admissible points p on the side x < 0 (farthest-point sampling
    among the admissible nodes there, as above), each followed by its partner, the admissible node
    nearest to the mirror image of p (:func:`mirror_points`). The candidates are interleaved,
    point 2k the k-th point and 2k + 1 its partner, so they are a prefix again and the placements
    are (2k, 2k + 1) (:func:`mirror_pairs`). On a mesh that is not itself mirror-symmetric the
    partner is a mirror image only within the mesh's resolution: :attr:`SurfacePoints.mirror_error`
    is each partner's distance from the exact image, against the longest surface edge at the
    partner node (:attr:`SurfacePoints.resolution`); both are stored with the candidates.

Each placement is the scenario with ``[grasp] fingers`` at its two points (the nodes' reference
positions): :func:`placement_scenario`, planned exactly as ``fingerlift plan`` plans that
scenario (:class:`~fingerlift.solid3d.sweeper.Solid3DSweeper`).

A sweep keeps the chosen points in its store (:mod:`fingerlift.sweep.layout3d`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import ScenarioError
from ..scenario import Scenario

#: A node is no candidate when the normal of a surface triangle around it turns from the node's
#: normal by more than this (degrees): an edge or a corner, where a fingertip has no one contact
#: normal (a box's edge: 45, its corner: 54.7; a smooth surface's coarse mesh: a few degrees).
CREASE_ANGLE = 30.0
#: A fingertip centre may sit this fraction of its radius closer to the object than the radius
#: (the scenario's own test, :meth:`fingerlift.scenario.Scenario3D._place_fingers`).
CUT_TOLERANCE = 1e-2


@dataclass(frozen=True)
class SurfacePoints:
    """Candidate fingertip points on a 3-D object's surface.

    Attributes
    ----------
    nodes : (N,) int ndarray
        Surface node of each point (the mesh's node index).
    points : (N, 3) ndarray
        Their reference positions (m).
    normals : (N, 3) ndarray
        Outward unit normals there.
    mirror_error, resolution : (N // 2,) ndarrays or None
        Mirror pairs only (:func:`mirror_points`): the distance (m) of each pair's partner from the
        exact mirror image of its point, and the longest surface edge at the partner node (m).
    """

    nodes: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    mirror_error: np.ndarray | None = None
    resolution: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.nodes)

    def rows(self) -> list[tuple]:
        """Rows of the store's ``candidates`` table (finger, node, x, y, z, nx, ny, nz)."""
        return [(k, int(n), *map(float, p), *map(float, q))
                for k, (n, p, q) in enumerate(zip(self.nodes, self.points, self.normals))]

    @classmethod
    def from_rows(cls, rows: list[dict]) -> "SurfacePoints":
        """From the rows of :func:`~fingerlift.sweep.store.read_candidates`."""
        return cls(np.array([r["node"] for r in rows], int),
                   np.array([[r["x"], r["y"], r["z"]] for r in rows], float).reshape(-1, 3),
                   np.array([[r["nx"], r["ny"], r["nz"]] for r in rows], float).reshape(-1, 3))


def node_normals(nodes: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surface's corner nodes (sorted), their outward unit normals (the area-weighted mean of
    the normals of the triangles around each; the triangles outward by the right-hand rule) and
    the cosine of the largest angle between that normal and the normal of a triangle around it
    (1 on a flat face, about 0.58 on a box's corner)."""
    nodes, triangles = np.asarray(nodes, float), np.asarray(triangles, int)
    p = nodes[triangles]
    area_normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # twice the area times the unit normal
    acc = np.zeros_like(nodes)
    for c in range(3):
        np.add.at(acc, triangles[:, c], area_normal)
    unit = acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-300)
    tri_unit = area_normal / np.linalg.norm(area_normal, axis=1, keepdims=True)
    worst = np.ones(len(nodes))
    for c in range(3):
        np.minimum.at(worst, triangles[:, c], np.einsum("ij,ij->i", tri_unit, unit[triangles[:, c]]))
    surface = np.unique(triangles)
    return surface, unit[surface], worst[surface]


def farthest_points(X: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` points of X (k, 3) chosen by farthest-point sampling: first the one
    farthest from the centroid, then each time the one farthest from those chosen (the lowest
    index on a tie). Fewer when X has fewer points."""
    X = np.asarray(X, float)
    count = min(int(count), len(X))
    if count <= 0:
        return np.zeros(0, int)
    first = int(np.argmax(np.linalg.norm(X - X.mean(axis=0), axis=1)))
    chosen = [first]
    dist = np.linalg.norm(X - X[first], axis=1)
    for _ in range(count - 1):
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, np.linalg.norm(X - X[k], axis=1))
    return np.array(chosen, int)


def admissible(scenario: Scenario, points: np.ndarray, normals: np.ndarray, radius: float,
               sphere: bool = True) -> np.ndarray:
    """Where a fingertip of ``radius`` (m) touching the surface at ``points`` along ``normals`` stays
    above the table and, for a sphere, out of the object elsewhere (module docstring)."""
    centres = points + radius * normals
    ok = centres[:, 1] >= (1 - CUT_TOLERANCE) * radius
    if sphere and ok.any():
        ok[ok] = scenario.distance(centres[ok]) >= (1 - CUT_TOLERANCE) * radius
    return ok


def surface_points(scenario: Scenario, count: int) -> SurfacePoints:
    """The first ``count`` candidate points of a 3-D scenario (module docstring); meshes the object."""
    obj = scenario.build_object()
    surface, normals, flatness = node_normals(obj.nodes, obj.surface)
    X = np.asarray(obj.nodes, float)[surface]
    g = scenario.spec.grasp
    ok = admissible(scenario, X, normals, g.finger_radius, sphere=g.finger_shape == "sphere")
    ok &= flatness >= math.cos(math.radians(CREASE_ANGLE))
    idx = np.flatnonzero(ok)
    if len(idx) < 2:
        raise ScenarioError("fewer than two surface nodes where a fingertip fits (above the table, out of the object "
                            "elsewhere): no placement to sweep", key="grasp.finger_radius")
    pick = idx[farthest_points(X[idx], count)]
    return SurfacePoints(surface[pick], X[pick], normals[pick])


@lru_cache(maxsize=8)
def _cached_points(scenario_json: str, count: int) -> SurfacePoints:
    return surface_points(Scenario.from_dict(json.loads(scenario_json)), count)


@lru_cache(maxsize=8)
def _cached_mirror(scenario_json: str, count: int, plane: str) -> SurfacePoints:
    return mirror_points(Scenario.from_dict(json.loads(scenario_json)), count, plane)


def cached_surface_points(scenario: Scenario, count: int, pairs: str | None = None) -> SurfacePoints:
    """:func:`surface_points` (or, with ``pairs`` a mirror plane, :func:`mirror_points` of
    ceil(count / 2) pairs), computed once per process and scenario (a sweep's workers ask for
    them with every batch)."""
    key = json.dumps(scenario.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
    if pairs in MIRROR_PLANES:
        return _cached_mirror(key, (int(count) + 1) // 2, pairs)
    return _cached_points(key, int(count))


#: The symmetry planes of ``--pairs``: the coordinate each reflects.
MIRROR_PLANES = {"mirror-x": 0, "mirror-z": 2}


def mirror_points(scenario: Scenario, count: int, plane: str) -> SurfacePoints:
    """``count`` mirror pairs of candidate points across the plane of ``plane`` (``"mirror-x"``:
    x = 0, ``"mirror-z"``: z = 0), interleaved: point 2k on the side below the plane, point 2k + 1
    the admissible node nearest its mirror image (module docstring, "Mirror pairs"); meshes the
    object.

    Raises
    ------
    ScenarioError
        No admissible node on one side of the plane, or an unknown plane.
    """
    if plane not in MIRROR_PLANES:
        raise ScenarioError(f"must be one of {sorted(MIRROR_PLANES)}, not {plane!r}", key="--pairs")
    axis = MIRROR_PLANES[plane]
    obj = scenario.build_object()
    surface, normals, flatness = node_normals(obj.nodes, obj.surface)
    X = np.asarray(obj.nodes, float)[surface]
    g = scenario.spec.grasp
    ok = admissible(scenario, X, normals, g.finger_radius, sphere=g.finger_shape == "sphere")
    ok &= flatness >= math.cos(math.radians(CREASE_ANGLE))
    size = float(np.ptp(X, axis=0).max())
    side = np.flatnonzero(ok & (X[:, axis] < -1e-6 * size))
    other = np.flatnonzero(ok & (X[:, axis] > 1e-6 * size))
    if not len(side) or not len(other):
        raise ScenarioError(f"no surface node where a fingertip fits on both sides of the plane {'xyz'[axis]} = 0: "
                            "no mirror pair to sweep", key="--pairs")
    # the longest surface edge at each node: the mesh's resolution there
    T = np.asarray(obj.surface, int)
    P = np.asarray(obj.nodes, float)
    longest = np.zeros(len(P))
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = np.linalg.norm(P[T[:, a]] - P[T[:, b]], axis=1)
        np.maximum.at(longest, T[:, a], e)
        np.maximum.at(longest, T[:, b], e)
    picks = side[farthest_points(X[side], count)]
    flip = np.ones(3)
    flip[axis] = -1.0
    order, error, res = [], [], []
    for i in picks:
        image = X[i] * flip
        d = np.linalg.norm(X[other] - image, axis=1)
        k = other[int(np.argmin(d))]
        order += [i, k]
        error.append(float(d.min()))
        res.append(float(longest[surface[k]]))
    order = np.array(order, int)
    return SurfacePoints(surface[order], X[order], normals[order], np.array(error), np.array(res))


def mirror_pairs(cands: SurfacePoints) -> list[tuple[int, int]]:
    """The placements of mirror candidates (:func:`mirror_points`): (2k, 2k + 1)."""
    return [(2 * k, 2 * k + 1) for k in range(len(cands) // 2)]


def squeeze_pairs(cands: SurfacePoints, angle: float) -> list[tuple[int, int]]:
    """Pairs (i, j), i < j, of candidate points whose line makes at most ``angle`` degrees with the
    inward normal at both (module docstring)."""
    c = math.cos(math.radians(angle))
    P, N = cands.points, cands.normals
    out = []
    for i in range(len(P)):
        d = P[i + 1:] - P[i]
        length = np.linalg.norm(d, axis=1)
        ok = (length > 0) & (d @ -N[i] >= c * length) & (np.einsum("ij,ij->i", -d, -N[i + 1:]) >= c * length)
        out += [(i, int(i + 1 + k)) for k in np.flatnonzero(ok)]
    return out


def placement_scenario(scenario: Scenario, cands: SurfacePoints, pair: tuple[int, int]) -> Scenario:
    """The scenario with its fingertips at the candidate points of ``pair`` (finger order as in
    the pair), as ``fingerlift plan`` would read it.

    Raises
    ------
    ScenarioError
        The placement is not a valid scenario (e.g. the two fingertips overlap).
    """
    return scenario.replace(grasp={"fingers": [cands.points[pair[0]].tolist(), cands.points[pair[1]].tolist()]})
