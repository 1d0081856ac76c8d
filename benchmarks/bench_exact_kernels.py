"""The parts of one Newton iteration of the exact ring, each timed in a compiled loop (no Python
between calls): the gradient, the Hessian's entries on the sparse pattern, the band Cholesky
factor of the free-dof block and one solve with it, on the ellipse example's exact rest state
held at fingers (30, 90) and the two supports.

Run from the repository root (microseconds per call, the median of ``--repeats`` loops of
``--calls`` calls)::

    PYTHONPATH=src python benchmarks/bench_exact_kernels.py [--calls 2000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numba
import numpy as np

import fingerlift as fl
from fingerlift.fem import exact_kernels
from fingerlift.fem.exact_rest import exact_rest
from fingerlift.fem.exact_ring import ExactRing

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ellipse_hollow.toml"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    jit = exact_kernels.get()

    @numba.njit
    def loop_gradient(N, u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, ka, kb):
        s = 0.0
        for _ in range(N):
            s += jit.gradient(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, ka, kb)[0]
        return s

    @numba.njit
    def loop_hessian(N, u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, ka, kb, scatter, nnz):
        s = 0.0
        for _ in range(N):
            s += jit.hessian_data(u, a, b, p, i, q, s_in, s_out, D0T, Phi, L, ka, kb, scatter, nnz)[0]
        return s

    @numba.njit
    def loop_cholesky(N, H, keep, flat, w, m):
        s = 0.0
        for _ in range(N):
            s += jit.band_cholesky(H, keep, flat, w, m)[0][0, 0]
        return s

    @numba.njit
    def loop_solve(N, c, w, place, rhs):
        s = 0.0
        for _ in range(N):
            s += jit.cholesky_solve(c, w, place, rhs)[0]
        return s

    sc = fl.load_scenario(EXAMPLE)
    ring = ExactRing.from_object(sc.build_object())
    rest = exact_rest(ring, sc.support_nodes)
    u = np.ascontiguousarray(rest.displacement.ravel())
    s1, s2 = sc.support_nodes
    fixed = np.sort(np.array([60, 61, 180, 181, 2 * s1 + 1, 2 * s2 + 1]))
    pat = ring._free_pattern(fixed)
    free, place, keep, flat, w = pat[0], pat[2], pat[3], pat[4], pat[5]
    m = len(free)
    kern, scatter, nnz = ring._kern, ring._kern_scatter, len(ring._rows)
    H = jit.hessian_data(u, *kern, scatter, nnz)
    c, ok = jit.band_cholesky(H, keep, flat, w, m)
    assert ok
    rhs = np.ones(m)
    runs = {
        "gradient": lambda N: loop_gradient(N, u, *kern),
        "Hessian entries": lambda N: loop_hessian(N, u, *kern, scatter, nnz),
        "band Cholesky": lambda N: loop_cholesky(N, H, keep, flat, w, m),
        "Cholesky solve": lambda N: loop_solve(N, c, w, place, rhs),
    }
    print(f"exact ring kernels: {ring.n} nodes, {m} free dofs, half-bandwidth {w}, {nnz} Hessian entries; "
          f"load average {os.getloadavg()[0]:.2f}; microseconds per call (median of {args.repeats} x {args.calls})")
    for name, run in runs.items():
        run(1)  # compile
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            run(args.calls)
            times.append((time.perf_counter() - t0) / args.calls * 1e6)
        print(f"  {name:<16} {statistics.median(times):8.2f}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
