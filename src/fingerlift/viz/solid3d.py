"""Figures of 3-D objects: the resting shape on the table and its table patch; a fingertip's
pressed patch with its sticking and slipping points, the force and its cone.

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


def show(scenario, space, out_dir: Path, magnify: float = 1.0, patch: bool = False) -> tuple[Path, dict]:
    """The 3-D object at rest: the surface (displacement magnified) coloured by the
    displacement magnitude (mm), the table plane and the fingertips; beside it, the table patch
    seen from below with each contact's force.

    ``space`` is a :class:`~fingerlift.fem.rest3d.Resting3D`. With ``patch``, also the pressed
    patch of finger 1 (:func:`press`, ``patch.png``; it factorizes K again and follows a short
    motion: seconds for a thousand nodes, minutes for the 5,000-node ellipsoid). Returns the
    figure's path and the JSON summary of the resting state.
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
    pressed = press(scenario, obj, out_dir / "patch.png") if patch else None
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
    if pressed is not None:
        summary.update({"pressed_patch": pressed, "figures": [pressed["figure"]]})
    return out_dir / "rest.png", summary


def _cone(ax, apex, axis, slope, length, **style):
    """A circular cone (wireframe) of half-angle atan(slope) about ``axis`` from ``apex`` (m)."""
    axis = axis / np.linalg.norm(axis)
    e1 = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    th = np.linspace(0, 2 * np.pi, 33)
    h = length / np.sqrt(1 + slope**2)
    rim = apex + h * axis + (h * slope) * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2)
    r = _scene(rim)
    a = _scene(np.asarray(apex))
    ax.plot(r[:, 0], r[:, 1], r[:, 2], **style)
    style = {k: v for k, v in style.items() if k != "label"}
    for k in range(0, 32, 4):
        ax.plot([a[0], r[k, 0]], [a[1], r[k, 1]], [a[2], r[k, 2]], **style)


def pressed_patch(model, state, path: Path, finger: int = 0, kappa: float | None = None,
                  title: str = "") -> dict:
    """The patch of fingertip ``finger`` in a 3-D contact state: sticking and slipping points
    coloured, the finger's aggregate force with its Coulomb cone (and the cone narrowed by
    kappa, eq. 14).

    Left, in 3-D: the deformed surface near the fingertip, the fingertip, the contact points and
    the aggregate force F drawn from the patch's centre inside the circular cone about the
    patch normal N (:func:`fingerlift.solid3d.contact.aggregate`). Right: the patch seen along
    N, in the tangent plane, with each point's tangential force (arrows; a slipping point's on
    its cone's edge, opposing its slip).

    Parameters
    ----------
    model : fingerlift.solid3d.contact.ContactModel
    state : fingerlift.solid3d.contact.State3D
    path : Path
        The PNG to write.

    Returns
    -------
    dict: the patch's numbers (counts of sticking and slipping points, F_n and |F_t| in N).
    """
    from ..solid3d.contact import SLIP, aggregate

    tip = model.tips[finger]
    R = tip.radius
    c = state.centres[finger]
    k = np.flatnonzero(state.finger == finger)
    P = model.comp.nodes + state.u
    x = state.points(model)[k]
    f = state.force[k]
    slip = state.mode[k] == SLIP
    q = tip.offset(x, c)
    n = q / np.linalg.norm(q, axis=1, keepdims=True)
    fn = np.einsum("ki,ki->k", f, n)
    Fn, Ft = aggregate(model, state, finger)
    F = f.sum(axis=0)
    N = (fn[:, None] * n).sum(axis=0) if len(k) else -tip.offset(c, P.mean(axis=0))
    N /= np.linalg.norm(N)
    centre = (fn[:, None] * x).sum(axis=0) / fn.sum() if len(k) else c - R * N

    fig = plt.figure(figsize=(11.0, 5.0))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    T = model.comp.surface
    near = np.linalg.norm(tip.offset(P[T].mean(axis=1), c), axis=1) <= 2.0 * R
    ax.add_collection3d(Poly3DCollection(_scene(P[T[near]]), facecolor="0.82", edgecolor=(0, 0, 0, 0.25),
                                         linewidth=0.3, alpha=0.6))
    if tip.axis is None:
        _sphere(ax, c, R, color="tab:gray", lw=0.3, label="fingertip")
    else:
        a = np.asarray(tip.axis)
        seg = _scene(np.array([c - R * a, c + R * a]))
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="tab:gray", lw=1.0, label="fingertip axis")
    for mask, colour, name in ((~slip, "tab:blue", "sticking"), (slip, "tab:red", "slipping")):
        if np.any(mask):
            s = _scene(x[mask])
            ax.scatter(s[:, 0], s[:, 1], s[:, 2], color=colour, s=14, depthshade=False, label=f"{name} ({mask.sum()})")
    length = 0.9 * R
    if len(k):
        _cone(ax, centre, N, model.mu, length, color="tab:orange", lw=0.8, label=r"cone $\mu$")
        if kappa is not None:
            _cone(ax, centre, N, kappa * model.mu, length, color="tab:orange", lw=0.8, ls=":", label=r"cone $\kappa\mu$")
        tipF = centre + length * F / np.linalg.norm(F)
        seg = _scene(np.array([centre, tipF]))
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="k", lw=2.0, label=f"force F ({np.linalg.norm(F):.3g} N)")
    lo, hi = c - 1.6 * R, c + 1.6 * R
    box = _scene(np.array([lo, hi]))
    ax.set_xlim(box[:, 0])
    ax.set_ylim(box[:, 1])
    ax.set_zlim(box[:, 2])
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_zlabel("y (mm)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{title}fingertip {finger + 1}: patch, force and cone\n"
                 f"$F_n$ = {Fn:.4g} N, $|F_t|$ = {Ft:.4g} N, $\\mu F_n$ = {model.mu * Fn:.4g} N", fontsize=9)

    ax2 = fig.add_subplot(1, 2, 2)
    e1 = np.cross(N, [0, 1.0, 0] if abs(N[1]) < 0.9 else [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(N, e1)
    if len(k):
        d = x - centre
        uv = np.column_stack([d @ e1, d @ e2]) * MM
        ft = f - fn[:, None] * n
        tv = np.column_stack([ft @ e1, ft @ e2])
        span = max(float(np.ptp(uv, axis=0).max()), 0.2 * R * MM)
        scale = float(np.linalg.norm(tv, axis=1).max(initial=0.0))
        arrows = tv / scale * 0.25 * span if scale > 0 else tv
        for mask, colour, name in ((~slip, "tab:blue", "sticking"), (slip, "tab:red", "slipping")):
            if np.any(mask):
                ax2.scatter(uv[mask, 0], uv[mask, 1], color=colour, s=24, zorder=3, label=name)
                ax2.quiver(uv[mask, 0], uv[mask, 1], arrows[mask, 0], arrows[mask, 1], color=colour, angles="xy",
                           scale_units="xy", scale=1.0, width=0.005)
        Ftv = np.array([(F @ e1), (F @ e2)])
        if scale > 0:
            a2 = Ftv / scale * 0.25 * span
            ax2.quiver([0.0], [0.0], [a2[0]], [a2[1]], color="k", angles="xy", scale_units="xy", scale=1.0,
                       width=0.008, label=r"$F_t$ (patch total)")
        ax2.set_xlim(uv[:, 0].min() - 0.5 * span, uv[:, 0].max() + 0.5 * span)
        ax2.set_ylim(uv[:, 1].min() - 0.5 * span, uv[:, 1].max() + 0.5 * span)
        ax2.legend(fontsize=7, loc="upper right")
        ax2.set_title(f"patch seen along its normal: {len(k)} points, {int(slip.sum())} slipping\n"
                      f"arrows: tangential forces (largest {scale:.3g} N); $|F_t| / \\mu F_n$ = "
                      f"{Ft / max(model.mu * Fn, 1e-300):.3f}", fontsize=9)
    else:
        ax2.set_title("no contact", fontsize=9)
    ax2.set_aspect("equal")
    ax2.set_xlabel("tangent $t_1$ (mm)")
    ax2.set_ylabel("tangent $t_2$ (mm)")
    ax2.grid(alpha=0.25)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return {"finger": finger + 1, "points": int(len(k)), "sticking": int((~slip).sum()), "slipping": int(slip.sum()),
            "normal_force": Fn, "tangential_force": Ft, "force": F.tolist(), "patch_normal": N.tolist()}


#: ``fingerlift show``'s pressed patch: each fingertip pressed toward the other by this many
#: fingertip radii, then both lifted by as many (in ``PRESS_STEPS`` steps each).
PRESS = 0.05
PRESS_STEPS = 2


def press(scenario, obj, path: Path) -> dict:
    """Press the scenario's fingertips into the resting object and draw finger 1's patch
    (:func:`pressed_patch`) to ``path``.

    From the touching start at the surface nodes nearest ``[grasp] fingers``, each fingertip
    moves toward the other by ``PRESS`` R, then both rise by ``PRESS`` R, so the patch carries
    a tangential load (some of its points may slip). If the grip cannot hold the object up
    (no quasi-static state), the last state reached is drawn.

    Returns the patch's numbers (:func:`pressed_patch`), with ``lifted`` and, when the motion
    stopped early, ``stopped`` (why).
    """
    from ..solid3d.contact import ContactModel
    from ..solid3d.model import ContactError, Fingertip
    from ..solid3d.tracking import lifted, rest_state, touching_start, track

    g = scenario.spec.grasp
    R = g.finger_radius
    axis = None
    if g.finger_shape == "cylinder":
        axis = tuple(float(g.finger_axis == a) for a in "xyz")
    model = ContactModel.of(obj, [Fingertip(R, axis), Fingertip(R, axis)], scenario.grasp.friction)
    rest = rest_state(model)
    sn = model.comp.surf_nodes
    P = model.comp.nodes + rest.u
    ends = [int(sn[np.argmin(np.linalg.norm(P[sn] - p, axis=1))]) for p in np.asarray(scenario.finger_points)]
    start = touching_start(model, rest, ends)
    c0 = start.centres
    e = (c0[1] - c0[0]) / np.linalg.norm(c0[1] - c0[0])
    squeeze = np.concatenate([PRESS * R * e, -PRESS * R * e])
    up = squeeze + np.tile([0.0, PRESS * R, 0.0], 2)
    states, stopped = [start], None
    try:
        states += track(model, start, c0, np.zeros(6), squeeze, fixed=PRESS_STEPS)[1:]
        states += track(model, states[-1], c0, squeeze, up, fixed=PRESS_STEPS)[1:]
    except ContactError as err:
        stopped = str(err)
    end = states[-1]
    reached = "pressed" if len(states) <= PRESS_STEPS + 1 else "pressed and lifted"
    out = pressed_patch(model, end, path, 0, g.kappa,
                        title=f"{scenario.name}, {reached} {PRESS * R * MM:.3g} mm: ")
    out.update({"figure": Path(path).name, "lifted": lifted(end), "press": PRESS * R})
    if stopped:
        out["stopped"] = stopped
    return out


def write_figures(plan, out_dir: Path) -> list[Path]:
    """The figures of a 3-D plan (:mod:`fingerlift.viz.plan3d`)."""
    from .plan3d import write_figures as plan_figures

    return plan_figures(plan, out_dir)
