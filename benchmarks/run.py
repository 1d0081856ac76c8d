"""fingerlift planner benchmarks: plan latency (ours vs OMPL), state and segment throughput, the
factorization floor, the solid plan, the sweep, exact mechanics, and the targets of issues #6 and
#12 as PASS/FAIL lines.

Run from the repository root::

    python benchmarks/run.py [--quick] [--json FILE] [--profile]

Each latency is a median over seeds 0..N-1 (N = 100, or 20 with --quick) with min and max; the
planners compared are run interleaved, seed by seed, in the same process, so machine noise hits
them alike. Times are wall clock (``time.perf_counter``); imports, reading the scenario file and a
warm-up plan are excluded. BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_ /
MKL_NUM_THREADS) says otherwise: on the shared 2-core machine, OpenBLAS threads spinning against
other processes made batched figures vary five-fold between runs. See benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_exact as be  # noqa: E402
import fingerlift as fl  # noqa: E402
import bench_planner as bp  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402

TARGETS = {
    "ellipse_ms": 20.0,  # hollow ellipse plan median, ms
    "floor_multiple": 50.0,  # hollow ellipse plan median / factorization floor
    "success": 0.99,  # fraction of seeds that succeed (99 of 100)
    "states_per_s": 1e6,  # batched state tests
    "solid_s": 5.0,  # solid example plan median, s
}


def ms(x) -> str:
    return "-" if x is None else f"{1e3 * x:7.2f}"


def num(x, fmt="{:7.1f}") -> str:
    return "-" if x is None else fmt.format(x)


def versions() -> dict:
    out = {"python": platform.python_version(), "machine": platform.machine(), "numpy": np.__version__,
           "scipy": scipy.__version__, "cpus": os.cpu_count(), "blas_threads": os.environ["OPENBLAS_NUM_THREADS"]}
    try:
        from importlib.metadata import version

        out["ompl"] = version("ompl")
    except Exception:
        out["ompl"] = None
    try:
        from importlib.metadata import version

        out["fingerlift"] = version("fingerlift")
    except Exception:
        out["fingerlift"] = None
    return out


def print_latency(result: dict) -> None:
    print(f"\n  {result['example']}")
    print(f"    {'planner':<17} {'median ms':>9} {'[min':>8} {'max]':>8}  {'iters':>6} {'seg tests':>9} "
          f"{'success':>9} {'segments':>8}   model / goal / plan ms")
    for label, r in result["planners"].items():
        t = r["time"]
        st = r["stages"]
        print(f"    {label:<17} {ms(t['median']):>9} {ms(t['min']):>8} {ms(t['max']):>8}  "
              f"{num(r['iterations']['median'], '{:6.1f}'):>6} {num(r['segment_tests']['median'], '{:9.1f}'):>9} "
              f"{r['successes']:>4}/{r['seeds']:<4} {num(r['segments']['median'], '{:8.1f}'):>8}   "
              f"{ms(st['model']['median']).strip()} / {ms(st['goal']['median']).strip()} / {ms(st['plan']['median']).strip()}")


def print_prototypes(p: dict) -> None:
    print("\nPrototypes of the suggested core optimizations (benchmarks/bench_planner.py; core vs prototype, "
          "run alternately, medians)")
    rows = [
        ("is_valid, 100,000 states", "is_valid_per_s", "states/s", "{:,.0f}"),
        ("segments_valid, 100,000 segments", "segments_valid_batched_per_s", "segments/s", "{:,.0f}"),
        ("one segment, yes/no", "segment_single_us", "us", "{:.1f}"),
        ("sampler weight, batch of 32", "sampler_weight_us_per_batch_of_32", "us", "{:.1f}"),
        ("goal minimization (_minimize)", "minimize_us", "us", "{:.1f}"),
        ("model: rest + condensation, one LU", "model_ms", "ms", "{:.2f}"),
        ("model: the same, banded Cholesky", "model_banded_ms", "ms", "{:.2f}"),
        ("K_ii extraction", "submatrix_us", "us", "{:.1f}"),
    ]
    for label, key, unit, fmt in rows:
        if key not in p:
            continue
        r = p[key]
        core, proto = [v for k, v in r.items() if k != "speedup"]
        print(f"    {label:<34} {fmt.format(core):>12} -> {fmt.format(proto):>12} {unit:<10} x{r['speedup']:.2f}")
    d = {**p["model_max_rel_diff"], **{"b" + k: v for k, v in p["banded_max_rel_diff"].items()}}
    print(f"    agreement: constraints {p['constraints_max_abs_diff']:.1e} (abs, dimensionless), is_valid {100 * p['is_valid_agree']:.1f} %, "
          f"segment yes/no {100 * p['segment_valid_agree']:.1f} %, sampler weight {p['sampler_weight_max_abs_diff']:.1e}, "
          f"goal {'identical' if p['minimize_same'] else 'DIFFERENT'}, model rel. {max(d.values()):.1e}, "
          f"K_ii {'identical' if p['submatrix_same'] else 'DIFFERENT'}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 seeds, fewer repeats (about a minute)")
    parser.add_argument("--json", metavar="FILE", help="write every figure to FILE as JSON")
    parser.add_argument("--profile", action="store_true", help="also print a cProfile of 200 ellipse plans")
    parser.add_argument("--no-prototypes", action="store_true",
                        help="skip the measured prototypes of the suggested optimizations (skipped by --quick)")
    args = parser.parse_args(argv)
    seeds = 20 if args.quick else 100
    solid_seeds = 5 if args.quick else 20
    repeats = 5 if args.quick else 11
    stride = 20 if args.quick else 12

    report: dict = {"quick": args.quick, "seeds": seeds, "versions": versions(), "load_start": os.getloadavg()}
    t_start = time.perf_counter()
    print(f"fingerlift planner benchmarks ({'quick' if args.quick else 'full'}): Python {report['versions']['python']}, "
          f"numpy {np.__version__}, scipy {scipy.__version__}, ompl {report['versions']['ompl'] or 'not installed'}, "
          f"{os.cpu_count()} CPUs, BLAS threads {report['versions']['blas_threads']}, load average {report['load_start'][0]:.2f}")

    # 1. hollow plan latency
    have_ompl = bp.ompl_available()
    planners = bp.PLANNERS if have_ompl else bp.PLANNERS[:1]
    print(f"\nHollow plan latency: plan() without replay (model, goals, straight check, planner, post-processing),"
          f"\nmedian [min, max] over seeds 0..{seeds - 1}, planners interleaved seed by seed"
          + ("" if have_ompl else " (OMPL not installed: ours only)"))
    report["hollow"] = []
    for path in bp.hollow_examples():
        res = bp.hollow_latency(path, seeds, planners)
        report["hollow"].append(res)
        print_latency(res)

    # 2. throughput
    tp = bp.throughput(n_states=100_000, n_single=2_000 if not args.quick else 1_000, repeats=repeats)
    report["throughput"] = tp
    print(f"\nThroughput on the ellipse, states uniform in the sampling box ({100 * tp['state_valid_fraction']:.0f} % valid), "
          f"median of {repeats}")
    print(f"    is_valid, batched ({tp['states']:,} states)        {tp['is_valid_batched_per_s']:>14,.0f} states/s")
    print(f"    segments_valid, batched ({tp['states']:,} segments) {tp['segments_valid_batched_per_s']:>14,.0f} segments/s")
    print(f"    check_segment, one at a time ({tp['single_segments']:,})    {tp['check_segment_single_per_s']:>14,.0f} segments/s")
    print(f"    the planner's exact test (HollowMotionValidator.extend), one at a time: {tp['extend_single_us']:.1f} us per segment")

    # 3. the floor
    floor = bp.factorization_floor(repeats=51)
    report["floor"] = floor
    ours = report["hollow"][0]["planners"]["ours (RRT)"]
    ratio = ours["time"]["median"] / floor["time"]["median"]
    floor["ours_multiple"] = ratio
    print(f"\nFloor: one splu + solve of the ellipse's K ({floor['dofs']} dofs: supports' y and one x gauge removed): "
          f"median {ms(floor['time']['median']).strip()} ms [{ms(floor['time']['min']).strip()}, {ms(floor['time']['max']).strip()}]"
          f"\n    our ellipse plan = {ratio:.1f} x the floor")

    # 4. solid plan
    solid = bp.solid_plan(solid_seeds)
    report["solid"] = solid
    print("\nSolid plan (examples/ellipse_solid.toml): ", end="")
    if not solid["available"]:
        print(f"not available ({solid['why']})")
    elif "error" in solid:
        print(f"error: {solid['error']}")
    else:
        t = solid["time"]
        per_event = solid.get("per_event")
        print(f"median {t['median']:.3f} s [{t['min']:.3f}, {t['max']:.3f}] per plan over {solid['seeds']} seeds, "
              f"{solid['successes']}/{solid['seeds']} feasible; per event: "
              + (f"{ms(per_event['median']).strip()} ms [{ms(per_event['min']).strip()}, {ms(per_event['max']).strip()}] "
                 f"(plan time / simulated events, median {solid['events']['median']:.0f} events)"
                 if per_event else "not reported by the result"))

    # 5. sweep
    sw = bp.sweep_rate(stride=stride)
    report["sweep"] = sw
    print(f"\nSweep (ellipse, stride {stride}, 1 trial, 1 worker, max_iterations {sw.get('max_iterations', '-')}): ", end="")
    if not sw["available"]:
        print(f"not available ({sw['why']})")
    elif "error" in sw:
        print(f"error: {sw['error']}")
    else:
        rate = sw["placements_per_s"]
        print(f"{sw['placements']} placements in {sw['time']:.2f} s = {rate:.2f} placements/s" if rate else
              f"{sw['time']:.2f} s ({sw['summary']})")
        for name, part in sw.get("trials_split", {}).items():
            if part["trials"]:
                print(f"    {name:<8} trials: {part['trials']:>4}, median {ms(part['seconds']['median']).strip()} ms, "
                      f"total {part['total']:.2f} s")

    # 6. exact mechanics (issue #12): the trust check, one exact solve and the exact-model plan,
    # interleaved seed by seed with the linear plan they are multiples of
    exact_seeds = 5 if args.quick else 20
    ex = be.measure(fl.load_scenario(bp.ROOT / "examples" / "ellipse_hollow.toml"), exact_seeds)
    print(f"\nExact mechanics (examples/ellipse_hollow.toml, {exact_seeds} seeds interleaved; see bench_exact.py)")
    exact_targets = be.print_measured(ex, exact_seeds, indent="    ") if ex is not None else []
    report["exact"] = None if ex is None else {"rows": ex["rows"], "exact_successes": ex["exact_successes"]}

    # 7. targets
    print("\nTargets")
    targets = []

    def target(name: str, ok, detail: str) -> None:
        status = "N/A " if ok is None else ("PASS" if ok else "FAIL")
        targets.append({"target": name, "status": status.strip(), "detail": detail})
        print(f"  {status} {name}: {detail}")

    ell = report["hollow"][0]
    m = ours["time"]["median"]
    target(f"hollow ellipse plan median < {TARGETS['ellipse_ms']:.0f} ms", 1e3 * m < TARGETS["ellipse_ms"],
           f"{1e3 * m:.2f} ms")
    target(f"hollow ellipse plan < {TARGETS['floor_multiple']:.0f} x factorization floor", ratio < TARGETS["floor_multiple"],
           f"{ratio:.1f} x ({1e3 * floor['time']['median']:.3f} ms)")
    for res in report["hollow"]:
        p = res["planners"]
        if "OMPL RRTConnect" in p:
            a, b = p["ours (RRT)"]["time"]["median"], p["OMPL RRTConnect"]["time"]["median"]
            target(f"ours at least as fast as OMPL RRTConnect ({res['example']})", a <= b,
                   f"ours {1e3 * a:.2f} ms vs {1e3 * b:.2f} ms (ratio {a / b:.2f})")
        else:
            target(f"ours at least as fast as OMPL RRTConnect ({res['example']})", None, "OMPL not installed")
    for res in report["hollow"]:
        r = res["planners"]["ours (RRT)"]
        target(f"99 of 100 seeds succeed ({res['example']}, ours)", r["successes"] >= TARGETS["success"] * r["seeds"],
               f"{r['successes']}/{r['seeds']}" + (" (quick run: 20 seeds)" if args.quick else ""))
    target("batched state tests > 1e6 states/s", tp["is_valid_batched_per_s"] > TARGETS["states_per_s"],
           f"{tp['is_valid_batched_per_s']:,.0f} states/s")
    if solid.get("available") and "time" in solid:
        target(f"solid example plan < {TARGETS['solid_s']:.0f} s", solid["time"]["median"] < TARGETS["solid_s"],
               f"median {solid['time']['median']:.3f} s")
    else:
        target(f"solid example plan < {TARGETS['solid_s']:.0f} s", None,
               "not available" if not solid.get("available") else f"error: {solid.get('error')}")
    for name, by_wall, by_cpu in exact_targets:
        target(name + " (cpu)", by_cpu, "by wall clock " + ("PASS" if by_wall else "FAIL"))
    report["targets"] = targets
    report["load_end"] = os.getloadavg()
    report["seconds"] = time.perf_counter() - t_start
    print(f"\n(total {report['seconds']:.0f} s; load average {report['load_start'][0]:.2f} at start, "
          f"{report['load_end'][0]:.2f} at end)")

    if not (args.quick or args.no_prototypes):
        proto = bp.prototypes(repeats=repeats)
        report["prototypes"] = proto
        print_prototypes(proto)

    if args.profile:
        print("\ncProfile of 200 ellipse plans (ours, no replay)")
        print(bp.profile(plans=200))

    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1, default=float) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
