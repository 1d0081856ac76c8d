"""What every figure shares: the Agg backend, millimetre axes and the friction cones.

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
    """Friction cones at ``point`` opening along the inward unit ``normal``: mu (light), kappa mu (dark)."""
    normal = normal / np.linalg.norm(normal)
    for slope, alpha, name in ((mu, 0.18, r"cone $\mu$"), (kappa * mu, 0.38, r"cone $\kappa\mu$")):
        ang = np.arctan(slope)
        rot = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])  # noqa: E731
        tri = np.array([point, point + length * rot(ang) @ normal / np.cos(ang),
                        point + length * rot(-ang) @ normal / np.cos(ang)])
        ax.add_patch(PolygonPatch(tri * MM, closed=True, color=CONE_COLOR, alpha=alpha, lw=0,
                                  label=name if label else None))
