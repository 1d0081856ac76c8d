"""Geometrically exact mechanics: the trust check of a hollow plan and one exact equilibrium,
each beside the linear plan of the same scenario.

Run from the repository root::

    python benchmarks/bench_exact.py [SCENARIO.toml] [--seeds N]

Prints medians (with min and max) of wall-clock time (``time.perf_counter``) and of process CPU
time (``time.process_time``; on the shared 2-core machine other processes inflate wall clock),
over N repetitions interleaved in one process, and each as a multiple of the linear plan's median:

* linear plan: ``plan(scenario, seed=s, do_replay=False)`` for seeds 0..N-1 (model, goal, RRT);
* trust check: :func:`fingerlift.hollow.exact.nonlinear_report` of the seed-0 plan (exact rest state,
  replay of the path at the scenario's states per segment, lift to the true lift-off);
* one exact solve: :meth:`ExactGrasp.solve` at the linear goal straight from the exact rest state;
* exact-model plan: ``plan`` with ``[mechanics] model = "nonlinear"`` for seeds 0..N-1 (exact rest,
  exact goal, edges checked by adaptive continuation, no linear replay), with its success count.

Targets (issue #12): the trust check < 0.3 s, the exact-model plan < 2 s with 19 of 20 seeds.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import fingerlift as fl
from fingerlift.hollow.exact import exact_grasp, nonlinear_report
from fingerlift.plan import plan

ROOT = Path(__file__).resolve().parents[1]
TARGET_CHECK_S = 0.3
TARGET_PLAN_S = 2.0


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def measure(sc, seeds: int) -> dict | None:
    """Interleaved repetitions of the four timings; None when the scenario has no linear plan.

    Returns ``{"rows": {name: [(wall s, cpu s), ...]}, "linear_successes", "exact_successes",
    "states" (the trust check's exact states), "nodes"}``.
    """
    obj = sc.build_object()
    base = plan(sc, seed=0, do_replay=False)  # warm-up, and the plan that is checked
    if not base.feasible:
        return None
    path, psi = base.path.path, base.goal.psi
    nonlinear_report(obj, base.space, path)  # warm-up
    rows = {"linear plan": [], "trust check": [], "one exact solve": [], "exact-model plan": []}
    successes = exact_successes = 0
    sc_nl = sc.replace(mechanics={"model": "nonlinear"})
    report = None
    for seed in range(seeds):
        p, w, c = timed(lambda s=seed: plan(sc, seed=s, do_replay=False))
        successes += bool(p.feasible)
        rows["linear plan"].append((w, c))
        report, w, c = timed(lambda: nonlinear_report(obj, base.space, path, states_per_segment=sc.spec.replay.states_per_segment))
        rows["trust check"].append((w, c))
        grasp = exact_grasp(obj, base.space)
        _, w, c = timed(lambda g=grasp: g.solve(psi))
        rows["one exact solve"].append((w, c))
        q, w, c = timed(lambda s=seed: plan(sc_nl, seed=s, do_replay=False))
        exact_successes += bool(q.feasible and q.nonlinear_report()["ok"])
        rows["exact-model plan"].append((w, c))
    return {"rows": rows, "linear_successes": successes, "exact_successes": exact_successes,
            "states": report["states"], "nodes": obj.n}


def print_measured(m: dict, seeds: int, indent: str = "") -> list[tuple[str, bool, bool]]:
    """Print the table (medians, min-max, multiples of the linear plan) and the two target lines;
    return the targets as (name, PASS by wall, PASS by cpu)."""
    rows = m["rows"]
    lin_w = statistics.median(w for w, _ in rows["linear plan"])
    lin_c = statistics.median(c for _, c in rows["linear plan"])
    print(f"{indent}{'':18s} {'wall median':>12s} {'(min-max)':>17s} {'x linear':>9s} {'cpu median':>11s} {'x linear':>9s}")
    for name, vals in rows.items():
        ws, cs = [w for w, _ in vals], [c for _, c in vals]
        mw, mc = statistics.median(ws), statistics.median(cs)
        print(f"{indent}{name:18s} {1e3 * mw:9.1f} ms {1e3 * min(ws):7.1f}-{1e3 * max(ws):7.1f} ms {mw / lin_w:8.1f}x "
              f"{1e3 * mc:8.1f} ms {mc / lin_c:8.1f}x")
    med = {name: (statistics.median(w for w, _ in vals), statistics.median(c for _, c in vals))
           for name, vals in rows.items()}
    enough = m["exact_successes"] >= round(0.95 * seeds)
    plan_ok = tuple(t < TARGET_PLAN_S and enough for t in med["exact-model plan"])
    check_ok = tuple(t < TARGET_CHECK_S for t in med["trust check"])
    print(f"{indent}exact-model plan: {m['exact_successes']}/{seeds} seeds planned and passed their own check; "
          f"target < {TARGET_PLAN_S} s with 19/20: {'PASS' if plan_ok[0] else 'FAIL'} (wall), "
          f"{'PASS' if plan_ok[1] else 'FAIL'} (cpu)")
    print(f"{indent}trust check: {m['states']} exact states; target < {TARGET_CHECK_S} s: "
          f"{'PASS' if check_ok[0] else 'FAIL'} (wall), {'PASS' if check_ok[1] else 'FAIL'} (cpu)")
    return [(f"exact-model plan median < {TARGET_PLAN_S} s with 19/20 seeds", *plan_ok),
            (f"trust check median < {TARGET_CHECK_S} s", *check_ok)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "examples" / "ellipse_hollow.toml"))
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args(argv)
    sc = fl.load_scenario(args.scenario)
    m = measure(sc, args.seeds)
    if m is None:
        print(f"{args.scenario}: no linear plan")
        return 1
    print(f"{Path(args.scenario).name}: {m['nodes']} nodes, {args.seeds} repetitions; linear plans found "
          f"{m['linear_successes']}/{args.seeds}")
    print_measured(m, args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
