"""Exact-mechanics planning per placement, as the exact sweep plans it, optionally old beside new.

The exact sweep of docs/exact-mechanics.md (``fingerlift sweep examples/ellipse_hollow.toml --stride 6 --trials 1
--max-iterations 200 --mechanics nonlinear``) plans every placement's trial 0 with
``fingerlift.plan.plan(scenario, trial_seed(scenario, pair, 0), do_replay=False, space=space,
goals=goals, certify=False)`` under ``[mechanics] model = "nonlinear"`` (exact rest, exact goal,
exact straight squeeze, the re-targeted linear path, the tree search under exact mechanics). This
script does the same on a fixed, deterministic sample of those placements: ``--sample N`` of the
stride's placements off the supports, evenly spaced in the sweep's order (the first, then every
len / N-th), and prints for each the CPU time (``time.process_time``) of that ``plan`` call (the
placement's linear model and goals, built once per placement by the sweep's
``HollowSweeper.model``, are not timed), then the median and the total.

With ``--baseline REV`` the git revision REV is checked out into a temporary worktree
(``git worktree add --detach``) and planned in a second Python process that imports fingerlift from
it; the two processes (old and new) plan the sample alternately, placement by placement, so that
machine load hits both alike, and the table shows both CPU times, their ratio, and whether the two
results are identical. Each result is digested (SHA-256 of the planned flag, found_by, the reason,
the goal and its work, the straight squeeze's verdict, the path and the tree's path, floats in
full ``repr``); the last lines give the digests of the whole sample and the largest difference of
goal and path between old and new (m).

BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.
Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_exact_sweep.py [--stride 6] [--sample 10] [--baseline REV]
        [--pairs 'i,j;k,l']  # these placements instead of the sample
        [--profile FILE]     # cProfile of the new process's plans, written to FILE (pstats)
        [--profile-clock cpu]  # the profile's clock: process_time instead of the wall clock
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ellipse_hollow.toml"
MAX_ITERATIONS = 200  # docs/exact-mechanics.md's exact sweep (--max-iterations 200)


# -- the worker: one process per revision, plans the placements it is sent -------------------------
def _floats(a):
    import numpy as np

    return None if a is None else [repr(float(v)) for v in np.asarray(a, float).ravel()]


def summary(result) -> dict:
    """What a plan found, floats as their repr (identical results give identical summaries)."""
    path = result.path
    ok = bool(result.feasible)
    return {
        "planned": ok,
        "found_by": getattr(result, "found_by", None),
        "reason": result.reason,
        "goal": _floats(result.goal.psi),
        "work": None if result.goal.work is None else repr(float(result.goal.work)),
        "straight": None if result.straight is None else [bool(result.straight.valid), repr(float(result.straight.t_exit))],
        "path": _floats(path.path) if ok else None,
        "rrt_path": _floats(path.rrt_path) if ok else None,
        "iterations": int(path.iterations) if path is not None else None,
    }


def digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def worker(scenario_path: str, profile: str | None, clock: str = "wall") -> None:
    """Read placements (JSON lines ``[i, j]``) from stdin, plan each, answer one JSON line each."""
    import time

    import fingerlift as fl
    from fingerlift.plan import plan
    from fingerlift.sweep import trial_seed
    from fingerlift.hollow.sweeper import HollowSweeper

    # the modules the first plan would import otherwise (not timed)
    for name in ("scipy.optimize", "fingerlift.hollow.exact_plan", "fingerlift.hollow.exact",
                 "fingerlift.hollow.exact_tree"):
        try:
            __import__(name)
        except ImportError:
            pass
    sc = fl.load_scenario(scenario_path)
    sc = sc.replace(planner={"max_iterations": MAX_ITERATIONS}).replace(mechanics={"model": "nonlinear"})
    sweeper = HollowSweeper(sc)
    prof = None
    if profile:
        import cProfile

        prof = cProfile.Profile(time.process_time) if clock == "cpu" else cProfile.Profile()
    print(json.dumps({"ready": fl.__file__}), flush=True)
    for line in sys.stdin:
        pair = tuple(json.loads(line))
        space, goal, straight_goal = sweeper.model(pair)
        if prof is not None:
            prof.enable()
        t0 = time.process_time()
        r = plan(sc, trial_seed(sc, pair, 0), do_replay=False, space=space, goals=(goal, straight_goal), certify=False)
        cpu = time.process_time() - t0
        if prof is not None:
            prof.disable()
            prof.dump_stats(profile)
        s = summary(r)
        print(json.dumps({"pair": pair, "cpu": cpu, "summary": s, "digest": digest(s)}), flush=True)


class Worker:
    """A worker process importing fingerlift from ``src``."""

    def __init__(self, src: Path, profile: str | None = None, clock: str = "wall"):
        env = {**os.environ, "PYTHONPATH": str(src)}
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(EXAMPLE)]
        if profile:
            cmd += ["--profile", profile, "--profile-clock", clock]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        self.module = json.loads(self.proc.stdout.readline())["ready"]

    def plan(self, pair) -> dict:
        self.proc.stdin.write(json.dumps(list(pair)) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the worker importing {self.module} died at {pair}")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


# -- the driver ---------------------------------------------------------------------------------
def sample(stride: int, count: int) -> list[tuple[int, int]]:
    """``count`` placements of the stride, off the supports, evenly spaced in the sweep's order."""
    import fingerlift as fl
    from fingerlift.sweep.placements import placements, table_exclusion

    sc = fl.load_scenario(EXAMPLE)
    pairs = [p for p in placements(sc, stride) if table_exclusion(sc, p) is None]
    count = min(count, len(pairs))
    return [pairs[(k * len(pairs)) // count] for k in range(count)]


def largest_difference(a: dict, b: dict) -> float:
    """Largest |a - b| (m) over the goal and path entries of two summaries of one shape (inf if not)."""
    worst = 0.0
    for key in ("goal", "path", "rrt_path"):
        x, y = a[key], b[key]
        if x is None and y is None:
            continue
        if x is None or y is None or len(x) != len(y):
            return float("inf")
        worst = max([worst] + [abs(float(u) - float(v)) for u, v in zip(x, y)])
    return worst


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stride", type=int, default=6)
    ap.add_argument("--sample", type=int, default=10, help="placements in the sample (default 10)")
    ap.add_argument("--pairs", default=None, help="plan these placements instead of the sample: 'i,j;k,l;...'")
    ap.add_argument("--baseline", default=None, help="a git revision planned side by side (old)")
    ap.add_argument("--profile", default=None, help="write a cProfile of the new process's plans to this file")
    ap.add_argument("--profile-clock", choices=("wall", "cpu"), default="wall",
                    help="the profile's clock: the wall clock (default) or the process's CPU time")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker, args.profile, args.profile_clock)

    pairs = sample(args.stride, args.sample) if args.pairs is None else [
        tuple(int(v) for v in p.split(",")) for p in args.pairs.split(";")]
    tmp = None
    workers = {}
    try:
        if args.baseline:
            tmp = Path(tempfile.mkdtemp(prefix="fingerlift-baseline-"))
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(tmp / "wt"),
                            args.baseline], check=True)
            rev = subprocess.run(["git", "-C", str(tmp / "wt"), "rev-parse", "--short", "HEAD"], capture_output=True,
                                 text=True, check=True).stdout.strip()
            workers["old"] = Worker(tmp / "wt" / "src")
        workers["new"] = Worker(ROOT / "src", args.profile, args.profile_clock)
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        load = os.getloadavg()[0]
        print(f"exact planning per placement: {EXAMPLE.name}, stride {args.stride}, {len(pairs)} placements, "
              f"trial 0, max_iterations {MAX_ITERATIONS}; new = {head}{' + changes' if dirty else ''}"
              + (f", old = {args.baseline} ({rev})" if args.baseline else "")
              + f"; Python {platform.python_version()}, BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}, "
              f"load average {load:.2f}; CPU seconds (process_time) of plan()")
        names = list(workers)
        cols = "".join(f"{n + ' s':>10}" for n in names) + (f"{'old/new':>9}{'same':>6}" if len(names) == 2 else "")
        print(f"{'placement':>12}{cols}  result (new)")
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
            line += "  " + (f"planned ({s['iterations']} tree iterations)" if s["planned"] else
                            ("no goal" if s["goal"] is None else "goal, no path"))
            print(line, flush=True)
        print()
        for n in names:
            cpu = [r["cpu"] for r in out[n]]
            print(f"{n}: CPU per placement median {statistics.median(cpu):.2f} s, total {sum(cpu):.1f} s, "
                  f"planned {sum(r['summary']['planned'] for r in out[n])} of {len(cpu)}, "
                  f"digest {digest([r['digest'] for r in out[n]])}")
        if len(names) == 2:
            ratios = [o["cpu"] / max(w["cpu"], 1e-9) for o, w in zip(out["old"], out["new"])]
            co, cn = [r["cpu"] for r in out["old"]], [r["cpu"] for r in out["new"]]
            same = sum(o["digest"] == w["digest"] for o, w in zip(out["old"], out["new"]))
            diff = max(largest_difference(o["summary"], w["summary"]) for o, w in zip(out["old"], out["new"]))
            print(f"old/new: median of the ratios {statistics.median(ratios):.2f}, ratio of the medians "
                  f"{statistics.median(co) / max(statistics.median(cn), 1e-9):.2f}, ratio of the totals "
                  f"{sum(co) / max(sum(cn), 1e-9):.2f}; identical results {same} of {len(pairs)}, largest goal/path "
                  f"difference {diff:.3g} m")
        print(f"load average at the end {os.getloadavg()[0]:.2f}")
    finally:
        for w in workers.values():
            w.close()
        if tmp is not None:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "wt")], check=False)
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
