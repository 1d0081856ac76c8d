"""The two commands' library side: export a plan folder to an engine, replay it there.

Both write into an output folder of their own (:class:`~fingerlift.output.RunFolder`), by
default ``PLAN_DIR/<engine>-export`` and ``PLAN_DIR/<engine>-replay-<motion>``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..output import RunFolder, write_json
from .scene import ENGINE_COARSENING, require, scene_from_plan
from .timeline import Timing

ENGINES = ("mujoco", "drake")


def _backend(engine: str):
    if engine not in ENGINES:
        raise InputError(f"must be one of {', '.join(ENGINES)} (got {engine!r})", key="--engine")
    require(engine)
    if engine == "mujoco":
        from . import mujoco as backend
    else:
        from . import drake as backend
    return backend


def default_out(plan_dir, name: str) -> Path:
    """``PLAN_DIR/name`` (or beside plan.json when a file is given)."""
    p = Path(plan_dir)
    return (p if p.is_dir() else p.parent) / name


def export_plan(plan_dir, engine: str, out=None, motion: str = "path", timing: Timing = Timing(),
                settings=None, scenario_file=None) -> list[Path]:
    """Write the plan's scene in ``engine``'s format into ``out``; returns the files (final paths)."""
    backend = _backend(engine)
    out = default_out(plan_dir, f"{engine}-export") if out is None else out
    settings = backend.default_settings() if settings is None else settings
    with RunFolder(out, f"export --to {engine}") as run:
        scene = scene_from_plan(plan_dir, motion=motion, scenario_file=scenario_file)
        files = backend.export(scene, run.path, settings, timing)
        files.append(write_json(run.path / "scene.json", scene_summary(scene, engine, settings, timing)))
        run.commit()
    return [run.final(f) for f in files]


def scene_summary(scene, engine: str, settings, timing: Timing) -> dict:
    """What an export holds: bodies, masses, the trajectory's length, material and settings."""
    return {"engine": engine, "scenario": scene.name, "kind": scene.kind, "motion": scene.motion,
            "mass": scene.mass, "weight": scene.weight, "mu": scene.mu, "young": scene.young,
            "poisson": scene.poisson, "density": scene.density, "depth": scene.depth,
            "finger_radius": scene.finger_radius, "gravity": scene.gravity.tolist(),
            "waypoints": scene.waypoints.tolist(), "path_length": scene.path_length,
            "mesh": None if scene.mesh is None else {"nodes": len(scene.mesh.nodes), "tetrahedra": len(scene.mesh.elements)},
            "ring_segments": None if scene.ring is None else len(scene.ring.centre),
            "timing": dataclasses.asdict(timing), "settings": dataclasses.asdict(settings)}


def replay_plan(plan_dir, engine: str, out=None, motion: str = "path", timing: Timing = Timing(),
                settings=None, scenario_file=None, progress=None, figure: bool = True,
                coarsening: float = ENGINE_COARSENING) -> tuple[dict, list[Path]]:
    """Replay the plan's motion in ``engine``; write comparison.json, record.npz and comparison.png.

    ``coarsening``: a solid's engine mesh (:func:`~fingerlift.engines.scene.scene_from_plan`).

    Returns
    -------
    (comparison dict, files written at their final place)
    """
    from .compare import comparison, figure as draw
    from .predict import predict

    backend = _backend(engine)
    out = default_out(plan_dir, f"{engine}-replay-{motion}") if out is None else out
    settings = backend.default_settings() if settings is None else settings
    with RunFolder(out, f"engine-replay --engine {engine}") as run:
        scene = scene_from_plan(plan_dir, motion=motion, scenario_file=scenario_file, coarsening=coarsening)
        if progress:
            progress(f"{engine}: replaying {scene.name} ({scene.motion}), {sum(timing.durations(scene.path_length).values()):.2f} s simulated")
        t0, c0 = time.perf_counter(), time.process_time()
        rec = backend.replay(scene, settings, timing, progress=progress).arrays()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if progress:
            progress("predicting with fingerlift's own models")
        pred = predict(scene)
        data = comparison(scene, rec, pred, timing, dataclasses.asdict(settings), engine, wall)
        data["cpu_seconds"] = cpu  # the replay's processor time: its wall time on a core of its own
        files = [write_json(run.path / "comparison.json", data)]
        np.savez_compressed(run.path / "record.npz", **rec)
        files.append(run.path / "record.npz")
        if figure:
            files.append(draw(scene, rec, pred, run.path / "comparison.png", engine))
        run.commit()
    return data, [run.final(f) for f in files]
