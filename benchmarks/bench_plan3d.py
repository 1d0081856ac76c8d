"""CPU time of a 3-D plan and where it goes.

Plans a 3-D scenario (default: examples/solid3d/soft_ellipsoid.toml) ``--repeats`` times and
prints, each the median over the runs in CPU seconds (``time.process_time``), with its share of
the total:

* ``mesh``: meshing (gmsh) and assembling K and G (the first run only: the mesh is cached);
* ``factorization``: :meth:`fingerlift.solid3d.contact.ContactModel.of`, the sparse LU of K with
  the six rigid modes pinned and the surface incidences;
* ``rest``: the resting state on the table and the touching start;
* ``tracking``: contact tracking of every motion (first squeeze, edges, shortcuts, straight
  squeeze, replay);
* ``planning``: everything else of :func:`fingerlift.solid3d.plan.plan_solid3d` (goal estimates,
  the RRT's own work, bookkeeping);

and the plan's outcome (feasible, goal, work, motions). BLAS runs single-threaded unless
OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.

Run ``PYTHONPATH=src python benchmarks/bench_plan3d.py [SCENARIO] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import numpy as np  # noqa: E402

from fingerlift.scenario import load_scenario  # noqa: E402
from fingerlift.solid3d import space as space3d  # noqa: E402
from fingerlift.solid3d.contact import ContactModel  # noqa: E402
from fingerlift.solid3d.plan import plan_solid3d  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def one_run(path: Path) -> dict:
    """Times (CPU s) of one plan of the scenario at ``path``, by stage, and its outcome."""
    t0 = time.process_time()
    sc = load_scenario(path)
    obj = sc.build_object()
    t1 = time.process_time()
    friction = sc.grasp.friction
    model = ContactModel.of(obj, space3d.fingertips(sc), friction)
    t2 = time.process_time()
    space = space3d.Space3D.build(obj, model.tips, friction, space3d.nearest_surface_nodes(obj, sc.finger_points),
                                  model=model)
    t3 = time.process_time()
    # every motion goes through Space3D.motion: time it there
    spent = [0.0]
    motion = space.motion

    def timed(*args, **kwargs):
        s = time.process_time()
        try:
            return motion(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - s

    space.motion = timed
    plan = plan_solid3d(sc, space=space)
    t4 = time.process_time()
    total = t4 - t0
    times = {"mesh": t1 - t0, "factorization": t2 - t1, "rest": t3 - t2, "tracking": spent[0],
             "planning": (t4 - t3) - spent[0]}
    return {"times": times, "total": total, "nodes": int(obj.n), "feasible": plan.feasible, "reason": plan.reason,
            "goal": None if plan.goal is None or plan.goal.phi is None else plan.goal.phi.tolist(),
            "work": plan.work, "motions": plan.stats.get("motions"), "found_by": [r["found_by"] for r in plan.rounds]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "examples" / "solid3d" / "soft_ellipsoid.toml"))
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args(argv)
    runs = [one_run(Path(args.scenario)) for _ in range(args.repeats)]
    keys = list(runs[0]["times"])
    med = {k: float(np.median([r["times"][k] for r in runs])) for k in keys}
    total = float(np.median([r["total"] for r in runs]))
    last = runs[-1]
    print(f"{Path(args.scenario).name}: {last['nodes']} nodes, {args.repeats} run(s), CPU seconds (median)")
    print(f"{'stage':<14} {'seconds':>9} {'share':>7}")
    for k in keys:
        print(f"{k:<14} {med[k]:9.2f} {med[k] / total:7.1%}")
    print(f"{'total':<14} {total:9.2f} {1:7.1%}")
    print(f"feasible {last['feasible']} ({last['reason']}), goal (s, l, r) {last['goal']} m, work {last['work']} J, "
          f"{last['motions']} motions, rounds found by {last['found_by']}")


if __name__ == "__main__":
    main()
