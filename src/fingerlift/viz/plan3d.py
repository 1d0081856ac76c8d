"""Figures of a 3-D plan (:class:`~fingerlift.solid3d.plan.Plan3D`), drawn offscreen (Agg).

* ``shapes3d.png``: the object at rest and at the goal in three projections (front x-y, side
  z-y, top x-z), the fingertips, the contact points (sticking and slipping), and at the goal each
  finger's aggregate force with its cone narrowed by kappa about the patch normal;
* ``paths3d.png``: the fingertip centres' paths in the same three projections (the planner's
  path and the post-processed one) and the path in the planner's coordinates (s, l, r);
* ``margins3d.png``: along the replayed path, each finger's cone use |F_t| / (kappa mu F_n)
  (1 is the narrowed cone's edge), the table force and the fingers' work.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import MM  # (selects the Agg backend)

import matplotlib.pyplot as plt  # noqa: E402

#: (name, model axes (horizontal, vertical)) of the three projections
VIEWS = (("front (x-y)", (0, 1)), ("side (z-y)", (2, 1)), ("top (x-z)", (0, 2)))
AXIS = "xyz"
COLOURS = ("tab:blue", "tab:orange")


def _outline(ax, P, tri, ij, **style):
    """The surface triangles' edges projected on the axes ``ij`` (mm)."""
    i, j = ij
    E = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    E = np.unique(E, axis=0)
    segs = np.stack([P[E[:, 0]][:, [i, j]], P[E[:, 1]][:, [i, j]]], axis=1) * MM
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(segs, **style))


def _circle(ax, c, r, **style):
    t = np.linspace(0, 2 * np.pi, 60)
    ax.plot((c[0] + r * np.cos(t)) * MM, (c[1] + r * np.sin(t)) * MM, **style)


def _cone(ax, base, N, F, half, length, ij, colour):
    """The aggregate force F at ``base`` and its narrowed cone (half-angle ``half``) about N,
    projected on the plane of ``ij``: the cone's two edges in the plane through N and F."""
    i, j = ij
    e = F - (F @ N) * N
    e = e / np.linalg.norm(e) if np.linalg.norm(e) > 1e-12 * max(np.linalg.norm(F), 1e-300) else np.cross(N, np.eye(3)[2 - j])
    for sgn in (-1, 1):
        edge = np.cos(half) * N + sgn * np.sin(half) * e
        tip = base - length * edge  # the force on the object pushes along +N (into it)
        ax.plot([base[i] * MM, tip[i] * MM], [base[j] * MM, tip[j] * MM], color=colour, lw=0.8, ls="--")
    f = F / np.linalg.norm(F) * length
    ax.annotate("", xy=(base[i] * MM, base[j] * MM), xytext=((base[i] - f[i]) * MM, (base[j] - f[j]) * MM),
                arrowprops=dict(arrowstyle="->", color=colour, lw=1.4))


def write_figures(plan, out_dir: Path) -> list[Path]:
    """Draw the plan's figures into ``out_dir``; returns the files written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if plan.space is None:
        return []
    files = [_shapes(plan, out_dir / "shapes3d.png")]
    if len(plan.path):
        files.append(_paths(plan, out_dir / "paths3d.png"))
    if len(plan.states) > 1:
        files.append(_margins(plan, out_dir / "margins3d.png"))
    return files


def _patch_normal(space, st, j):
    k = np.flatnonzero(st.finger == j)
    x = st.points(space.model)[k]
    q = space.model.tips[j].offset(x, st.centres[j])
    n = q / np.linalg.norm(q, axis=1, keepdims=True)
    fn = np.einsum("ki,ki->k", st.force[k], n)
    N = (fn[:, None] * n).sum(axis=0)
    return x, N / np.linalg.norm(N)


def _shapes(plan, path: Path) -> Path:
    from ..solid3d.contact import SLIP

    space = plan.space
    obj, X, tri = space.obj, space.model.comp.nodes, space.model.comp.surface
    R = space.model.tips[0].radius
    rows = [("at rest, fingertips touching", space.start)]
    if plan.feasible:
        rows.append((f"at the goal (lifted), work {plan.work * 1e3:.3g} mJ", plan.states[-1].node.state))
    fig, axes = plt.subplots(len(rows), 3, figsize=(13, 4.2 * len(rows)), squeeze=False)
    half = np.arctan(space.kappa * space.model.mu)
    lo, hi = X.min(axis=0) - 1.6 * R, X.max(axis=0) + 1.6 * R
    lo[1] = min(lo[1], -0.1 * space.model.size)
    for r, (title, st) in enumerate(rows):
        P = X + st.u
        for c, (name, ij) in enumerate(VIEWS):
            ax = axes[r, c]
            i, j = ij
            _outline(ax, P, tri, ij, colors="0.55", linewidths=0.3)
            if j == 1:
                ax.axhline(0.0, color="k", lw=1.0, label="table")
            pts = st.points(space.model)
            fm = st.finger >= 0
            slip = fm & (st.mode == SLIP)
            ax.scatter(pts[fm & ~slip, i] * MM, pts[fm & ~slip, j] * MM, s=8, color="tab:green", label="sticking", zorder=3)
            if slip.any():
                ax.scatter(pts[slip, i] * MM, pts[slip, j] * MM, s=8, color="tab:red", label="slipping", zorder=3)
            tb = st.finger < 0
            if tb.any():
                ax.scatter(pts[tb, i] * MM, pts[tb, j] * MM, s=5, color="k", marker="s", label="table contacts", zorder=3)
            for f in range(2):
                _circle(ax, st.centres[f, [i, j]], R, color=COLOURS[f], lw=1.2, label=f"fingertip {f + 1}")
                if r > 0 and np.any(st.finger == f):
                    x, N = _patch_normal(space, st, f)
                    F = st.finger_force(f)
                    _cone(ax, x.mean(axis=0), N, F, half, 1.2 * R, ij, COLOURS[f])
            if r > 0 and c == 0:
                ax.plot([], [], color="0.3", ls="--", lw=0.8, label="cone narrowed by kappa")
                ax.plot([], [], color="0.3", lw=1.4, label="finger force (direction)")
            ax.set_xlim(lo[i] * MM, hi[i] * MM)
            ax.set_ylim(lo[j] * MM, hi[j] * MM)
            ax.set_aspect("equal")
            ax.set_xlabel(f"{AXIS[i]} (mm)")
            ax.set_ylabel(f"{AXIS[j]} (mm)")
            ax.set_title(f"{name}: {title}", fontsize=9)
            ax.grid(alpha=0.2)
            if c == 0:
                ax.legend(fontsize=6, loc="lower left")
    fig.suptitle(f"{plan.scenario.name}: {obj.nodes.shape[0]} nodes, weight {space.model.weight:.4g} N", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _paths(plan, path: Path) -> Path:
    space = plan.space
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.0))
    for label, ph, style in (("planner's path", plan.rrt_path, dict(ls=":", lw=1.0, marker=".")),
                             ("post-processed path", plan.path, dict(ls="-", lw=1.6, marker="o", ms=3))):
        if not len(ph):
            continue
        cen = space.c0[None] + space.psi(ph).reshape(-1, 2, 3)
        for c, (name, (i, j)) in enumerate(VIEWS):
            for f in range(2):
                d = (cen[:, f] - space.c0[f]) * MM
                axes[c].plot(d[:, i], d[:, j], color=COLOURS[f], label=f"finger {f + 1}, {label}", **style)
        axes[3].plot(ph[:, 0] * MM, ph[:, 1] * MM, color="k" if "post" in label else "0.5", label=label, **style)
    for c, (name, (i, j)) in enumerate(VIEWS):
        axes[c].set_xlabel(f"{AXIS[i]} displacement (mm)")
        axes[c].set_ylabel(f"{AXIS[j]} displacement (mm)")
        axes[c].set_title(f"fingertip centres, {name}", fontsize=9)
        axes[c].grid(alpha=0.3)
    axes[0].legend(fontsize=6)
    tilt = float(np.abs(plan.path[:, 2]).max()) * MM if len(plan.path) else 0.0
    axes[3].set_xlabel("squeeze s (mm)")
    axes[3].set_ylabel("lift l (mm)")
    axes[3].set_title(f"planner coordinates (largest tilt |r| {tilt:.3g} mm)", fontsize=9)
    axes[3].grid(alpha=0.3)
    axes[3].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _margins(plan, path: Path) -> Path:
    space = plan.space
    psi = np.array([space.psi(r.phi) for r in plan.states])
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(psi, axis=0), axis=1))] * MM
    ratio = np.array([space.cone_ratio(r.node.state) for r in plan.states])
    table = np.array([float(r.node.state.force[r.node.state.finger < 0, 1].sum()) for r in plan.states])
    work = np.array([r.node.work for r in plan.states]) * 1e3
    vert = np.array([r.vertex for r in plan.states])
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    for f in range(2):
        axes[0].plot(arc, ratio[:, f], color=COLOURS[f], marker=".", label=f"finger {f + 1}")
    axes[0].axhline(1.0, color="k", ls="--", lw=0.8, label="edge of the cone narrowed by kappa")
    axes[0].set_ylabel("|F_t| / (kappa mu F_n)")
    axes[0].set_title("cone use of each finger's aggregate force", fontsize=9)
    axes[1].plot(arc, table, color="k", marker=".")
    axes[1].axhline(space.model.weight, color="0.5", ls=":", label=f"weight {space.model.weight:.3g} N")
    axes[1].set_ylabel("table force (N)")
    axes[1].set_title("table force", fontsize=9)
    axes[2].plot(arc, work, color="tab:purple", marker=".")
    axes[2].set_ylabel("work of the fingers (mJ)")
    axes[2].set_title("work", fontsize=9)
    for ax in axes:
        for a in arc[vert][1:-1]:
            ax.axvline(a, color="0.8", lw=0.8)
        ax.set_xlabel("path length of psi (mm)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
