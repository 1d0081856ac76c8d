"""Figures of a 3-D plan, drawn offscreen (Agg) from a :class:`~fingerlift.viz.frames3d.Frames3D`.

Every ``make_*`` function takes the plan's values (:func:`~fingerlift.viz.frames3d.frames_of`)
and returns a matplotlib figure; ``figure_*`` writes it. :func:`write_figures` writes them all:

* ``shapes3d.png``: the object at rest, on the path (up to two vertices between) and at the
  goal, each in three orthographic views (front x-y seen from +z, side z-y seen from -x, top
  x-z seen from above), the deformation (the displacement less its rigid part) magnified and
  coloured in mm, the table, the fingertips, the contact points (sticking, slipping, on the
  table) and each finger's aggregate force with its cone narrowed by kappa drawn as a cone
  (the projection of the solid cone);
* ``patches3d.png``: each fingertip's patch at the goal: in 3-D with the cones kappa mu
  (surface) and mu (rim) about the patch normal and the force; in the tangent plane (mm) with
  each point's tangential force; and each point's force direction f_t / f_n against the circles
  mu (where slipping points lie) and kappa mu;
* ``paths3d.png``: the fingertip centres' paths in the three projections (mm) and the path in
  the planner's coordinates (s, l) with the tilt r;
* ``margins3d.png``: along the replayed path, each finger's margin to the narrowed and the full
  cone (deg), the table force (N and share of the weight) and the work (mJ);
* ``replay3d.gif``: the lift, one frame per replayed state (the three views, at most
  :data:`MAX_FRAMES`, evenly thinned beyond), written under a temporary name and renamed when
  complete: an interrupted run leaves no GIF;
* ``orbit3d.png`` and ``orbit3d.gif``: the last replayed state (the goal) seen from six azimuths
  about the vertical, and turning once (:func:`make_orbit`, :func:`animation_orbit`): the view at
  azimuth theta is seen from (sin theta, 0, cos theta) (0: from +z, the front view; 90 degrees:
  from +x), its horizontal axis the screen's "across" direction a(theta) = (cos theta, 0,
  -sin theta) (mm, from the vertical through the object's centre), its vertical axis y (mm);
  (a, y, toward) is right-handed, so no view is a mirror image. The GIF is written under a
  temporary name and renamed when complete.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .common import MM, force_scale_bar, nice_value  # (selects the Agg backend)
from .frames3d import TABLE, Frames3D, frames_of

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import cm, colors  # noqa: E402
from matplotlib.animation import PillowWriter  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

#: (title, horizontal axis, vertical axis, direction toward the viewer, vertical axis inverted)
VIEWS = (("front (x-y), seen from +z", 0, 1, (0.0, 0.0, 1.0), False),
         ("side (z-y), seen from -x", 2, 1, (-1.0, 0.0, 0.0), False),
         ("top (x-z), seen from above", 0, 2, (0.0, 1.0, 0.0), True))
AXIS = "xyz"
COLOURS = ("tab:blue", "tab:orange")
STICK, SLIP, ON_TABLE = "tab:green", "tab:red", "k"
CONE = "tab:orange"
CMAP = "viridis"
#: the largest deformation is drawn at about this share of the object's size (when it is smaller)
SHOWN_DEFORMATION = 0.05
#: the animation's most frames (more replayed states are thinned evenly, the first and last kept)
MAX_FRAMES = 60
#: the animation's resolution (dots per inch of its 12.5 x 5 inch frames)
DPI_GIF = 80
#: the longest force arrow, in fingertip radii
ARROW = 1.4


# -- what every view shares ---------------------------------------------------------------------------
def deformation(fr: Frames3D, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rigid part, deformation) of the displacement ``u`` (n, 3) (m): the rigid part is u's
    projection on the six linearized rigid-body modes of the reference nodes."""
    from ..solid3d.model import rigid_modes3

    V = rigid_modes3(fr.nodes)
    rigid = (V @ (V.T @ u.ravel())).reshape(-1, 3)
    return rigid, u - rigid


def magnification(fr: Frames3D, states=None) -> float:
    """The factor the deformation is drawn at: 1 when the largest deformation of ``states``
    (default: all) reaches :data:`SHOWN_DEFORMATION` of the size, else a round factor (1, 2 or 5
    times a power of ten) that brings it there."""
    states = fr.states if states is None else states
    big = max(float(np.linalg.norm(deformation(fr, st.u)[1], axis=1).max()) for st in states)
    want = SHOWN_DEFORMATION * fr.size
    return 1.0 if big <= 0 or big >= want else nice_value(want / big)


def shown_shape(fr: Frames3D, st, mag: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(drawn node positions (n, 3) m, drawn displacement (n, 3) m, deformation magnitude per node (n,) mm)."""
    rigid, d = deformation(fr, st.u)
    u = rigid + mag * d
    return fr.nodes + u, u, np.linalg.norm(d, axis=1) * MM


def force_scale(fr: Frames3D, states=None) -> float:
    """Arrow length per newton (m/N): the largest finger force of ``states`` at ARROW radii."""
    states = fr.states if states is None else states
    big = max((float(np.linalg.norm(st.finger_force(j))) for st in states for j in range(2)), default=0.0)
    return ARROW * fr.radius / big if big > 0 else 0.0


def cone_outline(apex, axis, half, length, h, v) -> np.ndarray:
    """The outline (k, 2) in mm of the solid circular cone with ``apex`` (m), opening along the
    unit ``axis`` with half-angle ``half`` (rad) and slant ``length`` (m), projected on the model
    axes (h, v): the convex hull of the apex and the rim (a cone is convex, so its projection is)."""
    from scipy.spatial import ConvexHull, QhullError

    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    e1 = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    t = np.linspace(0, 2 * np.pi, 73)[:-1]
    rim = apex + length * (np.cos(half) * axis + np.sin(half) * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2))
    pts = np.vstack([apex, rim])[:, [h, v]] * MM
    try:
        return pts[ConvexHull(pts).vertices]
    except QhullError:  # seen edge-on and degenerate: a segment
        return pts


def draw_view(ax, fr: Frames3D, st, view, mag: float, norm, scale: float, limits=None, forces=True):
    """One orthographic view of state ``st``: the surface's front faces in depth order coloured by
    the deformation (mm, ``norm``), the table, the fingertips, the contact points and, with
    ``forces``, each finger's aggregate force (``scale`` m/N) and its narrowed cone. Every labelled
    artist is drawn (nothing is labelled that is not on the axes)."""
    name, h, v, toward, flip = view
    toward = np.asarray(toward)
    P, u, dmm = shown_shape(fr, st, mag)
    T = fr.surface
    tri = P[T]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    front = normal @ toward > 0
    order = np.argsort(tri[front].mean(axis=1) @ toward)
    faces = tri[front][order][:, :, [h, v]] * MM
    shade = dmm[T[front][order]].mean(axis=1)
    cmap = plt.get_cmap(CMAP)
    ax.add_collection(PolyCollection(faces, facecolors=cmap(norm(shade)),
                                     edgecolors=(0, 0, 0, edge_alpha(len(faces))), linewidths=0.3, zorder=2))
    size = fr.size
    if v == 1:  # the table, seen edge-on
        ax.axhspan(-0.08 * size * MM, 0.0, color="0.86", zorder=0, label="table (y = 0)")
        ax.axhline(0.0, color="0.3", lw=0.8, zorder=1)
    x = st.points(fr.nodes, u)
    fm = st.finger >= 0
    for mask, colour, label, marker, s in ((fm & ~st.slip, STICK, "sticking", "o", 14),
                                           (fm & st.slip, SLIP, "slipping", "o", 14),
                                           (st.finger == TABLE, ON_TABLE, "on the table", "s", 6)):
        if v != 1 and label == "on the table":
            continue  # under the object, seen from above
        if mask.any():
            ax.scatter(x[mask, h] * MM, x[mask, v] * MM, s=s, color=colour, marker=marker, zorder=5, label=label,
                       edgecolors="white" if marker == "o" else "none", linewidths=0.4)
    depth = P @ toward
    for j in range(2):
        # a fingertip behind the object in this view is dashed
        behind = st.centres[j] @ toward < depth.min() + 0.25 * np.ptp(depth)
        draw_fingertip(ax, fr, j, st.centres[j], h, v, label=f"fingertip {j + 1}", ls="--" if behind else "-")
        p = fr.patch(st, j)
        if not forces or p is None or scale <= 0:
            continue
        _, N, F, _, _ = p
        k = st.finger == j
        apex = x[k].mean(axis=0)
        length = ARROW * fr.radius
        ax.add_patch(Polygon(cone_outline(apex, -N, fr.half_angle, length, h, v), closed=True, facecolor=CONE,
                             alpha=0.3, edgecolor=CONE, lw=0.6, zorder=3,
                             label=r"cone $\kappa\mu$ about the patch normal"))
        tail = apex - scale * F
        ax.annotate("", xy=(apex[h] * MM, apex[v] * MM), xytext=(tail[h] * MM, tail[v] * MM), zorder=6,
                    arrowprops=dict(arrowstyle="-|>", color=COLOURS[j], lw=1.6, shrinkA=0, shrinkB=0))
        ax.plot([], [], color=COLOURS[j], lw=1.6, label=f"force of fingertip {j + 1}")
    if limits is not None:
        ax.set_xlim(*limits[h])
        ax.set_ylim(*limits[v])
    if flip:
        ax.invert_yaxis()
    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXIS[h]} (mm)")
    ax.set_ylabel(f"{AXIS[v]} (mm)")
    ax.grid(alpha=0.2)


def edge_alpha(faces: int) -> float:
    """Opacity of the drawn faces' edges: fainter on fine meshes, whose edges would darken the colours."""
    return 0.25 if faces < 1000 else 0.08


def draw_fingertip(ax, fr: Frames3D, j: int, c, h, v, label=None, ls="-"):
    """Fingertip j at centre ``c`` (m) projected on (h, v): a sphere's circle, or a cylinder's two
    edges (its circle when seen along the axis); ``ls`` its line style."""
    R, a = fr.radius, fr.axes[j]
    if a is not None:
        a2 = np.array([a[h], a[v]], float)
        if np.linalg.norm(a2) > 0.5:
            a2 /= np.linalg.norm(a2)
            n2 = np.array([-a2[1], a2[0]])
            L = 2.0 * fr.size
            for sgn in (-1, 1):
                ends = np.array([c[[h, v]] + sgn * R * n2 - L * a2, c[[h, v]] + sgn * R * n2 + L * a2]) * MM
                ax.plot(ends[:, 0], ends[:, 1], color=COLOURS[j], lw=1.2, ls=ls, zorder=4,
                        label=label if sgn < 0 else None)
            return
    ax.add_patch(Circle((c[h] * MM, c[v] * MM), R * MM, facecolor="none", edgecolor=COLOURS[j], lw=1.2, ls=ls,
                        zorder=4, label=label))


def view_limits(fr: Frames3D, states, mag: float) -> np.ndarray:
    """(3, 2) limits per model axis (mm) holding every drawn shape and fingertip of ``states``
    (and the table band), with a margin."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for st in states:
        P = shown_shape(fr, st, mag)[0]
        lo = np.minimum(lo, np.minimum(P.min(axis=0), st.centres.min(axis=0) - fr.radius))
        hi = np.maximum(hi, np.maximum(P.max(axis=0), st.centres.max(axis=0) + fr.radius))
    pad = 0.12 * fr.size + 0.6 * fr.radius
    lo, hi = lo - pad, hi + pad
    lo[1] = min(lo[1], -0.08 * fr.size)
    return np.column_stack([lo, hi]) * MM


def legend_below(fig, axes, ncol=6):
    """One legend for the figure: the labelled artists of ``axes``, each label once."""
    seen = {}
    for ax in np.ravel(axes):
        for hd, lb in zip(*ax.get_legend_handles_labels()):
            if not lb.startswith("_"):
                seen.setdefault(lb, hd)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=min(ncol, len(seen)), fontsize=7,
                   frameon=False)
    return list(seen)


def _deformation_norm(fr, states):
    top = max(float(np.linalg.norm(deformation(fr, st.u)[1], axis=1).max()) for st in states) * MM
    return colors.Normalize(vmin=0.0, vmax=max(top, 1e-12))


def _colour_bar(fig, norm, rect=(0.9, 0.2, 0.014, 0.6)):
    """The deformation's colour bar in its own axes at ``rect`` (figure fractions)."""
    bar = fig.colorbar(cm.ScalarMappable(norm=norm, cmap=CMAP), cax=fig.add_axes(rect))
    bar.set_label("deformation |u - rigid part| (mm, true size)")
    return bar


def _phi_text(phi) -> str:
    return "(s, l, r) = (" + ", ".join(f"{v * MM:.3g}" for v in phi) + ") mm"


def _magnified(mag):
    return "" if mag == 1 else f", deformation drawn x{mag:g}"


# -- (a) the shapes -------------------------------------------------------------------------------------
def shape_states(fr: Frames3D) -> list[int]:
    """Indices of the states ``shapes3d.png`` draws: the start, up to two path vertices between
    (the middle state when there is none) and the last state (the goal when feasible)."""
    n = len(fr.states)
    if n <= 2:
        return list(range(n))
    inner = [k for k in range(1, n - 1) if fr.states[k].vertex] or [n // 2]
    if len(inner) > 2:
        inner = [inner[0], inner[-1]]
    return [0] + inner + [n - 1]


def make_shapes(fr: Frames3D):
    """``shapes3d.png``'s figure (module docstring)."""
    picks = shape_states(fr)
    states = [fr.states[k] for k in picks]
    mag = magnification(fr)
    norm = _deformation_norm(fr, states)
    scale = force_scale(fr, states)
    lim = view_limits(fr, states, mag)
    fig, axes = plt.subplots(len(states), 3, figsize=(13.5, 3.6 * len(states) + 0.8), squeeze=False)
    for r, (k, st) in enumerate(zip(picks, states)):
        label = st.label if (k < len(fr.states) - 1 or fr.feasible or k == 0) else "the last replayed state"
        for c, view in enumerate(VIEWS):
            draw_view(axes[r, c], fr, st, view, mag, norm, scale, lim)
            axes[r, c].set_title(f"{label}: {view[0]}" if c == 0 else view[0], fontsize=8)
        axes[r, 0].text(0.01, 0.98, f"state {k + 1}/{len(fr.states)}\n{_phi_text(st.phi)}", fontsize=7, va="top",
                        transform=axes[r, 0].transAxes)
    if scale > 0:
        force_scale_bar(axes[-1, 0], scale * MM, ARROW * fr.radius * MM * 0.6, loc="upper right")
    _colour_bar(fig, norm)
    legend_below(fig, axes)
    fig.suptitle(f"{fr.name}: the object along the lift ({len(fr.nodes)} nodes, weight {fr.weight:.3g} N"
                 f"{_magnified(mag)}; fingertips and forces at true size)", fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.86, bottom=0.1 if len(states) > 2 else 0.14, top=0.93, hspace=0.3,
                        wspace=0.25)
    return fig


# -- (b) the patches ------------------------------------------------------------------------------------
def tangent_frame(N) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents (t1, t2) of the patch normal N: t1 horizontal (when N is not vertical), t2 = N x t1."""
    N = np.asarray(N, float)
    t1 = np.cross([0.0, 1.0, 0.0], N)
    if np.linalg.norm(t1) < 1e-6:
        t1 = np.cross([1.0, 0.0, 0.0], N)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(N, t1)


def point_directions(fr: Frames3D, st, j: int) -> np.ndarray:
    """Each of finger j's contact points' force direction (k, 2): its tangential force over its
    normal force (f_t / f_n, dimensionless) in the point's own tangent plane, in tangents that
    the patch's (t1, t2) turn into; inside the circle mu, on it when the point slips."""
    k = np.flatnonzero(st.finger == j)
    n = fr.normals(st)[k]
    f = st.force[k]
    fn = np.einsum("ki,ki->k", f, n)
    ft = f - fn[:, None] * n
    t1, _ = tangent_frame(fr.patch(st, j)[1])
    e1 = t1 - (n @ t1)[:, None] * n
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(n, e1)
    return np.column_stack([np.einsum("ki,ki->k", ft, e1), np.einsum("ki,ki->k", ft, e2)]) / fn[:, None]


def _scene(P):
    """Model (x, y, z) -> mplot3d (x, z, y) in mm: the model's y up."""
    return np.asarray(P)[..., [0, 2, 1]] * MM


def _patch_3d(ax, fr, st, j, centre, N, F):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    R, c = fr.radius, st.centres[j]
    P = fr.nodes + st.u
    T = fr.surface
    near = np.linalg.norm(P[T].mean(axis=1) - c, axis=1) <= 2.2 * R
    ax.add_collection3d(Poly3DCollection(_scene(P[T[near]]), facecolor="0.8", edgecolor=(0, 0, 0, 0.3),
                                         linewidth=0.3, alpha=0.5))
    if fr.axes[j] is None:  # a sphere
        uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
        tip = c + R * np.stack([np.cos(uu) * np.sin(vv), np.cos(vv), np.sin(uu) * np.sin(vv)], axis=-1)
    else:  # a cylinder: a piece 3.6 R long about its axis
        a = np.asarray(fr.axes[j], float)
        b1 = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        b1 /= np.linalg.norm(b1)
        b2 = np.cross(a, b1)
        th, sl = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(-1.8 * R, 1.8 * R, 7))
        tip = c + sl[..., None] * a + R * (np.cos(th)[..., None] * b1 + np.sin(th)[..., None] * b2)
    s = _scene(tip)
    ax.plot_wireframe(s[..., 0], s[..., 1], s[..., 2], color=COLOURS[j], lw=0.3, alpha=0.35)
    ax.plot([], [], [], color=COLOURS[j], lw=0.8, label=f"fingertip {j + 1}")
    x = st.points(fr.nodes)
    k = st.finger == j
    for mask, colour, label in ((k & ~st.slip, STICK, "sticking"), (k & st.slip, SLIP, "slipping")):
        if mask.any():
            q = _scene(x[mask])
            ax.scatter(q[:, 0], q[:, 1], q[:, 2], color=colour, s=16, depthshade=False, label=label)
    # the cones open away from the object, around the force's tail (the force pushes along +N)
    axis = -N
    e1 = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    L = ARROW * R
    t = np.linspace(0, 2 * np.pi, 37)
    rho = np.linspace(0, L, 6)
    half = fr.half_angle
    surf = centre + rho[:, None, None] * (np.cos(half) * axis + np.sin(half) * (np.cos(t)[None, :, None] * e1
                                                                              + np.sin(t)[None, :, None] * e2))
    q = _scene(surf)
    ax.plot_surface(q[..., 0], q[..., 1], q[..., 2], color=CONE, alpha=0.3, linewidth=0, shade=False)
    ax.plot([], [], [], color=CONE, lw=6, alpha=0.3, label=r"cone $\kappa\mu$")
    full = np.arctan(fr.mu)
    rim = centre + L * (np.cos(full) * axis + np.sin(full) * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2))
    q = _scene(rim)
    ax.plot(q[:, 0], q[:, 1], q[:, 2], color=CONE, lw=0.8, ls="--", label=r"cone $\mu$ (rim)")
    tail = centre - L * F / np.linalg.norm(F)
    seg = _scene(np.array([tail, centre]))
    ax.quiver(seg[0, 0], seg[0, 1], seg[0, 2], *(seg[1] - seg[0]), color="k", lw=1.6, arrow_length_ratio=0.2,
              label=f"force F ({np.linalg.norm(F):.3g} N, direction)")
    box = _scene(np.array([c - 1.8 * R, c + 1.8 * R]))
    ax.set_xlim(box[:, 0])
    ax.set_ylim(box[:, 1])
    ax.set_zlim(box[:, 2])
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (mm)", fontsize=7)
    ax.set_ylabel("z (mm)", fontsize=7)
    ax.set_zlabel("y (mm)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=6, loc="upper left")


def make_patches(fr: Frames3D, index: int = -1):
    """``patches3d.png``'s figure: the patches of state ``index`` (default: the last, the goal
    when the plan is feasible), one row per touching fingertip (module docstring)."""
    st = fr.states[index]
    fingers = [j for j in range(2) if fr.patch(st, j) is not None]
    fig = plt.figure(figsize=(14.0, 5.4 * max(len(fingers), 1)))
    if not fingers:
        ax = fig.add_subplot(1, 1, 1)
        ax.set_axis_off()
        ax.text(0.5, 0.5, "no fingertip touches the object in this state", ha="center", transform=ax.transAxes)
        return fig
    kmu = fr.kappa * fr.mu
    for r, j in enumerate(fingers):
        centre, N, F, Fn, Ft = fr.patch(st, j)
        ax = fig.add_subplot(len(fingers), 3, 3 * r + 1, projection="3d")
        _patch_3d(ax, fr, st, j, centre, N, F)
        margin = np.degrees(fr.margin(st, j))
        ax.set_title(f"fingertip {j + 1}: patch, force and cones\n$F_n$ = {Fn:.3g} N, $|F_t|$ = {Ft:.3g} N, "
                     f"margin to $\\kappa\\mu$ {margin:.2f} deg", fontsize=8)
        # the patch in its tangent plane (mm), the points' tangential forces as arrows
        ax2 = fig.add_subplot(len(fingers), 3, 3 * r + 2)
        t1, t2 = tangent_frame(N)
        k = np.flatnonzero(st.finger == j)
        x = st.points(fr.nodes)[k]
        slip = st.slip[k]
        uv = np.column_stack([(x - centre) @ t1, (x - centre) @ t2]) * MM
        n = fr.normals(st)[k]
        f = st.force[k]
        ft = f - np.einsum("ki,ki->k", f, n)[:, None] * n
        tv = np.column_stack([ft @ t1, ft @ t2])
        span = max(float(np.ptp(uv, axis=0).max()) if len(uv) > 1 else 0.0, 0.3 * fr.radius * MM)
        big = float(np.linalg.norm(tv, axis=1).max(initial=0.0))
        arrows = tv / big * 0.3 * span if big > 0 else tv
        for mask, colour, label in ((~slip, STICK, "sticking"), (slip, SLIP, "slipping")):
            if mask.any():
                ax2.scatter(uv[mask, 0], uv[mask, 1], color=colour, s=26, zorder=3, label=label)
                if big > 0:
                    ax2.quiver(uv[mask, 0], uv[mask, 1], arrows[mask, 0], arrows[mask, 1], color=colour, angles="xy",
                               scale_units="xy", scale=1.0, width=0.006, zorder=4)
        if big > 0:
            ax2.plot([], [], color="0.4", lw=1.0, label=f"tangential force of a point (longest {big:.3g} N)")
        ax2.set_xlim(uv[:, 0].min() - 0.6 * span, uv[:, 0].max() + 0.6 * span)
        ax2.set_ylim(uv[:, 1].min() - 0.6 * span, uv[:, 1].max() + 0.6 * span)
        ax2.set_aspect("equal")
        ax2.set_xlabel("tangent t1, horizontal (mm)")
        ax2.set_ylabel("tangent t2 = N x t1 (mm)")
        ax2.set_title(f"the patch seen along its normal: {len(k)} points, {int(slip.sum())} slipping", fontsize=8)
        ax2.grid(alpha=0.25)
        ax2.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
        # the force directions against the cones: f_t / f_n per point, F_t / F_n of the finger
        ax3 = fig.add_subplot(len(fingers), 3, 3 * r + 3)
        ax3.add_patch(Circle((0, 0), kmu, facecolor=CONE, alpha=0.3, edgecolor="none",
                             label=rf"cone $\kappa\mu$ = {kmu:.3g} (the planner's limit)"))
        ax3.add_patch(Circle((0, 0), fr.mu, facecolor="none", edgecolor=CONE, ls="--", lw=1.0,
                             label=rf"cone $\mu$ = {fr.mu:.3g} (slipping points lie on it)"))
        d = point_directions(fr, st, j)
        for mask, colour, label in ((~slip, STICK, "sticking point"), (slip, SLIP, "slipping point")):
            if mask.any():
                ax3.scatter(d[mask, 0], d[mask, 1], color=colour, s=20, zorder=3, label=label)
        agg = np.array([(F - Fn * N) @ t1, (F - Fn * N) @ t2]) / Fn
        ax3.scatter([agg[0]], [agg[1]], marker="*", s=120, color=COLOURS[j], edgecolors="k", linewidths=0.5,
                    zorder=4, label=f"fingertip {j + 1}'s force, $F_t / F_n$")
        lim = 1.25 * max(fr.mu, float(np.abs(d).max(initial=0.0)), float(np.abs(agg).max()))
        ax3.set_xlim(-lim, lim)
        ax3.set_ylim(-lim, lim)
        ax3.set_aspect("equal")
        ax3.set_xlabel("tangential / normal force along t1 (N/N)")
        ax3.set_ylabel("tangential / normal force along t2 (N/N)")
        ax3.set_title("force directions in the friction cones", fontsize=8)
        ax3.grid(alpha=0.25)
        ax3.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    label = st.label or f"state {len(fr.states) if index == -1 else index + 1}"
    fig.suptitle(f"{fr.name}: the fingertips' patches {label} ({_phi_text(st.phi)})", fontsize=10)
    fig.subplots_adjust(left=0.03, right=0.98, bottom=0.12, top=0.9, wspace=0.3, hspace=0.5)
    return fig


# -- (c) the paths --------------------------------------------------------------------------------------
def make_paths(fr: Frames3D):
    """``paths3d.png``'s figure: the fingertip centres' displacements from the start (mm) in the
    three projections (the planner's path, the post-processed one and the replayed states) and
    the path in (s, l) (mm) with its tilt r."""
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.4))
    replayed = np.array([st.centres for st in fr.states])
    for label, ph, style in (("planner's path", fr.rrt_path, dict(ls=":", lw=1.0, marker=".")),
                             ("post-processed path", fr.path, dict(ls="-", lw=1.6, marker="o", ms=3))):
        if not len(ph):
            continue
        cen = fr.centres_along(ph)
        for c, (_, h, v, _, _) in enumerate(VIEWS):
            for j in range(2):
                d = (cen[:, j] - fr.c0[j]) * MM
                axes[c].plot(d[:, h], d[:, v], color=COLOURS[j], label=f"fingertip {j + 1}, {label}", **style)
        axes[3].plot(ph[:, 0] * MM, ph[:, 1] * MM, color="k" if "post" in label else "0.5", label=label, **style)
    for c, (name, h, v, _, _) in enumerate(VIEWS):
        for j in range(2):
            d = (replayed[:, j] - fr.c0[j]) * MM
            axes[c].scatter(d[:, h], d[:, v], s=14, facecolors="none", edgecolors=COLOURS[j], zorder=3,
                            label=f"fingertip {j + 1}, replayed states")
        axes[c].set_xlabel(f"{AXIS[h]} displacement (mm)")
        axes[c].set_ylabel(f"{AXIS[v]} displacement (mm)")
        axes[c].set_title(f"fingertip centres, {name}", fontsize=8)
        axes[c].grid(alpha=0.3)
        axes[c].set_aspect("equal", adjustable="datalim")
        if VIEWS[c][4]:
            axes[c].invert_yaxis()
    tilt = float(np.abs(fr.path[:, 2]).max()) * MM if len(fr.path) else 0.0
    axes[3].set_xlabel("squeeze s (mm)")
    axes[3].set_ylabel("lift l (mm)")
    axes[3].set_title(f"planner coordinates (largest tilt |r| {tilt:.3g} mm)", fontsize=8)
    axes[3].grid(alpha=0.3)
    legend_below(fig, axes, ncol=4)
    fig.suptitle(f"{fr.name}: fingertip paths", fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.27, top=0.88, wspace=0.35)
    return fig


# -- (d) margins and the table force ------------------------------------------------------------------
def along_path(fr: Frames3D) -> dict:
    """Per state: path length of psi (mm), margins to the narrowed and the full cone (deg, nan for
    a finger touching nothing), table force (N), work (mJ), vertex flags."""
    psi = np.array([(st.centres - fr.c0).ravel() for st in fr.states])
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(psi, axis=0), axis=1))] * MM
    return {
        "arc": arc,
        "margin": np.degrees([[fr.margin(st, j) for j in range(2)] for st in fr.states]),
        "margin_mu": np.degrees([[fr.margin(st, j, fr.mu) for j in range(2)] for st in fr.states]),
        "table": np.array([st.table_force for st in fr.states]),
        "work": np.array([st.work for st in fr.states]) * 1e3,
        "vertex": np.array([st.vertex for st in fr.states]),
    }


def make_margins(fr: Frames3D):
    """``margins3d.png``'s figure (module docstring)."""
    a = along_path(fr)
    arc = a["arc"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharex=True)
    for j in range(2):
        axes[0].plot(arc, a["margin"][:, j], color=COLOURS[j], marker=".", label=rf"fingertip {j + 1}, to $\kappa\mu$")
        axes[0].plot(arc, a["margin_mu"][:, j], color=COLOURS[j], ls="--", lw=0.9,
                     label=rf"fingertip {j + 1}, to $\mu$")
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel("cone margin (deg)")
    axes[0].set_title(r"margin of each finger's force: cone angle minus its angle to the patch normal"
                      "\n(no point: the finger touches nothing)", fontsize=8)
    axes[1].plot(arc, a["table"], color="k", marker=".", label="table force")
    axes[1].axhline(fr.weight, color="0.5", ls=":", label=f"weight {fr.weight:.3g} N")
    axes[1].set_ylabel("table force (N)")
    share = axes[1].secondary_yaxis("right", functions=(lambda f: 100 * f / fr.weight, lambda p: p * fr.weight / 100))
    share.set_ylabel("share of the weight (%)")
    axes[1].set_title("the table's upward force", fontsize=8)
    axes[2].plot(arc, a["work"], color="tab:purple", marker=".", label="work")
    axes[2].set_ylabel("work of the fingers (mJ)")
    axes[2].set_title("work", fontsize=8)
    for ax in axes:
        for x in arc[a["vertex"]][1:-1]:
            ax.axvline(x, color="0.8", lw=0.8, zorder=0)
        ax.set_xlabel("path length of the fingertip displacement psi (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{fr.name}: along the replayed path (grey lines: path vertices)", fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.97, bottom=0.14, top=0.83, wspace=0.38)
    return fig


# -- (e) the animation ----------------------------------------------------------------------------------
def frame_indices(n: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """The states the animation shows: all ``n`` up to ``max_frames``, else ``max_frames`` evenly
    spread with the first and the last."""
    if n <= max_frames:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_frames).round().astype(int))


def frame_title(fr: Frames3D, k: int) -> str:
    st = fr.states[k]
    m = [fr.margin(st, j) for j in range(2)]
    margins = ", ".join("-" if np.isnan(v) else f"{np.degrees(v):.2f}" for v in m)
    return (f"state {k + 1}/{len(fr.states)}, {st.label}: {_phi_text(st.phi)}\n"
            f"table force {st.table_force:.3g} N of {fr.weight:.3g} N, work {st.work * 1e3:.3g} mJ, "
            f"margins {margins} deg")


def animation_replay(fr: Frames3D, path: Path, fps: int = 4, max_frames: int = MAX_FRAMES, draw=None) -> Path:
    """Write the lift as a GIF to ``path``: one frame per replayed state (:func:`frame_indices`),
    each the three views with the same limits, magnification and force scale.

    Written to a temporary file beside ``path`` and renamed when every frame is in: an
    interrupt (KeyboardInterrupt) or an error leaves neither ``path`` nor the temporary file.
    ``draw(ax, fr, state, view, ...)`` replaces :func:`draw_view` (tests).
    """
    draw = draw_view if draw is None else draw
    path = Path(path)
    mag = magnification(fr)
    norm = _deformation_norm(fr, fr.states)
    scale = force_scale(fr)
    lim = view_limits(fr, fr.states, mag)
    fig, axes = plt.subplots(1, 3, figsize=(12.5, 5.0))
    _colour_bar(fig, norm, (0.88, 0.2, 0.014, 0.58))
    fig.subplots_adjust(left=0.05, right=0.84, bottom=0.2, top=0.82, wspace=0.28)
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    writer = PillowWriter(fps=fps)
    try:
        with writer.saving(fig, str(tmp), dpi=DPI_GIF):
            for k in frame_indices(len(fr.states), max_frames):
                for ax in axes:
                    ax.clear()
                for ax, view in zip(axes, VIEWS):
                    draw(ax, fr, fr.states[k], view, mag, norm, scale, lim)
                    ax.set_title(view[0], fontsize=8)
                fig.suptitle(frame_title(fr, int(k)) + _magnified(mag), fontsize=9)
                for old in fig.legends[:]:
                    old.remove()
                legend_below(fig, axes, ncol=8)  # this frame's entries only
                writer.grab_frame()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


# -- (f) the orbit view: the goal seen from several azimuths about the vertical --------------------
#: azimuths (deg) of ``orbit3d.png``'s views
AZIMUTHS = (0.0, 60.0, 120.0, 180.0, 240.0, 300.0)
#: frames of ``orbit3d.gif`` (one turn)
ORBIT_FRAMES = 24
#: the orbit GIF's resolution (dots per inch of its 6.5 x 5.6 inch frames)
ORBIT_DPI = 80


def camera(theta_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(toward the viewer, across the screen) unit vectors of the view at azimuth ``theta_deg``
    (deg): toward = (sin theta, 0, cos theta), across = (cos theta, 0, -sin theta); with y up,
    (across, y, toward) is right-handed, so no view is a mirror image."""
    t = np.radians(theta_deg)
    return np.array([np.sin(t), 0.0, np.cos(t)]), np.array([np.cos(t), 0.0, -np.sin(t)])


def project(X, across: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Screen coordinates (..., 2) in mm of points X (..., 3) (m): across the screen from the
    vertical axis through ``centre``, and the height y."""
    X = np.asarray(X, float)
    return np.stack([(X - centre) @ across, X[..., 1]], axis=-1) * MM


def projected_cone(apex, axis, half, length, across, centre) -> np.ndarray:
    """The outline (k, 2) in mm of a solid circular cone (apex m, unit ``axis``, half-angle rad,
    slant ``length`` m) projected on the view: the convex hull of its apex and rim."""
    from scipy.spatial import ConvexHull, QhullError

    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    e1 = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    t = np.linspace(0, 2 * np.pi, 73)[:-1]
    rim = apex + length * (np.cos(half) * axis + np.sin(half) * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2))
    pts = project(np.vstack([apex, rim]), across, centre)
    try:
        return pts[ConvexHull(pts).vertices]
    except QhullError:
        return pts


def orbit_limits(fr: Frames3D, st, mag: float, centre: np.ndarray) -> np.ndarray:
    """(2, 2) limits (mm) that hold the drawn shape and the fingertips at every azimuth: across,
    the largest horizontal distance from the vertical through ``centre``; up, the heights."""
    P = shown_shape(fr, st, mag)[0]
    pts = np.vstack([P, st.centres])
    r = float(np.max(np.hypot(pts[:, 0] - centre[0], pts[:, 2] - centre[2]))) + fr.radius
    lo = min(float(P[:, 1].min()), float(st.centres[:, 1].min()) - fr.radius, -0.08 * fr.size)
    hi = max(float(P[:, 1].max()), float(st.centres[:, 1].max()) + fr.radius)
    pad = 0.08 * fr.size
    return np.array([[-r - pad, r + pad], [lo - pad, hi + pad]]) * MM


def draw_orbit_view(ax, fr: Frames3D, st, theta: float, mag: float, norm, scale: float, centre, limits):
    """The view of state ``st`` at azimuth ``theta`` (deg) (module docstring). Every labelled artist
    is drawn."""
    toward, across = camera(theta)
    P, u, dmm = shown_shape(fr, st, mag)
    T = fr.surface
    tri = P[T]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    front = np.flatnonzero(normal @ toward > 0)
    front = front[np.argsort(tri[front].mean(axis=1) @ toward)]
    faces = project(tri[front], across, centre)
    cmap = plt.get_cmap(CMAP)
    ax.add_collection(PolyCollection(faces, facecolors=cmap(norm(dmm[T[front]].mean(axis=1))),
                                     edgecolors=(0, 0, 0, edge_alpha(len(faces))), linewidths=0.3, zorder=2))
    ax.axhspan(-0.08 * fr.size * MM, 0.0, color="0.86", zorder=0, label="table (y = 0)")
    ax.axhline(0.0, color="0.3", lw=0.8, zorder=1)
    x = st.points(fr.nodes, u)
    fm = st.finger >= 0
    xs = project(x, across, centre) if len(x) else np.zeros((0, 2))
    for mask, colour, label, marker, s in ((fm & ~st.slip, STICK, "sticking", "o", 14),
                                           (fm & st.slip, SLIP, "slipping", "o", 14),
                                           (st.finger == TABLE, ON_TABLE, "on the table", "s", 6)):
        if mask.any():
            ax.scatter(xs[mask, 0], xs[mask, 1], s=s, color=colour, marker=marker, zorder=5, label=label,
                       edgecolors="white" if marker == "o" else "none", linewidths=0.4)
    depth = P @ toward
    for j in range(2):
        behind = st.centres[j] @ toward < depth.min() + 0.25 * np.ptp(depth)
        c = project(st.centres[j], across, centre)
        a = fr.axes[j]
        label = f"fingertip {j + 1}"
        if a is not None and np.hypot(np.asarray(a) @ across, a[1]) > 0.5:  # a cylinder seen across: its edges
            a2 = np.array([np.asarray(a) @ across, a[1]])
            a2 /= np.linalg.norm(a2)
            n2 = np.array([-a2[1], a2[0]])
            L = 2.0 * fr.size * MM
            for sgn in (-1, 1):
                ends = np.array([c + sgn * fr.radius * MM * n2 - L * a2, c + sgn * fr.radius * MM * n2 + L * a2])
                ax.plot(ends[:, 0], ends[:, 1], color=COLOURS[j], lw=1.2, ls="--" if behind else "-", zorder=4,
                        label=label if sgn < 0 else None)
        else:
            ax.add_patch(Circle(tuple(c), fr.radius * MM, facecolor="none", edgecolor=COLOURS[j], lw=1.2,
                                ls="--" if behind else "-", zorder=4, label=label))
        p = fr.patch(st, j)
        if p is None or scale <= 0:
            continue
        _, N, F, _, _ = p
        apex = x[st.finger == j].mean(axis=0)
        ax.add_patch(Polygon(projected_cone(apex, -N, fr.half_angle, ARROW * fr.radius, across, centre), closed=True,
                             facecolor=CONE, alpha=0.3, edgecolor=CONE, lw=0.6, zorder=3,
                             label=r"cone $\kappa\mu$ about the patch normal"))
        head, tail = project(apex, across, centre), project(apex - scale * F, across, centre)
        ax.annotate("", xy=tuple(head), xytext=tuple(tail), zorder=6,
                    arrowprops=dict(arrowstyle="-|>", color=COLOURS[j], lw=1.6, shrinkA=0, shrinkB=0))
        ax.plot([], [], color=COLOURS[j], lw=1.6, label=f"force of fingertip {j + 1}")
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect("equal")
    ax.set_xlabel(f"across the view, (cos {theta:.0f}\u00b0, 0, -sin {theta:.0f}\u00b0) (mm)", fontsize=7)
    ax.set_ylabel("y (mm)")
    ax.set_title(f"azimuth {theta:.0f}\u00b0 (seen from ({np.sin(np.radians(theta)):.2f}, 0, "
                 f"{np.cos(np.radians(theta)):.2f}))", fontsize=8)
    ax.grid(alpha=0.2)


def _setup(fr: Frames3D):
    st = fr.states[-1]
    mag = magnification(fr)
    norm = _deformation_norm(fr, [st])
    scale = force_scale(fr, [st])
    centre = np.asarray(fr.nodes, float).mean(axis=0)
    return st, mag, norm, scale, centre, orbit_limits(fr, st, mag, centre)


def _title(fr: Frames3D, st, mag: float) -> str:
    what = "the goal" if fr.feasible else "the last replayed state"
    return (f"{fr.name}: {what} seen from around the vertical ({_phi_text(st.phi)}; table force "
            f"{st.table_force:.3g} N of {fr.weight:.3g} N{_magnified(mag)})")


def make_orbit(fr: Frames3D, azimuths=AZIMUTHS):
    """``orbit3d.png``'s figure (module docstring)."""
    st, mag, norm, scale, centre, lim = _setup(fr)
    cols = 3
    rows = int(np.ceil(len(azimuths) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(13.5, 3.0 * rows + 1.4), squeeze=False)
    for ax, theta in zip(axes.ravel(), azimuths):
        draw_orbit_view(ax, fr, st, float(theta), mag, norm, scale, centre, lim)
    for ax in axes.ravel()[len(azimuths):]:
        ax.set_axis_off()
    _colour_bar(fig, norm, (0.9, 0.25, 0.014, 0.5))
    legend_below(fig, axes)
    fig.suptitle(_title(fr, st, mag), fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.87, bottom=0.15, top=0.9, hspace=0.4, wspace=0.28)
    return fig


def figure_orbit(fr: Frames3D, path: Path) -> Path:
    fig = make_orbit(fr)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def animation_orbit(fr: Frames3D, path: Path, frames: int = ORBIT_FRAMES, fps: int = 6) -> Path:
    """Write ``orbit3d.gif`` (module docstring) to ``path``; an interrupted run leaves no file."""
    path = Path(path)
    st, mag, norm, scale, centre, lim = _setup(fr)
    fig, ax = plt.subplots(figsize=(6.5, 5.6))
    _colour_bar(fig, norm, (0.86, 0.3, 0.02, 0.45))
    fig.subplots_adjust(left=0.12, right=0.82, bottom=0.3, top=0.86)
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    writer = PillowWriter(fps=fps)
    try:
        with writer.saving(fig, str(tmp), dpi=ORBIT_DPI):
            for theta in np.linspace(0.0, 360.0, frames, endpoint=False):
                ax.clear()
                draw_orbit_view(ax, fr, st, float(theta), mag, norm, scale, centre, lim)
                fig.suptitle(_title(fr, st, mag).replace(" (", "\n("), fontsize=8)
                for old in fig.legends[:]:
                    old.remove()
                legend_below(fig, [ax], ncol=3)
                writer.grab_frame()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


# -- writing ---------------------------------------------------------------------------------------------
def _save(fig, path: Path, dpi: int = 110) -> Path:
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def figure_shapes(fr: Frames3D, path: Path) -> Path:
    return _save(make_shapes(fr), path)


def figure_patches(fr: Frames3D, path: Path) -> Path:
    return _save(make_patches(fr), path)


def figure_paths(fr: Frames3D, path: Path) -> Path:
    return _save(make_paths(fr), path)


def figure_margins(fr: Frames3D, path: Path) -> Path:
    return _save(make_margins(fr), path)


def write_frames(fr: Frames3D, out_dir: Path) -> list[Path]:
    """Draw every figure of ``fr`` into ``out_dir`` (module docstring); returns the files written:
    ``shapes3d.png`` always; the patches when a fingertip touches in the last state; the paths when
    there is a path; the margins, the animation and the orbit view when more than one state was
    replayed."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [figure_shapes(fr, out_dir / "shapes3d.png")]
    if any(fr.patch(fr.states[-1], j) is not None for j in range(2)):
        files.append(figure_patches(fr, out_dir / "patches3d.png"))
    if len(fr.path):
        files.append(figure_paths(fr, out_dir / "paths3d.png"))
    if len(fr.states) > 1:
        files.append(figure_margins(fr, out_dir / "margins3d.png"))
        files.append(animation_replay(fr, out_dir / "replay3d.gif"))
        files.append(figure_orbit(fr, out_dir / "orbit3d.png"))
        files.append(animation_orbit(fr, out_dir / "orbit3d.gif"))
    return files


def write_figures(plan, out_dir: Path) -> list[Path]:
    """Draw a :class:`~fingerlift.solid3d.plan.Plan3D`'s figures into ``out_dir`` (:func:`write_frames`);
    none when it has no space (the model could not be built)."""
    if plan.space is None:
        return []
    return write_frames(frames_of(plan), out_dir)
