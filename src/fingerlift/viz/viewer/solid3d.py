"""The viewer page of a 3-D plan: the three orthographic views of every replayed state behind a
slider.

The page shows, at the chosen state, the object in the views of ``shapes3d.png``
(:data:`fingerlift.viz.plan3d.VIEWS`: front x-y, side z-y, top x-z seen from above), its
surface's front faces coloured by the deformation (the displacement less its rigid part, mm,
magnified as in the PNG figures), the table, the fingertips, the contact points (sticking,
slipping, on the table) and each fingertip's aggregate force with its cone narrowed by kappa
(the projected solid cone); below, each finger's cone margin (deg) and the table force (N) along
the path with a cursor at the chosen state, and the path in the planner's coordinates (s, l)
with the chosen state. Everything comes from the plan's values
(:func:`fingerlift.viz.frames3d.frames_of`); nothing here computes mechanics.
"""

from __future__ import annotations

import html

import numpy as np

from ..common import MM
from ..frames3d import TABLE, Frames3D, frames_of
from ..plan3d import (ARROW, VIEWS, along_path, cone_outline, edge_alpha, force_scale, magnification, shown_shape,
                      view_limits)
from . import page
from .page import COLORS, Layers

#: the width of each view's plotting area (px)
FRAME = 340
#: the colour map of the deformation (Bokeh's Viridis, as the PNG figures' viridis)
PALETTE = "Viridis256"


def _hex(values, top) -> list[str]:
    """Viridis colours (hex) of ``values`` on [0, top]."""
    from bokeh.palettes import Viridis256

    k = np.clip(np.round(np.asarray(values, float) / max(top, 1e-300) * 255), 0, 255).astype(int)
    return [Viridis256[i] for i in k]


def view_frame(fr: Frames3D, st, view, mag: float, top: float, scale: float) -> dict:
    """Every state-dependent glyph of one view of ``st`` (mm): the front faces (in depth order,
    with their colours), the fingertips, the contact points, the forces and their cones."""
    _, h, v, toward, _ = view
    toward = np.asarray(toward)
    P, u, dmm = shown_shape(fr, st, mag)
    T = fr.surface
    tri = P[T]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    front = np.flatnonzero(normal @ toward > 0)
    front = front[np.argsort(tri[front].mean(axis=1) @ toward)]
    faces = tri[front][:, :, [h, v]] * MM
    out = {"faces": {"xs": [f[:, 0] for f in faces], "ys": [f[:, 1] for f in faces],
                     "color": _hex(dmm[T[front]].mean(axis=1), top)}}
    depth = P @ toward
    behind = [bool(c @ toward < depth.min() + 0.25 * np.ptp(depth)) for c in st.centres]
    # a sphere, or a cylinder seen along its axis, is a circle; a cylinder seen across, its two edges
    across = [fr.axes[j] is not None and np.hypot(fr.axes[j][h], fr.axes[j][v]) > 0.5 for j in range(2)]
    for key, want in (("tips", False), ("tips_behind", True)):
        js = [j for j in range(2) if behind[j] == want and not across[j]]
        out[key] = {"x": st.centres[js, h] * MM, "y": st.centres[js, v] * MM, "r": np.full(len(js), fr.radius * MM)}
    edges = {"x0": [], "y0": [], "x1": [], "y1": []}
    for j in (j for j in range(2) if across[j]):
        a2 = np.array([fr.axes[j][h], fr.axes[j][v]], float)
        a2 /= np.linalg.norm(a2)
        n2 = np.array([-a2[1], a2[0]])
        c = st.centres[j, [h, v]]
        for sgn in (-1, 1):
            p0, p1 = c + sgn * fr.radius * n2 - 2 * fr.size * a2, c + sgn * fr.radius * n2 + 2 * fr.size * a2
            for key, val in zip(("x0", "y0", "x1", "y1"), (*p0, *p1)):
                edges[key].append(val * MM)
    out["tip_edges"] = {k: np.asarray(val, float) for k, val in edges.items()}
    x = st.points(fr.nodes, u)
    fm = st.finger >= 0
    for name, mask in (("stick", fm & ~st.slip), ("slip", fm & st.slip), ("table", st.finger == TABLE)):
        if name == "table" and v != 1:
            mask = np.zeros_like(mask)  # under the object, seen from above
        out[name] = {"x": x[mask, h] * MM, "y": x[mask, v] * MM}
    cones, arrows = {"xs": [], "ys": []}, {"x0": [], "y0": [], "x1": [], "y1": [], "f": []}
    for j in range(2):
        p = fr.patch(st, j)
        if p is None or scale <= 0:
            continue
        _, N, F, _, _ = p
        apex = x[st.finger == j].mean(axis=0)
        c = cone_outline(apex, -N, fr.half_angle, ARROW * fr.radius, h, v)
        cones["xs"].append(c[:, 0])
        cones["ys"].append(c[:, 1])
        tail = apex - scale * F
        for key, val in (("x0", tail[h]), ("y0", tail[v]), ("x1", apex[h]), ("y1", apex[v])):
            arrows[key].append(val * MM)
        arrows["f"].append(float(np.linalg.norm(F)))
    out["cone"], out["force"] = cones, {k: np.asarray(a, float) for k, a in arrows.items()}
    return out


def _view_figure(fr, layers, frames, view, lim, k):
    name, h, v, _, flip = view
    _, models, _ = page.bokeh()
    yr = models.Range1d(*(lim[v][::-1] if flip else lim[v]))
    fig = page.plane_figure(name, x_range=models.Range1d(*lim[h]), y_range=yr, name=f"view-{k}")
    fig.match_aspect = False  # one scale on both axes: the frame's sides in the ranges' ratio
    fig.frame_width = FRAME
    fig.frame_height = int(round(FRAME * np.ptp(lim[v]) / np.ptp(lim[h])))
    fig.xaxis.axis_label = f"{'xyz'[h]} (mm)"
    fig.yaxis.axis_label = f"{'xyz'[v]} (mm)"
    if v == 1:
        fig.quad(left=[lim[h][0]], right=[lim[h][1]], bottom=[-0.08 * fr.size * MM], top=[0.0],
                 fill_color=COLORS["table_fill"], line_alpha=0, level="underlay", legend_label="table (y = 0)")
    src = lambda key, label=None: layers.add([f[key] for f in frames], label)  # noqa: E731
    fig.patches("xs", "ys", source=src("faces", f"faces-{k}"), fill_color="color", line_color="black",
                line_alpha=edge_alpha(max(len(f["faces"]["xs"]) for f in frames)), line_width=0.4)
    fig.patches("xs", "ys", source=src("cone"), fill_color=COLORS["cone"], fill_alpha=0.3, line_color=COLORS["cone"],
                legend_label="cone \u03ba\u03bc about the patch normal")
    page.draw_arrows(fig, src("force"), COLORS["aggregate"], "fingertip force", width=2.0,
                     hover=[("force", "@f{0.0000} N")])
    fig.circle("x", "y", radius="r", source=src("tips"), fill_alpha=0, line_color=COLORS["fingertip"],
               line_width=1.4, legend_label="fingertip")
    fig.circle("x", "y", radius="r", source=src("tips_behind"), fill_alpha=0, line_color=COLORS["fingertip"],
               line_dash="dashed", line_width=1.4, legend_label="fingertip behind the object")
    fig.segment("x0", "y0", "x1", "y1", source=src("tip_edges"), line_color=COLORS["fingertip"], line_width=1.4,
                legend_label="cylindrical fingertip (its edges)")
    for key, marker, label in (("stick", "circle", "sticking"), ("slip", "circle", "slipping"),
                               ("table", "square", "on the table")):
        fig.scatter("x", "y", source=src(key, f"{key}-{k}"), marker=marker, size=7 if marker == "circle" else 5,
                    color=COLORS[key], line_color="white", legend_label=label)
    page.legend_outside(fig, "below")
    fig.legend[0].ncols = 2
    return fig


def _along(fr, arc, a):
    u = page.line_figure("cone margin of each fingertip's force (to the cone narrowed by \u03ba)",
                         "path length of psi (mm)", "margin (deg)", width=640, height=260)
    f = page.line_figure("the table's upward force", "path length of psi (mm)", "table force (N)", width=640,
                         height=260, x_range=u.x_range)
    for j in range(2):
        m = a["margin"][:, j]
        ok = np.isfinite(m)
        if ok.any():
            u.line(arc[ok], m[ok], line_color=COLORS[f"finger{j + 1}"], line_width=2, legend_label=f"fingertip {j + 1}")
    u.line([arc[0], arc[-1]], [0.0, 0.0], line_color="black", legend_label="the cone's edge")
    f.line(arc, a["table"], line_color=COLORS["table"], line_width=2, legend_label="table force")
    f.line([arc[0], arc[-1]], [fr.weight] * 2, line_color="#7f7f7f", line_dash="dashed",
           legend_label=f"weight {fr.weight:.4g} N")
    for g in (u, f):
        page.legend_outside(g)
    return u, f


def _cspace(fr, layers):
    """(s, l) (mm): the planner's and the post-processed paths, the replayed states and the chosen one."""
    fig = page.plane_figure("planner coordinates (s, l)", width=420, height=360)
    fig.match_aspect = False
    fig.xaxis.axis_label = "squeeze s (mm)"
    fig.yaxis.axis_label = "lift l (mm)"
    if len(fr.rrt_path):
        p = fr.rrt_path * MM
        fig.line(p[:, 0], p[:, 1], line_color=COLORS["rrt"], line_dash="dotted", legend_label="planner's path")
    if len(fr.path):
        q = fr.path * MM
        fig.line(q[:, 0], q[:, 1], line_color=COLORS["path"], line_width=2.4, legend_label="post-processed path")
    every = np.array([st.phi for st in fr.states]) * MM
    fig.scatter(every[:, 0], every[:, 1], size=5, color="#555555", legend_label="replayed states")
    now = layers.add([page.points(np.asarray(st.phi[:2])[None]) for st in fr.states], "chosen-state")
    fig.scatter("x", "y", source=now, size=12, fill_color="white", line_color="black", line_width=2,
                legend_label="chosen state")
    page.legend_outside(fig, "below")
    return fig


def _text(fr, k, st) -> str:
    parts = []
    for j in range(2):
        kk = st.finger == j
        m = fr.margin(st, j)
        parts.append(f"fingertip {j + 1}: {int(kk.sum())} points, {int((kk & st.slip).sum())} slipping, |F| "
                     f"{np.linalg.norm(st.finger_force(j)):.4g} N, margin "
                     + ("-" if np.isnan(m) else f"{np.degrees(m):.2f} deg"))
    phi = ", ".join(f"{v * MM:.4g}" for v in st.phi)
    return (f"<b>state {k + 1} of {len(fr.states)}</b> ({html.escape(st.label)}): (s, l, r) = ({phi}) mm; work "
            f"{st.work * 1e3:.4g} mJ; table force {st.table_force:.4g} N; " + "; ".join(parts))


def trust_html(trust: dict | None) -> str:
    """The trust report of a 3-D plan (plan.json's ``trust``,
    :func:`fingerlift.solid3d.trust.trust_report`) as HTML: the independent checker's verdict on
    every replayed state, the worst cone margin and the table force over the path."""
    if not trust:
        return ("<h3>Trust report</h3><p class='fl-note'>no replayed states to check: the plan has no "
                "path</p>")
    ok = trust["ok"]
    verdict = (f"all {trust['states']} tracked states of the replay pass the independent checker"
               if ok else f"{trust['failures']} of {trust['states']} tracked states of the replay fail the "
               "independent checker")
    rows = [("states checked (every tracked state of the replay)", f"{trust['states']}"),
            ("passed", f"{trust['passed']}")]
    at = trust.get("worst_margin_at")
    if trust.get("worst_margin_deg") is not None and at:
        rows.append(("worst cone margin over the path (to the cone narrowed by \u03ba)",
                     f"{trust['worst_margin_deg']:.3f} deg (fingertip {at['finger']}, segment {at['segment'] + 1}, "
                     f"tracked state {at['state']})"))
    w = trust.get("weight") or 0.0
    share = (lambda f: f" ({f / w:.1%} of the weight)" if w > 0 else "")  # noqa: E731
    rows.append(("largest table force over the path", f"{trust['table_force_max']:.4g} N{share(trust['table_force_max'])}"))
    if trust.get("table_force_goal") is not None:
        rows.append(("table force at the goal", f"{trust['table_force_goal']:.4g} N{share(trust['table_force_goal'])}"))
    fails = "".join(f"<li>segment {f['segment'] + 1}, tracked state {f['state']}: {html.escape(f['error'])}</li>"
                    for f in trust.get("failed", []))
    cls = "" if ok else " class='fl-bad'"
    return (f"<h3>Trust report: every replayed state re-checked</h3>"
            f"<p{cls}>{verdict} (<code>{html.escape(trust['checker'])}</code>: "
            "equilibrium, no penetration, contact points on their fingertips and pushing, Coulomb cones, stick "
            "and slip against the state before, the cones narrowed by \u03ba)</p>"
            + page.html_table([(a, html.escape(b)) for a, b in rows], ("check", "value"))
            + (f"<ul>{fails}</ul>" if fails else ""))


def build_frames(fr: Frames3D, reason: str | None = None, trust: dict | None = None):
    """The page's Bokeh layout for a :class:`~fingerlift.viz.frames3d.Frames3D` (``reason``: why
    there is no plan, shown in the head; ``trust``: plan.json's trust report, shown below)."""
    _, models, layouts = page.bokeh()
    mag = magnification(fr)
    scale = force_scale(fr)
    lim = view_limits(fr, fr.states, mag)
    top = max(float(shown_shape(fr, st, 1.0)[2].max()) for st in fr.states)
    layers = Layers()
    views = []
    for k, view in enumerate(VIEWS):
        frames = [view_frame(fr, st, view, mag, top, scale) for st in fr.states]
        views.append(_view_figure(fr, layers, frames, view, lim, k))
    bar = models.ColorBar(color_mapper=models.LinearColorMapper(palette=PALETTE, low=0.0, high=max(top, 1e-12)),
                          title="deformation (mm)", width=12)
    views[-1].add_layout(bar, "right")
    a = along_path(fr)
    arc = a["arc"]
    figs = list(views)
    cursors = []
    if len(fr.states) > 1:
        u, f = _along(fr, arc, a)
        figs += [u, f, _cspace(fr, layers)]
        cursors = [page.cursor(u), page.cursor(f)]
    for g in figs:
        page.drop_unused_legend_items(g, layers)
    texts = [_text(fr, k, st) for k, st in enumerate(fr.states)]
    slider, button, info = page.player(layers, figs, cursors, arc, texts)
    name = html.escape(fr.name)
    mag_text = "" if mag == 1 else f"; the deformation is drawn x{mag:g} (fingertips and forces at true size)"
    head = page.div(f"<div class='fl-head'><h1>{name}: 3-D object, {'planned' if fr.feasible else 'no plan'}</h1>"
                    f"<p>{len(fr.states)} states (the start and the replay), {len(fr.nodes)} nodes; forces drawn at "
                    f"{scale * MM:.3g} mm per N{mag_text}. Contact points: green sticking, red slipping, blue on the "
                    "table. Drag the slider or press play; click a legend entry to hide it; scroll to zoom.</p>"
                    + ("" if fr.feasible or not reason else f"<p class='fl-bad'>{html.escape(str(reason))}</p>")
                    + "</div>", width=1300)
    rows = [head, layouts.row(button, slider), info, layouts.row(*views)]
    if len(figs) > 3:
        rows.append(layouts.row(layouts.column(*figs[3:5]), figs[5]))
    rows.append(page.div(trust_html(trust), width=900, name="trust-report"))
    return layouts.column(*rows)


def build(plan):
    """The page's Bokeh layout for a :class:`~fingerlift.solid3d.plan.Plan3D`."""
    if plan.space is None:
        return page.div(f"<h1>{html.escape(plan.scenario.name)}: 3-D object, no plan</h1>"
                        f"<p class='fl-bad'>{html.escape(str(plan.reason))}</p>", width=900)
    return build_frames(frames_of(plan), plan.reason, getattr(plan, "trust", None))
