"""Sweep throughput and what the whole graspable-region map costs, measured, not projected.

Four measurements on the paper's ellipse (``examples/ellipse_hollow.toml``, 120 ring nodes):

1. **map**: the whole map (every node, 5 trials, 2 local workers, :func:`fingerlift.sweep.run_sweep`)
   at two planner budgets, side by side: 200 iterations per trial (*fast*) and 1,000
   (*reference*, skipped under ``--quick``). Wall seconds, placements per second, placements
   graspable by planning and by a straight squeeze, and how far the two maps agree
   (placements graspable in one and not the other).
2. **budget**: one trial at the scenario's own budget (20,000 iterations) on a fixed random
   sample of the placements that the fast map found no path for: how many of them a 100
   times larger budget solves.
3. **rate**: placements per second at 1 and 2 workers on a fixed random subset (fast
   budget, worker start-up included, median of a few repeats).
4. **growth**: the whole map (fast budget, 2 workers) for rings of 24 to 120 nodes and the
   exponent p of map time ~ nodes^p (pairs grow as nodes^2).

Times are wall seconds on this machine (shared: expect noise). BLAS runs single-threaded
unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.

``--verdicts`` measures only the whole map *with its verdicts* (docs/sweeps.md's command: every
node, 5 trials, budget 200, 2 workers): wall seconds, and CPU seconds of this process and its
worker processes together (``resource.getrusage``; steadier than wall time on a busy machine),
the verdict counts, and how many trials the certifier's pre-pass made unnecessary.

``--verdicts --every K`` sweeps every K-th placement only (of the 7,140, in their order; local
workers, no store), and ``--baseline REV`` measures the same sweep on the tree of git revision REV
too (its ``src`` unpacked by ``git archive`` into a temporary folder, run in a child process with
that ``PYTHONPATH``), alternating the two ``--repeat`` times: medians and the ratio, and whether
every placement's verdict, ``found_by``, detail (times removed) and trials' outcomes agree between
the two. ``--compare STORE`` compares them (or, without ``--baseline``, this tree's) with a whole-map
store as well (opened read-only); ``--start S`` starts the subset at the S-th placement.
``--profile`` runs the subset in this process under cProfile instead and prints where the time
goes (certificate search and its parts, certificates kept, RRT trials, the model and goals).

Run ``python benchmarks/bench_sweep.py [--quick] [--verdicts [--every K] [--baseline REV] [--repeat N]
[--start S] [--compare STORE] [--profile]] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported; spawned workers inherit it

import numpy as np  # noqa: E402

import fingerlift as fl  # noqa: E402
from fingerlift.hollow.sweeper import HollowSweeper  # noqa: E402
from fingerlift.plan import plan  # noqa: E402
from fingerlift.sweep import (  # noqa: E402
    SweepOptions,
    iter_results,
    placements,
    read_rows,
    run_sweep,
    summarize,
    trial_seed,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ellipse_hollow.toml"
TRIALS = 5
REFERENCE = {"max_iterations": 1000}
FAST = {"max_iterations": 200}


def sample(pairs: list, size: int, seed: int = 0) -> list:
    """A fixed random subset of ``size`` placements (all of them if there are fewer)."""
    if len(pairs) <= size:
        return list(pairs)
    return [pairs[k] for k in sorted(np.random.default_rng(seed).choice(len(pairs), size, replace=False))]


def whole_map(scenario, workers: int = 2) -> dict:
    """Sweep every placement of ``scenario`` into a fresh store: time, counts, graspable sets."""
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "map.sqlite"
        t0 = time.perf_counter()
        run_sweep(scenario, store, SweepOptions(stride=1, trials=TRIALS), workers=workers)
        seconds = time.perf_counter() - t0
        s = summarize(store)
        rows = read_rows(store)
    planned = {(r["finger1"], r["finger2"]) for r in rows if r["planned"]}
    swept = {(r["finger1"], r["finger2"]) for r in rows}
    return {"seconds": seconds, "pairs": s.candidates, "swept": len(swept), "excluded": s.excluded,
            "by_planning": s.by_planning, "by_straight": s.by_straight, "enlargement": s.enlargement,
            "planned": sorted(planned), "failed": sorted(swept - planned),
            "trial_seconds": float(sum(r["seconds"] for r in rows))}


def cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and of its finished children (the workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def verdict_map(scenario, workers: int = 2) -> dict:
    """The whole map with a verdict for every placement: wall and CPU seconds, counts."""
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "map.sqlite"
        c0, t0 = cpu_seconds(), time.perf_counter()
        run_sweep(scenario, store, SweepOptions(stride=1, trials=TRIALS), workers=workers)
        seconds, cpu = time.perf_counter() - t0, cpu_seconds() - c0
        s = summarize(store)
        rows = read_rows(store)
    skipped = sum(r["iterations"] is None for r in rows)
    return {"seconds": seconds, "cpu_seconds": cpu, "pairs": s.candidates, "verdicts": s.verdicts,
            "excluded": sum(s.excluded.values()), "by_planning": s.by_planning, "by_straight": s.by_straight,
            "skipped_trials": skipped, "trials": len(rows), "trial_seconds": float(sum(r["seconds"] for r in rows))}


def verdict_subset(scenario, every: int, workers: int = 2, start: int = 0) -> dict:
    """Every ``every``-th placement (from the ``start``-th) with its verdict, on local workers (no
    store): wall and CPU seconds, and per placement (verdict, found_by, detail, trials planned)."""
    pairs = placements(scenario, 1)[start::every]
    c0, t0 = cpu_seconds(), time.perf_counter()
    out = {}
    for batch in iter_results(scenario, pairs, TRIALS, workers=workers):
        planned: dict = {}
        for r in batch.rows:
            planned.setdefault((r.finger1, r.finger2), []).append((r.trial, int(r.planned)))
        for v in batch.verdicts:
            key = (v.finger1, v.finger2)
            out[f"{key[0]},{key[1]}"] = [v.verdict, v.found_by, v.detail, [p for _, p in sorted(planned.get(key, []))]]
    seconds, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    return {"seconds": seconds, "cpu_seconds": cpu, "placements": len(pairs), "rows": out}


def _timeless(detail: str) -> str:
    """A verdict's detail without its seconds (the only part that depends on the machine)."""
    import re

    return re.sub(r"[0-9.e+-]+ s\b", "<s>", detail)


def differences(a: dict, b: dict) -> list:
    """Placements whose verdict, found_by, detail (times removed) or trial outcomes differ."""
    keys = sorted(set(a) | set(b))
    norm = lambda r: None if r is None else (r[0], r[1], _timeless(r[2]), list(r[3]))  # noqa: E731
    return [k for k in keys if norm(a.get(k)) != norm(b.get(k))]


def store_rows(store: Path, keys) -> dict:
    """The same per-placement record from a sweep store (read-only) for the placements ``keys``."""
    import sqlite3

    conn = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    try:
        verdicts = {f"{a},{b}": [v, f, d] for a, b, v, f, d in
                    conn.execute("SELECT finger1, finger2, verdict, found_by, detail FROM verdicts")}
        planned: dict = {}
        for a, b, t, p in conn.execute("SELECT finger1, finger2, trial, planned FROM results ORDER BY trial"):
            planned.setdefault(f"{a},{b}", []).append(int(p))
    finally:
        conn.close()
    return {k: verdicts[k] + [planned.get(k, [])] for k in keys if k in verdicts}


def profile_subset(scenario, every: int) -> dict:
    """The subset in this process under cProfile: cumulative seconds of the sweep's parts."""
    import cProfile
    import pstats

    from fingerlift.sweep import SweepTask, canonical_json, run_batch

    pairs = placements(scenario, 1)[::every]
    js = canonical_json(scenario.to_dict())
    for pair in pairs:  # the worker's start-up (object, rest state, compiled kernels) first, not profiled
        if run_batch(SweepTask(js, TRIALS, (pair,))).verdicts[0].verdict != "excluded":
            break
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    for pair in pairs:
        run_batch(SweepTask(js, TRIALS, (pair,)))
    prof.disable()
    total = time.perf_counter() - t0
    stats = pstats.Stats(prof).stats
    cum = lambda file, name: sum(v[3] for (f, _, n), v in stats.items() if f.endswith(file) and n == name)  # noqa: E731
    parts = {
        "total": total,
        "certifier: search (Certifier.run)": cum("certify/search.py", "run"),
        "  cells classified (CellForms.classify)": cum("certify/bounds.py", "classify"),
        "  cheapest chains (graph and Dijkstra)": cum("certify/tree.py", "cheapest_chains"),
        "  of which the graph's CSR (CellTree.graph)": cum("certify/tree.py", "graph"),
        "  splits (CellTree.split, with their cells classified)": cum("certify/tree.py", "split"),
        "  witnesses (roadmap and lift-off)": cum("certify/witness.py", "roadmap_witness"),
        "  certificates built (build_certificate)": cum("certify/search.py", "build_certificate"),
        "certifier: set-up (Certifier.__init__, cheap witnesses, first grid)": cum("certify/search.py", "__init__"),
        "certificates kept (JSON, digest, zlib)": cum("sweep/certificates.py", "compress_certificate"),
        "RRT trials (HollowSweeper._trial)": cum("hollow/sweeper.py", "_trial"),
        "model and goals (HollowSweeper.model)": cum("hollow/sweeper.py", "model"),
        "isolated-start test": cum("hollow/margins.py", "start_is_isolated"),
    }
    return {"placements": len(pairs), "parts": parts}


def child_tree(rev: str, into: Path) -> Path:
    """The ``src`` folder of git revision ``rev`` of this repository, unpacked into ``into``."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    archive = subprocess.run(["git", "-C", str(root), "archive", rev, "src"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into / "src"


def run_child(src: Path, every: int, workers: int, out: Path) -> dict:
    """This benchmark's ``--verdicts --every`` run in a child process on the tree ``src``."""
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(src))
    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--verdicts", "--every", str(every),
                    "--workers", str(workers), "--json", str(out), "--child"], check=True, env=env)
    return json.loads(out.read_text())["verdict_subset"]


def side_by_side(args) -> None:
    """``--baseline REV``: the subset on REV's tree and on this one, alternating; medians, ratios, agreement."""
    import fingerlift
    import subprocess

    here = Path(fingerlift.__file__).resolve().parents[1]
    head = subprocess.run(["git", "-C", str(here.parent), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        base_src = child_tree(args.baseline, Path(tmp))
        runs: dict = {"baseline": [], "this": []}
        for k in range(args.repeat):
            for name, src in (("baseline", base_src), ("this", here)):
                r = run_child(src, args.every, args.workers, Path(tmp) / f"{name}{k}.json")
                runs[name].append(r)
                print(f"   {name:<8} run {k + 1}: wall {r['seconds']:7.1f} s, CPU {r['cpu_seconds']:7.1f} s")
    med = {n: {q: float(np.median([r[q] for r in rs])) for q in ("seconds", "cpu_seconds")} for n, rs in runs.items()}
    rows_b, rows_t = runs["baseline"][0]["rows"], runs["this"][0]["rows"]
    diff = differences(rows_b, rows_t)
    print(f"\nevery {args.every}th placement ({runs['this'][0]['placements']}), {TRIALS} trials, budget "
          f"{FAST['max_iterations']}, {args.workers} workers; baseline {args.baseline}, this tree {head}; "
          f"medians of {args.repeat}")
    for q, label in (("seconds", "wall"), ("cpu_seconds", "CPU")):
        print(f"   {label:<4} baseline {med['baseline'][q]:7.1f} s, this {med['this'][q]:7.1f} s, "
              f"ratio {med['baseline'][q] / med['this'][q]:.2f}")
    print(f"   verdicts, found_by, details (times removed) and trial outcomes: {len(rows_t) - len(diff)} of "
          f"{len(rows_t)} placements identical{'' if not diff else ', differ: ' + ' '.join(diff[:20])}")
    out = {"baseline": args.baseline, "this": head, "every": args.every, "medians": med,
           "runs": {n: [{q: r[q] for q in ("seconds", "cpu_seconds")} for r in rs] for n, rs in runs.items()},
           "differ": diff}
    if args.compare:
        ref = store_rows(args.compare, rows_t)
        d_ref = differences(ref, rows_t)
        print(f"   against {args.compare}: {len(rows_t) - len(d_ref)} of {len(rows_t)} identical"
              f"{'' if not d_ref else ', differ: ' + ' '.join(d_ref[:20])}")
        out["differ_store"] = d_ref
    print(f"   load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    if args.json:
        args.json.write_text(json.dumps({"side_by_side": out}, indent=1))


def full_budget(scenario, pairs: list) -> dict:
    """One trial of each placement at the scenario's own budget: solved count."""
    sc = scenario
    sweeper = HollowSweeper(sc)
    solved, times = [], []
    for pair in pairs:
        space, goal, straight = sweeper.model(pair)
        t0 = time.perf_counter()
        if plan(sc, trial_seed(sc, pair, 0), do_replay=False, space=space, goals=(goal, straight)).feasible:
            solved.append(pair)
        times.append(time.perf_counter() - t0)
    return {"placements": len(pairs), "solved": solved, "median_s": float(np.median(times)) if times else None,
            "budget": sc.spec.planner.max_iterations}


def rate(scenario, pairs: list, workers: int, repeats: int) -> float:
    """Median wall time (s) of sweeping ``pairs`` with ``workers`` processes."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _batch in iter_results(scenario, pairs, TRIALS, workers=workers):
            pass
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def growth(sizes, times) -> float:
    """Least-squares exponent p of time ~ size^p."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def line(name: str, m: dict) -> str:
    return (f"   {name:<10} {m['seconds']:7.1f} s  {m['pairs'] / m['seconds']:6.0f} placements/s  "
            f"graspable by planning {m['by_planning']}, by straight squeeze {m['by_straight']} "
            f"(x{m['enlargement']:.3f})  [trial time {m['trial_seconds']:.0f} s]")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="no reference map, smaller samples and rings")
    ap.add_argument("--verdicts", action="store_true", help="only the whole map with its verdicts, wall and CPU time")
    ap.add_argument("--every", type=int, default=1, help="with --verdicts: every K-th placement only (no store)")
    ap.add_argument("--start", type=int, default=0, help="with --every: the first placement's index")
    ap.add_argument("--workers", type=int, default=2, help="with --verdicts: local worker processes")
    ap.add_argument("--baseline", metavar="REV", help="with --verdicts: also time the tree of git revision REV")
    ap.add_argument("--repeat", type=int, default=1, help="with --baseline: runs of each tree (alternating)")
    ap.add_argument("--compare", type=Path, metavar="STORE", help="with --every: compare the verdicts with this store")
    ap.add_argument("--profile", action="store_true", help="with --verdicts: the subset under cProfile, one process")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", type=Path, help="also write the results here")
    args = ap.parse_args()
    base = fl.load_scenario(EXAMPLE)
    fast = base.replace(planner=FAST)
    out: dict = {"fast": FAST, "reference": REFERENCE}
    if not args.child:
        print(f"fingerlift {fl.__version__}, Python {platform.python_version()}, {os.cpu_count()} cores, "
              f"BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}")
    if args.verdicts and args.baseline:
        side_by_side(args)
        return
    if args.verdicts and args.profile:
        prof = profile_subset(fast, args.every)
        total = prof["parts"]["total"]
        print(f"\nprofile (cProfile, one process, cumulative s): every {args.every}th placement "
              f"({prof['placements']}), {TRIALS} trials, budget {FAST['max_iterations']}")
        for name, sec in prof["parts"].items():
            print(f"   {name:<70} {sec:8.1f} s  {100 * sec / total:5.1f} %")
        if args.json:
            args.json.write_text(json.dumps({"profile": prof}, indent=1))
        return
    if args.verdicts and (args.every > 1 or args.child):
        m = verdict_subset(fast, args.every, args.workers, args.start)
        if not args.child:
            print(f"\nevery {args.every}th placement from the {args.start}th ({m['placements']}) with verdicts: "
                  f"wall {m['seconds']:.1f} s, CPU {m['cpu_seconds']:.1f} s")
            if args.compare:
                d_ref = differences(store_rows(args.compare, m["rows"]), m["rows"])
                print(f"   against {args.compare}: {len(m['rows']) - len(d_ref)} of {len(m['rows'])} identical"
                      f"{'' if not d_ref else ', differ: ' + ' '.join(d_ref[:20])}")
        if args.json:
            args.json.write_text(json.dumps({"verdict_subset": m}))
        return
    if args.verdicts:
        m = verdict_map(fast, args.workers)
        v = m["verdicts"]
        non_excluded = m["pairs"] - m["excluded"]
        print(f"\nthe whole map with verdicts: every node of the ellipse, {TRIALS} trials, budget "
              f"{FAST['max_iterations']}, 2 workers")
        print(f"   wall {m['seconds']:.1f} s, CPU {m['cpu_seconds']:.1f} s (this process and its workers)")
        print(f"   verdicts: {v.get('planned', 0)} planned ({v.get('certificate_only', 0)} by the certifier only), "
              f"{v.get('unreachable', 0)} proven unreachable, {v.get('unknown', 0)} unknown "
              f"({100 * v.get('unknown', 0) / max(non_excluded, 1):.2f} % of {non_excluded} not excluded), "
              f"{v.get('excluded', 0)} excluded")
        print(f"   graspable by planning {m['by_planning']}, by straight squeeze {m['by_straight']}; "
              f"{m['skipped_trials']} of {m['trials']} trials skipped (proven unreachable before them)")
        print(f"   targets: < 180 s wall: {'PASS' if m['seconds'] < 180 else 'FAIL'}; "
              f"< 360 CPU s (180 s on 2 idle cores): {'PASS' if m['cpu_seconds'] < 360 else 'FAIL'}")
        if args.json:
            args.json.write_text(json.dumps({"verdict_map": m}, indent=1))
        return

    print(f"\n1. map: every node of the ellipse, {TRIALS} trials, 2 workers")
    m_fast = whole_map(fast)
    print(line("fast", m_fast) + f"   (budget {FAST['max_iterations']})")
    out["map_fast"] = {k: v for k, v in m_fast.items() if k not in ("planned", "failed")}
    if not args.quick:
        m_ref = whole_map(base.replace(planner=REFERENCE))
        print(line("reference", m_ref) + f"   (budget {REFERENCE['max_iterations']})")
        a, b = set(m_fast["planned"]), set(m_ref["planned"])
        print(f"   agreement: {len(a & b)} graspable in both; only in fast {len(a - b)}, only in reference "
              f"{len(b - a)}; fast map {m_ref['seconds'] / m_fast['seconds']:.1f}x faster")
        out["map_reference"] = {k: v for k, v in m_ref.items() if k not in ("planned", "failed")}
        out["agreement"] = {"both": len(a & b), "only_fast": sorted(a - b), "only_reference": sorted(b - a)}
    print(f"   target: the whole map in < 60 s: {'PASS' if m_fast['seconds'] < 60 else 'FAIL'} "
          f"({m_fast['seconds']:.1f} s at budget {FAST['max_iterations']})")

    n_check = 8 if args.quick else 30
    check = sample(m_fast["failed"], n_check, seed=1)
    fb = full_budget(base, check)
    print(f"\n2. budget: {fb['placements']} placements without a path in the fast map, one trial each at "
          f"{fb['budget']} iterations: {len(fb['solved'])} solved {fb['solved'] or ''}; "
          f"median {fb['median_s']:.2f} s per trial")
    out["full_budget"] = fb

    subset, repeats = (48, 1) if args.quick else (720, 3)
    chosen = sample(placements(fast, 1), subset)
    print(f"\n3. rate: {subset} random placements x {TRIALS} trials (fast budget), median of {repeats}")
    rates = {}
    for workers in (1, 2):
        seconds = rate(fast, chosen, workers, repeats)
        rates[workers] = {"seconds": seconds, "placements_per_s": subset / seconds}
        print(f"   {workers} worker(s): {seconds:7.2f} s  {subset / seconds:7.1f} placements/s")
    print(f"   speed-up with 2 workers: {rates[1]['seconds'] / rates[2]['seconds']:.2f}")
    out["rate"] = rates

    sizes = (24, 48, 72) if args.quick else (24, 48, 72, 96)
    print("\n4. growth: the whole map (fast budget, 2 workers) against ring nodes")
    table = []
    for n in sizes:
        m = whole_map(fast.replace(object={"nodes": n}))
        table.append({"nodes": n, "pairs": m["pairs"], "seconds": m["seconds"], "by_planning": m["by_planning"]})
        print(f"   {n:4d} nodes: {m['pairs']:5d} pairs  {m['seconds']:6.1f} s  graspable by planning {m['by_planning']}")
    table.append({"nodes": 120, "pairs": m_fast["pairs"], "seconds": m_fast["seconds"], "by_planning": m_fast["by_planning"]})
    print(f"    120 nodes: {m_fast['pairs']:5d} pairs  {m_fast['seconds']:6.1f} s  (part 1)")
    p = growth([r["nodes"] for r in table], [r["seconds"] for r in table])
    print(f"   map time ~ nodes^{p:.2f} (pairs ~ nodes^2)")
    out["growth"] = {"maps": table, "exponent": p}
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
