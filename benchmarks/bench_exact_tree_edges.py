"""The edges the exact tree search follows, counted: for each placement (planned as
bench_exact_sweep.py's worker plans it), the edges ``check_edge`` followed in the tree search, how
many started at the rest state, how many distinct directions those had and the largest angle
between them, their exits and equilibria. ``--near-rtol 0`` turns the tree's edge reuse
(``exact_tree.NEAR_RTOL``) off (only bit-identical repeats are then reused, as before it).

    PYTHONPATH=src python benchmarks/bench_exact_tree_edges.py --pairs '6,30;36,72' [--near-rtol 0]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

import fingerlift as fl  # noqa: E402
import fingerlift.hollow.exact_tree as exact_tree  # noqa: E402
from fingerlift.hollow.sweeper import HollowSweeper  # noqa: E402
from fingerlift.plan import plan  # noqa: E402
from fingerlift.sweep import trial_seed  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ellipse_hollow.toml"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", required=True)
    ap.add_argument("--near-rtol", type=float, default=None)
    args = ap.parse_args(argv)
    if args.near_rtol is not None:
        exact_tree.NEAR_RTOL = args.near_rtol
    sc = fl.load_scenario(EXAMPLE).replace(planner={"max_iterations": 200}, mechanics={"model": "nonlinear"})
    sweeper = HollowSweeper(sc)
    log = []
    follow = exact_tree.check_edge

    def counted(grasp, space, a, b, start, *rest, **kw):
        e = follow(grasp, space, a, b, start, *rest, **kw)
        log.append((not np.any(start.finger_forces), np.asarray(b, float) - np.asarray(a, float), e.t_exit, e.solves))
        return e

    exact_tree.check_edge = counted
    print(f"NEAR_RTOL {exact_tree.NEAR_RTOL:g}")
    for pair in [tuple(int(v) for v in p.split(",")) for p in args.pairs.split(";")]:
        space, goal, straight = sweeper.model(pair)
        log.clear()
        r = plan(sc, trial_seed(sc, pair, 0), do_replay=False, space=space, goals=(goal, straight), certify=False)
        rest = [x for x in log if x[0]]
        line = f"{pair}: planned {bool(r.feasible)}; tree edges {len(log)}, equilibria {sum(x[3] for x in log)}"
        if rest:
            d = np.array([x[1] for x in rest])
            n = d / np.linalg.norm(d, axis=1, keepdims=True)
            angle = float(np.arccos(np.clip(n @ n[0], -1, 1)).max())
            exits = sorted({round(x[2], 6) for x in rest})
            line += (f"; from rest {len(rest)} ({len({x.tobytes() for x in d})} distinct motions, largest angle to the "
                     f"first {angle:.2g} rad, exits t = {exits[:4]}{' ...' if len(exits) > 4 else ''}, equilibria "
                     f"{sum(x[3] for x in rest)})")
        print(line, flush=True)


if __name__ == "__main__":
    main()
