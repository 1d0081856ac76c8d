"""The viewer page of a hollow-object plan: every replayed state of the ring behind a slider.

The page shows the deformed ring at the chosen replayed state with the finger forces, their
friction cones (narrowed by kappa, filled; full, outlined) and the support forces; the
fingertip paths in the plane; the finger displacements Psi with the planned path, the straight
squeeze and the goal; the cone margins and the table forces along the path and along the
straight squeeze, with a cursor at the chosen state; and the trust report (the linear plan
checked under exact mechanics, plan.json's ``nonlinear`` block). Everything drawn comes from
the plan's replay and its C-space; nothing here computes mechanics.
"""

from __future__ import annotations

import html

import numpy as np

from ..common import MM
from . import page
from .page import COLORS, FORCE_HOVER, Layers

#: Forces below this fraction of the weight are round-off (the fingers' force at rest): not drawn.
ZERO_FORCE = 1e-9


class _Rest:
    """The resting state in the shape of a replayed state (for plans without a replay)."""

    def __init__(self, sp_):
        self.psi = np.zeros(4)
        self.phase, self.segment = "path", 0
        self.shape = sp_.nodes + sp_.rest_displacement
        self.finger_forces = np.zeros((2, 2))
        self.support_forces = np.asarray(sp_.J, float)
        n = np.asarray(sp_.n, float)
        self.normals = n / np.linalg.norm(n, axis=1, keepdims=True)
        self.margins = np.full(2, np.nan)
        self.work = 0.0


def _states(plan) -> list:
    return list(plan.replay.states) if plan.replay is not None and plan.replay.states else [_Rest(plan.space)]


def _arc(states) -> np.ndarray:
    """Distance travelled in C-space at every state (mm)."""
    psi = np.array([s.psi for s in states])
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(psi, axis=0), axis=1))]) * MM


def _text(plan, k: int, st, n: int) -> str:
    sp_ = plan.space
    pushing = np.linalg.norm(st.finger_forces, axis=1) > ZERO_FORCE * sp_.weight
    phase = "hanging (lifted off)" if st.phase == "hang" else f"on path segment {st.segment + 1}"
    marg = ", ".join(f"{np.degrees(m):.2f}" if p else "-" for m, p in zip(st.margins, pushing))
    f = np.linalg.norm(st.finger_forces, axis=1)
    return (f"<b>state {k + 1} of {n}</b>, {phase}: &Psi; = (" + ", ".join(f"{v * MM:.3f}" for v in st.psi)
            + f") mm; work {st.work * 1e3:.4f} mJ; finger forces {f[0]:.4f}, {f[1]:.4f} N; cone margins "
            f"{marg} deg; support forces {st.support_forces[0]:.4f}, {st.support_forces[1]:.4f} N")


def _object_figure(plan, states, layers: Layers, scale: float):
    sp_ = plan.space
    fig = page.plane_figure("the ring at the chosen state (forces to scale, cones: narrowed filled, "
                            "full dashed)", width=700, height=500, name="object-figure")
    every = np.array([s.shape for s in states])
    lo, hi = every.reshape(-1, 2).min(axis=0) * MM, every.reshape(-1, 2).max(axis=0) * MM
    span = float(max(hi - lo))
    page.table_strip(fig, lo[0] - 0.25 * span, hi[0] + 0.25 * span, 0.05 * span)
    reach = 0.25 * sp_.size * MM  # forces are drawn at most this long, cones 0.18 of the size
    page.fix_view(fig, lo - reach, hi + reach)
    ref = page.closed_mm(sp_.nodes)
    fig.line(ref[:, 0], ref[:, 1], line_color=COLORS["reference"], line_dash="dashed", legend_label="reference shape")
    shape = layers.add([{"x": page.closed_mm(s.shape)[:, 0], "y": page.closed_mm(s.shape)[:, 1]} for s in states],
                       "deformed")
    fig.line("x", "y", source=shape, line_color=COLORS["shape"], line_width=2.2, legend_label="deformed shape")
    path_states = [s for s in states if s.phase == "path"]
    if plan.feasible and path_states:
        goal = page.closed_mm(path_states[-1].shape)
        fig.line(goal[:, 0], goal[:, 1], line_color=COLORS["goal"], line_width=1.6, line_dash="dotdash",
                 legend_label="shape at the goal Ψ* (lift-off)")
    fingers = list(sp_.fingers)
    tips = np.array([s.shape[fingers] for s in states])  # (n, 2, 2)
    for j in range(2 if len(states) > 1 else 0):
        t = tips[:, j] * MM
        fig.line(t[:, 0], t[:, 1], line_color=COLORS[f"finger{j + 1}"], line_width=1.5, line_alpha=0.8,
                 legend_label=f"fingertip path {j + 1}")
    length = 0.18 * sp_.size
    narrow = layers.add([page.cone_patches(s.shape[fingers], s.normals, sp_.kappa * sp_.mu, length) for s in states])
    fig.patches("xs", "ys", source=narrow, fill_color=COLORS["cone"], fill_alpha=0.38, line_alpha=0,
                legend_label="cone atan(\u03ba\u03bc)")
    full = layers.add([page.cone_patches(s.shape[fingers], s.normals, sp_.mu, length) for s in states])
    fig.patches("xs", "ys", source=full, fill_alpha=0, line_color=COLORS["cone"], line_dash="dashed",
                legend_label="cone atan(\u03bc) (outline)")
    floor = ZERO_FORCE * sp_.weight
    ff = layers.add([page.arrows(s.shape[fingers], s.finger_forces, scale, floor) for s in states])
    page.draw_arrows(fig, ff, COLORS["force"], "finger force", hover=FORCE_HOVER)
    supports = list(sp_.supports)
    sf = layers.add([page.arrows(s.shape[supports], np.column_stack([np.zeros(2), s.support_forces]), scale, floor)
                     for s in states])
    page.draw_arrows(fig, sf, COLORS["support"], "support force", width=1.6, hover=FORCE_HOVER)
    contacts = layers.add([page.points(s.shape[fingers], finger=["finger 1", "finger 2"]) for s in states])
    fig.scatter("x", "y", source=contacts, size=8, color="black", legend_label="finger contact")
    sup = layers.add([page.points(s.shape[supports]) for s in states])
    fig.scatter("x", "y", source=sup, marker="triangle", size=10, color=COLORS["support"], legend_label="support")
    page.legend_outside(fig)
    return fig


def _psi_figure(plan, states, layers: Layers):
    """Finger displacements from rest (mm): planned and RRT paths, straight squeeze, goal, now."""
    fig = page.plane_figure("finger displacements \u03a8 from rest", width=520, height=420)
    fig.xaxis.axis_label = "\u03c8x (mm)"
    fig.yaxis.axis_label = "\u03c8y (mm)"
    if plan.path is not None and len(plan.path.path):
        for j in range(2):
            c = COLORS[f"finger{j + 1}"]
            rrt = np.asarray(plan.path.rrt_path).reshape(-1, 2, 2)[:, j] * MM
            fig.line(rrt[:, 0], rrt[:, 1], line_color=COLORS["rrt"], line_width=1, legend_label="RRT path")
            p = np.asarray(plan.path.path).reshape(-1, 2, 2)[:, j] * MM
            fig.line(p[:, 0], p[:, 1], line_color=c, line_width=2.4, legend_label=f"planned path, finger {j + 1}")
            fig.scatter(p[:, 0], p[:, 1], color=c, size=6, legend_label=f"planned path, finger {j + 1}")
    if plan.goal is not None and plan.goal.psi is not None:
        g = np.asarray(plan.goal.psi).reshape(2, 2) * MM
        for j in range(2):
            fig.line([0, g[j, 0]], [0, g[j, 1]], line_color=COLORS["straight"], line_dash="dashed", line_width=1.5,
                     legend_label="straight squeeze to the goal")
        st = plan.straight
        if st is not None and not st.valid and st.t_exit is not None:
            x = st.t_exit * g
            fig.scatter(x[:, 0], x[:, 1], marker="inverted_triangle", size=11, color=COLORS["straight"],
                        legend_label=f"straight squeeze leaves the cones (t = {st.t_exit:.2g})")
        fig.scatter(g[:, 0], g[:, 1], marker="star", size=16, color=COLORS["goal"], line_color="black",
                    legend_label="goal \u03a8* (least-work lift-off)")
    every = np.array([s.psi for s in states]).reshape(-1, 2) * MM
    page.fix_view(fig, np.minimum(every.min(axis=0), 0), np.maximum(every.max(axis=0), 0))
    fig.scatter([0], [0], marker="square", size=8, color="black", legend_label="rest")
    now = layers.add([page.points(np.asarray(s.psi).reshape(2, 2)) for s in states])
    fig.scatter("x", "y", source=now, size=11, fill_color="white", line_color="black", line_width=2,
                legend_label="chosen state")
    page.legend_outside(fig, "below")
    fig.legend[0].ncols = 2
    return fig


def _along_figures(plan, states, arc):
    """Cone margins and support forces along the replay and along the straight squeeze."""
    sp_ = plan.space
    m = page.line_figure("cone margin of each finger force: atan(\u03ba\u03bc) - |\u03b8| (< 0: outside the "
                         "narrowed cone)", "distance travelled in C-space |\u0394\u03a8| (mm)", "cone margin (deg)",
                         width=700, height=290)
    t = page.line_figure("table (support) forces: lift-off where both reach zero",
                         "distance travelled in C-space |\u0394\u03a8| (mm)", "support force (N)", width=700,
                         height=290, x_range=m.x_range)
    pushing = np.array([np.linalg.norm(s.finger_forces, axis=1) > ZERO_FORCE * sp_.weight for s in states])
    marg = np.where(pushing, np.degrees(np.array([s.margins for s in states], float)), np.nan)
    sup = np.array([s.support_forces for s in states])
    for j, (dash, width) in enumerate((("solid", 3.5), ("solid", 1.5))):
        c = COLORS[f"finger{j + 1}"]
        m.line(arc, marg[:, j], line_color=c, line_width=width, line_alpha=0.7 if j == 0 else 1.0,
               legend_label=f"planned, finger {j + 1}")
        t.line(arc, sup[:, j], line_color=c, line_width=width, line_alpha=0.7 if j == 0 else 1.0,
               legend_label=f"planned, support {j + 1}")
    if plan.goal is not None and plan.goal.psi is not None:
        ts = np.linspace(0.0, 1.0, 200)
        spsi = ts[:, None] * np.asarray(plan.goal.psi)[None]
        smarg = np.degrees(np.asarray(sp_.cone_margin(spsi), float))
        smarg[0] = np.nan  # rest: no force, no margin
        ssup = np.asarray(sp_.support_forces(spsi), float)
        ss = ts * np.linalg.norm(plan.goal.psi) * MM
        for j, dash in enumerate(("dashed", "dotted")):
            c = COLORS[f"finger{j + 1}"]
            m.line(ss, smarg[:, j], line_color=c, line_dash=dash, line_width=2,
                   legend_label=f"straight squeeze, finger {j + 1}")
            t.line(ss, ssup[:, j], line_color=c, line_dash=dash, line_width=2,
                   legend_label=f"straight squeeze, support {j + 1}")
    for f in (m, t):
        f.add_layout(page.bokeh()[1].Span(location=0, dimension="width", line_color="black", line_width=1))
        page.legend_outside(f)
    return m, t


def _summary(plan, data: dict) -> str:
    g = data.get("goal")
    rows = [("feasible", page.fmt(data["feasible"])), ("reason", page.fmt(data.get("reason"))),
            ("fingers (nodes), supports (nodes)", f"{data['fingers']}, {data['supports']}"),
            ("\u03bc, \u03ba", f"{data['mu']:g}, {data['kappa']:g}"), ("weight", page.fmt(data["weight"], "N")),
            ("goal \u03a8*", page.fmt([v * MM for v in g], "mm") if g else "null"),
            ("work at the goal", page.fmt(data["work"] * 1e3 if data.get("work") is not None else None, "mJ")),
            ("turns of the planned path", page.fmt(data.get("turns"))), ("found by", page.fmt(data.get("found_by")))]
    st = data.get("straight") or {}
    rows.append(("straight squeeze to the goal", "valid" if st.get("feasible") else "no goal" if not g else
                 f"leaves the valid set at t = {page.fmt(st.get('t_exit'))}"))
    if st.get("best_work") is not None:
        rows.append(("least-work lift-off a straight squeeze reaches", page.fmt([v * MM for v in st["best_goal"]], "mm")
                     + f", {st['best_work'] * 1e3:.4g} mJ"))
    if data.get("planner"):
        p = data["planner"]
        rows.append(("planner", f"{p['backend']}: {p['iterations']} iterations, tree of {p['tree_size']}"))
    return "<h3>The plan</h3>" + page.html_table(rows)


def build(plan):
    """The page's Bokeh layout for a :class:`~fingerlift.hollow.plan.HollowPlan`."""
    _, models, layouts = page.bokeh()
    data = plan.to_json()
    states = _states(plan)
    layers = Layers()
    fmax = max(float(np.linalg.norm(s.finger_forces, axis=1).max()) for s in states)
    fmax = max(fmax, float(np.max(states[0].support_forces)))
    scale = 0.25 * plan.space.size / (fmax if fmax > 0 else 1.0)
    obj = _object_figure(plan, states, layers, scale)
    replayed = plan.replay is not None and bool(plan.replay.states)
    if replayed:
        psi = _psi_figure(plan, states, layers)
        arc = _arc(states)
        m, t = _along_figures(plan, states, arc)
        cursors = [page.cursor(m), page.cursor(t)]
        figs = [obj, psi, m, t]
    else:  # no plan: the ring at rest, nothing to play
        arc, cursors, figs = np.zeros(1), [], [obj]
    for f in figs:
        page.drop_unused_legend_items(f, layers)
    texts = [_text(plan, k, s, len(states)) for k, s in enumerate(states)]
    slider, button, info = page.player(layers, figs, cursors, arc, texts)
    name = html.escape(plan.scenario.name)
    ok = (data.get("nonlinear") or {}).get("ok")
    head = page.div(f"<div class='fl-head'><h1>{name}: hollow ring, {'planned' if plan.feasible else 'no plan'}</h1>"
                    + (f"<p>{len(states)} replayed states; forces drawn at {scale * MM:.3g} mm per N; drag the "
                       "slider or press play; click a legend entry to hide it; scroll to zoom.</p>" if replayed else
                       f"<p>no path to replay: the ring at rest (support forces at {scale * MM:.3g} mm per N)</p>")
                    + ("" if plan.feasible else f"<p class='fl-bad'>{html.escape(str(plan.reason))}</p>")
                    + ("" if ok or ok is None else "<p class='fl-bad'>exact mechanics does not confirm this plan: "
                       "see the trust report below</p>") + "</div>", width=1200)
    rep = data.get("replay") or {}
    linear = [("replay: least cone margin", page.fmt(rep.get("min_cone_margin_deg"), "deg")),
              ("replay: least support force before lift-off (over the weight)",
               page.fmt(rep.get("min_support_force"))),
              ("replay: largest force mismatch (over the weight)", page.fmt(rep.get("force_mismatch")))] if rep else []
    trust = page.div(page.trust_html(data.get("nonlinear"), linear), width=560, name="trust-report")
    summary = page.div(_summary(plan, data), width=560)
    if not replayed:
        return layouts.column(head, layouts.row(obj, layouts.column(summary, trust)))
    return layouts.column(head, layouts.row(button, slider), info, layouts.row(obj, psi),
                          layouts.row(layouts.column(m, t), layouts.column(summary, trust)))
