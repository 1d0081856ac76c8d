"""The exact goal search on every placement of a stride, under the NumPy and the compiled kernels.

For each placement of ``examples/ellipse_hollow.toml`` off the supports (the sweep's order), the
exact lift-off goal of ``fingerlift.hollow.exact_plan.exact_goal`` (the search ``plan()`` runs
under ``[mechanics] model = "nonlinear"``, with the linear goal's squeeze as its hint) on each
kernel path asked for, each path with its own rest state, and its CPU time
(``time.process_time``). With both paths it prints every placement where they differ (a goal on
one and none on the other, or goals more than 1e-9 m apart) and the count of placements that
agree; ``--json FILE`` writes one line per placement.

    PYTHONPATH=src python benchmarks/exact_goal_survey.py [--stride 6] [--kernels both|numba|numpy]
        [--pairs 'i,j;k,l'] [--json FILE] [--steps] [--uncapped]

``--steps`` also prints each placement's largest levelling step (the secant's change of tau, as a
multiple of the object's size); ``--uncapped`` lifts the cap on that step
(``exact_plan.LEVEL_STEP_RTOL`` = inf: the goal search as it was before the cap).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ellipse_hollow.toml"


def main(argv=None) -> int:
    import fingerlift as fl
    from fingerlift.fem import exact_kernels
    from fingerlift.hollow.exact import clear_rest_cache, exact_grasp
    from fingerlift.sweep.placements import placements, table_exclusion
    from fingerlift.sweep.sweepers import HollowSweeper

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stride", type=int, default=6)
    ap.add_argument("--kernels", choices=("both", "numba", "numpy"), default="both")
    ap.add_argument("--pairs", default=None, help="these placements instead of the stride's: 'i,j;k,l'")
    ap.add_argument("--json", default=None, help="write one JSON line per placement here")
    ap.add_argument("--steps", action="store_true", help="print each placement's largest levelling step")
    ap.add_argument("--uncapped", action="store_true", help="no cap on the levelling step (as before it)")
    args = ap.parse_args(argv)
    import fingerlift.hollow.exact_plan as ep

    if args.uncapped:
        ep.LEVEL_STEP_RTOL = float("inf")
    taus: list = []
    largest = [0.0]
    if args.steps:  # record the tau of every hanging solve of a levelling
        level, hang = ep._level, ep._hang_at

        def record_level(grasp, start, s, tau0, size):
            taus.clear()
            try:
                return level(grasp, start, s, tau0, size)
            finally:
                largest[0] = max([largest[0]] + [abs(b - a) / size for a, b in zip(taus[1:], taus[2:])])

        def record_hang(grasp, start, s, tau):
            taus.append(tau)
            return hang(grasp, start, s, tau)

        ep._level, ep._hang_at = record_level, record_hang
    sc = fl.load_scenario(EXAMPLE).replace(mechanics={"model": "nonlinear"})
    sweeper, obj = HollowSweeper(sc), sc.build_object()
    if args.pairs:
        pairs = [tuple(int(v) for v in p.split(",")) for p in args.pairs.split(";")]
    else:
        pairs = [p for p in placements(sc, args.stride) if table_exclusion(sc, p) is None]
    paths = {"both": ("numba", "numpy"), "numba": ("numba",), "numpy": ("numpy",)}[args.kernels]
    if "numba" in paths and not exact_kernels.HAVE_NUMBA:
        raise SystemExit("numba is not installed: --kernels numpy")
    out = open(args.json, "w") if args.json else None
    cpu = {p: [] for p in paths}
    goals = {p: 0 for p in paths}
    agree, differ = 0, []
    print(f"exact goal search, {EXAMPLE.name}, {len(pairs)} placements, kernels {', '.join(paths)}; "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    for pair in pairs:
        space, goal, _ = sweeper.model(pair)
        hint = float(goal.psi[0]) if goal.feasible else 0.0
        found = {}
        for path in paths:
            exact_kernels.ENABLED = path == "numba"
            clear_rest_cache()
            largest[0] = 0.0
            t0 = time.process_time()
            g = ep.exact_goal(exact_grasp(obj, space), space, hint)
            cpu[path].append(time.process_time() - t0)
            if args.steps:
                print(f"  {pair} {path}: {'goal' if g.feasible else 'no goal'}, largest levelling step "
                      f"{largest[0]:.3g} sizes", flush=True)
            found[path] = g
            goals[path] += bool(g.feasible)
        if len(paths) == 2:
            a, b = found["numba"], found["numpy"]
            same = a.feasible == b.feasible and (not a.feasible or float(np.abs(a.psi - b.psi).max()) <= 1e-9)
            agree += same
            if not same:
                differ.append(pair)
                print(f"  {pair}: numba {'goal' if a.feasible else 'none'}"
                      f"{f' (squeeze {1e3 * a.psi[0]:.2f} mm)' if a.feasible else ''}, numpy "
                      f"{'goal' if b.feasible else 'none'}{f' (squeeze {1e3 * b.psi[0]:.2f} mm)' if b.feasible else ''}",
                      flush=True)
        if out:
            out.write(json.dumps({"pair": list(pair), **{p: {"goal": None if not g.feasible else g.psi.tolist(),
                                                             "reason": g.reason, "cpu": cpu[p][-1]}
                                                         for p, g in found.items()}}) + "\n")
    for path in paths:
        print(f"{path}: {goals[path]} goals of {len(pairs)}; CPU per placement median {statistics.median(cpu[path]):.3f} s, "
              f"total {sum(cpu[path]):.1f} s")
    if len(paths) == 2:
        print(f"the two paths agree on {agree} of {len(pairs)} placements; differ on {differ}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0 if len(paths) < 2 or not differ else 1


if __name__ == "__main__":
    raise SystemExit(main())
