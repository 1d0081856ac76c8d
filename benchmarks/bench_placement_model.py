"""Per-placement cost of the hollow model: the reduced model, both goals and the start cone.

A sweep (:class:`fingerlift.hollow.sweeper.HollowSweeper`) builds, for every finger placement on one
ring, ``HollowCSpace.build(..., prepared=PreparedRing)``, ``least_work_goal``,
``straight_squeeze_goal`` and ``planning.start_cone``. This script times those four stages
per placement on the shipped ellipse (120 nodes), for

* old: the code before the prepared flexibility (a sparse condensation of K per placement,
  the goal routines and the start cone of that commit), loaded from git at ``BASE``; and
* new: the current code (``HollowCSpace.build`` on the prepared flexibility, and
  ``planning.start_cone``, which is now :meth:`HollowCSpace.start_cone
  <fingerlift.hollow.cspace.HollowCSpace.start_cone>`, computed afresh for every placement).

Old and new run alternately, placement by placement, on one fixed random sample of
placements (fingers off the supports), so that machine noise hits both alike; medians in
milliseconds. The last lines give the largest disagreement between old and new (C, J, n, L,
response relative to each array's max-abs; goal psi and work relative to their size; the
start cone's margin) and the placements whose goal only one version finds.

BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says
otherwise. Run ``python benchmarks/bench_placement_model.py [--placements N] [--seed S]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import numpy as np  # noqa: E402

import fingerlift as fl  # noqa: E402
from fingerlift.hollow import cspace, goal  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ellipse_hollow.toml"
BASE = "13d53f1"  # the last commit with the per-placement condensation and the old goal routines
STAGES = ("build", "goals", "start_cone", "total")


#: the old modules' relative imports, as today's modules
OLD_IMPORTS = {
    "from .geometry import ROT90": "from fingerlift.geometry import ROT90",
    "from .mechanics import Condensation, RingRest, ring_rest":
        "from fingerlift.fem.mechanics import Condensation\nfrom fingerlift.fem.rest import RingRest, ring_rest",
    "from .cspace import HollowCSpace": "from fingerlift.hollow.cspace import HollowCSpace",
    "from .motion import check_segment": "from fingerlift.hollow.motion import check_segment",
    "from .postprocess import minimum_turns, sequential_drop":
        "from fingerlift.planning.postprocess import minimum_turns, sequential_drop",
    "from .rrt import RRTOptions, RRTResult, rrt": "from fingerlift.planning.rrt import RRTOptions, RRTResult, rrt",
}


def load_old(name: str, commit: str = BASE):
    """The module ``fingerlift.<name>`` as it was at ``commit`` (its relative imports resolve to
    the current package; the old cspace needs only Condensation, RingRest and ring_rest)."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:src/fingerlift/{name}.py"],
                         capture_output=True, text=True, check=True).stdout
    for old_import, new_import in OLD_IMPORTS.items():  # the flat layout of then -> today's modules
        src = src.replace(old_import, new_import)
    mod_name = f"fingerlift._old_{name}"
    module = importlib.util.module_from_spec(importlib.util.spec_from_loader(mod_name, loader=None))
    module.__package__ = "fingerlift"
    sys.modules[mod_name] = module  # dataclasses look their module up
    exec(compile(src, f"{commit}:src/fingerlift/{name}.py", "exec"), module.__dict__)
    return module


def placements(n: int, supports, count: int, seed: int) -> list[tuple[int, int]]:
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if i not in supports and j not in supports]
    rng = np.random.default_rng(seed)
    return [pairs[k] for k in rng.choice(len(pairs), size=min(count, len(pairs)), replace=False)]


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run_pipeline(build, lw, ss, cone):
    """Times (s) of the four stages of one placement, and their results."""
    t_build, space = timed(build)
    t_lw, g = timed(lambda: lw(space))
    t_ss, s = timed(lambda: ss(space))
    t_cone, c = timed(lambda: cone(space))
    return (t_build, t_lw + t_ss, t_cone), (space, g, s, c)


def rel(x, y) -> float:
    return float(np.abs(np.asarray(x) - np.asarray(y)).max() / max(np.abs(np.asarray(y)).max(), np.finfo(float).tiny))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=400, help="size of the random sample (default 400)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    args = parser.parse_args(argv)

    old_cspace, old_goal, old_planning = load_old("cspace"), load_old("goal"), load_old("planning")
    sc = fl.load_scenario(EXAMPLE)
    obj, g, supports = sc.build_object(), sc.spec.grasp, sc.support_nodes
    old_pre, new_pre = old_cspace.PreparedRing.of(obj, supports), cspace.PreparedRing.of(obj, supports)
    sample = placements(obj.n, set(supports), args.placements, args.seed)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"fingerlift per-placement model benchmark: {EXAMPLE.name} ({obj.n} nodes), {len(sample)} random placements "
          f"(seed {args.seed}), old = {BASE}, Python {platform.python_version()}, numpy {np.__version__}, "
          f"{os.cpu_count()} CPUs, BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}, load average {load:.2f}")

    rows = {"old": [], "new": []}
    worst = {k: 0.0 for k in ("C", "J", "n", "L", "response", "goal psi", "goal work", "start margin")}
    flips = []  # placements whose goal is feasible by one version only
    for rnd in range(2):  # the first round warms up caches and is not kept
        for pair in sample:
            t_old, (so, go, sso, co) = run_pipeline(
                lambda: old_cspace.HollowCSpace.build(obj, pair, supports, g.friction, prepared=old_pre),
                old_goal.least_work_goal, old_goal.straight_squeeze_goal, old_planning.start_cone)
            t_new, (sn, gn, ssn, cn) = run_pipeline(
                lambda: cspace.HollowCSpace.build(obj, pair, supports, g.friction, prepared=new_pre),
                goal.least_work_goal, goal.straight_squeeze_goal, lambda space: space.start_cone())
            if rnd == 0:
                for k in ("C", "J", "n", "L", "response"):
                    worst[k] = max(worst[k], rel(getattr(sn, k), getattr(so, k)))
                for name, new_goal, old_goal_ in (("least-work", gn, go), ("straight", ssn, sso)):
                    if new_goal.feasible != old_goal_.feasible:
                        flips.append((pair, name, old_goal_.beta))
                    elif new_goal.feasible:
                        worst["goal psi"] = max(worst["goal psi"], rel(new_goal.psi, old_goal_.psi))
                        worst["goal work"] = max(worst["goal work"], rel(new_goal.work, old_goal_.work))
                worst["start margin"] = max(worst["start margin"], abs(cn[1] - co[1]))
                continue
            for key, t in (("old", t_old), ("new", t_new)):
                rows[key].append(list(t) + [sum(t)])

    med = {k: 1e3 * np.median(np.array(v), axis=0) for k, v in rows.items()}
    print("\nmedian per placement (ms)")
    print(f"  {'':32}" + "".join(f"{s:>12}" for s in STAGES))
    for k, m in med.items():
        print(f"  {k:32}" + "".join(f"{x:>12.3f}" for x in m))
    print(f"  {'old / new':32}" + "".join(f"{a / b:>12.1f}" for a, b in zip(med["old"], med["new"])))
    print("\nlargest old/new disagreement over the sample: "
          + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
    for pair, name, beta in flips:  # the old straight squeeze interpolated its slopes: spurious far goals
        print(f"  {pair}: {name} goal feasible only in {'old (beta = %.3g m)' % beta if beta is not None else 'new'}")
    if hasattr(os, "getloadavg"):
        print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
