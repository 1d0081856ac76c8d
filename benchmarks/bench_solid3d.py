"""Cost of a 3-D object's model against one sparse factorization of its stiffness.

The soft ellipsoid of ``examples/solid3d/soft_ellipsoid.toml`` (about 5,000 nodes, P1,
graded toward the fingertips and the table) is built and rested on the table; the table gives
the median over ``--repeats`` runs (seconds) of

* ``mesh``: gmsh's tetrahedral mesh of the shape (:func:`fingerlift.fem.mesh3d.tetrahedralize`);
* ``assemble``: K and G by scikit-fem (:meth:`Solid3D.stiffness`, :meth:`Solid3D.gravity`);
* ``rest``: :func:`fingerlift.fem.rest3d.rest_state` (the condensation onto the candidate table
  nodes: one factorization and one solve per candidate node, then the dense active-set iteration);
* ``factorize``: one sparse LU of K with six support dofs removed (the factorization the
  condensation does, SuperLU in its symmetric mode), the yardstick;
* ``solve``: one solve with that factor;

and each as a multiple of ``factorize``. BLAS runs single-threaded unless
OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.

Run ``PYTHONPATH=src python benchmarks/bench_solid3d.py [--repeats R]``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import numpy as np  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

import fingerlift as fl  # noqa: E402
from fingerlift.fem.mechanics import complement_dofs  # noqa: E402
from fingerlift.fem.mesh3d import tetrahedralize  # noqa: E402
from fingerlift.fem.rest3d import rest_state  # noqa: E402
from fingerlift.fem.solid3d import Solid3D, node_dofs  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "solid3d" / "soft_ellipsoid.toml"


def once() -> dict:
    sc = fl.load_scenario(EXAMPLE)
    m = sc.spec.material
    out = {}
    t = time.perf_counter()
    v, tets = tetrahedralize(sc.size_field, shape=sc.shape)
    out["mesh"] = time.perf_counter() - t
    obj = Solid3D.from_tets(v, tets, m.young, m.poisson, m.density, order=sc.spec.object.order)
    t = time.perf_counter()
    K, G = obj.stiffness(), obj.gravity()
    out["assemble"] = time.perf_counter() - t
    t = time.perf_counter()
    rest = rest_state(obj)
    out["rest"] = time.perf_counter() - t
    fixed = node_dofs(rest.table_contacts[:3])  # three nodes: the six rigid modes
    free = complement_dofs(K.shape[0], fixed)
    Kff = K[free][:, free].tocsc()
    t = time.perf_counter()
    lu = spla.splu(Kff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    out["factorize"] = time.perf_counter() - t
    t = time.perf_counter()
    lu.solve(G[free])
    out["solve"] = time.perf_counter() - t
    out.update(nodes=obj.n, tetrahedra=len(obj.elements), candidates=len(rest.candidates),
               contacts=len(rest.table_contacts), fill=lu.L.nnz + lu.U.nnz)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    runs = [once() for _ in range(args.repeats)]
    first = runs[0]
    print(f"soft ellipsoid: {first['nodes']} nodes, {first['tetrahedra']} tetrahedra, {first['candidates']} candidate "
          f"table nodes, {first['contacts']} contacts; LU fill {first['fill']:,} ({args.repeats} runs, medians)")
    fact = float(np.median([r["factorize"] for r in runs]))
    print(f"{'step':<10} {'seconds':>9} {'x factorize':>12}")
    for key in ("mesh", "assemble", "rest", "factorize", "solve"):
        med = float(np.median([r[key] for r in runs]))
        print(f"{key:<10} {med:9.3f} {med / fact:12.2f}")


if __name__ == "__main__":
    main()
