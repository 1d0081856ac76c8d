"""Exact mechanics against a baseline revision, side by side in one run: per placement, and whole sweeps.

1. Exact planning per placement (``bench_exact_sweep.py``'s measurement: the ellipse, stride 6, trial 0,
   ``--max-iterations 200``, ``[mechanics] model = "nonlinear"``, ``plan(..., certify=False)``, CPU time
   ``time.process_time`` of the ``plan`` call): ``--sample N`` placements, the new code and (with
   ``--baseline REV``) revision REV planned alternately placement by placement in two worker processes;
   each worker plans one placement off the sample first, untimed (imports, and the compiled kernels'
   load from numba's cache), then the sample. Median, 90th percentile and maximum CPU per placement,
   the ratios old/new, and how many results are identical (planned, found_by, reason, goal and work,
   the straight squeeze's verdict, the paths: floats in full repr).
2. Sweeps, wall time of ``fingerlift sweep examples/ellipse_hollow.toml --trials 1 --max-iterations 200
   --workers W`` in a fresh process each (start-up, imports and the kernels' load included): the linear
   and the exact (``--mechanics nonlinear``) sweep at stride 12 with the new code, the exact one with the
   baseline too, and with ``--stride6`` the exact sweep at stride 6 (new code; ``--stride6-baseline``
   also the old, which took 1,333 to 1,793 s). The verdict counts of each store, and whether old and new
   stores give every placement the same verdict.

0. With ``--first-call``: the compiled kernels' first-call cost, a fresh process's first exact solves with an
   empty numba cache (``NUMBA_CACHE_DIR`` a new folder: compiling), again with that cache (loading), and by
   the NumPy path (``FINGERLIFT_EXACT_KERNELS=numpy``).

BLAS threads 1. Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_exact_speed.py --sample 20 --baseline REV [--workers 2] [--stride6]
        [--no-sweeps] [--no-placements] [--first-call]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_exact_sweep as bes  # noqa: E402  (the per-placement worker and the sample)

ROOT = HERE.parent
EXAMPLE = ROOT / "examples" / "ellipse_hollow.toml"


def quantile(values, q: float) -> float:
    """The q-quantile by linear interpolation between order statistics (numpy's default)."""
    v = sorted(values)
    if not v:
        return float("nan")
    x = q * (len(v) - 1)
    i = int(x)
    return v[i] if i + 1 >= len(v) else v[i] + (x - i) * (v[i + 1] - v[i])


def stats(cpu) -> str:
    return (f"median {statistics.median(cpu):6.2f} s, p90 {quantile(cpu, 0.9):6.2f} s, max {max(cpu):6.2f} s, "
            f"total {sum(cpu):7.1f} s")


FIRST_SOLVE = """
import time
t0 = time.perf_counter()
import fingerlift as fl
from fingerlift.fem.exact_grasp import ExactGrasp
from fingerlift.fem.exact_rest import exact_rest
from fingerlift.fem.exact_ring import ExactRing
sc = fl.load_scenario({example!r})
obj = sc.build_object()
t1 = time.perf_counter()
ring = ExactRing.from_object(obj)
rest = exact_rest(ring, sc.support_nodes)
grasp = ExactGrasp(ring, rest, (30, 90), sc.support_nodes)
state = grasp.solve([0.003, 0.01, -0.003, 0.01])
grasp.rates(state, [1.0, 0.0, -1.0, 0.0])
t2 = time.perf_counter()
ring = ExactRing.from_object(obj)
rest = exact_rest(ring, sc.support_nodes)
grasp = ExactGrasp(ring, rest, (30, 90), sc.support_nodes)
state = grasp.solve([0.003, 0.01, -0.003, 0.01])
grasp.rates(state, [1.0, 0.0, -1.0, 0.0])
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def first_call(tmp: Path) -> None:
    """The kernels' first-call cost: a fresh process's first exact solves (rest, one held state, one
    path tangent) with an empty numba cache (compiling), with that cache filled (loading), and by the
    NumPy path; the same solves a second time in the process beside each."""
    print("\n0. first exact solves in a fresh process (wall s): imports + scenario | first rest, state, tangent | "
          "the same again")
    code = FIRST_SOLVE.format(example=str(EXAMPLE))
    cache = tmp / "numba-cache"
    for name, extra in (("numba, empty cache (compile)", {"NUMBA_CACHE_DIR": str(cache)}),
                        ("numba, cache filled (load)", {"NUMBA_CACHE_DIR": str(cache)}),
                        ("NumPy path", {"FINGERLIFT_EXACT_KERNELS": "numpy"})):
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), **extra}
        got = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        a, b, c = (float(x) for x in got.stdout.split())
        print(f"  {name:<30} {a:7.2f} | {b:7.2f} | {c:7.3f}", flush=True)


def placements(args, src: dict) -> None:
    pairs = bes.sample(args.stride, args.sample)
    allp = bes.sample(args.stride, 10 * args.sample)
    warm = next(p for p in allp if p not in pairs)  # one placement off the sample, planned untimed
    workers = {name: bes.Worker(path) for name, path in src.items()}
    try:
        names = list(workers)
        for w in workers.values():
            w.plan(warm)
        print(f"\n1. exact planning per placement: stride {args.stride}, {len(pairs)} placements (warm-up {warm} "
              f"untimed), trial 0, max_iterations {bes.MAX_ITERATIONS}; CPU s of plan()")
        print(f"{'placement':>12}" + "".join(f"{n + ' s':>10}" for n in names)
              + (f"{'old/new':>9}{'same':>6}" if len(names) == 2 else "") + "  result (new)")
        out = {n: [] for n in names}
        for pair in pairs:
            got = {n: workers[n].plan(pair) for n in names}
            for n in names:
                out[n].append(got[n])
            line = f"{pair!s:>12}" + "".join(f"{got[n]['cpu']:>10.2f}" for n in names)
            if len(names) == 2:
                o, w = got["old"], got["new"]
                line += f"{o['cpu'] / max(w['cpu'], 1e-9):>9.2f}{'yes' if o['digest'] == w['digest'] else 'NO':>6}"
            s = got["new"]["summary"]
            line += "  " + (f"planned ({s['found_by']})" if s["planned"] else
                            ("no goal" if s["goal"] is None else "goal, no path"))
            print(line, flush=True)
        print()
        for n in names:
            cpu = [r["cpu"] for r in out[n]]
            print(f"  {n}: {stats(cpu)}; planned {sum(r['summary']['planned'] for r in out[n])} of {len(cpu)}")
        if len(names) == 2:
            co, cn = [r["cpu"] for r in out["old"]], [r["cpu"] for r in out["new"]]
            ratios = [o / max(w, 1e-9) for o, w in zip(co, cn)]
            same = sum(o["digest"] == w["digest"] for o, w in zip(out["old"], out["new"]))
            same_plan = sum(o["summary"]["planned"] == w["summary"]["planned"] and
                            o["summary"]["found_by"] == w["summary"]["found_by"]
                            for o, w in zip(out["old"], out["new"]))
            diff = max(bes.largest_difference(o["summary"], w["summary"]) for o, w in zip(out["old"], out["new"]))
            print(f"  old/new: median {statistics.median(co) / max(statistics.median(cn), 1e-9):.2f}x, "
                  f"p90 {quantile(co, 0.9) / max(quantile(cn, 0.9), 1e-9):.2f}x, max {max(co) / max(max(cn), 1e-9):.2f}x, "
                  f"total {sum(co) / max(sum(cn), 1e-9):.2f}x, median of the per-placement ratios "
                  f"{statistics.median(ratios):.2f}x")
            print(f"  results: identical (every float) {same} of {len(pairs)}, same outcome (planned, found_by) "
                  f"{same_plan} of {len(pairs)}, largest goal/path difference {diff:.3g} m")
    finally:
        for w in workers.values():
            w.close()


def verdicts(path: Path) -> dict:
    with sqlite3.connect(path) as conn:
        return {(i, j): v for i, j, v in conn.execute("SELECT finger1, finger2, verdict FROM verdicts")}


def counts(v: dict) -> str:
    out = {}
    for x in v.values():
        out[x] = out.get(x, 0) + 1
    return ", ".join(f"{k} {out[k]}" for k in sorted(out))


def sweep(src: Path, out: Path, stride: int, mechanics: str, workers: int) -> float:
    """Wall time (s) of one ``fingerlift sweep`` in a fresh process importing fingerlift from ``src``."""
    cmd = [sys.executable, "-c", "import sys; from fingerlift.cli import main; sys.exit(main(sys.argv[1:]))", "sweep",
           str(EXAMPLE), "--out", str(out), "--stride", str(stride), "--trials", "1", "--workers", str(workers),
           "--max-iterations", "200", "--mechanics", mechanics]
    t0 = time.perf_counter()
    subprocess.run(cmd, env={**os.environ, "PYTHONPATH": str(src)}, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def sweeps(args, src: dict, tmp: Path) -> None:
    print(f"\n2. sweeps: wall time of `fingerlift sweep` (trials 1, max-iterations 200, {args.workers} workers), "
          "fresh process each")
    runs = [("new", 12, "linear"), ("new", 12, "nonlinear")]
    if "old" in src:
        runs.append(("old", 12, "nonlinear"))
    if args.stride6:
        runs.append(("new", 6, "nonlinear"))
        if "old" in src and args.stride6_baseline:
            runs.append(("old", 6, "nonlinear"))
    wall, stores = {}, {}
    for name, stride, mech in runs:
        store = tmp / f"{name}-{stride}-{mech}.sqlite"
        wall[name, stride, mech] = t = sweep(src[name], store, stride, mech, args.workers)
        stores[name, stride, mech] = v = verdicts(store)
        print(f"  {name:>3} stride {stride:>2} {mech:>9}: {t:8.1f} s wall, {len(v)} placements ({counts(v)})", flush=True)
    lin, nl = wall["new", 12, "linear"], wall["new", 12, "nonlinear"]
    print(f"  stride 12: exact / linear (new) {nl / lin:.2f}x")
    for stride in (12, 6):
        if ("old", stride, "nonlinear") in wall:
            o, n = ("old", stride, "nonlinear"), ("new", stride, "nonlinear")
            diff = sorted(p for p in stores[n] if stores[o].get(p) != stores[n][p])
            print(f"  stride {stride}: exact old / new {wall[o] / wall[n]:.2f}x (old/linear {wall[o] / lin:.2f}x); "
                  f"verdicts differing {len(diff)}{': ' + str(diff[:20]) if diff else ''}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stride", type=int, default=6, help="the placements' stride (part 1)")
    ap.add_argument("--sample", type=int, default=20)
    ap.add_argument("--baseline", default=None, help="a git revision run side by side (old)")
    ap.add_argument("--workers", type=int, default=2, help="sweep workers (part 2)")
    ap.add_argument("--stride6", action="store_true", help="also the stride-6 exact sweep (new)")
    ap.add_argument("--stride6-baseline", action="store_true", help="and the old revision's stride-6 exact sweep")
    ap.add_argument("--first-call", action="store_true", help="also the kernels' first-call cost (part 0)")
    ap.add_argument("--no-sweeps", action="store_true")
    ap.add_argument("--no-placements", action="store_true")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="fingerlift-speed-"))
    src = {"new": ROOT / "src"}
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        rev = None
        if args.baseline:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(tmp / "wt"),
                            args.baseline], check=True)
            rev = subprocess.run(["git", "-C", str(tmp / "wt"), "rev-parse", "--short", "HEAD"], capture_output=True,
                                 text=True, check=True).stdout.strip()
            src = {"old": tmp / "wt" / "src", **src}
        print(f"exact mechanics speed: new = {head}{' + changes' if dirty else ''}"
              + (f", old = {args.baseline} ({rev})" if rev else "")
              + f"; Python {sys.version.split()[0]}, {os.cpu_count()} CPUs, BLAS threads "
              f"{os.environ['OPENBLAS_NUM_THREADS']}, FINGERLIFT_EXACT_KERNELS="
              f"{os.environ.get('FINGERLIFT_EXACT_KERNELS', '(unset: numba)')}, load average {os.getloadavg()[0]:.2f}")
        if args.first_call:
            first_call(tmp)
        if not args.no_placements:
            placements(args, src)
        if not args.no_sweeps:
            sweeps(args, src, tmp)
        print(f"\nload average at the end {os.getloadavg()[0]:.2f}")
    finally:
        if args.baseline:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "wt")], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
