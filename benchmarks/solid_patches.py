"""Contact patches of a solid plan: patch sizes, slipping nodes, goal, work and time.

Plans a solid scenario (default ``examples/ellipse_solid_area.toml``) and prints the boundary
and mesh sizes, the goal Phi* (mm), the work (mJ), the patch size per finger at the goal, the
largest patch and the most slipping nodes over the reported states, how many reported states
have slipping nodes, and the plan's time (median over ``--repeats`` runs; wall and CPU).

Run ``python benchmarks/solid_patches.py [scenario.toml] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import numpy as np  # noqa: E402

import fingerlift as fl  # noqa: E402
from fingerlift.solid.plan import plan_solid  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ellipse_solid_area.toml"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(EXAMPLE))
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sc = fl.load_scenario(args.scenario)
    obj = sc.build_object()
    walls, cpus = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        res = plan_solid(sc)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    st = res.states
    goal = st[-1].state
    print(f"{sc.name}: {obj.n_boundary} boundary nodes, {obj.n} mesh nodes, {len(obj.triangles)} triangles")
    print(f"feasible {res.feasible}; goal Phi* = ({res.goal.phi[0] * 1e3:.4f}, {res.goal.phi[1] * 1e3:.4f}) mm; "
          f"work {res.work * 1e3:.4f} mJ; rounds {len(res.rounds)}; simulations {res.stats['simulations']}, "
          f"events {res.stats['events']}")
    print(f"patch at the goal: {[len(goal.nodes_of(j)) for j in range(2)]} nodes per finger, "
          f"{len(goal.slipping)} slipping; largest patch {max(len(r.state.nodes_of(j)) for r in st for j in range(2))}; "
          f"most slipping {max(len(r.state.slipping) for r in st)}; states with slipping nodes "
          f"{sum(len(r.state.slipping) > 0 for r in st)} of {len(st)}")
    print(f"straight squeeze: {res.straight}")
    print(f"plan time: median {np.median(walls):.2f} s wall, {np.median(cpus):.2f} s CPU over {args.repeats} runs")


if __name__ == "__main__":
    main()
