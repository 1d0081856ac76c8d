"""Sweep throughput and what a whole graspable-region map costs.

Four measurements on the paper's ellipse (``examples/ellipse_hollow.toml``, 120 ring nodes):

1. **rate**: placements per second of the sweep machinery (:func:`fingerlift.sweep.iter_results`,
   worker start-up included) at 1 and 2 local workers, median of a few repeats, on a fixed
   random subset of placements, 5 trials each. The planner budget is capped (``--budget``):
   at the scenario's 20,000 iterations one failing placement alone costs minutes.
2. **classes**: placements classified by their model alone (no planning): excluded
   (support, no lift-off state, isolated rest state), *straight* (the straight squeeze reaches
   the least-work goal, so the planner returns at iteration 0) or *search* (the planner must
   search), with the model's cost per placement (C-space, both goals, isolation test), for
   rings of 24 to 120 nodes (a random sample of placements where there are many).
3. **trials**: the cost of a straight trial and of one planner iteration (from the rate runs'
   rows), and how often the planner solves a *search* placement: within the scenario's full
   budget (a few placements, one trial each) or, with ``--quick``, within the capped budget
   (the searching trials of the rate runs).
4. **projection**: the whole map (every node, 5 trials) as
   P (t_model + T (f_straight t_straight + f_search (s t_solved + (1 - s) t_failed))) / workers,
   with t_failed measured at the full budget B when it was run, else B t_iter,
   and the growth exponent p of map time ~ nodes^p. The per-trial costs measured at 120
   nodes are used for every ring (the C-space has four dimensions whatever the ring).

Times are wall seconds on this machine (shared: expect noise). BLAS runs single-threaded
unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.

Run ``python benchmarks/bench_sweep.py [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported; spawned workers inherit it

import numpy as np  # noqa: E402

import fingerlift as fl  # noqa: E402
from fingerlift.motion import check_segment  # noqa: E402
from fingerlift.plan import plan  # noqa: E402
from fingerlift.sweep import (HollowSweeper, iter_results, placements, start_is_isolated,  # noqa: E402
                              table_exclusion, trial_seed)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ellipse_hollow.toml"
TRIALS = 5


def sample(pairs: list, size: int, seed: int = 0) -> list:
    """A fixed random subset of ``size`` placements (all of them if there are fewer)."""
    if len(pairs) <= size:
        return list(pairs)
    return [pairs[k] for k in sorted(np.random.default_rng(seed).choice(len(pairs), size, replace=False))]


def rate(scenario, pairs: list, workers: int, repeats: int) -> tuple[float, list]:
    """Median wall time (s) of sweeping ``pairs`` with ``workers`` processes, and the last run's rows."""
    times, rows = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rows = [r for batch in iter_results(scenario, pairs, TRIALS, workers=workers) for r in batch.rows]
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), rows


def classify(scenario, pairs: list) -> dict:
    """Class counts of ``pairs`` and the model's median cost per placement (s)."""
    sweeper = HollowSweeper(scenario)
    counts = {"support": 0, "no-lift-off": 0, "isolated-start": 0, "straight": 0, "search": 0}
    times = []
    for pair in pairs:
        if table_exclusion(scenario, pair) is not None:
            counts["support"] += 1
            continue
        t0 = time.perf_counter()
        space, goal, _ = sweeper.model(pair)
        isolated = goal.feasible and start_is_isolated(space)
        times.append(time.perf_counter() - t0)
        if not goal.feasible:
            counts["no-lift-off"] += 1
        elif isolated:
            counts["isolated-start"] += 1
        else:
            counts["straight" if check_segment(space, np.zeros(4), goal.psi).valid else "search"] += 1
    return {"counts": counts, "t_model": float(np.median(times)) if times else 0.0}


def search_pairs(scenario, pairs: list) -> list:
    """The placements of ``pairs`` where the planner must search."""
    sweeper = HollowSweeper(scenario)
    out = []
    for pair in pairs:
        if table_exclusion(scenario, pair) is None:
            space, goal, _ = sweeper.model(pair)
            if goal.feasible and not start_is_isolated(space) and not check_segment(space, np.zeros(4), goal.psi).valid:
                out.append(pair)
    return out


def full_budget_success(scenario, pairs: list) -> dict:
    """One trial at the scenario's own budget on each of ``pairs``: solved share and times (s)."""
    sweeper = HollowSweeper(scenario)
    solved, t_solved, t_failed = 0, [], []
    for pair in pairs:
        space, goal, straight = sweeper.model(pair)
        t0 = time.perf_counter()
        ok = plan(scenario, trial_seed(scenario, pair, 0), do_replay=False, space=space, goals=(goal, straight)).feasible
        (t_solved if ok else t_failed).append(time.perf_counter() - t0)
        solved += ok
        print(f"    full budget {pair}: {'solved' if ok else 'failed'} in {(t_solved if ok else t_failed)[-1]:.1f} s",
              flush=True)
    return {"placements": len(pairs), "solved": solved, "t_solved": float(np.mean(t_solved)) if t_solved else 0.0,
            "t_failed": float(np.mean(t_failed)) if t_failed else None}


def capped_success(rows: list) -> dict:
    """Like :func:`full_budget_success`, from the searching trials of the rate runs (capped budget)."""
    search = [r for r in rows if r.iterations]
    solved = [r.seconds for r in search if r.planned]
    failed = [r.seconds for r in search if not r.planned]
    return {"placements": len(search), "solved": len(solved), "t_solved": float(np.mean(solved)) if solved else 0.0,
            "t_failed": float(np.mean(failed)) if failed else None}


def trial_costs(rows: list) -> dict:
    """Cost of a straight trial (s) and of one planner iteration (s) from sweep rows."""
    straight = [r.seconds for r in rows if r.iterations == 0]
    failed = [r.seconds / r.iterations for r in rows if not r.planned and r.iterations]
    return {"t_straight": float(np.median(straight)) if straight else 0.0,
            "t_iteration": float(np.median(failed)) if failed else None}


def projection(n_pairs: int, cls: dict, costs: dict, success: dict, budget: int, workers: int) -> float:
    """Projected wall time (s) of the whole map (see the module docstring)."""
    counts = cls["counts"]
    total = sum(counts.values())
    f_straight, f_search = counts["straight"] / total, counts["search"] / total
    s = success["solved"] / success["placements"] if success["placements"] else 0.0
    t_failed = success["t_failed"] or budget * costs["t_iteration"]  # measured at full budget, if run
    t_search = s * success["t_solved"] + (1 - s) * t_failed
    per = cls["t_model"] + TRIALS * (f_straight * costs["t_straight"] + f_search * t_search)
    return n_pairs * per / workers


def growth(sizes, times) -> float:
    """Least-squares exponent p of time ~ size^p."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller subsets; no full-budget trials")
    ap.add_argument("--budget", type=int, default=100, help="planner iterations in the rate runs")
    ap.add_argument("--json", type=Path, help="also write the results here")
    args = ap.parse_args()
    subset, repeats, classified, full = (24, 1, 120, 0) if args.quick else (48, 3, 300, 6)

    base = fl.load_scenario(EXAMPLE)
    full_budget = base.spec.planner.max_iterations
    capped = base.replace(planner={"max_iterations": args.budget})
    pairs = placements(base, 1)
    print(f"fingerlift {fl.__version__}, Python {platform.python_version()}, {os.cpu_count()} cores, "
          f"BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"\n1. rate: {subset} random placements of {len(pairs)} x {TRIALS} trials, budget {args.budget} "
          f"iterations, median of {repeats}")
    rates, rows = {}, []
    for workers in (1, 2):
        seconds, rows_w = rate(capped, sample(pairs, subset), workers, repeats)
        rows = rows or rows_w
        rates[workers] = {"seconds": seconds, "placements_per_s": subset / seconds}
        print(f"   {workers} worker(s): {seconds:7.2f} s  {subset / seconds:7.2f} placements/s")
    print(f"   speed-up with 2 workers: {rates[1]['seconds'] / rates[2]['seconds']:.2f}")

    costs = trial_costs(rows)
    print(f"\n3. trials: straight trial {costs['t_straight'] * 1e3:.2f} ms, planner iteration "
          f"{(costs['t_iteration'] or 0) * 1e3:.2f} ms")
    if full:
        hard = sample(search_pairs(base, sample(pairs, 200, seed=1)), full, seed=2)
        success = full_budget_success(base, hard)
        budget = full_budget
    else:
        success = capped_success(rows)
        budget = args.budget
    print(f"   searching trials solved within {budget} iterations: {success['solved']} of {success['placements']}"
          + ("" if success["t_failed"] is None else f"; a failing one takes {success['t_failed']:.2f} s"))

    print(f"\n2./4. classes and projected whole map (every node, {TRIALS} trials, budget {budget}); "
          f"model cost from up to {classified} placements")
    print(f"   {'nodes':>5} {'pairs':>6} {'t_model ms':>10} {'excl':>5} {'straight':>8} {'search':>6} "
          f"{'map 1 worker':>13} {'map 2 workers':>13}")
    table = []
    for n in (24, 48, 72, 96, 120):
        sc = base.replace(object={"nodes": n})
        ps = placements(sc, 1)
        cls = classify(sc, sample(ps, classified))
        c, tot = cls["counts"], sum(cls["counts"].values())
        t1, t2 = (projection(len(ps), cls, costs, success, budget, w) if costs["t_iteration"] else float("nan")
                  for w in (1, 2))
        table.append({"nodes": n, "pairs": len(ps), **cls, "map_1": t1, "map_2": t2})
        excl = c["support"] + c["no-lift-off"] + c["isolated-start"]
        print(f"   {n:5d} {len(ps):6d} {cls['t_model'] * 1e3:10.2f} {excl / tot:5.0%} {c['straight'] / tot:8.0%} "
              f"{c['search'] / tot:6.0%} {t1:12.0f}s {t2:12.0f}s")
    p = growth([r["nodes"] for r in table], [r["map_1"] for r in table])
    p_model = growth([r["nodes"] for r in table], [r["pairs"] * r["t_model"] for r in table])
    print(f"   growth: map time ~ nodes^{p:.2f}; model part alone ~ nodes^{p_model:.2f}")
    print(f"   target: the 120-node map in < 60 s; projected {table[-1]['map_2']:.0f} s with 2 workers")
    if args.json:
        args.json.write_text(json.dumps({"rate": rates, "trials": costs, "full_budget": success, "budget": budget,
                                         "maps": table, "growth": p, "growth_model": p_model}, indent=1))


if __name__ == "__main__":
    main()
