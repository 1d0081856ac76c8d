"""Cost of the event-driven solid contact and of whole solid plans against mesh size.

The example solid (``examples/ellipse_solid.toml``) is re-meshed with 40 to 240 boundary nodes
(interior triangles following the boundary spacing, so the mesh has about nb^2 / 4 nodes).
For each size the table gives

* ``model``: boundary condensation (one sparse factorization, dense Schur complement and its
  pseudo-inverse), done once per object;
* ``segment``: the planned path simulated again from the touching start (the replay without
  dense output), per segment, with the events (mode switches) and steps per segment and the
  cost per step; this is what every RRT edge costs;
* ``plan``: :func:`fingerlift.solid.plan.plan_solid` end to end (no figures).

With ``--graded`` the example is ``examples/ellipse_solid_area.toml`` (meshes graded toward the
contacts) with ``patch_nodes`` 4, 6, 9 (and 13 without ``--quick``) boundary nodes across the
expected patch, the coarse spacing refined alike: then the patch size at the goal (nodes per
finger) grows with the level too, and the table shows the cost per event against both.

Each time is the median of ``--repeats`` runs, in seconds. The per-step cost grows with the
number of boundary nodes only (the contact solve is O(m^3 + nb m) for m contact unknowns),
not with the number of mesh nodes.

BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says
otherwise (idle-spinning BLAS threads spoil timings on a small shared machine).

Run ``python benchmarks/bench_solid.py [--quick] [--graded] [--repeats R]``.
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
from fingerlift.solid.space import SolidSpace  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ellipse_solid.toml"
GRADED = Path(__file__).resolve().parents[1] / "examples" / "ellipse_solid_area.toml"


def median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def simulate_path(space, path):
    """Simulate ``path`` (k, 2) from the start; the segments."""
    segs, state = [], space.start
    for b in path[1:]:
        segs.append(space.motion(state, b))
        state = segs[-1].state
    return segs


def scenario_with(nodes: int):
    base = fl.load_scenario(EXAMPLE)
    # 4 k + 2 boundary nodes keep a node exactly at each side, where the fingers are
    return base.replace(object={"nodes": 4 * (nodes // 4) + 2})


def graded_with(patch_nodes: float):
    base = fl.load_scenario(GRADED)
    coarse = int(round(50 * patch_nodes / 6))
    return base.replace(object={"patch_nodes": patch_nodes, "nodes": 4 * (coarse // 4) + 2})


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--graded", action="store_true", help="the graded example, refined by patch_nodes")
    args = ap.parse_args()
    if args.graded:
        sizes = [4, 6, 9] if args.quick else [4, 6, 9, 13]
    else:
        sizes = [40, 74, 120] if args.quick else [40, 74, 120, 180, 240]
    print(f"{'nb':>5} {'nodes':>6} {'tri':>6} | {'model s':>8} | {'segment s':>9} {'events':>6} {'steps':>5} "
          f"{'ms/step':>8} {'ms/event':>8} {'patch':>5} | {'plan s':>7} {'feasible':>8} {'sims':>5}")
    print(f"{'':>20} | {'':>8} | {'per segment':>22} {'':>8} |")
    for nb in sizes:
        sc = graded_with(nb) if args.graded else scenario_with(nb)
        t_model, space = median_time(lambda: SolidSpace.of(sc), args.repeats)
        t_plan, res = median_time(lambda: plan_solid(sc), max(1, args.repeats if nb <= 120 else 1))
        t_path, segs = median_time(lambda: simulate_path(space, res.path), args.repeats)
        k = max(len(segs), 1)
        events, steps = sum(s.events for s in segs), sum(len(s.steps) for s in segs)
        patch = max(len(segs[-1].state.nodes_of(j)) for j in range(2)) if segs else 0
        print(f"{space.model.nb:>5} {space.obj.n:>6} {len(space.obj.triangles):>6} | {t_model:>8.3f} | "
              f"{t_path / k:>9.4f} {events / k:>6.1f} {steps / k:>5.1f} {1e3 * t_path / max(steps, 1):>8.2f} "
              f"{1e3 * t_path / max(events, 1):>8.2f} {patch:>5} | "
              f"{t_plan:>7.2f} {str(res.feasible):>8} {res.stats.get('simulations', 0):>5}")


if __name__ == "__main__":
    main()
