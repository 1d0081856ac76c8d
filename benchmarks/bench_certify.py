"""Certifier time per placement on the shipped ellipse's failing placements.

A placement counts as failing when all 5 sweep trials fail at a budget of 200 planner
iterations (the sweep's seeds). Prints the verdict counts and the distribution (median, p90,
max, mean) of the certifier's CPU time (``time.process_time``: steadier on a shared machine) and
wall-clock time, and how many cells it needed.

With ``--baseline REV`` the certifier of git revision REV (``src/fingerlift/hollow/certify.py``,
or the ``certify/`` package it was split into, as committed there) runs on the same placements,
alternating with the current one placement by placement, so that both see the same machine load;
the two distributions are printed side by side with their ratio, and the verdicts are compared
(they must agree wherever both decided).

    PYTHONPATH=src python benchmarks/bench_certify.py [--placements N] [--seed S] [--baseline REV]
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

import fingerlift as fl
import fingerlift.hollow
from fingerlift.hollow import certify as current
from fingerlift.plan import plan
from fingerlift.hollow.sweeper import HollowSweeper
from fingerlift.hollow.margins import start_is_isolated
from fingerlift.sweep import placements, table_exclusion, trial_seed

ROOT = Path(__file__).resolve().parents[1]


def failing_placements(sc, count: int, rng: np.random.Generator):
    """Random placements of the ellipse that fail all 5 trials at 200 iterations (with their models)."""
    sw = HollowSweeper(sc)
    pairs = placements(sc, 1)
    rng.shuffle(pairs)
    out = []
    for pair in pairs:
        if len(out) >= count:
            break
        if table_exclusion(sc, pair):
            continue
        space, goal, straight_goal = sw.model(pair)
        if not goal.feasible or start_is_isolated(space):
            continue
        if not any(plan(sc, trial_seed(sc, pair, t), do_replay=False, space=space, goals=(goal, straight_goal),
                        certify=False).feasible for t in range(5)):
            out.append((pair, space, goal))
    return out


def baseline_module(rev: str):
    """The certifier of git revision ``rev`` (``hollow/certify.py``, or the ``hollow/certify/`` package
    it was split into), imported inside the package (its relative imports resolve to the current
    package's other modules)."""
    def show(path):
        return subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:src/fingerlift/hollow/{path}"],
                              capture_output=True, text=True)

    name = "fingerlift.hollow._certify_baseline"
    tmp = Path(tempfile.mkdtemp())
    single = show("certify.py")
    if single.returncode == 0:
        path = tmp / "certify_baseline.py"
        path.write_text(single.stdout)
        spec = importlib.util.spec_from_file_location(name, path, submodule_search_locations=None)
    else:
        listing = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", f"{rev}:src/fingerlift/hollow/certify"],
                                 check=True, capture_output=True, text=True).stdout.split()
        folder = tmp / "certify_baseline"
        folder.mkdir()
        for f in listing:
            (folder / f).write_text(show(f"certify/{f}").stdout)
        path = folder / "__init__.py"
        spec = importlib.util.spec_from_file_location(name, path, submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    module.__package__ = name if spec.submodule_search_locations else "fingerlift.hollow"
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def measure(module, space, goal):
    t0, c0 = time.perf_counter(), time.process_time()
    v = module.certify(space, goal, module.CertifyOptions())
    return v, time.perf_counter() - t0, time.process_time() - c0


def stats(values) -> str:
    t = np.array(values) * 1e3
    return f"median {np.median(t):6.1f}, p90 {np.percentile(t, 90):6.1f}, max {t.max():7.1f}, mean {t.mean():6.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--placements", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline", help="git revision whose certifier runs side by side (e.g. main)")
    args = ap.parse_args()
    sc = fl.load_scenario(ROOT / "examples" / "ellipse_hollow.toml").replace(planner={"max_iterations": 200})
    cases = failing_placements(sc, args.placements, np.random.default_rng(args.seed))
    runs = {"current": current}
    if args.baseline:
        runs = {f"baseline {args.baseline}": baseline_module(args.baseline), **runs}
    got = {name: {"wall": [], "cpu": [], "cells": [], "verdict": []} for name in runs}
    for _pair, space, goal in cases:
        for name, module in runs.items():
            v, wall, cpu = measure(module, space, goal)
            for key, value in (("wall", wall), ("cpu", cpu), ("cells", v.cells), ("verdict", v.verdict)):
                got[name][key].append(value)
    print(f"{len(cases)} failing placements of the ellipse (budget 200, 5 trials), seed {args.seed}")
    for name, g in got.items():
        print(f"\n{name}: verdicts " + ", ".join(f"{k} {n}" for k, n in sorted(Counter(g['verdict']).items())))
        print(f"   CPU time (ms):        {stats(g['cpu'])}")
        print(f"   wall-clock time (ms): {stats(g['wall'])}")
        c = np.array(g["cells"])
        print(f"   cells: median {np.median(c):.0f}, p90 {np.percentile(c, 90):.0f}, max {c.max()}, "
              f"total {c.sum()}")
    if args.baseline:
        (nb, b), (nc, c) = got.items()
        ratio = lambda key, f: f(np.array(b[key])) / f(np.array(c[key]))
        print(f"\nbaseline / current: CPU median x{ratio('cpu', np.median):.2f}, mean x{ratio('cpu', np.mean):.2f}, "
              f"max x{ratio('cpu', np.max):.2f}; cells total x{ratio('cells', np.sum):.2f}")
        clash = [i for i, (x, y) in enumerate(zip(b["verdict"], c["verdict"]))
                 if {x, y} == {"reachable", "unreachable"}]
        differ = sum(x != y for x, y in zip(b["verdict"], c["verdict"]))
        print(f"verdicts differ on {differ} placements; reachable against unreachable on {len(clash)} (must be 0)")


if __name__ == "__main__":
    main()
