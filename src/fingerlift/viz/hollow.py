"""Figures of hollow-object plans (the paper's Figs. 3 and 4) and the replay animation.

Every function takes the library's result objects and writes PNG (or GIF) files; nothing
here computes mechanics. Lengths are drawn in millimetres, forces in newtons.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

from .common import CONE_COLOR, MM, closed, draw_cone

COLORS = {"reference": "0.65", "rest": "tab:blue", "shape": "tab:blue", "force": "tab:red",
          "support": "tab:green", "cone": CONE_COLOR, "rrt": "0.5", "path": "tab:red", "straight": "tab:purple"}


def draw_state(ax, sp_, shape, finger_forces, support_forces, normals, force_scale, title, reference=True,
               forces_as_directions=False):
    """One panel of the ring of C-space ``sp_``: deformed shape, finger forces with their cones,
    support forces, table."""
    size = sp_.size
    if reference:
        ax.plot(*closed(sp_.nodes).T, color=COLORS["reference"], lw=0.8, ls="--", label="reference shape")
    ax.plot(*closed(shape).T, color=COLORS["shape"], lw=1.6, label="deformed shape")
    ax.axhline(0, color="k", lw=1.0)
    ax.fill_between(np.array([-1, 1]) * 0.75 * size * MM, 0, -0.04 * size * MM, color="0.85", zorder=0)
    for k, i in enumerate(sp_.fingers):
        p = shape[i]
        draw_cone(ax, p, normals[k], sp_.mu, sp_.kappa, 0.18 * size, label=(k == 0))
        f = finger_forces[k]
        nf = np.linalg.norm(f)
        if nf > (0.0 if forces_as_directions else 1e-6 * sp_.weight):  # no round-off arrows at rest
            vec = f / nf * 0.22 * size if forces_as_directions else f * force_scale
            ax.annotate("", xy=(p + vec) * MM, xytext=p * MM,
                        arrowprops=dict(arrowstyle="-|>", color=COLORS["force"], lw=1.8))
        ax.plot(*(p * MM), "o", color="k", ms=5, label="finger contact" if k == 0 else None)
    for k, i in enumerate(sp_.supports):
        p = shape[i]
        ax.plot(*(p * MM), "^", color=COLORS["support"], ms=7, label="support" if k == 0 else None)
        if support_forces[k] > 0 and not forces_as_directions:
            ax.annotate("", xy=(p + np.array([0, support_forces[k] * force_scale])) * MM, xytext=p * MM,
                        arrowprops=dict(arrowstyle="-|>", color=COLORS["support"], lw=1.5))
    ax.plot([], [], color=COLORS["force"], lw=1.8, label="finger force" + (" (direction)" if forces_as_directions else ""))
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_xlim(-0.75 * size * MM, 0.75 * size * MM)
    ax.set_ylim(-0.04 * size * MM, 1.05 * size * MM)
    ax.grid(alpha=0.25)


def _rest_normals(sp_):
    return sp_.n / np.linalg.norm(sp_.n, axis=1, keepdims=True)


def figure_rest(sp_, path: Path, magnify: float = 1.0) -> Path:
    """Reference and resting shapes (Fig. 3a, b) of C-space ``sp_``, with supports, fingers and cones."""
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    shape = sp_.nodes + magnify * sp_.rest_displacement
    scale = 0.25 * sp_.size / max(sp_.J.max(), 1e-300)
    mag = "" if magnify == 1 else f", displacement x{magnify:g}"
    draw_state(ax, sp_, shape, np.zeros((2, 2)), sp_.J, _rest_normals(sp_), scale,
               f"At rest under gravity (to scale{mag}); weight {sp_.weight:.4g} N")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _fmt_psi(psi):
    return "(" + ", ".join(f"{v * MM:.2f}" for v in psi) + ") mm"


def figure_shapes(plan, path: Path) -> Path:
    """Shapes at start, each intermediate path vertex and the goal (Fig. 3b-d), and the straight squeeze (Fig. 3e)."""
    rep = plan.replay
    sp_ = plan.space
    verts = plan.path.path
    picks = []
    for k, v in enumerate(verts):
        st = min(rep.path_states, key=lambda s: np.linalg.norm(s.psi - v))
        picks.append((st, ("start" if k == 0 else "goal (lift-off)" if k == len(verts) - 1 else f"turn {k}")))
    fmax = max(np.abs(s.finger_forces).max() for s in rep.states) or 1.0
    scale = 0.25 * sp_.size / fmax
    n = len(picks) + 1
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5.0 * cols, 4.6 * rows), squeeze=False)
    for ax, (st, label) in zip(axes.flat, picks):
        draw_state(ax, sp_, st.shape, st.finger_forces, st.support_forces, st.normals, scale,
                   f"{label}: $\\Psi$ = {_fmt_psi(st.psi)}\nwork {st.work * 1e3:.3f} mJ")
    ax = axes.flat[len(picks)]
    t = plan.straight.t_exit if plan.straight is not None and not plan.straight.valid else 1.0
    psi = t * plan.goal.psi
    shape = sp_.shape(psi)
    ff = sp_.finger_forces(psi) if t > 0 else sp_.finger_forces(plan.goal.psi)
    a = sp_.normals(psi)
    verdict = "fails" if t < 1 else "succeeds"
    draw_state(ax, sp_, shape, ff, sp_.support_forces(psi), a / np.linalg.norm(a, axis=1, keepdims=True), scale,
               f"straight squeeze {verdict}" + (f" at t = {t:.2g}:\nforces leave their cones" if t < 1 else ""),
               forces_as_directions=True)
    for extra in list(axes.flat)[len(picks) + 1:]:
        extra.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)
    fig.suptitle(f"{plan.scenario.name}: planned path with {len(verts) - 2} turn(s) "
                 f"(forces drawn at {scale * MM:.3g} mm/N)", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def figure_paths(plan, path: Path) -> Path:
    """Planned paths per finger in the plane (Fig. 4): (a) by RRT, (b) post-processed."""
    sp_ = plan.space
    base = sp_.finger_positions(np.zeros(4))
    fig, axes = plt.subplots(2, 2, figsize=(9, 8), squeeze=False)
    left_first = base[0, 0] < base[1, 0]
    tree = plan.path.tree
    parents = plan.path.parents
    straight = np.linspace(0, 1, 2)[:, None] * plan.goal.psi
    for row, (pts, name) in enumerate(((plan.path.rrt_path, "(a) RRT"), (plan.path.path, "(b) post-processed"))):
        for k, side in enumerate(("left", "right") if left_first else ("first", "second")):
            ax = axes[row, k]
            if row == 0 and len(tree) > 1:
                for i in range(1, len(tree)):
                    seg = np.array([tree[parents[i]], tree[i]]).reshape(2, 2, 2)[:, k]
                    ax.plot(*(seg * MM).T, color="0.8", lw=0.6, label="RRT tree" if i == 1 else None)
            xy = pts.reshape(-1, 2, 2)[:, k] * MM
            ax.plot(*xy.T, "-o", color=COLORS["path"], ms=4, lw=1.8, label="path")
            sxy = straight.reshape(-1, 2, 2)[:, k] * MM
            ax.plot(*sxy.T, "--", color=COLORS["straight"], lw=1.2, label="straight squeeze")
            ax.plot(0, 0, "ks", ms=6, label="start")
            ax.plot(*xy[-1], "*", color="gold", mec="k", ms=13, label="goal")
            ax.set_title(f"{name}: {side} finger", fontsize=10)
            ax.set_xlabel(r"$\psi_x$ (mm)")
            ax.set_ylabel(r"$\psi_y$ (mm)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="best")
    fig.suptitle("Finger displacements from rest", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def figure_margins(plan, path: Path) -> Path:
    """Friction-angle margin and support forces along the planned path and the straight squeeze."""
    sp_ = plan.space
    rep = plan.replay
    states = rep.path_states
    # arc length in C-space as the abscissa (mm)
    s = np.concatenate([[0.0], np.cumsum([np.linalg.norm(b.psi - a.psi) for a, b in zip(states[:-1], states[1:])])]) * MM
    margins = np.degrees(np.array([st.margins for st in states]))
    sup = np.array([st.support_forces for st in states])
    ts = np.linspace(0, 1, 200)
    spsi = ts[:, None] * plan.goal.psi
    smarg = np.degrees(sp_.cone_margin(spsi))
    ssup = sp_.support_forces(spsi)
    ss = ts * np.linalg.norm(plan.goal.psi) * MM
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=False)
    colors = ("tab:blue", "tab:green")
    for k, name in enumerate(("finger 1", "finger 2")):
        a1.plot(s[1:], margins[1:, k], lw=1.8, color=colors[k], label=f"planned, {name}")
        a1.plot(ss[1:], smarg[1:, k], "--", lw=1.2, color=colors[k], label=f"straight, {name}")
    a1.axhline(0, color="k", lw=0.8)
    a1.set_ylabel(r"cone margin $\arctan(\kappa\mu) - |\theta|$ (deg)")
    a1.set_title("Distance of each finger force from the edge of its narrowed cone (< 0: slips)", fontsize=10)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    for k in range(2):
        a2.plot(s, sup[:, k], lw=1.8, color=colors[k], label=f"planned, support {k + 1}")
        a2.plot(ss, ssup[:, k], "--", lw=1.2, color=colors[k], label=f"straight, support {k + 1}")
    a2.axhline(0, color="k", lw=0.8)
    a2.set_xlabel(r"distance travelled in C-space $|\Delta\Psi|$ (mm)")
    a2.set_ylabel("support force (N)")
    a2.set_title("Table forces: lift-off where both reach zero", fontsize=10)
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def animation_replay(plan, path: Path, fps: int = 12) -> Path:
    """GIF of the quasi-static replay, lift-off and hanging included."""
    rep = plan.replay
    sp_ = plan.space
    fmax = max(np.abs(s.finger_forces).max() for s in rep.states) or 1.0
    scale = 0.25 * sp_.size / fmax
    fig, ax = plt.subplots(figsize=(5.5, 5.0))

    def frame(i):
        ax.clear()
        st = rep.states[i]
        phase = "hanging" if st.phase == "hang" else f"segment {st.segment + 1}"
        draw_state(ax, sp_, st.shape, st.finger_forces, st.support_forces, st.normals, scale,
                   f"{phase}: work {st.work * 1e3:.3f} mJ, margins "
                   + ", ".join(f"{np.degrees(m):.1f}" for m in st.margins) + " deg")
        ax.legend(loc="upper right", fontsize=6, framealpha=0.9)
        return []

    anim = FuncAnimation(fig, frame, frames=len(rep.states), blit=False)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return path


def write_figures(plan, out_dir: Path) -> list[Path]:
    """All figures of a feasible hollow plan into ``out_dir``."""
    out_dir = Path(out_dir)
    files = [figure_rest(plan.space, out_dir / "rest.png")]
    if plan.feasible and plan.replay is not None:
        files += [figure_shapes(plan, out_dir / "shapes.png"), figure_paths(plan, out_dir / "paths.png"),
                  figure_margins(plan, out_dir / "margins.png"), animation_replay(plan, out_dir / "replay.gif")]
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
