"""The table under every node: the default linear plan against a baseline revision, side by side.

    PYTHONPATH=src python benchmarks/bench_table.py --baseline REV [--rounds 5]

Times (``time.process_time``, CPU seconds) ``fingerlift.plan`` of ``examples/ellipse_hollow.toml``
and ``examples/paper_fig3.toml`` with their defaults (``[mechanics] table = "supports"``), without
and with plan.json's exact-mechanics report (``to_json()``, as ``fingerlift plan`` writes it),
in this tree and in revision REV (exported with ``git archive`` into a temporary folder and imported
in a second process), alternately round by round, and prints the medians and their ratios, and
whether both trees' plans (goal, work, path vertices, the replay's numbers) are bit for bit the
same. Then,
in this tree only: the linear plan of ``examples/box_hollow_soft.toml`` (``table = "nodes"``), the
exact-model plan of the same box under the paper's supports and with every node on the table
(each after a warm-up plan, so that the compiled kernels' first call is not timed). ``--box-only``
times the box alone (no baseline).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASES = ("ellipse_hollow.toml", "paper_fig3.toml")

WORKER = r"""
import json, sys, time
import fingerlift as fl
out = {}
for name in sys.argv[2:]:
    sc = fl.load_scenario(sys.argv[1] + "/" + name)
    fl.plan(sc, seed=1).to_json()  # warm-up (imports and first calls are not timed)
    t = time.process_time(); p = fl.plan(sc, seed=1); a = time.process_time() - t
    t = time.process_time(); p.to_json(); b = time.process_time() - t
    r = p.replay
    same = [float(x).hex() for x in [*p.goal.psi, p.goal.work, *p.path.path.ravel(), r.force_mismatch, r.min_margin,
                                     r.min_support_force, r.max_penetration]]
    out[name] = [a, a + b, same]
print(json.dumps(out))
"""


def _run(src: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    res = subprocess.run([sys.executable, "-c", WORKER, str(ROOT / "examples"), *CASES], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="git revision to compare against (required without --box-only)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--box-only", action="store_true", help="time the box's plans only")
    args = ap.parse_args(argv)
    if not args.box_only and not args.baseline:
        ap.error("--baseline is required (or --box-only)")
    if not args.box_only:
        _compare(args)
    sys.path.insert(0, str(ROOT / "src"))
    import fingerlift as fl

    box = fl.load_scenario(ROOT / "examples" / "box_hollow_soft.toml")
    for label, sc in (("box, table = nodes, linear", box),
                      ("box, supports, nonlinear", box.replace(mechanics={"table": "supports", "model": "nonlinear"})),
                      ("box, table = nodes, nonlinear", box.replace(mechanics={"model": "nonlinear"}))):
        fl.plan(sc, seed=1, do_replay=False)  # warm-up
        cpu = []
        for _ in range(max(args.rounds, 1)):
            t = time.process_time()
            p = fl.plan(sc, seed=1, do_replay=False)
            cpu.append(time.process_time() - t)
        print(f"{label:<30} CPU median {float(np.median(cpu)):7.3f} s  feasible {p.feasible}  found_by {p.found_by}")
    return 0


def _compare(args) -> None:
    """The default linear plans of CASES in this tree and in the baseline, side by side."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "base.tar"
        subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), args.baseline, "src"], check=True)
        with tarfile.open(archive) as tar:
            tar.extractall(tmp, filter="data")
        times = {"baseline": [], "this tree": []}
        for _ in range(args.rounds):
            times["baseline"].append(_run(Path(tmp) / "src"))
            times["this tree"].append(_run(ROOT / "src"))
    print(f"{'case':<22} {'what':<18} {'baseline (s)':>12} {'this tree (s)':>13} {'ratio':>6}")
    for name in CASES:
        for k, what in enumerate(("plan", "plan + to_json")):
            b = float(np.median([r[name][k] for r in times["baseline"]]))
            n = float(np.median([r[name][k] for r in times["this tree"]]))
            print(f"{name:<22} {what:<18} {b:12.3f} {n:13.3f} {n / b:6.2f}")
        same = times["baseline"][0][name][2] == times["this tree"][0][name][2]
        print(f"{name:<22} goal, work, path and replay bit for bit as the baseline's: {same}")


if __name__ == "__main__":
    sys.exit(main())
