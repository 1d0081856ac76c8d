"""Mesh convergence of a 3-D plan's goal and work (issue #23: the ellipsoid example's goal and work
change by less than 2 % between the two finest of three mesh levels).

Plans the scenario (default: examples/solid3d/soft_ellipsoid.toml) at three mesh levels, its
``[object] max_edge`` times each of ``--factors`` (default 2, sqrt 2, 1: the last is the example's
own mesh), each in its own process under ``--timeout`` seconds (``fingerlift.solid3d.plan.plan_solid3d``
with the scenario's seed), and prints one row per level: max_edge (mm), nodes, feasible, the goal
(s, l) (mm), the replayed work and the goal estimate's work (mJ), CPU seconds (user + system of
the level's process); then the changes between the two finest levels, |Phi*_fine - Phi*_mid| /
|Phi*_fine| and |W_fine - W_mid| / W_fine (of the estimate's work when a level has no plan), each
against the 2 % target. A level that times out or ends without a goal is reported as such and the
changes are not computed.

Run ``PYTHONPATH=src nice -n 10 python benchmarks/convergence3d.py [SCENARIO] [--factors 2 1.414 1]
[--timeout 3600] [--json FILE]``. The levels run one at a time (one process, two BLAS threads at
most). It needs a contact solver fast enough for the finest level (about 5,000 nodes for the
ellipsoid): with the solver of December 2026 that level did not finish its first squeeze in
30 minutes (docs/plan3d.md), so the script is ready but its table is not yet measured.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.02


def one_level(path: str, factor: float, out: str) -> None:
    """Plan the scenario at ``path`` with max_edge times ``factor``; write the outcome to ``out``."""
    import numpy as np

    from fingerlift.scenario import load_scenario
    from fingerlift.solid3d.plan import plan_solid3d

    sc = load_scenario(path)
    edge = sc.spec.object.max_edge
    if edge is None:
        raise SystemExit(f"{path}: [object] max_edge is not set (the levels scale it)")
    sc = sc.replace(object={"max_edge": float(edge) * factor})
    plan = plan_solid3d(sc)
    goal = plan.goal
    row = {"factor": factor, "max_edge": float(edge) * factor,
           "nodes": None if plan.space is None else int(plan.space.model.comp.n),
           "feasible": bool(plan.feasible), "reason": plan.reason,
           "goal": None if goal is None or goal.phi is None else np.asarray(goal.phi, float).tolist(),
           "work": plan.work, "estimate_work": None if goal is None else goal.work}
    Path(out).write_text(json.dumps(row), encoding="utf-8")


def run_level(path: str, factor: float, timeout: float) -> dict:
    """One level in its own process: its row and CPU seconds, or why it has none."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "row.json"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        env = dict(os.environ, OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "2"))
        try:
            proc = subprocess.run([sys.executable, __file__, path, "--one", str(factor), "--row", str(out)],
                                  env=env, timeout=timeout, capture_output=True, text=True)
            code = proc.returncode
        except subprocess.TimeoutExpired:
            code = "timeout"
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if code == 0 and out.is_file():
            row = json.loads(out.read_text(encoding="utf-8"))
        else:
            row = {"factor": factor, "feasible": False, "goal": None, "work": None, "estimate_work": None,
                   "reason": f"cut off after {timeout:g} s" if code == "timeout" else f"exit {code}"}
        row["cpu"] = cpu
        return row


def changes(rows: list[dict]) -> dict | None:
    """Relative changes of the goal and the work between the two finest levels (the last two rows)."""
    mid, fine = rows[-2], rows[-1]
    if mid.get("goal") is None or fine.get("goal") is None:
        return None
    g0, g1 = mid["goal"], fine["goal"]
    dgoal = math.dist(g0, g1) / max(math.hypot(*g1), 1e-300)
    key = "work" if mid.get("work") is not None and fine.get("work") is not None else "estimate_work"
    w0, w1 = mid.get(key), fine.get(key)
    dwork = None if w0 is None or w1 is None else abs(w1 - w0) / max(abs(w1), 1e-300)
    return {"goal": dgoal, "work": dwork, "work_of": key}


def fmt(v, scale=1.0, spec=".4g"):
    return "-" if v is None else format(v * scale, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "examples" / "solid3d" / "soft_ellipsoid.toml"))
    ap.add_argument("--factors", type=float, nargs="+", default=[2.0, math.sqrt(2.0), 1.0])
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per level")
    ap.add_argument("--json", help="write the rows and the changes here")
    ap.add_argument("--one", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--row", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one is not None:
        one_level(args.scenario, args.one, args.row)
        return 0
    factors = sorted(args.factors, reverse=True)  # coarse to fine
    if len(factors) < 2:
        ap.error("give at least two --factors")
    rows = []
    print("| max_edge (mm) | nodes | feasible | s (mm) | l (mm) | work (mJ) | estimate work (mJ) | CPU (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for f in factors:
        row = run_level(args.scenario, f, args.timeout)
        rows.append(row)
        goal = row.get("goal") or [None, None]
        print(f"| {fmt(row.get('max_edge'), 1e3)} | {row.get('nodes') or '-'} | {'yes' if row['feasible'] else 'no'} | "
              f"{fmt(goal[0], 1e3)} | {fmt(goal[1], 1e3)} | {fmt(row.get('work'), 1e3)} | "
              f"{fmt(row.get('estimate_work'), 1e3)} | {row['cpu']:.0f} |", flush=True)
        if not row["feasible"] and row.get("reason"):
            print(f"  {row['reason']}", flush=True)
    ch = changes(rows)
    if ch is None:
        print("changes between the two finest levels: not computed (a level has no goal)")
    else:
        ok = ch["goal"] < TARGET and ch["work"] is not None and ch["work"] < TARGET
        print(f"changes between the two finest levels: goal {ch['goal']:.2%}, {ch['work_of']} "
              f"{fmt(ch['work'], 100, '.2f')}% (target < {TARGET:.0%}: {'met' if ok else 'not met'})")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "changes": ch}, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
