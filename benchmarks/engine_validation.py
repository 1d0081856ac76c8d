"""Validation of fingerlift's plans in physics engines: every number of docs/engines.md.

For the hollow and solid examples and the paper's ellipse, plans each (``fingerlift plan``),
then replays in MuJoCo (``fingerlift engine-replay``'s library side) the planned path and the
straight squeeze to the goal, and prints one table row per replay: lifted and held, the engine's
lift-off and slip onset against fingerlift's lift-off and cone exits (linear and exact models),
the peak finger force against ours, the largest force difference along the motion, and the
replay's wall time.

    python benchmarks/engine_validation.py                   # the validation table (about 10 min on 2 cores)
    python benchmarks/engine_validation.py --settings        # MuJoCo settings that matter, on the paper's plan and the solid
    python benchmarks/engine_validation.py --speeds          # quasi-static check: the same replays at half the speed
    python benchmarks/engine_validation.py --json FILE       # also write every result
    python benchmarks/engine_validation.py --work DIR --reuse   # the tables again from the replays stored in DIR
    python benchmarks/engine_validation.py --engine drake --only ellipse_solid   # the same rows in Drake
    python benchmarks/engine_validation.py --engine drake --settings --only ellipse_solid   # Drake's time step, material

Run from the repository root with ``PYTHONPATH=src``. Default motion speed 5 mm/s in the plan's
coordinates, 0.5 s of settling, 5 mm of extra lift, 1 s of hold.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

import fingerlift as fl  # noqa: E402
from fingerlift.engines import mujoco as M  # noqa: E402
from fingerlift.engines.run import replay_plan  # noqa: E402
from fingerlift.engines.timeline import Timing  # noqa: E402
from fingerlift.output import plan_and_write  # noqa: E402

EXAMPLES = ("ellipse_hollow", "ellipse_solid", "paper_fig3")


def plans(where: Path) -> dict:
    out = {}
    for name in EXAMPLES:
        d = where / name
        if not (d / "plan.json").exists():
            plan_and_write(fl.load_scenario(ROOT / "examples" / f"{name}.toml"), d, figures=False)
        out[name] = d
    return out


def fmt(x, spec=".3f"):
    if x is None:
        return "none"
    if isinstance(x, list):
        return ", ".join(fmt(v, spec) for v in x)
    return format(x, spec)


def row(name, data) -> str:
    e, p = data["engine_result"], data["prediction"]
    lin, ex = p.get("linear", {}), p.get("exact", {})
    cone = f"{fmt(lin.get('cone_exit'))} / {fmt(ex.get('cone_exit')) if ex else '-'}"
    if lin.get("slide_onset"):  # a solid's straight squeeze: where our contacts start to slide
        cone += f" (slide {fmt(lin['slide_onset'])}, simulated to {fmt(lin.get('valid_to'))})"
    narrow = f"{fmt(lin.get('narrow_cone_exit'))} / {fmt(ex.get('narrow_cone_exit')) if ex else '-'}"
    lift = f"{fmt(lin.get('lift_off'))} / {fmt(ex.get('lift_off')) if ex else '-'}"
    peak = f"{fmt(e['peak_force'], '.3f')} / {fmt(lin.get('peak_force'))} / {fmt(ex.get('peak_force')) if ex else '-'}"
    diff = f"{fmt(lin.get('force_difference_max'))} / {fmt(ex.get('force_difference_max')) if ex else '-'}"
    return (f"| {name} | {data['motion']} | {'yes' if e['lifted_and_held'] else 'no'} | {fmt(e['lift_off'])} | {lift} | "
            f"{fmt(e['slip_onset'])}{onset(e)} | {cone} | {narrow} | {peak} | {diff} | {data['weight']:.4f} | "
            f"{1e3 * e['end']['sink_during_hold']:.2f} | {wall(data)} |")


def onset(e) -> str:
    """Where the engine's fingertips first press at the cone (friction use >= CONE_USE), if ever."""
    cone = e.get("cone_onset")
    return "" if not cone or all(x is None for x in cone) else f" (at the cone from {fmt(cone)})"


def wall(data) -> str:
    """The replay's wall time, and its processor time where recorded (s)."""
    cpu = data.get("cpu_seconds")
    return f"{data['wall_seconds']:.0f}" + ("" if cpu is None else f" ({cpu:.0f})")


HEADER = ("| example | motion | lifted and held | engine lift-off | our lift-off (linear / exact) | engine slip onset "
          "(finger 1, 2) | our mu-cone exit (linear / exact) | narrowed-cone exit (linear / exact) | peak |f| (N): "
          "engine / linear / exact | largest |f| difference (N): linear / exact | weight (N) | sink in hold (mm) | "
          "wall (processor) (s) |\n|" + "---|" * 13)


def replay(plan_dir, motion, out, settings=None, timing=Timing()):
    if REUSE and (Path(out) / "record.npz").exists():
        return resummarize(plan_dir, motion, Path(out))
    data, _ = replay_plan(plan_dir, ENGINE, out, motion, timing, settings, figure=True, coarsening=COARSENING)
    data["coarsening"] = COARSENING
    return data


#: the engine replaying (--engine)
ENGINE = "mujoco"
#: a solid's engine mesh: interior triangles up to this many times the scenario's (--coarsening)
COARSENING = 10.0


#: --reuse: summarize the records a previous run left in the work folder instead of replaying
REUSE = False


def resummarize(plan_dir, motion, out: Path) -> dict:
    """The comparison of a stored replay (record.npz, comparison.json's timing, settings and wall
    time) recomputed with the current thresholds and our current prediction."""
    from fingerlift.engines.compare import comparison, figure
    from fingerlift.engines.predict import predict
    from fingerlift.engines.scene import scene_from_plan

    old = json.loads((out / "comparison.json").read_text())
    rec = dict(np.load(out / "record.npz"))
    scene = scene_from_plan(plan_dir, motion=motion, coarsening=COARSENING)
    timing = Timing(**old["timing"])
    pred = predict(scene)
    data = comparison(scene, rec, pred, timing, old["settings"], old["engine"], old["wall_seconds"])
    if "cpu_seconds" in old:
        data["cpu_seconds"] = old["cpu_seconds"]
    (out / "comparison.json").write_text(json.dumps(data, indent=1, sort_keys=True, default=float))
    figure(scene, rec, pred, out / "comparison.png", old["engine"])
    return data


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--engine", choices=("mujoco", "drake"), default="mujoco", help="the engine (default mujoco)")
    ap.add_argument("--settings", action="store_true", help="MuJoCo's cone, impratio, noslip and time step; "
                    "Drake's time step and material model")
    ap.add_argument("--speeds", action="store_true", help="the quasi-static check at half the speed")
    ap.add_argument("--only", nargs="*", default=None, help="examples to run (default all)")
    ap.add_argument("--motions", nargs="*", default=["path", "straight"], help="motions to run (default both)")
    ap.add_argument("--variants", nargs="*", default=None,
                    help="--settings: the variants to run (default all): MuJoCo pyramidal impratio1 noslip impratio100 "
                    "timestep1ms; Drake dt0.5ms dt2ms linear neohookean")
    ap.add_argument("--coarsening", type=float, default=10.0, help="a solid's engine mesh: its interior triangles up "
                    "to this many times the scenario's largest (default 10; 1: the planner's own mesh)")
    ap.add_argument("--work", type=Path, default=None, help="folder for the plans and replays (default: a temporary one)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--reuse", action="store_true", help="summarize the replays a previous run left in --work "
                    "(record.npz) again instead of replaying them")
    args = ap.parse_args(argv)
    global REUSE, ENGINE, COARSENING
    REUSE, ENGINE, COARSENING = args.reuse, args.engine, args.coarsening
    tag = "" if ENGINE == "mujoco" else f"{ENGINE}-"  # replay folders: <engine>-<example>-<motion>
    if COARSENING != 10.0:
        tag += f"coarsening{COARSENING:g}-"
    work = args.work or Path(tempfile.mkdtemp(prefix="engine-validation-"))
    dirs = plans(work)
    names = args.only or list(EXAMPLES)
    results = {}
    if not (args.settings or args.speeds):
        print(HEADER)
        for name in names:
            for motion in args.motions:
                data = replay(dirs[name], motion, work / f"{tag}{name}-{motion}")
                results[f"{name}/{motion}"] = data
                print(row(name, data), flush=True)
    if args.speeds:
        print("| example | motion | speed (mm/s) | slip onset | lift-off | held | largest change of |f| at the same "
              "fraction, of the weight | wall (s) |\n|---|---|---|---|---|---|---|---|")
        for name in names:
            for motion in args.motions:
                runs = []
                for speed in (0.005, 0.0025):
                    out = work / f"{tag}{name}-{motion}-speed{speed}"
                    data = replay(dirs[name], motion, out, timing=Timing(speed=speed))
                    rec = np.load(out / "record.npz")
                    runs.append((speed, data, rec))
                from fingerlift.engines.compare import forces_at

                grid = np.linspace(0.02, 0.98, 49)
                fa = forces_at({k: runs[0][2][k] for k in runs[0][2].files}, grid)
                fb = forces_at({k: runs[1][2][k] for k in runs[1][2].files}, grid)
                change = float(np.abs(fa - fb).max() / runs[0][1]["weight"])
                for speed, data, _ in runs:
                    e = data["engine_result"]
                    print(f"| {name} | {motion} | {1e3 * speed:g} | {fmt(e['slip_onset'])} | {fmt(e['lift_off'])} | "
                          f"{'yes' if e['lifted_and_held'] else 'no'} | {change:.3f} | {wall(data)} |", flush=True)
                results[f"{name}/{motion}/speeds"] = {"change_over_weight": change,
                                                      "runs": [r[1] for r in runs]}
    if args.settings:
        variants = {"default": ("default (elliptic, impratio 10, no noslip, 0.25 ms ring / 1 ms solid)", {}),
                    "pyramidal": ("pyramidal cone", {"cone": "pyramidal"}),
                    "impratio1": ("impratio 1", {"impratio": 1.0}),
                    "noslip": ("noslip 20 iterations", {"noslip_iterations": 20}),
                    "impratio100": ("impratio 100", {"impratio": 100.0}),
                    "timestep1ms": ("time step 1 ms (ring)", {"timestep": 1e-3})}
        if ENGINE == "drake":
            from fingerlift.engines import drake as backend

            variants = {"default": ("default (1 ms, corotated)", {}),
                        "dt0.5ms": ("time step 0.5 ms", {"time_step": 5e-4}),
                        "dt2ms": ("time step 2 ms", {"time_step": 2e-3}),
                        "linear": ("linear material", {"material": "linear"}),
                        "neohookean": ("neo-Hookean material", {"material": "neohookean"})}
        else:
            backend = M
        chosen = args.variants or list(variants)
        variants = dict(variants[v] for v in chosen)
        print("| example | motion | settings | held | slip onset | lift-off | peak |f| (N) | sink in hold (mm) | "
              "largest |f| difference to exact (N) | wall (s) |\n|---|---|---|---|---|---|---|---|---|---|")
        for name, motion in (("paper_fig3", "path"), ("ellipse_solid", "path")):
            if args.only and name not in args.only:
                continue
            for label, change in variants.items():
                if name == "ellipse_solid" and "ring" in label:
                    continue
                st = dataclasses.replace(backend.default_settings(), **change)
                folder = f"{tag}{name}-{motion}-{'-'.join(f'{k}{v}' for k, v in sorted(change.items())) or 'default'}"
                if ENGINE == "mujoco":  # the folder names of the MuJoCo runs so far
                    folder = f"{name}-{motion}-{'-'.join(sorted(change)) or 'default'}"
                try:
                    data = replay(dirs[name], motion, work / folder, st)
                except (M.EngineDiverged, ValueError) as exc:  # ValueError: MuJoCo refuses the combination
                    print(f"| {name} | {motion} | {label} | {'diverged' if isinstance(exc, M.EngineDiverged) else 'refused'}: "
                          f"{exc} | | | | | | |", flush=True)
                    continue
                e = data["engine_result"]
                ref = data["prediction"].get("exact", data["prediction"]["linear"])
                print(f"| {name} | {motion} | {label} | {'yes' if e['lifted_and_held'] else 'no'} | {fmt(e['slip_onset'])} | "
                      f"{fmt(e['lift_off'])} | {e['peak_force']:.3f} | {1e3 * e['end']['sink_during_hold']:.2f} | "
                      f"{fmt(ref.get('force_difference_max'))} | {wall(data)} |", flush=True)
                results[f"{name}/{motion}/{label}"] = data
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=float))
    print(f"(work folder: {work})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
