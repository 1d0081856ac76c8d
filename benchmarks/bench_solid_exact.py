"""Cost of the exact-mechanics check of a solid plan, side by side with the linear plan it checks.

For ``examples/ellipse_solid.toml`` and seeds 0 .. R-1, interleaved seed by seed:

* ``plan``: :func:`fingerlift.solid.plan.plan_solid` (the paper's linear mechanics), no figures;
* ``check``: :func:`fingerlift.solid.exact.check_solid_plan` of that plan: the exact rest (with its
  stability test), every reported state recomputed (St. Venant-Kirchhoff, same mesh), the goal's
  table contact and the report;
* ``check / plan``: the ratio of the two medians;
* ``one state``: one exact state (the goal) from the linear state, by the boundary chord
  iteration, and by plain Newton (``chord=False``), median of 5.

Times are medians in seconds. BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or
OMP_/MKL_NUM_THREADS) says otherwise.

Run ``python benchmarks/bench_solid_exact.py [--repeats R]``.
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
from fingerlift.scenario import Friction  # noqa: E402
from fingerlift.solid.exact import Checker, check_solid_plan  # noqa: E402
from fingerlift.solid.plan import plan_solid  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ellipse_solid.toml"


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="seeds (plans) to time")
    args = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    scenario = fl.load_scenario(EXAMPLE)
    plan_solid(scenario, seed=0)  # warm-up (imports, caches)
    plans, checks, states, last = [], [], [], None
    for seed in range(args.repeats):
        tp, plan = timed(lambda seed=seed: plan_solid(scenario, seed=seed))
        if not plan.feasible:
            print(f"seed {seed}: no plan ({plan.reason})")
            continue
        tc, check = timed(lambda plan=plan: check_solid_plan(plan))
        plans.append(tp)
        checks.append(tc)
        states.append(len(plan.states))
        last = (plan, check)
    if last is None:
        print("no feasible plan to check")
        return 1
    plan, check = last
    g = plan.scenario.spec.grasp
    goal = plan.states[-1]
    u_lin = plan.space.model.full_displacement(goal.state).ravel()
    one = {}
    for name, chord in (("chord", True), ("newton", False)):
        chk = Checker(plan.space.obj, g.finger_radius, Friction(g.mu, g.kappa), chord=chord)
        chk.place_fingers(plan.space.start, check.rest)
        st = chk.frame(goal.state)
        one[name] = float(np.median([timed(lambda c=chk, s=st: c.state(goal.phi, s, u_lin))[0] for _ in range(5)]))
    mp, mc = float(np.median(plans)), float(np.median(checks))
    print(f"example: {EXAMPLE.name}, {plan.space.obj.n} mesh nodes, {len(plan.space.obj.triangles)} triangles, "
          f"median {int(np.median(states))} reported states, {len(plans)} plans")
    print(f"{'':28s}{'median s':>10s}")
    print(f"{'linear plan (plan_solid)':28s}{mp:10.3f}")
    print(f"{'exact check':28s}{mc:10.3f}")
    print(f"{'check / plan':28s}{mc / mp:10.3f}")
    print(f"{'one state, boundary chord':28s}{one['chord']:10.4f}")
    print(f"{'one state, plain Newton':28s}{one['newton']:10.4f}")
    print(f"report of the last plan: ok={check.report['ok']}, modes_consistent={check.report['modes_consistent']}, "
          f"first_inconsistent_state={check.report['first_inconsistent_state']}, "
          f"min_cone_margin_deg={check.report['min_cone_margin_deg']:.3f}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
