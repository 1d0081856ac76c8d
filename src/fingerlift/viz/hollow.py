"""Figures of hollow-object plans (the paper's Figs. 3 and 4) and the replay animation.

Every ``figure_*`` function takes the library's result objects and writes a PNG (or GIF) file;
the matching ``make_*`` function builds and returns the matplotlib Figure without writing it
(for tests and notebooks). Nothing here computes mechanics. Lengths are drawn in millimetres,
forces in newtons.

Rules every figure keeps: a legend entry only for something drawn; limits fitted to everything
drawn; forces drawn to one scale per figure with a scale bar, and forces too small for that scale
drawn as unit-direction arrows in their own style with their own legend entry.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

from .common import CONE_COLOR, MM, closed, draw_cone, fit_limits, force_scale_bar

COLORS = {"reference": "0.65", "rest": "tab:blue", "shape": "tab:blue", "force": "tab:red",
          "direction": "m", "support": "tab:green", "cone": CONE_COLOR, "rrt": "0.55",
          "path": "tab:red", "straight": "tab:purple"}

#: Forces below this fraction of the weight are round-off (e.g. the fingers' force at rest): not drawn.
ZERO_FORCE = 1e-9
#: An arrow shorter than this fraction of the object's size cannot be seen: drawn as a direction instead.
TINY_ARROW = 0.03
#: Length of a unit-direction arrow, as a fraction of the object's size.
DIRECTION_LENGTH = 0.22


def _label_once(ax, label: str) -> str:
    """``label`` the first time it is used on ``ax``, otherwise a label the legend skips."""
    used = {a.get_label() for a in (*ax.lines, *ax.patches)}
    return "_nolegend_" if label in used else label


def _arrow(ax, p, vec, color, label, ls="-", lw=1.8):
    """An arrow from ``p`` along ``vec`` (m): a labelled line for the shaft and an arrow head on it."""
    a, b = p * MM, (p + vec) * MM
    ax.plot([a[0], b[0]], [a[1], b[1]], color=color, lw=lw, ls=ls, solid_capstyle="butt",
            label=_label_once(ax, label), zorder=4)
    ax.annotate("", xy=b, xytext=b - 0.05 * (b - a), zorder=4,
                arrowprops=dict(arrowstyle="-|>", color=color, lw=lw, shrinkA=0, shrinkB=0,
                                mutation_scale=14))


def draw_state(ax, sp_, shape, finger_forces, support_forces, normals, force_scale, title, reference=True,
               forces_as_directions=False):
    """One panel of the ring of C-space ``sp_``: deformed shape, finger forces with their cones,
    support forces, table.

    Forces (N) are drawn at ``force_scale`` (m/N). A finger force whose arrow would be shorter than
    :data:`TINY_ARROW` of the size, or every nonzero finger force if ``forces_as_directions``, is
    drawn as a dashed unit-direction arrow labelled as such; forces below :data:`ZERO_FORCE` times
    the weight are not drawn. Limits are left to the caller (:func:`~fingerlift.viz.common.fit_limits`).
    Returns the number of finger forces drawn as directions.
    """
    size = sp_.size
    if reference:
        ax.plot(*closed(sp_.nodes).T, color=COLORS["reference"], lw=0.8, ls="--", label="reference shape")
    ax.plot(*closed(shape).T, color=COLORS["shape"], lw=1.6, label="deformed shape", zorder=3)
    ax.axhline(0, color="k", lw=1.0)
    ax.axhspan(-1e6, 0, color="0.85", zorder=0)
    directions = 0
    for k, i in enumerate(sp_.fingers):
        p = shape[i]
        draw_cone(ax, p, normals[k], sp_.mu, sp_.kappa, 0.18 * size, label=(k == 0))
        f = finger_forces[k]
        nf = np.linalg.norm(f)
        if nf > (0.0 if forces_as_directions else ZERO_FORCE * sp_.weight):
            if forces_as_directions or nf * force_scale < TINY_ARROW * size:
                _arrow(ax, p, f / nf * DIRECTION_LENGTH * size, COLORS["direction"],
                       "finger force direction (too small to scale)", ls=(0, (4, 2)), lw=1.8)
                directions += 1
            else:
                _arrow(ax, p, f * force_scale, COLORS["force"], "finger force")
        ax.plot(*(p * MM), "o", color="k", ms=5, label="finger contact" if k == 0 else None, zorder=5)
    for k, i in enumerate(sp_.supports):
        p = shape[i]
        ax.plot(*(p * MM), "^", color=COLORS["support"], ms=7, label="support" if k == 0 else None, zorder=5)
        if support_forces[k] > ZERO_FORCE * sp_.weight:
            _arrow(ax, p, np.array([0.0, support_forces[k] * force_scale]), COLORS["support"], "support force",
                   lw=1.5)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(alpha=0.25)
    return directions


def _table_depth(sp_) -> tuple:
    """Extra bounds that keep a strip of the table (4 % of the size) in view."""
    return (0.0, 0.0, -0.04 * sp_.size * MM, 0.0)


def _scale_bar(ax, sp_, force_scale):
    force_scale_bar(ax, force_scale * MM, 0.15 * sp_.size * MM)


def _rest_normals(sp_):
    return sp_.n / np.linalg.norm(sp_.n, axis=1, keepdims=True)


def make_rest(sp_, magnify: float = 1.0):
    """Figure of the reference and resting shapes (Fig. 3a, b) of C-space ``sp_``, with supports, fingers and cones."""
    fig, ax = plt.subplots(figsize=(8.0, 5.5))
    shape = sp_.nodes + magnify * sp_.rest_displacement
    scale = 0.25 * sp_.size / max(sp_.J.max(), 1e-300)
    mag = "" if magnify == 1 else f", displacement x{magnify:g}"
    draw_state(ax, sp_, shape, np.zeros((2, 2)), sp_.J, _rest_normals(sp_), scale,
               f"At rest under gravity (to scale{mag}); weight {sp_.weight:.4g} N\n"
               f"no finger force at rest; support forces at {scale * MM:.3g} mm/N")
    fit_limits([ax], include=_table_depth(sp_))
    _scale_bar(ax, sp_, scale)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, framealpha=0.9)  # off the drawing
    fig.tight_layout()
    return fig


def _save(fig, path: Path, dpi: int) -> Path:
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def figure_rest(sp_, path: Path, magnify: float = 1.0) -> Path:
    """Write :func:`make_rest` to ``path`` (PNG)."""
    return _save(make_rest(sp_, magnify), path, 130)


def _fmt_psi(psi):
    return "(" + ", ".join(f"{v * MM:.2f}" for v in psi) + ") mm"


def _shared_legend(fig, axes, **kw):
    """One figure legend with every label drawn on any of ``axes`` (first occurrence wins)."""
    seen = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    return fig.legend(list(seen.values()), list(seen.keys()), **kw)


def _force_scale(plan) -> float:
    """m/N so that the largest finger force of the replay is drawn 0.25 of the object's size long."""
    fmax = max(np.linalg.norm(s.finger_forces, axis=1).max() for s in plan.replay.states)
    return 0.25 * plan.space.size / (fmax if fmax > 0 else 1.0)


def make_shapes(plan):
    """Figure of the shapes at start, each intermediate path vertex and the goal (Fig. 3b-d), and the
    straight squeeze (Fig. 3e), all at one force scale."""
    rep = plan.replay
    sp_ = plan.space
    verts = plan.path.path
    picks = []
    for k, v in enumerate(verts):
        st = min(rep.path_states, key=lambda s: np.linalg.norm(s.psi - v))
        picks.append((st, ("start" if k == 0 else "goal (lift-off)" if k == len(verts) - 1 else f"turn {k}")))
    scale = _force_scale(plan)
    n = len(picks) + 1
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5.0 * cols, 4.8 * rows + 0.6), squeeze=False,
                             layout="constrained")
    for ax, (st, label) in zip(axes.flat, picks):
        draw_state(ax, sp_, st.shape, st.finger_forces, st.support_forces, st.normals, scale,
                   f"{label}: $\\Psi$ = {_fmt_psi(st.psi)}\nwork {st.work * 1e3:.3f} mJ")
    ax = axes.flat[len(picks)]
    t = plan.straight.t_exit if plan.straight is not None and not plan.straight.valid else 1.0
    psi = t * plan.goal.psi
    shape = sp_.shape(psi)
    ff = sp_.finger_forces(psi)
    fmag = np.linalg.norm(ff, axis=1).max()
    if t > 0 and fmag * scale >= TINY_ARROW * sp_.size:
        note = ""
    else:  # the forces grow linearly from zero: draw their direction (that of the goal's at t = 0)
        ff = ff if t > 0 else sp_.finger_forces(plan.goal.psi)
        note = f"\n|f| = {fmag:.2g} N: finger forces as directions"
    a = sp_.normals(psi)
    verdict = "fails" if t < 1 else "succeeds"
    draw_state(ax, sp_, shape, ff, sp_.support_forces(psi), a / np.linalg.norm(a, axis=1, keepdims=True), scale,
               f"straight squeeze {verdict}" + (f" at t = {t:.2g}: forces leave their cones" if t < 1 else "")
               + note, forces_as_directions=bool(note))
    used = list(axes.flat)[:len(picks) + 1]
    for extra in list(axes.flat)[len(picks) + 1:]:
        extra.axis("off")
    fit_limits(used, include=_table_depth(sp_))
    for ax in used:
        _scale_bar(ax, sp_, scale)
    _shared_legend(fig, used, loc="outside lower center", ncol=5, fontsize=8)
    fig.suptitle(f"{plan.scenario.name}: planned path with {len(verts) - 2} turn(s) "
                 f"(forces drawn at {scale * MM:.3g} mm/N in every panel)", fontsize=11)
    return fig


def figure_shapes(plan, path: Path) -> Path:
    """Write :func:`make_shapes` to ``path`` (PNG)."""
    return _save(make_shapes(plan), path, 120)


def off_path_edges(tree: np.ndarray, parents: np.ndarray, path: np.ndarray, rtol: float = 1e-9) -> list:
    """Indices i of the tree edges (parents[i], i) that are not a segment of ``path``.

    ``tree`` (m, d) and ``path`` (k, d) are points in C-space; an edge counts as on the path when
    its two ends match two consecutive path vertices (either order) to ``rtol`` of the path's extent.
    """
    tol = rtol * max(float(np.abs(path).max()) if len(path) else 0.0, 1e-300)
    segs = [(a, b) for a, b in zip(path[:-1], path[1:])]
    out = []
    for i in range(1, len(tree)):
        p, q = tree[parents[i]], tree[i]
        on = any((np.abs(p - a).max() <= tol and np.abs(q - b).max() <= tol)
                 or (np.abs(p - b).max() <= tol and np.abs(q - a).max() <= tol) for a, b in segs)
        if not on:
            out.append(i)
    return out


def make_paths(plan):
    """Figure of the planned paths per finger in the plane (Fig. 4): (a) by RRT, (b) post-processed.

    The RRT tree is drawn (thin, grey, under the path) only where it leaves the path; when every
    tree edge is a path edge the panel title says so and the legend has no tree entry.
    """
    sp_ = plan.space
    base = sp_.finger_positions(np.zeros(4))
    fig, axes = plt.subplots(2, 2, figsize=(9, 8), squeeze=False)
    left_first = base[0, 0] < base[1, 0]
    tree = np.asarray(plan.path.tree)
    parents = np.asarray(plan.path.parents)
    off = off_path_edges(tree, parents, np.asarray(plan.path.rrt_path)) if len(tree) > 1 else []
    straight = np.linspace(0, 1, 2)[:, None] * plan.goal.psi
    for row, (pts, name) in enumerate(((plan.path.rrt_path, "(a) RRT"), (plan.path.path, "(b) post-processed"))):
        for k, side in enumerate(("left", "right") if left_first else ("first", "second")):
            ax = axes[row, k]
            title = f"{name}: {side} finger"
            if row == 0 and off:
                seg = np.full((3 * len(off), 2), np.nan)
                seg[0::3] = tree[parents[off]].reshape(-1, 2, 2)[:, k]
                seg[1::3] = tree[off].reshape(-1, 2, 2)[:, k]
                ax.plot(*(seg * MM).T, color=COLORS["rrt"], lw=0.7, zorder=1,
                        label=f"RRT tree off the path ({len(off)} of {len(tree) - 1} edges)")
            elif row == 0 and len(tree) > 1:
                title += f"\n(the RRT tree is the path: {len(tree)} nodes)"
            xy = pts.reshape(-1, 2, 2)[:, k] * MM
            ax.plot(*xy.T, "-o", color=COLORS["path"], ms=4, lw=1.8, label="path", zorder=3)
            sxy = straight.reshape(-1, 2, 2)[:, k] * MM
            ax.plot(*sxy.T, "--", color=COLORS["straight"], lw=1.2, label="straight squeeze", zorder=2)
            ax.plot(0, 0, "ks", ms=6, label="start", zorder=4)
            ax.plot(*xy[-1], "*", color="gold", mec="k", ms=13, label="goal", zorder=4)
            ax.set_title(title, fontsize=10)
            ax.set_xlabel(r"$\psi_x$ (mm)")
            ax.set_ylabel(r"$\psi_y$ (mm)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="best")
    fig.suptitle("Finger displacements from rest", fontsize=11)
    fig.tight_layout()
    return fig


def figure_paths(plan, path: Path) -> Path:
    """Write :func:`make_paths` to ``path`` (PNG)."""
    return _save(make_paths(plan), path, 120)


# Curves of the two fingers (supports) coincide for symmetric placements: the first is drawn wide
# and pale with round markers, the second narrow on top of it with crosses at other places, so
# both stay visible wherever they overlap.
_CURVE_STYLES = (dict(color="tab:blue", lw=3.6, alpha=0.55, marker="o", ms=5, zorder=2),
                 dict(color="tab:green", lw=1.4, alpha=1.0, marker="x", ms=6, zorder=3))


def _styled(ax, x, y, k, label, straight=False):
    st = dict(_CURVE_STYLES[k])
    n = len(x)
    every = max(n // 8, 1)
    st["markevery"] = (0, every) if k == 0 else (every // 2, every)
    if straight:
        st.update(ls=(0, (5, 2)) if k == 0 else (0, (1.5, 1.5)), lw=st["lw"] * 0.8, marker=None)
    ax.plot(x, y, label=label, **st)


def make_margins(plan):
    """Figure of the friction-angle margin and support forces along the planned path and the straight squeeze.

    States without finger force (rest) have no force direction, hence no margin: they are left out.
    """
    sp_ = plan.space
    rep = plan.replay
    states = rep.path_states
    # arc length in C-space as the abscissa (mm)
    s = np.concatenate([[0.0], np.cumsum([np.linalg.norm(b.psi - a.psi) for a, b in zip(states[:-1], states[1:])])]) * MM
    margins = np.degrees(np.array([st.margins for st in states]))
    forced = np.array([np.linalg.norm(st.finger_forces, axis=1) > ZERO_FORCE * sp_.weight for st in states])
    margins = np.where(forced, margins, np.nan)
    sup = np.array([st.support_forces for st in states])
    ts = np.linspace(0, 1, 200)
    spsi = ts[:, None] * plan.goal.psi
    smarg = np.degrees(sp_.cone_margin(spsi))
    smarg[0] = np.nan  # rest: no force, no margin
    ssup = sp_.support_forces(spsi)
    ss = ts * np.linalg.norm(plan.goal.psi) * MM
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=False)
    for k, name in enumerate(("finger 1", "finger 2")):
        _styled(a1, s, margins[:, k], k, f"planned, {name}")
    for k, name in enumerate(("finger 1", "finger 2")):
        _styled(a1, ss, smarg[:, k], k, f"straight, {name}", straight=True)
    a1.axhline(0, color="k", lw=0.8)
    a1.set_ylabel(r"cone margin $\arctan(\kappa\mu) - |\theta|$ (deg)")
    a1.set_title("Distance of each finger force from the edge of its narrowed cone (< 0: slips)", fontsize=10)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    for k in range(2):
        _styled(a2, s, sup[:, k], k, f"planned, support {k + 1}")
    for k in range(2):
        _styled(a2, ss, ssup[:, k], k, f"straight, support {k + 1}", straight=True)
    a2.axhline(0, color="k", lw=0.8)
    a2.set_xlabel(r"distance travelled in C-space $|\Delta\Psi|$ (mm)")
    a2.set_ylabel("support force (N)")
    a2.set_title("Table forces: lift-off where both reach zero", fontsize=10)
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    a1.set_xlabel(r"distance travelled in C-space $|\Delta\Psi|$ (mm)")
    fig.tight_layout()
    return fig


def figure_margins(plan, path: Path) -> Path:
    """Write :func:`make_margins` to ``path`` (PNG)."""
    return _save(make_margins(plan), path, 120)


def frame_title(state, weight: float) -> str:
    """Title of one replay frame: phase, work and the cone margin of each finger that pushes.

    A finger whose force is below :data:`ZERO_FORCE` times ``weight`` (N) has no force direction,
    hence no margin; a state where neither pushes (rest) shows none.
    """
    phase = "hanging" if state.phase == "hang" else f"segment {state.segment + 1}"
    pushing = np.linalg.norm(state.finger_forces, axis=1) > ZERO_FORCE * weight
    text = f"{phase}: work {state.work * 1e3:.3f} mJ"
    if not pushing.any():
        return text + ", no finger force"
    return text + ", margins " + ", ".join(f"{np.degrees(m):.1f}" if p else "-"
                                           for m, p in zip(state.margins, pushing)) + " deg"


def replay_limits(plan, force_scale: float | None = None) -> np.ndarray:
    """(xmin, xmax, ymin, ymax) in mm holding what every replay frame draws, padded by 6 %."""
    sp_ = plan.space
    scale = _force_scale(plan) if force_scale is None else force_scale
    fig, ax = plt.subplots()
    for st in plan.replay.states:  # every frame's artists on one axes, nothing rendered
        draw_state(ax, sp_, st.shape, st.finger_forces, st.support_forces, st.normals, scale, "")
    lim = fit_limits([ax], pad=0.0, include=_table_depth(sp_))
    plt.close(fig)
    m = 0.06 * max(lim[1] - lim[0], lim[3] - lim[2])
    return lim + np.array([-m, m, -m, m])


def draw_replay_frame(ax, plan, i: int, force_scale: float | None = None, limits=None):
    """Draw replay state ``i`` of ``plan`` on ``ax`` (cleared first).

    Forces are drawn at ``force_scale`` (m/N; default: that of every hollow figure of the plan),
    within ``limits`` (mm; default: fitted to this frame).
    """
    ax.clear()
    sp_ = plan.space
    scale = _force_scale(plan) if force_scale is None else force_scale
    st = plan.replay.states[i]
    draw_state(ax, sp_, st.shape, st.finger_forces, st.support_forces, st.normals, scale,
               frame_title(st, sp_.weight))
    if limits is None:
        fit_limits([ax], include=_table_depth(sp_))
    else:
        ax.set_xlim(*limits[:2])
        ax.set_ylim(*limits[2:])
    _scale_bar(ax, sp_, scale)
    ax.legend(loc="upper right", fontsize=6, framealpha=0.9)


def make_replay(plan, fps: int = 12):
    """(Figure, FuncAnimation) of the quasi-static replay, lift-off and hanging included.

    Every frame has the same limits (:func:`replay_limits`) and the same force scale.
    """
    scale = _force_scale(plan)
    lim = replay_limits(plan, scale)
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    anim = FuncAnimation(fig, lambda i: draw_replay_frame(ax, plan, i, scale, lim) or [],
                         frames=len(plan.replay.states), blit=False, interval=1000 / fps)
    return fig, anim


def animation_replay(plan, path: Path, fps: int = 12) -> Path:
    """Write the frames of :func:`make_replay` to ``path`` (GIF), rendering each frame once."""
    scale = _force_scale(plan)
    lim = replay_limits(plan, scale)
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, path, dpi=80):
        for i in range(len(plan.replay.states)):
            draw_replay_frame(ax, plan, i, scale, lim)
            writer.grab_frame()
    plt.close(fig)
    return path


def make_table(plan):
    """``[mechanics] table = "nodes"``: the table contact patch and its release.

    (a) The ring at rest, at the replayed state with the most nodes on the table and at the last
    one before lift-off, with the nodes on the table and their upward table forces (one scale,
    with a scale bar). (b) Along the
    replay: the table's total force over the weight and the number of nodes on the table.
    """
    rep, sp_, table = plan.replay, plan.space, plan.table
    path_states = [st for st in rep.states if st.phase == "path"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.0, 6.4))
    rest_shape = table.nodes + table.rest.displacement
    rest_forces = np.zeros(len(table.nodes))
    rest_forces[table.rest.table_nodes] = table.rest.table_forces
    floor = ZERO_FORCE * sp_.weight
    touching = [k for k, st in enumerate(path_states) if st.table_forces.max() > floor]
    count = np.array([int((st.table_forces > floor).sum()) for st in path_states])
    widest = int(np.argmax(count))
    last = touching[-1] if touching else 0
    fmax = max(rest_forces.max(), path_states[widest].table_forces.max(), 1e-30)
    scale = 0.15 * sp_.size / fmax  # m/N
    for shape, forces, color, fcolor, name in (
            (rest_shape, rest_forces, COLORS["rest"], COLORS["support"], "at rest"),
            (path_states[widest].shape, path_states[widest].table_forces, "tab:purple", "tab:olive",
             f"widest patch (state {widest})"),
            (path_states[last].shape, path_states[last].table_forces, "tab:brown", "tab:pink",
             f"last state on the table (state {last})")):
        ax.plot(*closed(shape).T, color=color, lw=1.4, label=name)
        on = np.flatnonzero(forces > ZERO_FORCE * sp_.weight)
        ax.plot(*(shape[on] * MM).T, "o", color=color, ms=4, label=f"nodes on the table, {name}")
        for i in on:
            _arrow(ax, shape[i], np.array([0.0, forces[i] * scale]), fcolor, f"table force, {name}", lw=1.2)
    lo = min(rest_shape[:, 1].min(), path_states[widest].shape[:, 1].min())
    ax.axhline(0.0, color="k", lw=1.0, label="table")
    ax.set_ylim((lo - 0.05 * sp_.size) * MM, (lo + 0.45 * sp_.size) * MM)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("(a) the table contact patch")
    force_scale_bar(ax, scale * MM, 0.15 * sp_.size * MM)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    k = np.arange(len(path_states))
    total = np.array([st.table_forces.sum() for st in path_states]) / sp_.weight
    bx.plot(k, total, color="tab:green", label="table force / weight")
    bx.set_xlabel("replayed state along the path")
    bx.set_ylabel("total table force / weight")
    bx.set_ylim(bottom=-0.05)
    cx = bx.twinx()
    cx.step(k, count, where="mid", color="tab:purple", label="nodes on the table")
    cx.set_ylabel("nodes on the table")
    cx.set_ylim(bottom=0)
    if touching and last + 1 < len(k):
        bx.axvline(last + 1, color="0.4", ls="--", label="lift-off (the last node leaves)")
    lines = bx.get_lines() + cx.get_lines()
    bx.legend(lines, [ln.get_label() for ln in lines], fontsize=8, loc="upper right")
    bx.set_title("(b) its release along the path")
    fig.tight_layout()
    return fig


def figure_table(plan, path: Path) -> Path:
    """Write :func:`make_table` to ``path`` (PNG)."""
    return _save(make_table(plan), path, 120)


def write_figures(plan, out_dir: Path) -> list[Path]:
    """All figures of a feasible hollow plan into ``out_dir`` (and ``table.png`` with
    ``[mechanics] table = "nodes"``)."""
    out_dir = Path(out_dir)
    files = [figure_rest(plan.space, out_dir / "rest.png")]
    if plan.feasible and plan.replay is not None:
        files += [figure_shapes(plan, out_dir / "shapes.png"), figure_paths(plan, out_dir / "paths.png"),
                  figure_margins(plan, out_dir / "margins.png"), animation_replay(plan, out_dir / "replay.gif")]
        if getattr(plan, "table", None) is not None and plan.replay.states[0].table_forces is not None:
            files.append(figure_table(plan, out_dir / "table.png"))
    return files


def show(scenario, space, out_dir: Path, magnify: float = 1.0) -> tuple[Path, dict]:
    """The ring at rest: :func:`figure_rest` and the JSON summary of the resting state.

    ``space`` is the scenario's :class:`~fingerlift.hollow.cspace.HollowCSpace`.
    """
    obj = scenario.build_object()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig = figure_rest(space, out_dir / "rest.png", magnify=magnify)
    disp = np.linalg.norm(space.rest_displacement, axis=1)
    summary = {
        "kind": "hollow", "scenario": scenario.name, "nodes": int(obj.n),
        "weight": space.weight, "length": obj.length,
        "supports": list(space.supports), "support_forces": space.J.tolist(),
        "fingers": list(space.fingers),
        "max_displacement": float(disp.max()), "max_displacement_node": int(disp.argmax()),
        "gravity_displacement": space.rest_displacement.tolist(),
    }
    return fig, summary
