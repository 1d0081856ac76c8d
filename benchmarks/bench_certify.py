"""Certifier time per placement on the shipped ellipse's failing placements.

A placement counts as failing when all 5 sweep trials fail at a budget of 200 planner
iterations (the sweep's seeds). Prints the verdict counts and the distribution (median, p90,
max) of the certifier's wall-clock and CPU time (CPU time is steadier on a shared machine), and
how many cells it needed.

    PYTHONPATH=src python benchmarks/bench_certify.py [--placements N] [--seed S]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np

import fingerlift as fl
from fingerlift.hollow.certify import CertifyOptions, certify
from fingerlift.plan import plan
from fingerlift.sweep import HollowSweeper, placements, start_is_isolated, table_exclusion, trial_seed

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--placements", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    sc = fl.load_scenario(ROOT / "examples" / "ellipse_hollow.toml").replace(planner={"max_iterations": 200})
    cases = failing_placements(sc, args.placements, np.random.default_rng(args.seed))
    opts = CertifyOptions()
    times, cpu, cells, verdicts = [], [], [], Counter()
    for pair, space, goal in cases:
        t0, c0 = time.perf_counter(), time.process_time()
        v = certify(space, goal, opts)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        cells.append(v.cells)
        verdicts[v.verdict] += 1
    print(f"{len(cases)} failing placements of the ellipse (budget 200, 5 trials), seed {args.seed}")
    print("verdicts: " + ", ".join(f"{k} {n}" for k, n in sorted(verdicts.items())))
    for what, values in (("wall-clock", times), ("CPU", cpu)):
        t = np.array(values) * 1e3
        print(f"certifier {what} time (ms): median {np.median(t):.0f}, p90 {np.percentile(t, 90):.0f}, "
              f"max {t.max():.0f}")
    print(f"cells: median {np.median(cells):.0f}, p90 {np.percentile(cells, 90):.0f}, max {max(cells)}")


if __name__ == "__main__":
    main()
