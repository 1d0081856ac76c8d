"""Plane geometry of outlines: sampling, orientation and distances.

All lengths are in metres. Outlines are (n, 2) arrays of points without a repeated
closing point; internally every outline is counter-clockwise, so that rotating the
tangent by +90 degrees gives the inward normal.
"""

from __future__ import annotations

import numpy as np

ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])  # rotates a vector by +90 degrees


def signed_area(points: np.ndarray) -> float:
    """Signed area (m^2) of a closed polygon: positive when counter-clockwise."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def ensure_ccw(points: np.ndarray) -> np.ndarray:
    """Return the outline counter-clockwise (reversed if it was clockwise)."""
    return points if signed_area(points) > 0 else points[::-1].copy()


def ellipse_outline(width: float, height: float, n: int) -> np.ndarray:
    """``n`` points equally spaced in arc length on an ellipse, counter-clockwise.

    The ellipse has full axes ``width`` x ``height`` and centre (0, height / 2). Points
    sit at arc lengths (k + 1/2) L / n from the lowest point, so the first and the
    last point straddle the bottom symmetrically.
    """
    a, b = width / 2.0, height / 2.0
    m = 64 * n  # the speed is smooth and periodic: cumulative trapezoid errors are O(1/m^2)
    phi = np.linspace(-np.pi / 2, 3 * np.pi / 2, m + 1)  # starts at the bottom, CCW
    speed = np.hypot(a * np.sin(phi), b * np.cos(phi))  # |d(x, y)/d phi|
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]))]) * (phi[1] - phi[0])
    targets = (np.arange(n) + 0.5) * s[-1] / n
    phis = np.interp(targets, s, phi)
    return np.column_stack([a * np.cos(phis), b + b * np.sin(phis)])


def resample_polygon(vertices: np.ndarray, n: int) -> np.ndarray:
    """Resample a closed polygon to about ``n`` points along its perimeter, keeping corners.

    Every vertex of the polygon is kept; each edge receives a number of interior points
    proportional to its length (largest-remainder rounding), so the result has exactly
    ``max(n, len(vertices))`` points, counter-clockwise.
    """
    v = ensure_ccw(np.asarray(vertices, dtype=float))
    k = len(v)
    edges = np.roll(v, -1, axis=0) - v
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    extra = max(n, k) - k
    share = extra * lengths / lengths.sum()
    counts = np.floor(share).astype(int)
    rest = extra - counts.sum()
    counts[np.argsort(-(share - counts), kind="stable")[:rest]] += 1
    out = []
    for i in range(k):
        t = np.arange(counts[i] + 1) / (counts[i] + 1)
        out.append(v[i] + t[:, None] * edges[i])
    return np.vstack(out)


def point_segment_distance(p: np.ndarray, outline: np.ndarray) -> float:
    """Distance (m) from point ``p`` to the closed polyline ``outline``."""
    a = outline
    b = np.roll(outline, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    d = a + t[:, None] * ab - p
    return float(np.min(np.hypot(d[:, 0], d[:, 1])))


def polygon_is_simple(vertices: np.ndarray) -> bool:
    """True when the closed polygon does not cross or touch itself."""
    from shapely.geometry import Polygon

    poly = Polygon(vertices)
    return bool(poly.exterior.is_simple and poly.is_valid)
