"""Cost of one 3-D contact state against one sparse factorization of the object's stiffness.

A 6 x 4 x 6 cm box of P1 tetrahedra (``--cells`` per edge, 16 by default: 17^3 = 4,913 nodes,
the size of the ellipsoid example) rests on the table and is squeezed between two spherical
fingertips (radius 1 cm, mu = 0.8) by 0.5 mm each. The table gives, each the median of
``--repeats`` runs in seconds:

* ``factor``: one sparse LU factorization of K with the six rigid modes pinned (scipy's SuperLU),
  the unit everything is measured in;
* ``model``: :meth:`fingerlift.solid3d.contact.ContactModel.of` (the factorization and the
  surface incidences);
* ``rest``: the resting state on the frictionless table (its compliance columns solved on demand);
* ``state``: one contact state, a squeeze step from the touching start (the compliance columns of
  every contact dof, table and fingertips, solved afresh; the semi-smooth Newton iterations and
  the geometry updates);

and the ratios model / factor and state / factor. The box is the tests' scikit-fem assembly
(tests/solid3d/blocks3d.py).

With ``--track SCENARIO`` it instead times the tracking of a 3-D scenario's first squeeze, as the
planner starts it (:func:`fingerlift.solid3d.goal.squeeze_estimate`: the first ``--motions`` of
``--samples`` equal squeeze motions up to ``[planner] squeeze_limit``, each through
``Space3D.motion``), in CPU seconds (``time.process_time``): ``model`` (the factorization),
``rest`` (the resting state and the touching start) and ``track``, with the counts of implicit
steps (``solve_step``), geometry iterations (linearizations), contact Newton solves
(``_ac_solve`` calls: starts and fall-backs included), dense Newton solves and tracked states, and
the last state's finger forces. ``--baseline REV`` runs the same measurement with git revision
REV (a temporary ``git worktree``) in alternation, each in a fresh process, and prints the
medians side by side with the ratio old / new and the largest difference of the finger forces
of the two trees' last states relative to max(W, |F_j|).

BLAS runs single-threaded unless OPENBLAS_NUM_THREADS (or OMP_/MKL_NUM_THREADS) says otherwise.

Run ``python benchmarks/bench_contact3d.py [--cells N] [--repeats R]`` or
``PYTHONPATH=src python benchmarks/bench_contact3d.py --track SCENARIO [--motions M] [--baseline REV]
[--repeats R]`` (``--profile`` prints a cProfile of the tracking instead, of this tree or, with
``--baseline REV``, of REV's).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "solid3d"))
from blocks3d import Block  # noqa: E402

from fingerlift.scenario import Friction  # noqa: E402
from fingerlift.solid3d.contact import ContactModel, solve_step  # noqa: E402
from fingerlift.solid3d.model import Fingertip, rigid_modes3  # noqa: E402
from fingerlift.solid3d.tracking import rest_state, touching_start  # noqa: E402


def _median(f, repeats):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def track_worker(path: str, samples: int, motions: int, profile: bool = False) -> dict:
    """Times (CPU s) and counts of the first ``motions`` of ``samples`` equal squeeze motions of
    the scenario at ``path`` (whichever fingerlift is on the path)."""
    import cProfile
    import pstats

    import scipy.linalg as sla

    from fingerlift.scenario import load_scenario
    from fingerlift.solid3d import contact
    from fingerlift.solid3d import space as space3d
    from fingerlift.solid3d.goal import squeeze_range

    counts = {"steps": 0, "geometry": 0, "newton_solves": 0, "dense_solves": 0}

    def counted(name, f):
        def g(*a, **k):
            counts[name] += 1
            return f(*a, **k)
        return g

    contact._solve_step = counted("steps", contact._solve_step)
    contact._linearize = counted("geometry", contact._linearize)
    contact._ac_solve = counted("newton_solves", contact._ac_solve)
    contact.la.solve = counted("dense_solves", sla.solve)
    sc = load_scenario(Path(path))
    obj = sc.build_object()
    t0 = time.process_time()
    model = ContactModel.of(obj, space3d.fingertips(sc), sc.grasp.friction)
    t1 = time.process_time()
    space = space3d.Space3D.build(obj, model.tips, sc.grasp.friction,
                                  space3d.nearest_surface_nodes(obj, sc.finger_points), model=model)
    t2 = time.process_time()
    s_max = squeeze_range(space, sc.spec.planner.squeeze_limit)
    node, prev, states, stop = space3d.Node3D(space.start), np.zeros(3), 0, None
    prof = cProfile.Profile() if profile else None
    if prof:
        prof.enable()
    for k in range(1, motions + 1):
        phi = np.array([k * s_max / samples, 0.0, 0.0])
        m = space.motion(node, prev, phi)
        states += len(m.states) - 1
        node, prev = m.node, phi
        if m.t < 1.0:
            stop = m.violation
            break
    t3 = time.process_time()
    if prof:
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(30)
    st = node.state
    return {"nodes": int(obj.n), "model": t1 - t0, "rest": t2 - t1, "track": t3 - t2, "states": states,
            "stop": stop, "weight": model.weight, "counts": counts,
            "forces": [st.finger_force(j).tolist() for j in range(2)], "table": st.table_force}


def _revision(root: Path, rev: str = "HEAD") -> str:
    return subprocess.run(["git", "-C", str(root), "rev-parse", "--short", rev], capture_output=True, text=True,
                          check=True).stdout.strip()


def track_compare(args) -> None:
    """--track: this tree (and --baseline REV) side by side, alternately, each run a fresh process."""
    root = Path(__file__).resolve().parents[1]
    tmp = Path(tempfile.mkdtemp(prefix="fingerlift-contact3d-"))
    trees = {"new": root / "src"}
    try:
        if args.baseline:
            subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", "--quiet", str(tmp / "wt"),
                            args.baseline], check=True)
            trees = {"old": tmp / "wt" / "src", **trees}
        print(f"{Path(args.track).name}: first {args.motions} of {args.samples} squeeze motions; new = "
              f"{_revision(root)}" + (f", old = {args.baseline} ({_revision(tmp / 'wt')})" if args.baseline else "")
              + f"; BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}; load average {os.getloadavg()[0]:.2f}",
              flush=True)
        runs = {name: [] for name in trees}
        for rep in range(args.repeats):
            for name, src in trees.items():
                env = dict(os.environ, PYTHONPATH=str(src))
                out = subprocess.run([sys.executable, __file__, "--worker", args.track, "--samples", str(args.samples),
                                      "--motions", str(args.motions)], env=env, capture_output=True, text=True)
                if out.returncode:
                    print(out.stderr[-3000:])
                    raise SystemExit(f"the {name} worker failed")
                r = json.loads(out.stdout.strip().splitlines()[-1])
                runs[name].append(r)
                print(f"  run {rep + 1} {name}: model {r['model']:.2f} s, rest {r['rest']:.2f} s, track "
                      f"{r['track']:.2f} s, {r['states']} states, {r['counts']}"
                      + (f", stopped: {r['stop']}" if r["stop"] else ""), flush=True)
        med = {name: {k: float(np.median([r[k] for r in rs])) for k in ("model", "rest", "track")}
               for name, rs in runs.items()}
        r_new = runs["new"][-1]
        print(f"{r_new['nodes']} nodes; CPU seconds, medians of {args.repeats}")
        if "old" in runs:
            print("| stage | old (s) | new (s) | old / new |")
            print("|---|---|---|---|")
            for k in ("model", "rest", "track"):
                print(f"| {k} | {med['old'][k]:.2f} | {med['new'][k]:.2f} | {med['old'][k] / max(med['new'][k], 1e-9):.2f} |")
            r_old = runs["old"][-1]
            W = r_new["weight"]
            scale = max(W, *(np.linalg.norm(f) for r in (r_old, r_new) for f in r["forces"]))
            diff = max(np.linalg.norm(np.subtract(a, b)) for a, b in zip(r_old["forces"], r_new["forces"])) / scale
            print(f"last state's finger forces: old {np.round(r_old['forces'], 6).tolist()} N, new "
                  f"{np.round(r_new['forces'], 6).tolist()} N; largest difference {diff:.2e} of max(W, |F_j|); "
                  f"table old {r_old['table']:.6g} N, new {r_new['table']:.6g} N")
        else:
            for k in ("model", "rest", "track"):
                print(f"{k}: {med['new'][k]:.2f} s")
        print(f"load average at the end {os.getloadavg()[0]:.2f}")
    finally:
        if args.baseline:
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(tmp / "wt")], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--track", default=None, help="a 3-D scenario: time its first squeeze instead")
    ap.add_argument("--samples", type=int, default=10, help="equal squeeze motions of the first squeeze")
    ap.add_argument("--motions", type=int, default=1, help="how many of them to track")
    ap.add_argument("--baseline", default=None, help="a git revision timed side by side (old)")
    ap.add_argument("--profile", action="store_true", help="with --track: a cProfile of this tree's tracking")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(track_worker(args.worker, args.samples, args.motions, args.profile)))
        return
    if args.track and args.profile:
        if args.baseline:  # the profile of the baseline's tracking, in a worker importing it
            root = Path(__file__).resolve().parents[1]
            tmp = Path(tempfile.mkdtemp(prefix="fingerlift-contact3d-"))
            try:
                subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", "--quiet", str(tmp / "wt"),
                                args.baseline], check=True)
                subprocess.run([sys.executable, __file__, "--worker", args.track, "--samples", str(args.samples),
                                "--motions", str(args.motions), "--profile"],
                               env=dict(os.environ, PYTHONPATH=str(tmp / "wt" / "src")), check=True)
            finally:
                subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(tmp / "wt")], check=False)
                shutil.rmtree(tmp, ignore_errors=True)
            return
        r = track_worker(args.track, args.samples, args.motions, profile=True)
        print({k: r[k] for k in ("nodes", "model", "rest", "track", "states", "counts", "stop")})
        return
    if args.track:
        track_compare(args)
        return
    n = args.cells
    obj = Block(np.linspace(-0.03, 0.03, n + 1), np.linspace(0, 0.04, n + 1), np.linspace(-0.03, 0.03, n + 1))
    K = sp.csr_matrix(obj.stiffness())
    free = np.arange(6, 3 * len(obj.nodes))  # any six pinned dofs: the same fill as the model's

    def factor():
        return spla.splu(K[free][:, free].tocsc(), permc_spec="MMD_AT_PLUS_A")

    rigid_modes3(obj.nodes)
    t_factor, _ = _median(factor, args.repeats)
    tips = [Fingertip(0.01), Fingertip(0.01)]
    t_model, model = _median(lambda: ContactModel.of(obj, tips, Friction(0.8)), args.repeats)
    t_rest, rest = _median(lambda: rest_state(ContactModel.of(obj, tips, Friction(0.8))), 1)
    t_rest -= t_model
    X = obj.nodes
    ends = [int(np.argmin(np.linalg.norm(X - p, axis=1))) for p in ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0])]
    rest = rest_state(model)
    start = touching_start(model, rest, ends)
    target = start.centres + [[0.0005, 0, 0], [-0.0005, 0, 0]]

    def state():
        m = ContactModel(model.comp, model.tips, model.friction, model.edges, model.edge_pairs, model.node_pairs)
        m.comp._cols.clear()  # the columns of the contact dofs are part of the state's cost
        return solve_step(m, start, target)

    t_state, st = _median(state, args.repeats)
    print(f"{len(X)} nodes, {len(obj.surface)} surface triangles, {len(st.finger)} contact points "
          f"(finger force {np.linalg.norm(st.finger_force(0)):.3g} N)")
    print("| factor (s) | model (s) | rest (s) | state (s) | model / factor | state / factor |")
    print("|---|---|---|---|---|---|")
    print(f"| {t_factor:.3g} | {t_model:.3g} | {t_rest:.3g} | {t_state:.3g} | {t_model / t_factor:.2f} | "
          f"{t_state / t_factor:.2f} |")


if __name__ == "__main__":
    main()
