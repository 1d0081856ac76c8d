"""What every figure shares: the Agg backend, millimetre axes, friction cones, limits and scale bars.

Lengths are drawn in millimetres (:data:`MM`), forces in newtons.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only, no display: once, before pyplot is imported anywhere
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402

MM = 1e3  # metres -> millimetres on every axis
CONE_COLOR = "tab:orange"


def closed(xy: np.ndarray) -> np.ndarray:
    """A closed outline (k + 1, 2) in millimetres from k points in metres."""
    return np.vstack([xy, xy[:1]]) * MM


def draw_cone(ax, point, normal, mu, kappa, length, label=True):
    """Friction cones at ``point`` (m) opening along the inward ``normal``.

    The narrowed cone (half-angle atan(kappa mu)) is filled; the full cone (atan mu) is a dashed
    outline drawn on top, so both stay visible however close kappa is to 1.
    """
    normal = normal / np.linalg.norm(normal)
    for slope, name, style in ((kappa * mu, r"cone $\kappa\mu$", dict(facecolor=CONE_COLOR, alpha=0.38, lw=0)),
                               (mu, r"cone $\mu$ (outline)", dict(fill=False, edgecolor=CONE_COLOR, lw=1.0,
                                                                  ls="--"))):
        ang = np.arctan(slope)
        rot = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])  # noqa: E731
        tri = np.array([point, point + length * rot(ang) @ normal / np.cos(ang),
                        point + length * rot(-ang) @ normal / np.cos(ang)])
        ax.add_patch(PolygonPatch(tri * MM, closed=True, label=name if label else None, zorder=1.5, **style))


def data_bounds(ax) -> np.ndarray | None:
    """(xmin, xmax, ymin, ymax) in data units of everything drawn in data coordinates on ``ax``.

    Counts lines, polygon patches, collections and annotation end points; artists placed in axes
    coordinates (``axhline``, scale bars, text) do not count. None if nothing is drawn.
    """
    pts = []
    for line in ax.lines:
        if line.get_transform() is ax.transData and line.get_visible():
            pts.append(np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)]))
    for patch in ax.patches:
        if isinstance(patch, PolygonPatch) and patch.get_data_transform() is ax.transData and patch.get_visible():
            pts.append(np.asarray(patch.get_xy(), float))
    for coll in ax.collections:
        if coll.get_transform() is ax.transData and coll.get_visible():
            for p in coll.get_paths():
                pts.append(np.asarray(p.vertices, float))
    for text in ax.texts:
        if hasattr(text, "xyann") and text.xycoords == "data":
            tc = text.anncoords
            pts.append(np.array([text.xy, text.xyann if tc in (None, "data") else text.xy], float))
    if not pts:
        return None
    p = np.vstack(pts)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        return None
    return np.array([p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()])


def fit_limits(axes, pad: float = 0.06, include=None) -> np.ndarray:
    """Set the same limits on every axes in ``axes``: the union of their :func:`data_bounds`.

    ``include`` is an optional extra (xmin, xmax, ymin, ymax) to keep in view (e.g. the table);
    ``pad`` is the margin added on every side as a fraction of the larger span. Returns the limits.
    """
    boxes = [b for b in (data_bounds(ax) for ax in axes) if b is not None]
    if include is not None:
        boxes.append(np.asarray(include, float))
    b = np.array(boxes)
    lim = np.array([b[:, 0].min(), b[:, 1].max(), b[:, 2].min(), b[:, 3].max()])
    m = pad * max(lim[1] - lim[0], lim[3] - lim[2], 1e-300)
    lim += np.array([-m, m, -m, m])
    for ax in axes:
        ax.set_xlim(lim[0], lim[1])
        ax.set_ylim(lim[2], lim[3])
    return lim


def nice_value(x: float) -> float:
    """The largest 1, 2 or 5 times a power of ten not above ``x`` (> 0)."""
    e = np.floor(np.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10 ** e <= x:
            return float(m * 10 ** e)
    return float(10 ** e)


def force_scale_bar(ax, mm_per_newton: float, target_mm: float, loc: str = "upper left"):
    """A scale bar of a round force close to ``target_mm`` long, for forces drawn at ``mm_per_newton``."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    force = nice_value(target_mm / mm_per_newton)
    bar = AnchoredSizeBar(ax.transData, force * mm_per_newton, f"{force:g} N (force scale)", loc,
                          pad=0.4, borderpad=0.5, sep=3, frameon=False, size_vertical=0,
                          fontproperties={"size": 7})
    ax.add_artist(bar)
    return bar
