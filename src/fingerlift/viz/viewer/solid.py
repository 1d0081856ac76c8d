"""The viewer page of a solid-object plan: every reported state of the replay behind a slider.

The page shows the deformed mesh at the chosen state with the fingertips, the contact nodes
coloured by their state (sticking green, slipping red, on the table blue), the nodal contact
forces and each fingertip's aggregate force with its friction cones; beside it a zoom on each
fingertip's contact patch; the configuration space (s, l) with the planned path, the straight
motion and the goal; the fingertip paths; the cone usage and the table and finger forces
along the path with a cursor at the chosen state; and the trust report (plan.json's
``nonlinear`` block). Everything drawn comes from the plan's replay; nothing here computes
mechanics.
"""

from __future__ import annotations

import html

import numpy as np

from ...solid.contact import aggregate_forces, contact_normals
from ...solid.segments import segment_frames
from ..common import MM
from ..solid import patch_window
from . import page
from .page import COLORS, FORCE_HOVER, Layers

#: Forces below this fraction of the weight are not drawn.
ZERO_FORCE = 1e-6


def _positions(plan, rep) -> np.ndarray:
    """Deformed positions (n, 2) of every mesh node (m)."""
    return plan.space.obj.nodes + plan.space.model.full_displacement(rep.state)


def _segment_points(model, st):
    """Contact points on segments between nodes (k, 2), their forces and whether they slip."""
    if not st.n_segments:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, bool)
    x = segment_frames(model, st).x
    return x, np.asarray(st.seg_force, float), np.asarray(st.seg_mode == 3)


def _apex(model, st, P):
    """Per fingertip: the patch's mean contact point and summed inward normal (None without contact)."""
    n = contact_normals(model, st)
    seg_x, _, _ = _segment_points(model, st)
    seg_n = segment_frames(model, st).n if st.n_segments else np.zeros((0, 2))
    out = []
    for j in range(2):
        idx, ks = st.nodes_of(j), st.segments_of(j)
        if not len(idx) + len(ks):
            out.append(None)
            continue
        out.append((np.vstack([P[idx], seg_x[ks]]).mean(axis=0), n[idx].sum(axis=0) + seg_n[ks].sum(axis=0)))
    return out


def _frames(plan, positions, scale, length):
    """Per state, the data of every state-dependent glyph (mm) at force scale ``scale`` (m/N);
    ``positions`` holds every state's deformed node positions (m)."""
    sp_ = plan.space
    model = sp_.model
    nb = model.nb
    floor = ZERO_FORCE * model.weight
    out = []
    for rep, P in zip(plan.states, positions):
        st = rep.state
        stick = np.flatnonzero(st.mode == 2)
        slip = np.asarray(st.slipping, int)
        table = np.asarray(st.table_nodes, int)
        seg_x, seg_f, seg_slip = _segment_points(model, st)
        contact = np.concatenate([stick, slip, table])
        F = np.asarray(st.force, float)
        apex = _apex(model, st, P)
        pts = [a[0] for a in apex if a is not None]
        nrm = [a[1] for a in apex if a is not None]
        ff = [st.finger_force(j) for j, a in enumerate(apex) if a is not None]
        out.append({
            "outline": {"x": page.closed_mm(P[:nb])[:, 0], "y": page.closed_mm(P[:nb])[:, 1]},
            "tips": {"x": st.centres[:, 0] * MM, "y": st.centres[:, 1] * MM, "r": np.full(2, model.radius * MM),
                     "finger": ["fingertip 1", "fingertip 2"]},
            "stick": page.points(np.vstack([P[stick], seg_x[~seg_slip]]),
                                 node=[str(i) for i in stick] + ["segment"] * int(np.sum(~seg_slip))),
            "slip": page.points(np.vstack([P[slip], seg_x[seg_slip]]),
                                node=[str(i) for i in slip] + ["segment"] * int(np.sum(seg_slip))),
            "table": page.points(P[table], node=[str(i) for i in table]),
            "nodal": (np.vstack([P[contact], seg_x]), np.vstack([F[contact], seg_f])),
            "narrow": page.cone_patches(pts, nrm, sp_.kappa * model.mu, length) if pts else {"xs": [], "ys": []},
            "full": page.cone_patches(pts, nrm, model.mu, length) if pts else {"xs": [], "ys": []},
            "finger": page.arrows(pts, ff, scale, floor) if pts else page.arrows(np.zeros((0, 2)), np.zeros((0, 2)),
                                                                                scale),
            "P": P * MM,
        })
    return out


def _scale(plan) -> float:
    """m/N so that the largest force of the replay is drawn a quarter of the object's size long."""
    fmax = max(float(np.abs(r.state.force).max()) for r in plan.states)
    fin = max(max(np.linalg.norm(r.state.finger_force(j)) for j in range(2)) for r in plan.states)
    return 0.25 * plan.space.model.size / max(fmax, fin, 1e-300)


def _draw_state(fig, layers: Layers, sources: dict, frames, key_scale, mesh_src=None, label=True):
    """The state-dependent glyphs on ``fig`` (shared sources where already made)."""
    def src(name, make):
        if name not in sources:
            sources[name] = layers.add(make(), {"outline": "deformed", "slip": "slipping"}.get(name))
        return sources[name]

    kw = (lambda text: {"legend_label": text}) if label else (lambda text: {})
    if mesh_src is not None:
        fig.line("x", "y", source=mesh_src, line_color=COLORS["mesh"], line_width=0.6, **kw("mesh (deformed)"))
    fig.line("x", "y", source=src("outline", lambda: [f["outline"] for f in frames]), line_color=COLORS["shape"],
             line_width=2, **kw("deformed outline"))
    fig.circle("x", "y", radius="r", source=src("tips", lambda: [f["tips"] for f in frames]), fill_color="#e6e6e6",
               fill_alpha=0.7, line_color=COLORS["fingertip"], line_width=1.3, **kw("fingertip"))
    fig.patches("xs", "ys", source=src(f"narrow{key_scale}", lambda: [f["narrow"] for f in frames]),
                fill_color=COLORS["cone"], fill_alpha=0.38, line_alpha=0, **kw("cone atan(\u03ba\u03bc)"))
    fig.patches("xs", "ys", source=src(f"full{key_scale}", lambda: [f["full"] for f in frames]), fill_alpha=0,
                line_color=COLORS["cone"], line_dash="dashed", **kw("cone atan(\u03bc) (outline)"))
    page.draw_arrows(fig, src(f"nodal{key_scale}", lambda: [f[f"nodal{key_scale}"] for f in frames]),
                     COLORS["force"], "nodal contact force" if label else None, width=1.2, head=6, hover=FORCE_HOVER)
    page.draw_arrows(fig, src(f"finger{key_scale}", lambda: [f[f"finger{key_scale}"] for f in frames]),
                     COLORS["aggregate"], "fingertip force (total)" if label else None, width=2.4, hover=FORCE_HOVER)
    for name, marker, text in (("stick", "circle", "sticking"), ("slip", "circle", "slipping"),
                               ("table", "square", "on the table")):
        r = fig.scatter("x", "y", source=src(name, lambda n=name: [f[n] for f in frames]), marker=marker,
                        size=6 if marker == "circle" else 5, color=COLORS[name], **kw(text))
        fig.add_tools(page.bokeh()[1].HoverTool(renderers=[r], tooltips=[("node", "@node"), ("state", text)]))


def _object_figures(plan, layers: Layers):
    sp_ = plan.space
    model, obj = sp_.model, sp_.obj
    scale = _scale(plan)
    size = model.size
    positions = [_positions(plan, r) for r in plan.states]
    frames = _frames(plan, positions, scale, 0.16 * size)
    for f in frames:
        f["nodal"] = page.arrows(*f["nodal"], scale, ZERO_FORCE * model.weight)
    allP = np.vstack([f["P"] for f in frames])
    lo, hi = allP.min(axis=0), allP.max(axis=0)
    span = float(max(hi - lo))
    main = page.plane_figure("the solid at the chosen state (forces to scale; cones at each fingertip's patch)",
                             width=700, height=520, name="object-figure")
    page.table_strip(main, lo[0] - 0.3 * span, hi[0] + 0.3 * span, 0.05 * span)
    c = np.array([r.state.centres for r in plan.states]).reshape(-1, 2) * MM
    r_mm = model.radius * MM
    page.fix_view(main, np.minimum(lo, c.min(axis=0) - r_mm) - 0.05 * span,
                  np.maximum(hi, c.max(axis=0) + r_mm) + 0.05 * span)
    ref = page.closed_mm(obj.nodes[:model.nb])
    main.line(ref[:, 0], ref[:, 1], line_color=COLORS["reference"], line_dash="dashed", legend_label="undeformed")
    _, models, _ = page.bokeh()
    tri = np.asarray(obj.triangles)
    edges = np.unique(np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1), axis=0)
    mesh_src = models.ColumnDataSource(data=page.mesh_lines(edges, frames[0]["P"]))
    c = np.array([r.state.centres for r in plan.states]) * MM
    sources: dict = {}
    _draw_state(main, layers, sources, frames, "", mesh_src)
    for j in range(2):
        main.line(c[:, j, 0], c[:, j, 1], line_color=COLORS[f"finger{j + 1}"], line_width=1.6,
                  legend_label=f"fingertip centre path {j + 1}")
    page.legend_outside(main)
    zooms = []
    for j in range(2):
        wins = [patch_window(plan, r, j) for r in plan.states]
        zlo = np.min([w[0] - w[1] for w in wins], axis=0)
        zhi = np.max([w[0] + w[1] for w in wins], axis=0)
        centre, half = 0.5 * (zlo + zhi), 0.5 * float(np.max(zhi - zlo))
        zscale = 0.5 * half / max(max(np.linalg.norm(r.state.finger_force(j)) for r in plan.states), 1e-300)
        zf = _frames(plan, positions, zscale, 0.5 * half)
        for f, g in zip(frames, zf):
            f[f"nodal_z{j}"] = page.arrows(*g["nodal"], zscale, ZERO_FORCE * model.weight)
            f[f"finger_z{j}"] = g["finger"]
            f[f"narrow_z{j}"], f[f"full_z{j}"] = g["narrow"], g["full"]
        _, models, _ = page.bokeh()
        z = page.plane_figure(f"fingertip {j + 1}: contact patch (forces at {zscale * MM:.3g} mm per N)", width=380,
                              height=380, x_range=models.Range1d((centre[0] - half) * MM, (centre[0] + half) * MM),
                              y_range=models.Range1d((centre[1] - half) * MM, (centre[1] + half) * MM))
        z.match_aspect = False
        _draw_state(z, layers, sources, frames, f"_z{j}", mesh_src, label=False)
        zooms.append(z)
    return main, zooms, (mesh_src, edges, np.array([f["P"] for f in frames])), scale


def _arc(plan) -> np.ndarray:
    phi = np.array([r.phi for r in plan.states])
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(phi, axis=0), axis=1))]) * MM


def _along(plan, arc):
    model = plan.space.model
    agg = np.array([aggregate_forces(model, r.state) for r in plan.states])
    usage = np.abs(agg[:, :, 0]) / np.maximum(model.mu * agg[:, :, 1], 1e-300)
    usage[agg[:, :, 1] <= 1e-9 * model.weight] = np.nan
    u = page.line_figure("cone usage of each fingertip's total force (|Ft| / \u03bc Fn; 1: the cone's edge)",
                         "path length in C-space (mm)", "|Ft| / (\u03bc Fn) (1)", width=700, height=270)
    f = page.line_figure("forces along the path", "path length in C-space (mm)", "force (N)", width=700,
                         height=270, x_range=u.x_range)
    for j in range(2):
        c = COLORS[f"finger{j + 1}"]
        u.line(arc, usage[:, j], line_color=c, line_width=3.5 if j == 0 else 1.5, line_alpha=0.7 if j == 0 else 1,
               legend_label=f"fingertip {j + 1}")
        f.line(arc, agg[:, j, 1], line_color=c, line_width=3.5 if j == 0 else 1.5, line_alpha=0.7 if j == 0 else 1,
               legend_label=f"fingertip {j + 1}, normal")
    u.line([arc[0], arc[-1]], [plan.space.kappa] * 2, line_color=COLORS["cone"], line_dash="dashed", line_width=2,
           legend_label=f"\u03ba = {plan.space.kappa:g} (narrowed cone)")
    u.line([arc[0], arc[-1]], [1.0, 1.0], line_color="black", line_width=1, legend_label="cone edge")
    table = np.array([r.state.force[r.state.table_nodes, 1].sum() for r in plan.states])
    f.line(arc, table, line_color=COLORS["table"], line_width=2.4, line_dash="dashdot", legend_label="table (total)")
    f.line([arc[0], arc[-1]], [model.weight] * 2, line_color="#7f7f7f", line_dash="dashed",
           legend_label=f"weight {model.weight:.4g} N")
    verts = arc[[k for k, r in enumerate(plan.states) if r.vertex]]
    for g in (u, f):
        g.scatter(verts, np.zeros_like(verts), marker="dash", size=10,
                  color="#555555", legend_label="path vertices")
        page.legend_outside(g)
    return u, f


def _cspace(plan, layers: Layers):
    fig = page.plane_figure("configuration space \u03a6 = (s, l)", width=460, height=400)
    fig.match_aspect = False
    fig.xaxis.axis_label = "squeeze s (mm)"
    fig.yaxis.axis_label = "lift l (mm)"
    for r, rnd in enumerate(plan.rounds):
        g = np.asarray(rnd["goal"]) * MM
        fig.scatter([g[0]], [g[1]], marker="x", size=9, color="#666666", legend_label="goal estimates (rounds)")
    if len(plan.rrt_path):
        p = np.asarray(plan.rrt_path) * MM
        fig.line(p[:, 0], p[:, 1], line_color=COLORS["rrt"], legend_label="RRT path")
        q = np.asarray(plan.path) * MM
        fig.line(q[:, 0], q[:, 1], line_color=COLORS["path"], line_width=2.4, legend_label="planned path")
        fig.scatter(q[:, 0], q[:, 1], color=COLORS["path"], size=6, legend_label="planned path")
    if plan.goal is not None and plan.goal.phi is not None:
        g = np.asarray(plan.goal.phi) * MM
        fig.line([0, g[0]], [0, g[1]], line_color=COLORS["straight"], line_dash="dashed", line_width=1.6,
                 legend_label="straight motion")
        fv = plan.straight.get("first_violation")
        if fv is not None:
            v = np.asarray(fv) * MM
            fig.scatter([v[0]], [v[1]], marker="inverted_triangle", size=11, color=COLORS["straight"],
                        legend_label="straight motion: first violation")
        fig.scatter([g[0]], [g[1]], marker="star", size=16, color=COLORS["goal"], line_color="black",
                    legend_label="goal \u03a6*")
    every = np.array([r.phi for r in plan.states]) * MM
    page.fix_view(fig, np.minimum(every.min(axis=0), 0), np.maximum(every.max(axis=0), 0))
    fig.scatter([0], [0], marker="square", size=8, color="black", legend_label="rest")
    now = layers.add([page.points(np.asarray(r.phi)[None]) for r in plan.states])
    fig.scatter("x", "y", source=now, size=11, fill_color="white", line_color="black", line_width=2,
                legend_label="chosen state")
    page.legend_outside(fig, "below")
    fig.legend[0].ncols = 2
    return fig


def _text(plan, k, rep) -> str:
    st = rep.state
    parts = []
    for j in range(2):
        idx = st.nodes_of(j)
        n_slip = int(np.sum(st.mode[idx] == 3)) + int(np.sum(st.seg_mode[st.segments_of(j)] == 3))
        parts.append(f"fingertip {j + 1}: {len(idx) + len(st.segments_of(j))} contacts, {n_slip} slipping, "
                     f"|F| {np.linalg.norm(st.finger_force(j)):.4f} N")
    table = float(st.force[st.table_nodes, 1].sum())
    return (f"<b>state {k + 1} of {len(plan.states)}</b>{' (path vertex)' if rep.vertex else ''}: &Phi; = "
            f"({rep.phi[0] * MM:.4f}, {rep.phi[1] * MM:.4f}) mm; work {st.work * 1e3:.4f} mJ; table force "
            f"{table:.4f} N on {len(st.table_nodes)} nodes; " + "; ".join(parts))


def _summary(data: dict) -> str:
    g = data.get("goal")
    rows = [("feasible", page.fmt(data["feasible"])), ("reason", page.fmt(data.get("reason"))),
            ("\u03bc, \u03ba, fingertip radius", f"{data['mu']:g}, {data['kappa']:g}, "
             f"{page.fmt((data.get('finger_radius') or 0) * MM, 'mm')}"),
            ("weight", page.fmt(data.get("weight"), "N")),
            ("goal \u03a6* (s, l)", page.fmt([v * MM for v in g], "mm") if g else "null"),
            ("work along the replayed path", page.fmt(data["work"] * 1e3 if data.get("work") is not None else None,
                                                      "mJ")),
            ("planning rounds", str(len(data.get("rounds", [])))),
            ("straight motion to the goal", "valid" if (data.get("straight") or {}).get("feasible") else
             html.escape(str((data.get("straight") or {}).get("reason")))),
            ("contact simulations, events", f"{(data.get('stats') or {}).get('simulations', '-')}, "
             f"{(data.get('stats') or {}).get('events', '-')}")]
    return "<h3>The plan</h3>" + page.html_table(rows)


def build(plan):
    """The page's Bokeh layout for a :class:`~fingerlift.solid.plan.SolidPlan`."""
    _, models, layouts = page.bokeh()
    data = plan.to_json()
    name = html.escape(plan.scenario.name)
    if plan.space is None or not plan.states:
        return page.div(f"<h1>{name}: solid, no plan</h1><p class='fl-bad'>{html.escape(str(plan.reason))}</p>"
                        + page.trust_html(data.get("nonlinear"), []), width=900)
    layers = Layers()
    main, zooms, mesh, scale = _object_figures(plan, layers)
    trust = page.div(page.trust_html(data.get("nonlinear"), []), width=620, name="trust-report")
    if len(plan.states) < 2:  # no plan: the solid at the start, nothing to play
        page.player(layers, [main, *zooms], [], [0.0], [_text(plan, 0, plan.states[0])], mesh=mesh)
        return layouts.column(page.div(f"<h1>{name}: solid, no plan</h1><p class='fl-bad'>"
                                       f"{html.escape(str(plan.reason))}</p>", width=1200),
                              layouts.row(main, layouts.column(*zooms)), page.div(_summary(data), width=460), trust)
    cs = _cspace(plan, layers)
    arc = _arc(plan)
    u, f = _along(plan, arc)
    cursors = [page.cursor(u), page.cursor(f)]
    figs = [main, *zooms, cs, u, f]
    for g in figs:
        page.drop_unused_legend_items(g, layers)
    texts = [_text(plan, k, r) for k, r in enumerate(plan.states)]
    slider, button, info = page.player(layers, figs, cursors, arc, texts, mesh=mesh)
    ok = (data.get("nonlinear") or {}).get("ok")
    head = page.div(f"<div class='fl-head'><h1>{name}: solid, {'planned' if plan.feasible else 'no plan'}</h1>"
                    f"<p>{len(plan.states)} replayed states, {len(plan.space.obj.nodes)} mesh nodes; forces drawn at "
                    f"{scale * MM:.3g} mm per N; contact nodes: green sticking, red slipping, blue on the table. Drag "
                    "the slider or press play; click a legend entry to hide it; scroll to zoom.</p>"
                    + ("" if plan.feasible else f"<p class='fl-bad'>{html.escape(str(plan.reason))}</p>")
                    + ("" if ok or ok is None else "<p class='fl-bad'>exact mechanics does not confirm this plan: "
                       "see the trust report below</p>") + "</div>", width=1200)
    return layouts.column(head, layouts.row(button, slider), info, layouts.row(main, layouts.column(*zooms)),
                          layouts.row(layouts.column(u, f), layouts.column(cs, page.div(_summary(data), width=460))),
                          trust)
