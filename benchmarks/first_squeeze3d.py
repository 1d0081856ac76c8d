"""The first step of a 3-D scenario's squeeze, point by point: why a squeeze stops at s = 0.

Builds the scenario's space (``fingerlift.solid3d.space.Space3D.of``), tracks the squeeze
Phi = (s, 0, 0) from the touching start in ``--steps`` equal steps up to ``--s`` (m; without the
validity check, ``fingerlift.solid3d.tracking.track``), and prints for the first tracked state
each fingertip's contact points (feature, force in N, |f_t| / f_n about the fingertip normal, stick
or slip), each fingertip's aggregate |F_t| / F_n against kappa mu, and the table force against the
weight. A finger force with a downward tangential part means the object's material slips upward
along the fingertip: the squeeze pushes the object into the table.

Run ``PYTHONPATH=src python benchmarks/first_squeeze3d.py SCENARIO [--s 2e-4] [--steps 2]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from fingerlift.scenario import load_scenario
from fingerlift.solid3d.contact import SLIP, aggregate
from fingerlift.solid3d.space import Space3D
from fingerlift.solid3d.tracking import track


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--s", type=float, default=2e-4, help="squeeze tracked (m)")
    ap.add_argument("--steps", type=int, default=2, help="equal tracked steps")
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    space = Space3D.of(sc)
    model = space.model
    states = track(model, space.start, space.c0, np.zeros(6), space.psi([args.s, 0.0, 0.0]), fixed=args.steps)
    st = states[1]
    P = model.comp.nodes + st.u
    kmu = space.kappa * model.mu
    print(f"{sc.name}: {model.comp.n} nodes, fingertips at surface nodes {list(space.finger_nodes)}, mu {model.mu:g}, "
          f"kappa mu {kmu:g}; first of {args.steps} steps to s = {args.s:g} m")
    for j in range(len(model.tips)):
        Fn, Ft = aggregate(model, st, j)
        print(f"fingertip {j + 1}: aggregate |F_t| / F_n = {Ft / Fn:.4f} (kappa mu {kmu:g}; "
              f"{'outside' if Ft > kmu * Fn else 'inside'} the narrowed cone)")
        for k in np.flatnonzero(st.finger == j):
            x = sum(w * P[i] for i, w in zip(st.nodes[k], st.weights[k]) if i >= 0)
            n = model.tips[j].offset(x, st.centres[j])
            n = n / np.linalg.norm(n)
            f = st.force[k]
            fn = float(f @ n)
            ratio = float(np.linalg.norm(f - fn * n)) / fn
            feature = st.keys[k][1:] if st.keys else "-"
            print(f"  point {feature}: force {np.round(f, 4).tolist()} N, |f_t| / f_n = {ratio:.4f}, "
                  f"{'slip' if st.mode[k] == SLIP else 'stick'}")
    print(f"table force {st.table_force:.4g} N, weight {model.weight:.4g} N")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
