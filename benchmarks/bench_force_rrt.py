"""The RRT in force coordinates ([planner] coordinates = "force") against the default, side by side.

On examples/ellipse_hollow.toml, with the sweep's seeds (:func:`fingerlift.sweep.trial_seed`, trial
0..trials-1) and its budget (``--budget``, 200 as in the whole map of docs/sweeps.md):

* the RRT's false negatives (benchmarks/data/ellipse_false_negatives.txt): placements the certifier
  planned and 5 default trials did not; how many the force option plans (any trial) and in how many trials;
* a random sample of the placements the default RRT planned (benchmarks/data/ellipse_rrt_planned.txt):
  does the force option lose any (no trial plans);
* a random sample of the placements the certifier proved unreachable
  (benchmarks/data/ellipse_unreachable.txt): every trial must fail; what a failing trial costs;
* CPU time per plan (time.process_time) of both, trial by trial in the same run: medians and the
  median of the per-plan ratios, split into planned and failed plans;
* the hollow examples (ellipse_hollow, paper_fig3, polygon_hollow) planned end to end
  (:func:`fingerlift.plan.plan`, no replay) with seeds 0..``--seeds``-1 under both: plans, median
  iterations, post-processed segments and CPU time.

    PYTHONPATH=src python benchmarks/bench_force_rrt.py [--sample 120] [--unreachable 100] [--trials 5]
        [--budget 200] [--seeds 20]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import fingerlift as fl
from fingerlift.hollow.cspace import HollowCSpace, PreparedRing
from fingerlift.hollow.goal import least_work_goal
from fingerlift.hollow.planner import plan_path
from fingerlift.sweep import trial_seed

HERE = Path(__file__).resolve().parent
EXAMPLE = HERE.parent / "examples" / "ellipse_hollow.toml"


def read_pairs(name: str) -> list[tuple[int, int]]:
    lines = (HERE / "data" / name).read_text().splitlines()
    return [tuple(int(x) for x in ln.split()) for ln in lines if ln.strip() and not ln.startswith("#")]


def run(pairs, trials: int, budget: int, sc, obj, pre):
    """Per placement and coordinates: trials planned and CPU seconds per plan (lists)."""
    g = sc.grasp
    opts = {c: sc.spec.planner.model_copy(update={"max_iterations": budget, "coordinates": c})
            for c in ("displacement", "force")}
    out = []
    for pair in pairs:
        space = HollowCSpace.build(obj, pair, sc.support_nodes, g.friction, prepared=pre)
        goal = least_work_goal(space)
        row = {"pair": pair, "displacement": [], "force": []}
        for trial in range(trials):
            for c in ("displacement", "force"):  # interleaved: the same load for both
                rng = np.random.default_rng(trial_seed(sc, pair, trial))
                t0 = time.process_time()
                ok = plan_path(space, goal.psi, opts[c], rng).success
                row[c].append((ok, time.process_time() - t0))
        out.append(row)
    return out


def summary(rows, label: str) -> None:
    n = len(rows)
    for c in ("displacement", "force"):
        any_ok = sum(any(ok for ok, _ in r[c]) for r in rows)
        trials_ok = sum(ok for r in rows for ok, _ in r[c])
        total = sum(len(r[c]) for r in rows)
        print(f"  {label}: {c:12s} planned {any_ok:4d} / {n} placements (any trial), {trials_ok:5d} / {total} trials")
    lost = [r["pair"] for r in rows if any(ok for ok, _ in r["displacement"]) and not any(ok for ok, _ in r["force"])]
    gained = [r["pair"] for r in rows if any(ok for ok, _ in r["force"]) and not any(ok for ok, _ in r["displacement"])]
    print(f"  {label}: force loses {len(lost)} placement(s) {lost[:10]}, gains {len(gained)}")


def timing(rows) -> None:
    d = [(ok, s) for r in rows for ok, s in r["displacement"]]
    f = [(ok, s) for r in rows for ok, s in r["force"]]
    for name, keep in (("planned by both", lambda a, b: a[0] and b[0]), ("failed by both", lambda a, b: not a[0] and not b[0]),
                       ("all", lambda a, b: True)):
        pairs = [(a[1], b[1]) for a, b in zip(d, f) if keep(a, b)]
        if not pairs:
            continue
        a, b = np.array(pairs).T
        ratio = np.median(b / np.maximum(a, 1e-9))
        print(f"  CPU ms per plan, {name:15s} ({len(pairs):4d} plans): displacement {1e3 * np.median(a):7.2f}, "
              f"force {1e3 * np.median(b):7.2f}, median ratio force/displacement {ratio:5.2f}")


def examples(seeds: int) -> None:
    from fingerlift.hollow.cspace import HollowCSpace
    from fingerlift.plan import plan

    for name in ("ellipse_hollow", "paper_fig3", "polygon_hollow"):
        base = fl.load_scenario(HERE.parent / "examples" / f"{name}.toml")
        space = HollowCSpace.of(base)
        res = {}
        for seed in range(seeds):
            for c in ("displacement", "force"):
                sc = base.replace(planner={"coordinates": c})
                t0 = time.process_time()
                r = plan(sc, seed, do_replay=False, space=space, certify=False)
                res.setdefault(c, []).append((r.feasible, time.process_time() - t0,
                                              r.path.iterations if r.path is not None else 0,
                                              len(r.path.path) - 1 if r.feasible else 0))
        for c, rows in res.items():
            ok = [x for x in rows if x[0]]
            print(f"  {name:15s} {c:12s} planned {len(ok):3d} / {seeds}, median iterations "
                  f"{np.median([x[2] for x in rows]):6.0f}, segments {np.median([x[3] for x in ok]) if ok else 0:4.0f}, "
                  f"CPU ms {1e3 * np.median([x[1] for x in rows]):7.2f}")
        ratio = np.median([b[1] / max(a[1], 1e-9) for a, b in zip(res["displacement"], res["force"])])
        print(f"  {name:15s} median ratio of CPU time force/displacement {ratio:5.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=120, help="placements drawn from those the default RRT planned")
    ap.add_argument("--unreachable", type=int, default=100, help="placements drawn from the proven-unreachable")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--budget", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0, help="of the random sample")
    ap.add_argument("--seeds", type=int, default=20, help="per example plan")
    a = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    sc = fl.load_scenario(EXAMPLE)
    obj = sc.build_object()
    pre = PreparedRing.of(obj, sc.support_nodes)
    fn = read_pairs("ellipse_false_negatives.txt")
    planned = read_pairs("ellipse_rrt_planned.txt")
    pick = np.random.default_rng(a.seed).choice(len(planned), min(a.sample, len(planned)), replace=False)
    sample = [planned[i] for i in sorted(pick)]
    print(f"ellipse, budget {a.budget}, trials {a.trials} (sweep seeds); CPU time (time.process_time)")
    rows_fn = run(fn, a.trials, a.budget, sc, obj, pre)
    summary(rows_fn, "false negatives")
    rows_ok = run(sample, a.trials, a.budget, sc, obj, pre)
    summary(rows_ok, f"sample of {len(sample)} RRT-planned")
    timing(rows_fn + rows_ok)
    unreachable = read_pairs("ellipse_unreachable.txt")
    pick = np.random.default_rng(a.seed + 1).choice(len(unreachable), min(a.unreachable, len(unreachable)), replace=False)
    rows_un = run([unreachable[i] for i in sorted(pick)], a.trials, a.budget, sc, obj, pre)
    summary(rows_un, f"sample of {len(rows_un)} proven unreachable")
    timing(rows_un)
    print(f"hollow examples, their own budgets, seeds 0..{a.seeds - 1}, CPU time (time.process_time)")
    examples(a.seeds)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
