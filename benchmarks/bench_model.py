"""How the FEM models scale: assembly, factorization and reduced stiffness.

Rings (:class:`fingerlift.fem.ring.RingObject`) of 100 to 100,000 nodes are condensed onto the six
contact dofs of the paper (two finger nodes' x, y and two support nodes' y); solids
(:class:`fingerlift.fem.solid.SolidObject`) of 1,000 to 200,000 triangles onto 32 dofs (x, y of
16 boundary nodes spread around the outline). Each time is the median of a few repeats, in
seconds; the growth exponent p of t ~ size^p is fitted by least squares of log t on log size.

BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says
otherwise: on a small shared machine, idle-spinning BLAS threads make the dense parts of the
condensation several times slower and the timings meaningless.

Run ``python benchmarks/bench_model.py [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

from fingerlift.fem.mechanics import Condensation  # noqa: E402
from fingerlift.fem.ring import RingObject  # noqa: E402
from fingerlift.fem.solid import SolidObject  # noqa: E402
from fingerlift.geometry import ellipse_outline  # noqa: E402

WIDTH, HEIGHT = 0.164, 0.118  # m, the paper's ellipse
TRIANGLES_PER_NB2 = 1480 / 74**2  # triangles of a default mesh per boundary node squared (measured)
STAGES = ("assemble", "factor", "condense")


def median_time(fn, repeats: int) -> tuple[float, object]:
    """Median wall time (s) of ``fn()`` over ``repeats`` calls, and its last result."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def factor_time(K: sp.spmatrix, dofs: np.ndarray, repeats: int) -> float:
    """Median time (s) of the sparse LU of K_ii, the matrix that :class:`Condensation` factorizes."""
    free = np.setdiff1d(np.arange(K.shape[0]), dofs)
    K_ii = sp.csr_matrix(K)[free][:, free].tocsc()
    return median_time(lambda: spla.splu(K_ii), repeats)[0]


def bench(obj, dofs: np.ndarray, repeats: int) -> dict:
    """Times of one object: assembly of K and G, factorization of K_ii, condensation onto dofs."""
    t_asm, (K, G) = median_time(lambda: (obj.stiffness(), obj.gravity()), repeats)
    t_cond, cond = median_time(lambda: Condensation.of(K, G, dofs), repeats)
    assert cond.C.shape == (len(dofs), len(dofs))
    return {"dofs": 2 * obj.n, "assemble": t_asm, "factor": factor_time(K, dofs, repeats), "condense": t_cond}


def ring_row(n: int, repeats: int) -> dict:
    ring = RingObject(ellipse_outline(WIDTH, HEIGHT, n), 5e7, 1000.0, 0.0018, 0.012)
    fingers, supports = (n // 4, 3 * n // 4), (0, n - 1)
    dofs = np.array([2 * fingers[0], 2 * fingers[0] + 1, 2 * fingers[1], 2 * fingers[1] + 1, 2 * supports[0] + 1, 2 * supports[1] + 1])
    return {"size": n, **bench(ring, dofs, repeats)}


def solid_row(target: int, repeats: int) -> dict:
    nb = max(16, int(round(np.sqrt(target / TRIANGLES_PER_NB2))))
    t_mesh, solid = median_time(
        lambda: SolidObject.from_outline(ellipse_outline(WIDTH, HEIGHT, nb), 5e5, 0.3, 500.0, 0.012), min(repeats, 2)
    )
    picked = np.linspace(0, nb, 16, endpoint=False).astype(int)
    dofs = np.column_stack([2 * picked, 2 * picked + 1]).ravel()
    return {"size": len(solid.triangles), "boundary_nodes": nb, "mesh": t_mesh, **bench(solid, dofs, repeats)}


def growth(rows: list[dict], key: str) -> float:
    """Least-squares slope of log(time) on log(size)."""
    size = np.log([r["size"] for r in rows])
    t = np.log([max(r[key], 1e-9) for r in rows])
    return float(np.polyfit(size, t, 1)[0])


def print_table(title: str, unit: str, rows: list[dict], keys: tuple[str, ...]) -> dict:
    print(f"\n{title}")
    print(f"{unit:>10} {'dofs':>9} " + " ".join(f"{k + ' (s)':>13}" for k in keys))
    for r in rows:
        print(f"{r['size']:>10} {r['dofs']:>9} " + " ".join(f"{r[k]:>13.4f}" for k in keys))
    exponents = {k: growth(rows, k) for k in keys}
    print(f"{'growth p':>20} " + " ".join(f"{exponents[k]:>13.2f}" for k in keys))
    return exponents


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes only (well under a minute)")
    parser.add_argument("--json", metavar="FILE", help="also write the figures to FILE as JSON")
    args = parser.parse_args(argv)
    if args.quick:
        ring_sizes, solid_sizes, repeats = [100, 300, 1000, 3000, 10000, 30000], [1000, 3000, 10000, 30000], 3
    else:
        ring_sizes = [100, 300, 1000, 3000, 10000, 30000, 100000]
        solid_sizes, repeats = [1000, 3000, 10000, 30000, 100000, 200000], 3
    threads = os.environ["OPENBLAS_NUM_THREADS"]
    print(f"fingerlift model benchmark: median of {repeats} repeats, Python {platform.python_version()}, "
          f"{platform.machine()}, {os.cpu_count()} cores, BLAS threads {threads}")

    rings = [ring_row(n, repeats) for n in ring_sizes]
    ring_p = print_table("Rings: condensed onto 6 contact dofs", "nodes", rings, STAGES)
    solids = [solid_row(m, repeats) for m in solid_sizes]
    solid_p = print_table("Solids: condensed onto 32 boundary dofs", "triangles", solids, ("mesh",) + STAGES)
    if args.json:
        report = {"repeats": repeats, "blas_threads": threads, "rings": {"rows": rings, "growth": ring_p}, "solids": {"rows": solids, "growth": solid_p}}
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
