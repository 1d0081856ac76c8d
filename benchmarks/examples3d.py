"""The four 3-D examples planned: one table row each.

Plans each example of ``examples/solid3d/`` (the sponge block, the soft ellipsoid, the thin-walled
cup and the scanned potato) with ``fingerlift plan SCENARIO --out DIR/NAME --no-figures``, one at a
time in a child process, unless ``DIR/NAME/plan.json`` is there already, and prints one row per
example read from its plan.json:

* ``feasible``: plan.json's ``feasible`` (the reason of a refusal is printed below the table);
* ``s``, ``l``: the goal in the planner's reduced coordinates, ``goal_phi`` (mm; the tilt r of the
  goal is 0 by construction, docs/plan3d.md);
* ``work``: the fingers' work along the replayed path (mJ; ``work``) and the goal estimate's
  ``goal_estimate.work`` (mJ: the goal's energy less the resting state's);
* ``vertices``, ``turns``: points of the post-processed path ``path_phi`` (rest and goal
  included) and its turns (vertices less 2);
* ``straight``: whether the single straight motion from rest to the goal is valid and lifts
  (``straight.feasible``);
* ``patch``: contact points of finger 1 and finger 2 at the goal, the last replayed state
  (``states[-1].contacts`` with ``finger`` 0 or 1); for a plan without a path, the glued points
  the goal estimate assumed (``goal_estimate.contacts``), marked ``est.``;
* ``slip``: finger contact points slipping at the goal (``mode`` ``"slip"``);
* ``CPU``: the child process's CPU time (user + system, s; ``DIR/NAME.cpu.json``) and the sum of
  plan.json's ``stats.cpu`` stages (the planning itself, without imports and writing).

Run ``PYTHONPATH=src python benchmarks/examples3d.py DIR [--only NAME ...] [--json FILE]``;
``--json`` writes the rows at full precision. A plan can take minutes of CPU (contact tracking).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the examples, in the order of the table
EXAMPLES = ("sponge_block", "soft_ellipsoid", "paper_cup", "potato_scan")
TIMEOUT = 1800  # s of wall time per plan


def scenario_path(name: str) -> Path:
    """The scenario file of example ``name``."""
    return ROOT / "examples" / "solid3d" / f"{name}.toml"


def command(name: str, out: Path) -> list[str]:
    """The command line that plans example ``name`` into ``out / name``."""
    return ["fingerlift", "plan", f"examples/solid3d/{name}.toml", "--out", str(out / name), "--no-figures"]


def run_plan(name: str, out: Path) -> dict:
    """Plan example ``name`` in a child process; its exit status and CPU time (user + system, s).

    Written to ``out / (name + ".cpu.json")`` as well."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src")] + [p for p in [env.get("PYTHONPATH")] if p])
    args = command(name, out)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-m", "fingerlift.cli"] + args[1:], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    rec = {"command": " ".join(args), "exit": proc.returncode,
           "user": after.ru_utime - before.ru_utime, "sys": after.ru_stime - before.ru_stime,
           "stdout": proc.stdout.strip()}
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(args)} exited {proc.returncode}:\n{proc.stderr}")
    (out / f"{name}.cpu.json").write_text(json.dumps(rec, indent=1), encoding="utf-8")
    return rec


def finger_points(state: dict) -> tuple[list[int], list[int]]:
    """(contact points, slipping contact points) of finger 1 and finger 2 in a replayed state."""
    pts, slip = [0, 0], [0, 0]
    for c in state["contacts"]:
        if c["finger"] in (0, 1):
            pts[c["finger"]] += 1
            slip[c["finger"]] += c["mode"] == "slip"
    return pts, slip


def row(plan: dict, cpu: dict | None = None) -> dict:
    """The table row of one plan.json (``plan``, as loaded) and its CPU record (or None).

    Lengths in mm, work in mJ, CPU in s; None where the plan has no such value."""
    mm = lambda v: None if v is None else 1e3 * float(v)  # noqa: E731
    phi = plan.get("goal_phi")
    est = plan.get("goal_estimate") or {}
    feasible = bool(plan["feasible"])
    out = {
        "scenario": plan["scenario"],
        "feasible": feasible,
        "reason": plan["reason"],
        "s": mm(phi[0]) if phi else None, "l": mm(phi[1]) if phi else None, "r": mm(phi[2]) if phi else None,
        "work": mm(plan["work"]),
        "estimate_work": mm(est.get("work")),
        "vertices": len(plan["path_phi"]),
        "turns": max(len(plan["path_phi"]) - 2, 0) if plan["path_phi"] else None,
        "straight": bool(plan["straight"]["feasible"]) if plan.get("straight") and phi else None,  # none without a goal
        "straight_reason": (plan.get("straight") or {}).get("reason"),
        "rounds": [r["found_by"] for r in plan.get("rounds") or []],
        "iterations": sum(r["iterations"] for r in plan.get("rounds") or []),
        "motions": (plan.get("stats") or {}).get("motions"),
        "cpu_stages": sum(((plan.get("stats") or {}).get("cpu") or {}).values()),
        "cpu": None if cpu is None else cpu["user"] + cpu["sys"],
    }
    if feasible and plan["states"]:
        pts, slip = finger_points(plan["states"][-1])
        out.update(patch=pts, patch_from="replay", slip=slip)
    else:
        contacts = est.get("contacts")
        out.update(patch=[len(c) for c in contacts] if contacts else None, patch_from="estimate", slip=None)
    return out


def fmt(v, digits: int = 2) -> str:
    """A table cell."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


HEADER = ("| example | feasible | s (mm) | l (mm) | work (mJ) | estimate work (mJ) | vertices (turns) | "
          "straight squeeze | patch points f1, f2 | slipping f1, f2 | CPU (s) |")


def table(rows: dict[str, dict]) -> str:
    """The Markdown table of the rows (name -> row), then each refusal's reason."""
    lines = [HEADER, "|" + "---|" * (HEADER.count("|") - 1)]
    for name, r in rows.items():
        patch = "-" if r["patch"] is None else ", ".join(map(str, r["patch"])) + (
            " (est.)" if r["patch_from"] == "estimate" else "")
        slip = "-" if r["slip"] is None else ", ".join(map(str, r["slip"]))
        verts = "-" if not r["vertices"] else f"{r['vertices']} ({r['turns']})"
        cpu = fmt(r["cpu"], 0) if r["cpu"] is not None else "-"
        lines.append(f"| {name} | {fmt(r['feasible'])} | {fmt(r['s'])} | {fmt(r['l'])} | {fmt(r['work'], 3)} | "
                     f"{fmt(r['estimate_work'], 3)} | {verts} | {fmt(r['straight'])} | {patch} | {slip} | "
                     f"{cpu} ({fmt(r['cpu_stages'], 0)}) |")
    notes = [f"* {name}: {r['reason']}" for name, r in rows.items() if not r["feasible"]]
    notes += [f"* {name}, straight squeeze: {r['straight_reason']}" for name, r in rows.items()
              if r["straight"] is False and r["straight_reason"]]
    return "\n".join(lines + ([""] + notes if notes else []))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder of the plans (DIR/NAME/plan.json); missing ones are planned")
    ap.add_argument("--only", nargs="+", choices=EXAMPLES, help="these examples only")
    ap.add_argument("--json", type=Path, help="write the rows at full precision to this file")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = {}
    for name in args.only or EXAMPLES:
        plan_file, cpu_file = args.out / name / "plan.json", args.out / f"{name}.cpu.json"
        if not plan_file.is_file():
            print(f"planning {name} ...", file=sys.stderr, flush=True)
            run_plan(name, args.out)
        cpu = json.loads(cpu_file.read_text(encoding="utf-8")) if cpu_file.is_file() else None
        rows[name] = row(json.loads(plan_file.read_text(encoding="utf-8")), cpu)
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
