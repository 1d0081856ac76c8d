"""The report of a 3-D sweep store: the map of graspable placements drawn on the object's surface.

:func:`fingerlift.sweep.report.write_report` hands a 3-D store to :class:`SweepData3D`, which writes

* ``surface_map.png``: the object's surface (as the store keeps it) from four sides, every
  candidate fingertip point coloured by the share of its placements that lift (planned in some
  trial), grey where it has none yet; each view shows the points whose outward normal faces it;
* ``summary.md``: the counts (placements, exclusions, graspable by planning and by a straight
  squeeze) and the table of points: position (mm), placements, how many lift, the share;
* ``rows.csv``, ``excluded.csv`` and ``points.csv`` (optional): the store's rows, exclusions
  and candidate points with their shares.

The shares are those of the placements swept so far: a point's share is its placements that
lift over its swept placements, excluded ones included (they do not lift).
Lengths are drawn in millimetres; the store itself is SI.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ..viz.common import MM
from .layout3d import candidate_pairs, stored_points, stored_surface
from .reportdata import StoreData, write_csv

#: The four views of the map: (elevation, azimuth) in degrees of matplotlib's camera.
VIEWS = ((25, 45), (25, 135), (25, 225), (25, 315))


class SweepData3D(StoreData):
    """Everything a 3-D report needs from a store, read once (no meshing: the store keeps the
    candidate points and the surface): :class:`~fingerlift.sweep.reportdata.StoreData` and the
    kind's geometry.

    Attributes
    ----------
    scenario : Scenario
    options : SweepOptions
    points : SurfacePoints
        The candidate points (:class:`fingerlift.solid3d.placements.SurfacePoints`).
    pairs : list of (int, int)
        The placements.
    stats : list of PlacementStats
    summary : SweepSummary
    placements_of, lifting_of : (N,) int ndarrays
        Per point: swept placements (excluded ones included), and those that lift.
    """

    def __init__(self, store: str | Path):
        super().__init__(store)
        self.points = stored_points(store, self.scenario)
        self.surface = stored_surface(store)
        self.pairs = candidate_pairs(self.scenario, self.points, self.options)
        n = len(self.points)
        self.placements_of = np.zeros(n, int)
        self.lifting_of = np.zeros(n, int)
        self.possible_of = np.zeros(n, int)
        for i, j in self.pairs:
            self.possible_of[[i, j]] += 1
        for s in self.stats:
            self.placements_of[[s.finger1, s.finger2]] += 1
            if s.by_planning:
                self.lifting_of[[s.finger1, s.finger2]] += 1
        for e in self.exclusions:
            self.placements_of[[e["finger1"], e["finger2"]]] += 1
        self.mark_swept(self.pairs)

    def share(self) -> np.ndarray:
        """Per point: the share of its swept placements that lift (NaN: none swept)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.placements_of > 0, self.lifting_of / np.maximum(self.placements_of, 1), np.nan)

    def write(self, out: Path, csv: bool) -> list[Path]:
        """Write the report's files into the folder ``out`` (the module docstring's list)."""
        files = [plot_surface_map(self, out / "surface_map.png")]
        (out / "summary.md").write_text(summary_markdown(self), encoding="utf-8")
        files.append(out / "summary.md")
        if csv:
            files += self.write_tables(out)
            files.append(write_csv(out / "points.csv", POINT_COLUMNS, point_rows(self)))
        return files


#: Columns of ``points.csv`` and of the summary's table of points.
POINT_COLUMNS = ("finger", "node", "x_mm", "y_mm", "z_mm", "placements", "swept", "lifting", "share")


def point_rows(data: SweepData3D) -> list[dict]:
    """One row per candidate point: position (mm), its placements, those swept and those that
    lift, and the share (empty when none is swept)."""
    share = data.share()
    out = []
    for k, (node, p) in enumerate(zip(data.points.nodes, data.points.points)):
        out.append({"finger": k, "node": int(node), "x_mm": round(p[0] * MM, 3), "y_mm": round(p[1] * MM, 3),
                    "z_mm": round(p[2] * MM, 3), "placements": int(data.possible_of[k]),
                    "swept": int(data.placements_of[k]), "lifting": int(data.lifting_of[k]),
                    "share": "" if np.isnan(share[k]) else round(float(share[k]), 4)})
    return out


def _plot_xyz(P: np.ndarray) -> np.ndarray:
    """Scenario (x, y, z), y up, to the plot's axes (z, x, y): a cyclic turn (no mirror image),
    the plot's vertical axis the scenario's y."""
    P = np.asarray(P, float)
    return P[..., [2, 0, 1]]


def _camera(elev: float, azim: float) -> np.ndarray:
    """Unit vector toward matplotlib's camera, in the plot's axes."""
    e, a = np.radians(elev), np.radians(azim)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def plot_surface_map(data: SweepData3D, path: Path) -> Path:
    """The surface map (module docstring): four views and a colour bar of the share."""
    share = data.share()
    cmap = matplotlib.colormaps["viridis"]
    fig = plt.figure(figsize=(13, 10.5))
    P = _plot_xyz(data.points.points) * MM
    N = _plot_xyz(data.points.normals)
    nodes, tris = data.surface if data.surface is not None else (np.zeros((0, 3)), np.zeros((0, 3), int))
    V = _plot_xyz(nodes) * MM
    lo, hi = (V.min(axis=0), V.max(axis=0)) if len(V) else (P.min(axis=0), P.max(axis=0))
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.05
    light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    scatter = None
    for k, (elev, azim) in enumerate(VIEWS):
        ax = fig.add_subplot(2, 2, k + 1, projection="3d")
        ax.computed_zorder = False  # the points drawn face the camera: over the surface, not sorted into it
        if len(tris):
            q = V[tris]
            fn = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
            fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
            shade = 0.55 + 0.35 * np.clip(fn @ light, -1, 1)
            ax.add_collection3d(Poly3DCollection(q, facecolors=np.column_stack([shade, shade, shade, np.full(len(q), 0.35)]),
                                                 edgecolors=(0.4, 0.4, 0.4, 0.15), linewidths=0.2, zorder=1))
        facing = N @ _camera(elev, azim) > 0
        none = facing & np.isnan(share)
        some = facing & ~np.isnan(share)
        if none.any():
            ax.scatter(*P[none].T, s=40, facecolor="none", edgecolor="0.35", linewidth=1.0, depthshade=False, zorder=5)
        scatter = ax.scatter(*P[some].T, c=share[some], cmap=cmap, vmin=0, vmax=1, s=60, edgecolor="k",
                             linewidth=0.6, depthshade=False, zorder=6)
        for i in np.flatnonzero(facing):
            ax.text(*(P[i] + 0.05 * half * (N[i] + np.array([0.0, 0.0, 1.0]))), str(i), fontsize=7, zorder=10)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(max(centre[2] - half, -0.02 * half), centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("z (mm)")
        ax.set_ylabel("x (mm)")
        ax.set_zlabel("y, up (mm)")
        ax.set_title(f"seen from elevation {elev}°, azimuth {azim}°", fontsize=9)
    s = data.summary
    fig.suptitle(f"{s.name}: {len(data.points)} candidate fingertip points, {s.candidates} placements "
                 f"(pairs within {data.options.angle:g}° of both inward normals), {s.swept + sum(s.excluded.values())} "
                 f"swept;\nlifted by planning {s.by_planning}, by a straight squeeze {s.by_straight}; "
                 f"{data.options.trials} trials per placement. Open circles: no placement swept; numbers: finger index",
                 fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.86, bottom=0.03, top=0.9, wspace=0.05, hspace=0.08)
    cax = fig.add_axes([0.9, 0.2, 0.02, 0.6])
    sm = scatter if scatter is not None else plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(sm, cax=cax, label="share of the point's swept placements that lift\n(planned in some trial; "
                 "excluded ones count as not lifting)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summary_markdown(data: SweepData3D) -> str:
    """The Markdown summary: the counts and the table of points."""
    s, sc, T = data.summary, data.scenario, data.options.trials
    counts = np.bincount([p.successes for p in data.stats], minlength=T + 1)
    rows = [
        ("candidate fingertip points (farthest-point sampling of the surface nodes)", len(data.points)),
        (f"placements (pairs within {data.options.angle:g}° of both inward normals)", s.candidates),
        *[(f"excluded: {rule}", n) for rule, n in sorted(s.excluded.items())],
        ("swept placements (complete)", f"{s.swept} ({s.complete})"),
        ("not swept yet", len(data.unswept)),
        (f"graspable by planning (any of {T} trials)", s.by_planning),
        ("graspable by a straight squeeze to some trial's goal", s.by_straight),
        (f"placements planned in 0 / {T} of {T} trials", f"{counts[0]} / {counts[T]}"),
    ]
    g = sc.spec.grasp
    head = (f"# Sweep of `{sc.name}` (3-D)\n\nseed {sc.seed}, mu {g.mu}, kappa {g.kappa}, fingertip radius "
            f"{g.finger_radius * MM:g} mm ({g.finger_shape}), {T} trials per placement, RRT budget "
            f"{sc.spec.planner.solid_iterations} iterations per round, at most {sc.spec.planner.max_rounds} rounds, "
            f"fingerlift {data.meta.get('fingerlift_version')}\n\n")
    table = "| quantity | value |\n|---|---|\n" + "".join(f"| {k} | {v} |\n" for k, v in rows)
    pts = ("\n## Candidate points\n\nshare: of the point's swept placements, those that lift (planned in some trial); "
           "positions in the table frame (mm, y up).\n\n| finger | node | x | y | z | placements | swept | lifting | share |\n"
           "|---|---|---|---|---|---|---|---|---|\n"
           + "".join("| " + " | ".join(str(r[c]) if r[c] != "" else "-" for c in POINT_COLUMNS) + " |\n"
                     for r in point_rows(data)))
    return head + table + pts
