"""Writing results to an output directory: plan.json (atomically) and figures.

Input is validated before anything is written, so a bad scenario never touches earlier
results; JSON files are replaced atomically, so a killed run never leaves half a file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np


def dumps(data: dict) -> str:
    """The canonical text of a result: indented, key-sorted JSON."""
    return json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: Path, data: dict) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same directory, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(dumps(data))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def plan_and_write(scenario, out_dir: Path, seed=None, figures: bool = True, progress=None):
    """Plan ``scenario``, write ``out_dir/plan.json`` and (optionally) the figures.

    Returns the plan result (a :class:`~fingerlift.plan.HollowPlan` or a solid plan).
    """
    from .plan import plan

    result = plan(scenario, seed=seed, progress=progress)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "plan.json", result.to_json())
    if figures:
        if progress:
            progress("drawing figures")
        if scenario.kind == "solid":
            from .solid_figures import write_figures
        else:
            from .figures import write_figures
        write_figures(result, out_dir)
    return result


def show_scenario(scenario, out_dir: Path, magnify: float = 1.0) -> list[Path]:
    """Figure of the reference and resting shapes and a JSON summary of the resting state."""
    out_dir = Path(out_dir)
    if scenario.kind == "solid":
        return _show_solid(scenario, out_dir, magnify)
    from .cspace import HollowCSpace
    from .figures import figure_rest

    g = scenario.spec.grasp
    obj = scenario.build_object()
    space = HollowCSpace.build(obj, scenario.finger_nodes, scenario.support_nodes, g.mu, g.kappa)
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
    return [fig, write_json(out_dir / "summary.json", summary)]


def _show_solid(scenario, out_dir: Path, magnify: float) -> list[Path]:
    """The solid at rest: mesh (displacement magnified), table contacts and forces, fingertips."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from .solid_planning import SolidSpace

    space = SolidSpace.of(scenario)
    obj, rest, radius = space.obj, space.rest, space.model.radius
    nb = len(obj.boundary)
    P = obj.nodes + magnify * rest.displacement
    mm = 1e3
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
    return [out_dir / "rest.png", write_json(out_dir / "summary.json", summary)]
