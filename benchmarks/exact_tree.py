"""The tree search under exact mechanics on the placements an exact sweep could not plan.

Reads a nonlinear sweep store (docs/exact-mechanics.md's ``fingerlift sweep examples/ellipse_hollow.toml --out
nl.sqlite --stride 6 --trials 1 --workers 2 --max-iterations 200 --mechanics nonlinear``), takes the
placements whose exact goal is feasible (a goal is stored) but that no trial planned, plans each
again like the sweep's trial 0 (same seed, same budget) and, for every plan found, replays it
densely under exact mechanics (80 states per segment, fixed steps). Prints one line per placement
(CPU seconds, process_time) and the count.

    python benchmarks/exact_tree.py nl.sqlite [--first K]
"""

from __future__ import annotations

import argparse
import sqlite3
import time

import fingerlift as fl
from fingerlift.hollow.exact import nonlinear_report
from fingerlift.plan import plan
from fingerlift.sweep import read_meta, trial_seed
from fingerlift.hollow.sweeper import HollowSweeper


def candidates(store: str) -> list[tuple[int, int]]:
    with sqlite3.connect(f"file:{store}?mode=ro", uri=True) as conn:
        return [tuple(r) for r in conn.execute(
            "SELECT finger1, finger2 FROM results WHERE trial = 0 AND planned = 0 AND goal_1x IS NOT NULL "
            "ORDER BY seconds")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("store")
    ap.add_argument("--first", type=int, default=None, help="only the first K candidates (fastest in the store first)")
    args = ap.parse_args()
    sc = fl.Scenario.from_dict(read_meta(args.store)["scenario"])
    sweeper = HollowSweeper(sc)
    pairs = candidates(args.store)[: args.first]
    planned = holds = 0
    cpu = []
    for pair in pairs:
        space, goal, straight_goal = sweeper.model(pair)
        t0 = time.process_time()
        r = plan(sc, trial_seed(sc, pair, 0), do_replay=False, space=space, goals=(goal, straight_goal), certify=False)
        cpu.append(time.process_time() - t0)
        line = f"{pair}: {'planned' if r.feasible else 'no plan'} in {cpu[-1]:.2f} s CPU"
        if r.feasible:
            planned += 1
            rep = nonlinear_report(sweeper.obj, space, r.path.path, model="nonlinear", states_per_segment=80)
            holds += bool(rep["ok"])
            line += (f", {len(r.path.path) - 1} segments, {r.path.iterations} tree iterations; dense replay ok "
                     f"{rep['ok']}, least margin {rep['min_cone_margin_deg']:.2g} deg")
        print(line, flush=True)
    cpu.sort()
    print(f"planned {planned} of {len(pairs)} (dense exact replay ok for {holds}); CPU per placement median "
          f"{cpu[len(cpu) // 2]:.2f} s, max {cpu[-1]:.2f} s")


if __name__ == "__main__":
    main()
