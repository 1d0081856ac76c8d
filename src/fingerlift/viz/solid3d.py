"""Figures of 3-D objects: the resting shape on the table and its table patch.

Drawn with matplotlib's 3-D axes (mplot3d) on the Agg backend: it renders without a display,
is already a dependency and draws the few thousand surface triangles of these meshes in about
a second; PyVista would need VTK and an offscreen OpenGL context that many servers and CI
machines lack. The scene's vertical axis is the model's y (mplot3d's third axis).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import MM  # (selects the Agg backend)

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import cm, colors  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402


def _scene(P: np.ndarray) -> np.ndarray:
    """Model (x, y, z) -> mplot3d (x, z, y) in millimetres: the model's y up."""
    return P[..., [0, 2, 1]] * MM


def _sphere(ax, centre, radius, **style):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    pts = centre + radius * np.stack([np.cos(u) * np.sin(v), np.cos(v), np.sin(u) * np.sin(v)], axis=-1)
    s = _scene(pts)
    ax.plot_wireframe(s[..., 0], s[..., 1], s[..., 2], **style)


def show(scenario, space, out_dir: Path, magnify: float = 1.0) -> tuple[Path, dict]:
    """The 3-D object at rest: the surface (displacement magnified) coloured by the
    displacement magnitude (mm), the table plane and the fingertips; beside it, the table patch
    seen from below with each contact's force.

    ``space`` is a :class:`~fingerlift.fem.rest3d.Resting3D`. Returns the figure's path and
    the JSON summary of the resting state.
    """
    obj, rest = space.obj, space.rest
    u = rest.displacement
    P = obj.nodes + magnify * u
    disp = np.linalg.norm(u, axis=1) * MM
    tri = obj.surface
    face_disp = disp[tri].mean(axis=1)
    norm = colors.Normalize(vmin=0.0, vmax=max(float(disp.max()), 1e-12))
    cmap = plt.get_cmap("viridis")

    fig = plt.figure(figsize=(11.0, 5.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    size = obj.size
    lo, hi = obj.nodes.min(axis=0), obj.nodes.max(axis=0)
    pad = 0.25 * size
    tx = np.array([lo[0] - pad, hi[0] + pad])
    tz = np.array([lo[2] - pad, hi[2] + pad])
    table = np.array([[tx[0], 0, tz[0]], [tx[1], 0, tz[0]], [tx[1], 0, tz[1]], [tx[0], 0, tz[1]]])
    ax.add_collection3d(Poly3DCollection([_scene(table)], facecolor="0.85", edgecolor="0.6", alpha=0.5))
    shade = Poly3DCollection(_scene(P[tri]), facecolor=cmap(norm(face_disp)), edgecolor=(0, 0, 0, 0.15),
                             linewidth=0.2)
    ax.add_collection3d(shade)
    c = _scene(P[rest.table_contacts])
    ax.scatter(c[:, 0], c[:, 1], c[:, 2], color="tab:red", s=6, depthshade=False, label="table contacts")
    g = scenario.spec.grasp
    for j, centre in enumerate(getattr(scenario, "finger_centres", [])):
        _sphere(ax, centre, g.finger_radius, color="tab:orange", lw=0.4, label="fingertip" if j == 0 else None)
    box = _scene(np.array([[tx[0], 0, tz[0]], [tx[1], hi[1] + 0.1 * size, tz[1]]]))
    ax.set_xlim(box[:, 0])
    ax.set_ylim(box[:, 1])
    ax.set_zlim(box[:, 2])
    ax.set_box_aspect(np.ptp(box, axis=0))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_zlabel("y (mm)")
    ax.view_init(elev=22, azim=-60)
    ax.legend(fontsize=7, loc="upper left")
    mappable = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(mappable, ax=ax, shrink=0.6, pad=0.16, label="displacement magnitude (mm)")
    mag = "" if magnify == 1 else f", displacement x{magnify:g}"
    ax.set_title(f"{scenario.name} at rest{mag}\n{obj.n} nodes, P{obj.order}, weight {obj.weight:.4g} N", fontsize=9)

    ax2 = fig.add_subplot(1, 2, 2)
    bottom = tri[np.all(obj.nodes[tri, 1] <= 0.02 * size, axis=1)]
    if len(bottom):
        for t in bottom:
            xy = obj.nodes[np.r_[t, t[:1]]][:, [0, 2]] * MM
            ax2.plot(xy[:, 0], xy[:, 1], color="0.8", lw=0.4)
    f = rest.table_forces
    xz = obj.nodes[rest.table_contacts][:, [0, 2]] * MM
    sc = ax2.scatter(xz[:, 0], xz[:, 1], c=f * 1e3, cmap="magma_r", s=18, edgecolor="k", linewidth=0.3,
                     vmin=0.0, vmax=max(float(f.max()) * 1e3, 1e-12))
    fig.colorbar(sc, ax=ax2, label="table force (mN)")
    if len(xz) >= 3:
        from scipy.spatial import ConvexHull, QhullError

        try:
            h = ConvexHull(xz)
            ring = xz[np.r_[h.vertices, h.vertices[:1]]]
            ax2.plot(ring[:, 0], ring[:, 1], color="tab:red", lw=1.0, label="table patch (hull of the contacts)")
            ax2.legend(fontsize=7, loc="upper right")
        except QhullError:
            pass
    ax2.set_aspect("equal")
    ax2.set_xlabel("x (mm)")
    ax2.set_ylabel("z (mm)")
    ax2.set_title(f"table patch from below: {len(f)} contact nodes carrying {f.sum():.4g} N", fontsize=9)
    ax2.grid(alpha=0.25)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out_dir / "rest.png", dpi=130)
    plt.close(fig)
    summary = {
        "kind": "solid3d", "scenario": scenario.name, "nodes": int(obj.n), "order": int(obj.order),
        "elements": int(len(obj.elements)), "surface_triangles": int(len(obj.surface)),
        "volume": obj.volume, "weight": obj.weight, "size": obj.size,
        "table_contacts": rest.table_contacts.tolist(), "table_forces": rest.table_forces.tolist(),
        "pin_forces": rest.pin_forces.tolist(), "residual": rest.residual,
        "finger_points": np.asarray(scenario.finger_points).tolist(),
        "finger_centres": np.asarray(scenario.finger_centres).tolist(),
        "max_displacement": float(disp.max() / MM), "max_displacement_node": int(disp.argmax()),
    }
    return out_dir / "rest.png", summary


def write_figures(plan, out_dir: Path) -> list[Path]:
    """The figures of a 3-D plan (:mod:`fingerlift.viz.plan3d`)."""
    from .plan3d import write_figures as plan_figures

    return plan_figures(plan, out_dir)
