"""The 3-D sweep's speed: a sweep of about 100 placements with 2 workers (issue #23's target: under 30 min).

Sweeps a 3-D scenario (default the tiny box of ``tests/solid3d/tiny_box.toml``) with
:func:`fingerlift.sweep.run_sweep` into a fresh store: the fewest candidate points whose pairs
(``--angle``, default 40 degrees) number at least ``--placements`` (default 100), ``--trials`` trials
each (default 5), ``--workers`` local processes (default 2). Prints the wall seconds, the CPU
seconds of this process and its workers together (``resource.getrusage``: steadier than wall
time on a shared machine), the load average before and after, the outcome counts and, side by
side, the measured wall time against the target and the same scaled to exactly 100 placements.

Run ``PYTHONPATH=src nice -n 10 python benchmarks/bench_sweep3d.py [SCENARIO] [--placements K]
[--trials T] [--workers W] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported; spawned workers inherit it

import fingerlift as fl  # noqa: E402
from fingerlift.sweep import SweepOptions, run_sweep, summarize  # noqa: E402
from fingerlift.solid3d.placements import squeeze_pairs, surface_points  # noqa: E402
from fingerlift.sweep.layout3d import DEFAULT_ANGLE  # noqa: E402

TINY = Path(__file__).resolve().parents[1] / "tests" / "solid3d" / "tiny_box.toml"
TARGET_SECONDS = 30 * 60


def points_for(scenario, placements: int, angle: float, most: int = 400) -> tuple[int, int]:
    """The fewest candidate points whose pairs number at least ``placements``, and that number."""
    cands = surface_points(scenario, most)
    for n in range(2, len(cands) + 1):
        sub = type(cands)(cands.nodes[:n], cands.points[:n], cands.normals[:n])  # a prefix: the sweep's own points
        count = len(squeeze_pairs(sub, angle))
        if count >= placements:
            return n, count
    raise SystemExit(f"even {len(cands)} points give fewer than {placements} placements")


def cpu_seconds() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", type=Path, default=TINY)
    ap.add_argument("--placements", type=int, default=100)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--angle", type=float, default=DEFAULT_ANGLE)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    sc = fl.load_scenario(args.scenario)
    n, count = points_for(sc, args.placements, args.angle)
    print(f"{sc.name}: {n} candidate points give {count} placements (angle {args.angle:g} deg), "
          f"{args.trials} trials each, {args.workers} workers")
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "bench.sqlite"
        c0, t0 = cpu_seconds(), time.perf_counter()
        run_sweep(sc, store, SweepOptions(trials=args.trials, points=n, angle=args.angle), workers=args.workers)
        wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
        s = summarize(store)
    load1 = os.getloadavg()
    scaled = wall * 100 / count
    out = {"scenario": sc.name, "points": n, "placements": count, "trials": args.trials, "workers": args.workers,
           "wall_s": wall, "cpu_s": cpu, "wall_per_placement_s": wall / count, "cpu_per_placement_s": cpu / count,
           "wall_100_s": scaled, "target_s": TARGET_SECONDS, "load_before": load0[0], "load_after": load1[0],
           "excluded": s.excluded, "graspable_by_planning": s.by_planning, "by_straight": s.by_straight}
    print(f"  wall {wall:8.1f} s   cpu (this process + workers) {cpu:8.1f} s   "
          f"per placement: wall {wall / count:.2f} s, cpu {cpu / count:.2f} s")
    print(f"  excluded {sum(s.excluded.values())} {dict(s.excluded)}; graspable by planning {s.by_planning}, "
          f"by a straight squeeze {s.by_straight}")
    print(f"  100 placements: {scaled:8.1f} s wall (scaled from {count})   target {TARGET_SECONDS} s   "
          f"ratio {scaled / TARGET_SECONDS:.2f}   {'PASS' if scaled < TARGET_SECONDS else 'FAIL'}")
    print(f"  load average (1 min) before {load0[0]:.2f}, after {load1[0]:.2f}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
