"""The paper's Fig. 3 ellipse under geometrically exact mechanics: our plan, the paper's own path and
the straight squeeze, each replayed by :func:`fingerlift.hollow.exact.nonlinear_report`, and the plan
made with ``[mechanics] model = "nonlinear"``.

Run from the repository root::

    python benchmarks/paper_fig3_exact.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import fingerlift as fl
from fingerlift.hollow.exact import exact_grasp, nonlinear_report
from fingerlift.hollow.exact_edge import check_edge

ROOT = Path(__file__).resolve().parents[1]
MM = 1e-3
# the paper's path in our finger order (its finger 3 is our right finger; docs/paper.md)
PAPER_PATH = MM * np.array([[0, 0, 0, 0], [5.21, -2.23, -5.21, -1.84], [15.21, 11.64, -15.21, 11.62]])


def line(name: str, r: dict) -> str:
    lift = "lifts" if r["lifts_at_goal"] else (f"does not lift (table {r['table_force_at_goal']:.3g} N, "
                                               f"{r['extra_lift'] / MM:.2f} mm more)")
    return (f"{name:34s} {lift}; narrowed-cone margin {r['min_cone_margin_deg']:+.2f} deg, "
            f"true cone {r['min_true_cone_margin_deg']:+.2f} deg; ok={r['ok']}")


def main() -> None:
    sc = fl.load_scenario(ROOT / "examples" / "paper_fig3.toml")
    obj = sc.build_object()
    ours = fl.plan(sc, seed=1, do_replay=False)
    sp_ = ours.space
    r = nonlinear_report(obj, sp_, ours.path.path)
    print(f"exact rest: sag {r['sag'] / MM:.2f} mm (linear {np.linalg.norm(sp_.rest_displacement, axis=1).max() / MM:.2f} mm), "
          f"stable {r['rest_stable']} (stability {r['rest_stability']:.2f})")
    print(line("our linear plan (seed 1)", r))
    print(line("the paper's path", nonlinear_report(obj, sp_, PAPER_PATH)))
    print(line("straight squeeze to our goal", nonlinear_report(obj, sp_, np.array([np.zeros(4), ours.goal.psi]))))
    grasp = exact_grasp(obj, sp_)
    edge = check_edge(grasp, sp_, np.zeros(4), ours.goal.psi, grasp.rest_state())
    print(f"straight squeeze to our goal leaves the narrowed cone at t = {edge.t_exit:.3f} "
          f"({'valid' if edge.valid else 'invalid'})")
    nl = fl.plan(sc.replace(mechanics={"model": "nonlinear"}), seed=1, do_replay=False)
    if nl.feasible:
        rn = nl.to_json()["nonlinear"]
        print(f"exact-model plan: goal {np.round(nl.goal.psi / MM, 2).tolist()} mm, work {1e3 * nl.goal.work:.3f} mJ "
              f"(linear goal {np.round(ours.goal.psi / MM, 2).tolist()} mm, {1e3 * ours.goal.work:.3f} mJ), "
              f"{len(nl.path.path) - 2} turn(s); true-cone margin {rn['min_true_cone_margin_deg']:.2f} deg")
    else:
        print(f"exact-model plan: none ({nl.reason})")


if __name__ == "__main__":
    main()
