"""Cost of one 3-D contact state against one sparse factorization of the object's stiffness.

A 6 x 4 x 6 cm box of P1 tetrahedra (``--cells`` per edge, 16 by default: 17^3 = 4,913 nodes,
the size of the ellipsoid example) rests on the table and is squeezed between two spherical
fingertips (radius 1 cm, mu = 0.8) by 0.5 mm each. The table gives, each the median of
``--repeats`` runs in seconds:

* ``factor``: one sparse LU factorization of K with the six rigid modes pinned (scipy's SuperLU),
  the unit everything is measured in;
* ``model``: :meth:`fingerlift.solid3d.contact.ContactModel.of` (the factorization and the
  surface incidences);
* ``rest``: the resting state on the frictionless table (its compliance columns solved on demand);
* ``state``: one contact state, a squeeze step from the touching start (the compliance columns of
  every contact dof, table and fingertips, solved afresh; the semi-smooth Newton iterations and
  the geometry updates);

and the ratios model / factor and state / factor. The box is the tests' scikit-fem assembly
(tests/solid3d/blocks3d.py).

BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.

Run ``python benchmarks/bench_contact3d.py [--cells N] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "solid3d"))
from blocks3d import Block  # noqa: E402

from fingerlift.scenario import Friction  # noqa: E402
from fingerlift.solid3d.contact import ContactModel, solve_step  # noqa: E402
from fingerlift.solid3d.model import Fingertip, rigid_modes3  # noqa: E402
from fingerlift.solid3d.tracking import rest_state, touching_start  # noqa: E402


def _median(f, repeats):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    n = args.cells
    obj = Block(np.linspace(-0.03, 0.03, n + 1), np.linspace(0, 0.04, n + 1), np.linspace(-0.03, 0.03, n + 1))
    K = sp.csr_matrix(obj.stiffness())
    free = np.arange(6, 3 * len(obj.nodes))  # any six pinned dofs: the same fill as the model's

    def factor():
        return spla.splu(K[free][:, free].tocsc(), permc_spec="MMD_AT_PLUS_A")

    rigid_modes3(obj.nodes)
    t_factor, _ = _median(factor, args.repeats)
    tips = [Fingertip(0.01), Fingertip(0.01)]
    t_model, model = _median(lambda: ContactModel.of(obj, tips, Friction(0.8)), args.repeats)
    t_rest, rest = _median(lambda: rest_state(ContactModel.of(obj, tips, Friction(0.8))), 1)
    t_rest -= t_model
    X = obj.nodes
    ends = [int(np.argmin(np.linalg.norm(X - p, axis=1))) for p in ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0])]
    rest = rest_state(model)
    start = touching_start(model, rest, ends)
    target = start.centres + [[0.0005, 0, 0], [-0.0005, 0, 0]]

    def state():
        m = ContactModel(model.comp, model.tips, model.friction, model.edges, model.edge_pairs, model.node_pairs)
        m.comp._cols.clear()  # the columns of the contact dofs are part of the state's cost
        return solve_step(m, start, target)

    t_state, st = _median(state, args.repeats)
    print(f"{len(X)} nodes, {len(obj.surface)} surface triangles, {len(st.finger)} contact points "
          f"(finger force {np.linalg.norm(st.finger_force(0)):.3g} N)")
    print("| factor (s) | model (s) | rest (s) | state (s) | model / factor | state / factor |")
    print("|---|---|---|---|---|---|")
    print(f"| {t_factor:.3g} | {t_model:.3g} | {t_rest:.3g} | {t_state:.3g} | {t_model / t_factor:.2f} | "
          f"{t_state / t_factor:.2f} |")


if __name__ == "__main__":
    main()
