"""Figures of solid-object plans (Section IV) and the replay animation.

Every function reads a :class:`~fingerlift.solid.plan.SolidPlan` and writes a PNG (or a
GIF); nothing here computes mechanics. Lengths are drawn in millimetres, forces in newtons.
Contact nodes are coloured by their state: sticking (green) or slipping (red) on a fingertip,
resting on the table (blue).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.patches import Circle

from ..solid.contact import contact_normals
from ..solid.segments import segment_frames
from .common import CONE_COLOR, MM, closed, draw_cone

COLORS = {"reference": "0.6", "shape": "tab:blue", "mesh": "0.82", "finger": "0.35", "stick": "tab:green",
          "slip": "tab:red", "table": "tab:blue", "force": "tab:red", "aggregate": "k", "cone": CONE_COLOR,
          "rrt": "0.55", "path": "tab:red", "straight": "tab:purple", "goal": "gold"}


def _arrow(ax, p, vec, color, lw=1.4, label=None):
    ax.annotate("", xy=(p + vec) * MM, xytext=p * MM, arrowprops=dict(arrowstyle="-|>", color=color, lw=lw))
    if label:
        ax.plot([], [], color=color, lw=lw, label=label)


def draw_state(ax, plan, rep, force_scale, title, legend=True, zoom=None, mesh=True):
    """One panel: mesh (optional) and outline, deformed; fingertips, contact nodes, forces and cones."""
    sp_ = plan.space
    model, obj, st = sp_.model, sp_.obj, rep.state
    nb = model.nb
    u = model.full_displacement(st)
    P = obj.nodes + u
    if mesh:
        ax.triplot(P[:, 0] * MM, P[:, 1] * MM, obj.triangles, color=COLORS["mesh"], lw=0.4, zorder=1)
    ax.plot(*closed(obj.nodes[:nb]).T, color=COLORS["reference"], lw=0.8, ls="--", label="undeformed", zorder=2)
    ax.plot(*closed(P[:nb]).T, color=COLORS["shape"], lw=1.4, label="deformed", zorder=3)
    size = model.size
    ax.axhline(0, color="k", lw=1.0)
    ax.fill_between(np.array([-2, 2]) * size * MM, 0, -0.05 * size * MM, color="0.88", zorder=0)
    def shown(points):
        """Which points lie in the panel: all of them, or those inside the zoom window."""
        points = np.atleast_2d(points)
        if zoom is None:
            return np.ones(len(points), bool)
        return np.all(np.abs(points - zoom[0]) <= zoom[1], axis=1)

    finger_labelled = False
    for j, c in enumerate(st.centres):
        # a fingertip counts as drawn when its circle reaches into the panel
        near = zoom is None or bool(np.all(np.abs(c - zoom[0]) <= zoom[1] + model.radius))
        ax.add_patch(Circle(c * MM, model.radius * MM, fc="0.9", ec=COLORS["finger"], lw=1.2, zorder=4,
                            label="fingertip" if near and not finger_labelled else None))
        finger_labelled |= near
    stick = np.flatnonzero(st.mode == 2)
    slip = st.slipping
    table = st.table_nodes
    # a legend entry only for what is drawn (no "slipping" when nothing slips, no "on the table"
    # when the zoom window holds no table node)
    ms = 4 if zoom is None else 6
    for idx, mark, key, name in ((stick, "o", "stick", "sticking"), (slip, "o", "slip", "slipping"),
                                 (table, "s", "table", "on the table")):
        idx = idx[shown(P[idx])] if len(idx) else idx
        if len(idx):
            ax.plot(*(P[idx] * MM).T, mark, color=COLORS[key], ms=ms if mark == "o" else ms - 1, zorder=6,
                    label=name)
    # contact points on segments between nodes: diamonds, coloured by stick or slip
    if st.n_segments:
        frames = segment_frames(model, st)
        seg_n, seg_x = frames.n, frames.x
        for slipping, key, name in ((False, "stick", "sticking on a segment"), (True, "slip", "slipping on a segment")):
            k = np.flatnonzero((st.seg_mode == 3) == slipping)
            k = k[shown(seg_x[k])] if len(k) else k
            if len(k):
                ax.plot(*(seg_x[k] * MM).T, "D", color=COLORS[key], ms=ms - 1, zorder=6, label=name)
    else:
        seg_n = seg_x = np.zeros((0, 2))
    F = st.force
    labelled = False
    points = [(P[i], F[i]) for i in np.concatenate([stick, slip, table])] + list(zip(seg_x, st.seg_force))
    for x, f in points:
        if np.linalg.norm(f) > 1e-6 * model.weight:
            visible = bool(shown(x)[0])
            _arrow(ax, x, f * force_scale, COLORS["force"], 1.0,
                   label="nodal force" if visible and not labelled else None)
            labelled |= visible
    n = contact_normals(model, st)
    cone_labelled = False
    for j in range(2):
        idx = st.nodes_of(j)
        ks = st.segments_of(j)
        if not len(idx) + len(ks):
            continue
        apex = np.vstack([P[idx], seg_x[ks]]).mean(axis=0)
        normal = n[idx].sum(axis=0) + seg_n[ks].sum(axis=0)
        first = bool(shown(apex)[0]) and not cone_labelled  # the legend names the first cone drawn
        draw_cone(ax, apex, normal, model.mu, sp_.kappa, 0.16 * size if zoom is None else 0.5 * zoom[1],
                  label=first)
        f = st.finger_force(j)
        if np.linalg.norm(f) > 1e-6 * model.weight:
            _arrow(ax, apex, f * force_scale, COLORS["aggregate"], 2.0, label="finger force" if first else None)
        cone_labelled |= first
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title, fontsize=9)
    if zoom is not None:
        centre, half = zoom
        ax.set_xlim((centre[0] - half) * MM, (centre[0] + half) * MM)
        ax.set_ylim((centre[1] - half) * MM, (centre[1] + half) * MM)
    else:
        lo, hi = P.min(axis=0), P.max(axis=0)
        pad = 0.3 * size
        ax.set_xlim((min(lo[0], st.centres[:, 0].min() - model.radius) - pad) * MM,
                    (max(hi[0], st.centres[:, 0].max() + model.radius) + pad) * MM)
        ax.set_ylim(-0.05 * size * MM, (hi[1] + pad) * MM)
    if legend:
        ax.legend(fontsize=6, loc="upper right", ncol=2)


def _force_scale(plan):
    fmax = max(float(np.abs(r.state.force).max()) for r in plan.states)
    fin = max(max(np.linalg.norm(r.state.finger_force(j)) for j in range(2)) for r in plan.states)
    return 0.25 * plan.space.model.size / max(fmax, fin, 1e-300)


def _picked(plan):
    """Start, a middle path vertex (or the middle state) and the goal."""
    verts = [k for k, r in enumerate(plan.states) if r.vertex]
    mid = verts[len(verts) // 2] if len(verts) > 2 else len(plan.states) // 2
    return [(0, "start"), (mid, "intermediate"), (len(plan.states) - 1, "goal" if plan.feasible else "last state")]


def _phi(rep):
    return f"$\\Phi$ = ({rep.phi[0] * MM:.3f}, {rep.phi[1] * MM:.3f}) mm"


def figure_states(plan, path: Path) -> Path:
    """Start, intermediate and goal: whole object (top) and finger 1's contact (bottom)."""
    scale = _force_scale(plan)
    picks = _picked(plan)
    fig, axes = plt.subplots(2, len(picks), figsize=(4.4 * len(picks), 8.4))
    model = plan.space.model
    for col, (k, name) in enumerate(picks):
        rep = plan.states[k]
        st = rep.state
        table_force = float(st.force[st.table_nodes, 1].sum())
        draw_state(axes[0, col], plan, rep, scale, f"{name}: {_phi(rep)}\ntable force {table_force:.3g} N",
                   legend=(col == 0))
        c = st.centres[0]
        toward = plan.space.start.centres[1] - plan.space.start.centres[0]
        centre = c + model.radius * toward / np.linalg.norm(toward)
        draw_state(axes[1, col], plan, rep, scale * 0.25, f"{name}: finger 1 contact (zoom)", legend=False,
                   zoom=(centre, 2.2 * model.radius))
    fig.suptitle(f"{plan.scenario.name}: solid grasp, replayed states (force arrows: {1 / scale / MM:.3g} N per mm "
                 f"of arrow; in the zooms {4 / scale / MM:.3g} N per mm)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure_paths(plan, path: Path) -> Path:
    """The C-space: RRT path, post-processed path, straight motion, goal estimates and lift-off line;
    and the fingertip centre trajectories."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.8))
    for r, rnd in enumerate(plan.rounds):
        g = np.asarray(rnd["goal"])
        ax.plot(*(g * MM), "x", color="0.4", ms=6, label="goal estimates (rounds)" if r == 0 else None)
    if plan.squeeze.get("s") is not None:
        ax.plot(plan.squeeze["s"] * MM, 0, "D", color="tab:cyan", ms=5, label="squeeze estimate")
    if plan.goal is not None and plan.goal.phi is not None:
        phi0, v0 = plan.goal.line
        lo, hi = plan.goal.interval
        span = 1.5 * np.linalg.norm(plan.goal.phi)
        ts = np.linspace(max(lo, plan.goal.t - span) if np.isfinite(lo) else plan.goal.t - span,
                         min(hi, plan.goal.t + span) if np.isfinite(hi) else plan.goal.t + span, 2)
        line = phi0[None] + ts[:, None] * v0[None]
        ax.plot(*(line * MM).T, color=COLORS["goal"], lw=3, alpha=0.6, label="lift-off line, valid t (eq. 27-30)")
        g = plan.goal.phi
        ax.plot([0, g[0] * MM], [0, g[1] * MM], ls=":", color=COLORS["straight"], lw=1.4, label="straight motion")
        fv = plan.straight.get("first_violation")
        if fv is not None:
            ax.plot(*(np.asarray(fv) * MM), "v", color=COLORS["straight"], ms=8, label="straight: first violation")
        ax.plot(*(g * MM), "*", color="k", ms=12, label="goal $\\Phi^*$", zorder=5)
    if len(plan.rrt_path):
        ax.plot(*(plan.rrt_path * MM).T, "o-", color=COLORS["rrt"], ms=3, lw=1, label="RRT path")
        ax.plot(*(plan.path * MM).T, "o-", color=COLORS["path"], ms=4, lw=1.8, label="post-processed path")
    ax.plot(0, 0, "ko", ms=4)
    ax.set_xlabel("squeeze s (mm)")
    ax.set_ylabel("lift l (mm)")
    ax.set_title("configuration space $\\Phi$ = (s, l)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    # fingertip centres in the plane
    c = np.array([r.state.centres for r in plan.states])
    for j in range(2):
        bx.plot(*(c[:, j] - c[0, j]).T * MM, "-", lw=1.6, label=f"finger {j + 1}")
        verts = np.array([r.state.centres[j] - c[0, j] for r in plan.states if r.vertex])
        bx.plot(*(verts * MM).T, "o", color="k", ms=3)
    bx.set_xlabel("x displacement of the fingertip centre (mm)")
    bx.set_ylabel("y displacement (mm)")
    bx.set_title("fingertip centre trajectories (dots: path vertices)", fontsize=10)
    bx.grid(alpha=0.3)
    bx.set_aspect("equal", adjustable="datalim")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure_forces(plan, path: Path) -> Path:
    """Along the replay: cone usage of each finger, finger and table forces, contact counts, work."""
    model = plan.space.model
    from ..solid.contact import aggregate_forces

    x = np.concatenate([[0.0], np.cumsum([np.linalg.norm(b.phi - a.phi) for a, b in zip(plan.states[:-1], plan.states[1:])])]) * MM
    agg = np.array([aggregate_forces(model, r.state) for r in plan.states])
    usage = np.abs(agg[:, :, 0]) / np.maximum(model.mu * agg[:, :, 1], 1e-300)
    usage[agg[:, :, 1] <= 1e-9 * model.weight] = np.nan
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    a = axes[0, 0]
    for j in range(2):
        a.plot(x, usage[:, j], ls="-" if j == 0 else "--", label=f"finger {j + 1}")
    a.axhline(plan.space.kappa, color=COLORS["cone"], ls="--", label="$\\kappa$ (narrowed cone)")
    a.axhline(1.0, color="k", lw=0.8, label="cone edge")
    a.set_ylabel("$|F_{a,t}| / (\\mu F_{a,n})$")
    a.set_title("aggregate finger force inside its cone (eqs. 29, 30)", fontsize=9)
    a.legend(fontsize=7)
    b = axes[0, 1]
    for j, color in enumerate(("tab:orange", "tab:green")):
        f = np.array([r.state.finger_force(j) for r in plan.states])
        b.plot(x, agg[:, j, 1], color=color, ls="-" if j == 0 else "--", label=f"finger {j + 1} normal")
        b.plot(x, f[:, 1], color=color, ls=":", lw=2, label=f"finger {j + 1} vertical")
    table = np.array([r.state.force[r.state.table_nodes, 1].sum() for r in plan.states])
    b.plot(x, table, color="tab:blue", lw=2, label="table (total)")
    b.axhline(model.weight, color="0.5", ls="--", lw=0.8, label="weight")
    b.set_ylabel("force (N)")
    b.legend(fontsize=7)
    c = axes[1, 0]
    for j, ls in enumerate(("-", "--")):
        stick = [np.sum(r.state.mode[r.state.nodes_of(j)] == 2) for r in plan.states]
        slip = [np.sum(r.state.mode[r.state.nodes_of(j)] == 3) for r in plan.states]
        c.step(x, stick, ls=ls, color=COLORS["stick"], where="post", label=f"finger {j + 1} sticking")
        c.step(x, slip, ls=ls, color=COLORS["slip"], where="post", label=f"finger {j + 1} slipping")
    c.step(x, [len(r.state.table_nodes) for r in plan.states], color=COLORS["table"], where="post", label="table")
    c.set_ylabel("contact nodes")
    c.set_xlabel("path length in C-space (mm)")
    c.legend(fontsize=7)
    d = axes[1, 1]
    d.plot(x, [r.state.work * 1e3 for r in plan.states], color="k")
    d.set_ylabel("work by the fingers (mJ)")
    d.set_xlabel("path length in C-space (mm)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        for k, r in enumerate(plan.states):
            if r.vertex:
                ax.axvline(x[k], color="0.75", lw=0.6, zorder=0)
    fig.suptitle(f"{plan.scenario.name}: along the replayed path (grey lines: path vertices)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def animation_replay(plan, path: Path, fps: int = 8, max_frames: int = 30) -> Path:
    """GIF of the replay: the reported states, thinned to ``max_frames`` (legend: see the PNGs)."""
    scale = _force_scale(plan)
    picks = np.unique(np.linspace(0, len(plan.states) - 1, min(max_frames, len(plan.states))).round().astype(int))
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    draw_state(ax, plan, plan.states[0], scale, "", legend=False, mesh=False)  # axes and limits once
    limits = ax.get_xlim(), ax.get_ylim()
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=80):
        for k in picks:
            for art in ax.lines[:] + ax.patches[:] + ax.collections[:] + ax.texts[:]:
                art.remove()
            rep = plan.states[k]
            draw_state(ax, plan, rep, scale, f"state {k + 1}/{len(plan.states)}, {_phi(rep)}\n"
                       "green: sticking, red: slipping, blue: on the table; arrows: forces", legend=False, mesh=False)
            ax.set_xlim(*limits[0])
            ax.set_ylim(*limits[1])
            writer.grab_frame()
    plt.close(fig)
    return path


def patch_window(plan, rep, j):
    """Centre and half-width (m) of a zoom on fingertip j's patch: the patch's nodes and segment
    contact points with a margin, at least a third of the fingertip radius."""
    model, st = plan.space.model, rep.state
    P = model.reference + st.u
    idx = st.nodes_of(j)
    pts = P[idx]
    if st.n_segments:
        pts = np.vstack([pts, segment_frames(model, st)[6][st.segments_of(j)]])
    if not len(pts):
        toward = plan.space.start.centres[1 - j] - plan.space.start.centres[j]
        return st.centres[j] + model.radius * toward / np.linalg.norm(toward), model.radius / 3
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return 0.5 * (lo + hi), max(0.8 * float(np.max(hi - lo)), model.radius / 3)


def _patch_pick(plan):
    """The first reported state where a node slips (else the middle one), and the goal."""
    last = len(plan.states) - 1
    slip = [k for k, r in enumerate(plan.states[:last]) if len(r.state.slipping)]
    first = (slip[0], "first slip") if slip else (last // 2, "intermediate")
    return [first, (last, "goal" if plan.feasible else "last state")]


def _patch_scale(plan, rep, j, half):
    """Force scale (m per N) so that the fingertip's aggregate force spans half the zoom."""
    f = max(np.linalg.norm(rep.state.finger_force(j)), 1e-300)
    return 0.5 * half / f


def figure_patch(plan, path: Path) -> Path:
    """Zoom on each fingertip's contact patch (columns) at the state with the most slipping nodes
    and at the goal (rows): sticking (green) and slipping (red) nodes, nodal forces (red arrows)
    and the aggregate finger force (black) with its friction cone (narrowed by kappa)."""
    picks = _patch_pick(plan)
    fig, axes = plt.subplots(len(picks), 2, figsize=(9.0, 4.4 * len(picks)), squeeze=False)
    for row, (k, name) in enumerate(picks):
        rep = plan.states[k]
        for j in range(2):
            centre, half = patch_window(plan, rep, j)
            scale = _patch_scale(plan, rep, j, half)
            st = rep.state
            idx = st.nodes_of(j)
            n_slip = int(np.sum(st.mode[idx] == 3))
            ks = st.segments_of(j)
            on_segments = f", {len(ks)} on segments" if len(ks) else ""
            n_slip += int(np.sum(st.seg_mode[ks] == 3))
            draw_state(axes[row, j], plan, rep, scale,
                       f"{name} (state {k + 1}/{len(plan.states)}), finger {j + 1}: {len(idx)} nodes{on_segments}, "
                       f"{n_slip} slipping\n{_phi(rep)}; arrows {1 / scale / MM:.3g} N per mm",
                       legend=True, zoom=(centre, half))
    fig.suptitle(f"{plan.scenario.name}: the contact patches", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def animation_patch(plan, path: Path, finger: int = 0, fps: int = 6, max_frames: int = 30) -> Path:
    """GIF of one fingertip's patch along the replay (fixed zoom around the patch at every state)."""
    reps = plan.states
    picks = np.unique(np.linspace(0, len(reps) - 1, min(max_frames, len(reps))).round().astype(int))
    windows = [patch_window(plan, reps[k], finger) for k in picks]
    lo = np.min([c - h for c, h in windows], axis=0)
    hi = np.max([c + h for c, h in windows], axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    scale = min(_patch_scale(plan, reps[k], finger, half) for k in picks
                if len(reps[k].state.nodes_of(finger)) + len(reps[k].state.segments_of(finger)))
    fig, ax = plt.subplots(figsize=(5.0, 5.0))
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=80):
        for k in picks:
            ax.clear()
            rep = reps[k]
            st = rep.state
            idx = st.nodes_of(finger)
            draw_state(ax, plan, rep, scale, f"finger {finger + 1}, state {k + 1}/{len(reps)}: {len(idx)} nodes, "
                       f"{int(np.sum(st.mode[idx] == 3))} slipping\n{_phi(rep)}", legend=True, zoom=(centre, half),
                       mesh=False)
            writer.grab_frame()
    plt.close(fig)
    return path


def write_figures(plan, out_dir) -> list[Path]:
    """Write the solid plan's figures into ``out_dir``: four PNGs and two GIFs (replay, patch)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if plan.space is None or not plan.states:
        return []
    return [figure_states(plan, out_dir / "solid_states.png"), figure_paths(plan, out_dir / "solid_paths.png"),
            figure_forces(plan, out_dir / "solid_forces.png"), figure_patch(plan, out_dir / "solid_patch.png"),
            animation_replay(plan, out_dir / "solid_replay.gif"), animation_patch(plan, out_dir / "solid_patch.gif")]


def show(scenario, space, out_dir: Path, magnify: float = 1.0) -> tuple[Path, dict]:
    """The solid at rest: mesh (displacement magnified), table contacts and forces, fingertips.

    ``space`` is the scenario's :class:`~fingerlift.solid.space.SolidSpace`. Returns the figure's
    path and the JSON summary of the resting state.
    """
    obj, rest, radius = space.obj, space.rest, space.model.radius
    nb = len(obj.boundary)
    P = obj.nodes + magnify * rest.displacement
    mm = MM
    size = float(np.ptp(obj.nodes, axis=0).max())
    fig, ax = plt.subplots(figsize=(6.5, 5.0))
    ax.triplot(P[:, 0] * mm, P[:, 1] * mm, obj.triangles, color="0.75", lw=0.4)
    ax.plot(*np.vstack([obj.nodes[:nb], obj.nodes[:1]]).T * mm, "--", color="0.5", lw=0.8, label="reference shape")
    ax.plot(*np.vstack([P[:nb], P[:1]]).T * mm, color="tab:blue", lw=1.5, label="resting shape")
    ax.axhline(0, color="k", lw=1.0)
    ax.fill_between(np.array([-1, 1]) * size * mm, 0, -0.04 * size * mm, color="0.85", zorder=0)
    scale = 0.2 * size / max(float(rest.table_forces.max()), 1e-300)
    for k, (i, f) in enumerate(zip(rest.table_nodes, rest.table_forces)):
        ax.annotate("", xy=(P[i] + [0, f * scale]) * mm, xytext=P[i] * mm,
                    arrowprops=dict(arrowstyle="-|>", color="tab:green", lw=1.3))
    ax.plot(*(P[rest.table_nodes] * mm).T, "s", color="tab:green", ms=4, label="table contacts")
    for j, c in enumerate(space.start.centres):
        ax.add_patch(Circle(c * mm, radius * mm, fc="0.92", ec="tab:red", lw=1.2, label="fingertip" if j == 0 else None))
    ax.plot(*(P[list(space.finger_nodes)] * mm).T, "o", color="k", ms=4, label="finger contact node")
    mag = "" if magnify == 1 else f", displacement x{magnify:g}"
    ax.set_title(f"{scenario.name} at rest (to scale{mag}); weight {obj.weight:.4g} N, "
                 f"{len(rest.table_nodes)} table nodes", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.25)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out_dir / "rest.png", dpi=130)
    plt.close(fig)
    disp = np.linalg.norm(rest.displacement, axis=1)
    summary = {
        "kind": "solid", "scenario": scenario.name, "nodes": int(obj.n), "boundary_nodes": nb,
        "triangles": int(len(obj.triangles)), "area": obj.area, "weight": obj.weight,
        "table_nodes": rest.table_nodes.tolist(), "table_forces": rest.table_forces.tolist(),
        "finger_nodes": list(space.finger_nodes), "finger_centres": space.start.centres.tolist(),
        "max_displacement": float(disp.max()), "max_displacement_node": int(disp.argmax()),
        "gravity_displacement": rest.displacement.tolist(),
    }
    return out_dir / "rest.png", summary
