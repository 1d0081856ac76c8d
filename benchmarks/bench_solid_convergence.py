"""Mesh convergence of the graded solid example: goal, work and patch size as the mesh is refined.

The example ``examples/ellipse_solid_area.toml`` is planned on meshes graded toward the
contacts with ``patch_nodes`` (boundary nodes across the expected Hertz patch 2a) and the coarse
``nodes`` refined together. For each level the table gives the boundary and mesh sizes, the
planned goal Phi* = (s, l) (mm), the work along the replayed plan (mJ), the patch size (nodes per
finger) at the goal, the most slipping nodes at a reported state, the straight squeeze's goal
estimate (the first squeeze's, eqs. 25-31), the plan time and the cost per contact event. The
last line gives the relative change between the two finest levels (the plan's answer should
change by less than 2 %).

Every round of the planning loop first tries the squeeze-then-lift path 0 -> (s*, 0) -> Phi*
(:func:`fingerlift.solid.plan.squeeze_then_lift`, no random draw); the ``path`` column says which
rounds it served (``S``) and which the RRT planned (``R``). The RRT's tree depends on the validity
of each edge, which changes with the mesh, so only rounds served by the deterministic path are
expected to converge; the work is path dependent (friction). Rounds agree when the re-estimated
goal moves by at most 0.5 % of |Phi*| (``GOAL_AGREEMENT``), a test that does not depend on the mesh.

BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.

Run ``python benchmarks/bench_solid_convergence.py [--levels 4,6,9,13]`` (about a minute of CPU).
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


def level(patch_nodes: float):
    """The example with ``patch_nodes`` across the patch and the coarse spacing refined alike."""
    base = fl.load_scenario(EXAMPLE)
    coarse = int(round(50 * patch_nodes / 6))
    return base.replace(object={"patch_nodes": patch_nodes, "nodes": 4 * (coarse // 4) + 2})


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="4,6,9,13", help="patch_nodes of each level, comma separated")
    args = ap.parse_args()
    levels = [float(v) for v in args.levels.split(",")]
    print(f"{'patch_nodes':>11} {'nb':>4} {'nodes':>6} | {'goal s mm':>9} {'goal l mm':>9} {'work mJ':>8} "
          f"{'patch':>7} {'slip':>4} {'path':>5} | {'squeeze s mm':>12} {'est l mm':>8} | {'plan s':>6} {'events':>6} {'ms/event':>8}")
    rows = []
    for pn in levels:
        sc = level(pn)
        obj = sc.build_object()
        t0 = time.process_time()
        res = plan_solid(sc)
        t = time.process_time() - t0
        goal = res.states[-1].state if res.feasible else None
        patch = [len(goal.nodes_of(j)) for j in range(2)] if goal is not None else [0, 0]
        slip = max(len(r.state.slipping) for r in res.states)
        g = res.goal.phi * 1e3 if res.goal is not None and res.goal.phi is not None else np.full(2, np.nan)
        work = res.work * 1e3 if res.feasible else np.nan
        first = res.rounds[0]["goal"] if res.rounds else [np.nan, np.nan]
        ev = max(res.stats.get("events", 0), 1)
        how = "".join("S" if r.get("found_by") == "squeeze-lift" else "R" for r in res.rounds)
        rows.append((g, work, np.array(first) * 1e3))
        print(f"{pn:>11g} {obj.n_boundary:>4} {obj.n:>6} | {g[0]:>9.4f} {g[1]:>9.4f} {work:>8.4f} "
              f"{patch[0]:>3},{patch[1]:>3} {slip:>4} {how:>5} | {res.squeeze.get('s', np.nan) * 1e3:>12.4f} {first[1] * 1e3:>8.4f} | "
              f"{t:>6.2f} {ev:>6} {1e3 * t / ev:>8.2f}")
    if len(rows) >= 2:
        (g1, w1, e1), (g2, w2, e2) = rows[-2], rows[-1]
        rel = lambda a, b: float(np.linalg.norm(np.atleast_1d(b - a)) / np.linalg.norm(np.atleast_1d(b)))  # noqa: E731
        print(f"change between the two finest levels: goal {rel(g1, g2):.2%}, work {rel(w1, w2):.2%}, "
              f"first estimate {rel(e1, e2):.2%}")


if __name__ == "__main__":
    main()
