"""Where the exact tree search's time goes, from a cProfile of exact plans (pstats file): the
shares of ``tree_search``'s cumulative time taken by the edge check and its parts, the compiled
kernels, the steering and the sampler.

Make the profile with a CPU clock, then read it::

    PYTHONPATH=src python benchmarks/bench_exact_sweep.py --pairs '66,114;42,78;6,30;36,72;36,66' \\
        --profile prof.pstats --profile-clock cpu
    python benchmarks/bench_exact_profile_shares.py prof.pstats

(the first placement, planned by a straight squeeze, loads numba's cache inside the profile but
outside the tree search). The profiler's overhead falls on Python calls, not on compiled code, so
the compiled share of an unprofiled run is larger than the profiled share printed here.
"""

from __future__ import annotations

import pstats
import sys


def shares(path: str) -> list[str]:
    st = pstats.Stats(path).stats

    def rows(name, file):
        return [v for (f, _, fn), v in st.items() if fn == name and file in f]

    def cum(name, file):
        return sum(v[3] for v in rows(name, file))

    def own(name, file):
        return sum(v[2] for v in rows(name, file))

    def calls(name, file):
        return sum(v[1] for v in rows(name, file))

    tree, plan, goal = cum("tree_search", "exact_tree"), cum("plan_exact", "exact_plan"), cum("exact_goal", "exact_plan")
    edge, solve = cum("check_edge", "exact_edge"), cum("solve", "exact_grasp")
    rates = cum("constraint_values", "exact_edge")
    kernels = sum(own(n, "exact_kernels_jit") for n in ("iterate", "held_rate", "predict", "gradient", "tangent_factor",
                                                         "hessian_data", "continuation", "tangent_solve"))
    pct = lambda x: f"{100 * x / tree:5.1f} %"
    return [
        f"profiled: plan_exact {plan:.2f} s, tree_search {tree:.2f} s ({100 * tree / plan:.0f} %), "
        f"exact_goal {goal:.2f} s ({100 * goal / plan:.1f} %)",
        f"edges followed (check_edge) {calls('check_edge', 'exact_edge')}, equilibria (ExactGrasp.solve) "
        f"{calls('solve', 'exact_grasp')}, path tangents (ExactGrasp.rates) {calls('rates', 'exact_grasp')}",
        "shares of tree_search:",
        f"  check_edge                                      {pct(edge)}",
        f"    equilibria (ExactGrasp.solve)                 {pct(solve)}",
        f"    path tangents, constraint rates               {pct(rates)}",
        f"    the rest of check_edge (step control, margins){pct(edge - solve - rates)}",
        f"  compiled kernels (own time)                     {pct(kernels)}",
        f"  project (steering)                              {pct(cum('project', 'exact_tree'))}",
        f"  local_constraints (steering)                    {pct(cum('local_constraints', 'exact_tree'))}",
        f"  the sampler                                     {pct(cum('__call__', 'exact_tree'))}",
        f"  _grow's own lines (nearest neighbour, lists)    {pct(own('_grow', 'exact_tree'))}",
    ]


if __name__ == "__main__":
    print("\n".join(shares(sys.argv[1])))
