"""The paper's own ellipse (Fig. 3, Section V): its numbers beside ours, and why its straight squeeze differs.

Prints five tables for ``examples/paper_fig3.toml``:

1. The least-work lift-off goal Psi* (eqs. 19-23) beside the paper's
   (1.521, 1.162, 1.521, 1.164) x 1e-2 m, which prints the x components without their signs.
   Our fingers are (left, right); the paper's intermediate state (-5.21, -1.84, 5.21, -2.23) mm
   moves its finger 3 towards -x, so its finger 3 is the right one, and its goal in our order is
   (+15.21, 11.64, -15.21, 11.62) mm.
2. The same goal for the example's near variants (finger one node up or down, the next pair of
   supports, other node counts): how sensitive the comparison is to node snapping and support choice.
3. The straight squeeze Psi(t) = t Psi* from rest under model variants (the paper's rest normals
   under gravity or the undeformed ones; the kappa-narrowed cone or the true mu cone; normals that
   turn with Psi (eq. 15) or stay at rest), each towards its own goal and towards the paper's:
   the exact first exit (:func:`fingerlift.hollow.motion.check_segment`), the states that are valid on a
   grid of 2,000 values of t, and the angle between force and normal at t = 0+, 0.30, 1.
4. The paper's own post-processed path (rest, its intermediate state, the goal) under our model.
5. The reading of kappa: the paper gives neither mu nor kappa, and its goal lies on both
   narrowed cones' edges, so kappa mu is read from the goal. For kappa = 0.930 ... 0.960
   (mu = 0.5) the goal's errors against the paper's; the example's kappa = 0.945 has the smallest
   largest error. kappa mu = 0.475 (kappa 0.95) fits the x components alone and leaves y 0.65 %
   below; the remaining differences are of the size of the paper's own asymmetry (its two y
   components differ by 0.17 %, a mirror-symmetric ring's cannot).

Along t Psi* the finger forces are t R_i Psi* (eq. 16): their direction does not change. The
normal n_i + t L_i Psi* (eq. 15) turns monotonically (its cross product with its derivative,
n_i x L_i Psi*, is constant), through less than 180 degrees. So the valid values of t form one
interval, and if the goal is valid it is [t_in, 1]: a straight squeeze to a valid goal in the
paper's linear model is valid from the start or fails at once, never first at t = 0.30. The third
table shows it for every variant.

Run ``PYTHONPATH=src python benchmarks/paper_fig3.py`` (about 2 s).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from fingerlift import load_scenario
from fingerlift.hollow.cspace import HollowCSpace, rest_normals
from fingerlift.hollow.goal import least_work_goal
from fingerlift.hollow.motion import check_segment
from fingerlift.scenario import Friction

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_fig3.toml"
#: The paper's goal magnitudes (m), Section V, in its own order (finger 3, finger 4).
PAPER_GOAL = np.array([1.521, 1.162, 1.521, 1.164]) * 1e-2
#: The paper's goal in our finger order (left, right) with the signs of a squeeze (m).
PAPER_GOAL_OURS = np.array([1.521, 1.164, -1.521, 1.162]) * 1e-2
#: The paper's intermediate state (m), Section V, (-5.21, -1.84, 5.21, -2.23) mm, in our order.
PAPER_MID_OURS = np.array([5.21, -2.23, -5.21, -1.84]) * 1e-3
#: The paper's failing straight-squeeze state (m), Section V: 0.30 of its goal.
PAPER_STRAIGHT = np.array([4.56, 3.49, 4.56, 3.49]) * 1e-3


def space_of(scenario) -> HollowCSpace:
    g = scenario.grasp
    return HollowCSpace.build(scenario.build_object(), scenario.finger_nodes, scenario.support_nodes, g.friction)


def relative_errors(psi: np.ndarray) -> np.ndarray:
    """(|psi| - paper) / paper, component-wise, with the paper's finger 3 = our right finger (fraction)."""
    ours_in_paper_order = np.abs(np.asarray(psi)[[2, 3, 0, 1]])
    return (ours_in_paper_order - PAPER_GOAL) / PAPER_GOAL


def variants(space: HollowCSpace) -> dict:
    """Model variants of the straight squeeze's check (same C, J; other normals or cone)."""
    n0 = rest_normals(space.nodes, np.zeros_like(space.rest_displacement))[list(space.fingers)]
    rep = lambda **kw: dataclasses.replace(space, **kw)  # noqa: E731
    return {
        "ours: rest normals under gravity, kappa mu cone": space,
        "true mu cone (kappa = 1)": rep(friction=Friction(space.mu, 1.0)),
        "undeformed normals (rest without gravity)": rep(n=n0),
        "undeformed normals, true mu cone": rep(n=n0, friction=Friction(space.mu, 1.0)),
        "normals fixed at rest (L = 0)": rep(L=np.zeros_like(space.L)),
        "undeformed normals fixed (L = 0)": rep(n=n0, L=np.zeros_like(space.L)),
    }


def valid_set(space: HollowCSpace, goal: np.ndarray, m: int = 2000) -> tuple[float, float] | None:
    """(first, last) valid t of t goal on the grid t = k/m, k = 1..m (None if none); with
    :func:`is_one_interval` the whole valid set."""
    t = np.arange(1, m + 1) / m
    ok = space.is_valid(t[:, None] * goal)
    return (float(t[ok][0]), float(t[ok][-1])) if ok.any() else None


def is_one_interval(space: HollowCSpace, goal: np.ndarray, m: int = 2000) -> bool:
    """Whether the valid grid points of t goal (t = k/m, k = 1..m) are contiguous (or none)."""
    t = np.arange(1, m + 1) / m
    ok = space.is_valid(t[:, None] * goal)
    idx = np.flatnonzero(ok)
    return bool(len(idx) == 0 or ok[idx[0]:idx[-1] + 1].all())


def straight_angles(space: HollowCSpace, goal: np.ndarray, ts=(1e-9, 0.30, 1.0)) -> np.ndarray:
    """|angle| between force and normal (deg) at t goal for each t, the larger of the two fingers."""
    return np.degrees(np.abs(space.angles(np.asarray(ts)[:, None] * goal)).max(axis=1))


def main() -> None:
    sc = load_scenario(EXAMPLE)
    sp = space_of(sc)
    goal = least_work_goal(sp)
    print(f"{EXAMPLE.name}: fingers at nodes {sp.fingers}, supports {sp.supports}, weight {sp.weight:.5g} N")
    print("\n1. Least-work lift-off goal (mm), in the paper's order (finger 3 = our right finger)")
    ours = np.abs(goal.psi[[2, 3, 0, 1]]) * 1e3
    print(f"   {'':10s} {'|psi3x|':>8s} {'psi3y':>8s} {'|psi4x|':>8s} {'psi4y':>8s}")
    print("   paper      " + " ".join(f"{v:8.3f}" for v in PAPER_GOAL * 1e3))
    print("   ours       " + " ".join(f"{v:8.3f}" for v in ours))
    print("   error (%)  " + " ".join(f"{v:8.2f}" for v in relative_errors(goal.psi) * 100))
    print(f"   work {goal.work * 1e3:.4f} mJ; active constraints {goal.active} (the kappa mu cones' edges)")

    print("\n2. Near variants of the example: goal (mm, our order) and largest |error| (%)")
    obj_spec = sc.spec.object
    f1, f2 = sc.finger_nodes
    n = obj_spec.nodes
    rows = [("the example", sc)]
    outline = sc.outline
    for d, label in ((-1, "fingers one node higher"), (1, "fingers one node lower")):
        fingers = [outline[(f1 + d) % n].tolist(), outline[(f2 - d) % n].tolist()]
        rows.append((label, sc.replace(grasp={"fingers": fingers})))
    # the scenario admits only the two lowest nodes as supports (any other pair has nodes below it)
    s_ = (0.1093 - 0.082) / 0.082  # sin of the fingers' parametric angle, ~20 deg
    lying = [[-0.082 * np.sqrt(1 - s_**2), 0.059 * (1 + s_)], [0.082 * np.sqrt(1 - s_**2), 0.059 * (1 + s_)]]
    rows.append(("lying (0.164 m wide), same angle", sc.replace(object={"width": 0.164, "height": 0.118},
                                                                 grasp={"fingers": lying})))
    for nodes in (100, 136, 200, 360):
        rows.append((f"{nodes} nodes", sc.replace(object={"nodes": nodes})))
    for label, s in rows:
        sp2 = space_of(s)
        g2 = least_work_goal(sp2)
        err = relative_errors(g2.psi) * 100
        print(f"   {label:32s} fingers {str(sp2.fingers):10s} goal {np.array2string(g2.psi * 1e3, precision=3)}"
              f"  errors {np.array2string(err, precision=2)}  max {np.abs(err).max():.2f}")

    print("\n3. Straight squeeze t Psi* from rest, under model variants")
    print(f"   paper: fails at {PAPER_STRAIGHT * 1e3} mm = t {PAPER_STRAIGHT[0] / PAPER_GOAL[0]:.3f} "
          f"(x), {PAPER_STRAIGHT[1] / PAPER_GOAL[[1, 3]].mean():.3f} (y) of its goal")
    for name, v in variants(sp).items():
        gv = least_work_goal(v)
        cone = np.degrees(np.arctan(v.k))
        for gname, target in (("own goal", gv.psi), ("paper's goal", PAPER_GOAL_OURS)):
            if target is None:
                print(f"   {name:48s} {gname:12s} no goal")
                continue
            chk = check_segment(v, np.zeros(4), target)
            vs = valid_set(v, target)
            a0, a3, a1 = straight_angles(v, target)
            span = "none" if vs is None else f"[{vs[0]:.4f}, {vs[1]:.4f}]"
            print(f"   {name:48s} {gname:12s} exit t={'valid' if chk.valid else f'{chk.t_exit:.2g}':>7s}"
                  f"  valid t in {span:16s} one interval {is_one_interval(v, target)}"
                  f"  |theta| deg at t=0+ {a0:5.2f}, 0.30 {a3:5.2f}, 1 {a1:5.2f} (cone {cone:.2f})")
        if gv.psi is not None:
            print(f"   {'':48s} own goal {np.array2string(gv.psi * 1e3, precision=3)} mm")

    print("\n4. The paper's post-processed path (Fig. 4(b)) in our model: 0 -> its intermediate state -> goal")
    mid = PAPER_MID_OURS
    margin = np.degrees(sp.cone_margin(mid))
    print(f"   intermediate {mid * 1e3} mm (our order): cone margins {np.array2string(margin, precision=2)} deg, "
          f"support forces {np.array2string(sp.support_forces(mid), precision=4)} N")
    names = ["cone 1 (-)", "cone 1 (+)", "push 1", "cone 2 (-)", "cone 2 (+)", "push 2", "support 1", "support 2"]
    for label, a, b in (("rest -> intermediate", np.zeros(4), mid), ("intermediate -> our goal", mid, goal.psi),
                        ("intermediate -> the paper's goal", mid, PAPER_GOAL_OURS)):
        chk = check_segment(sp, a, b)
        print(f"   {label:34s} " + ("valid" if chk.valid else f"leaves at t = {chk.t_exit:.4f} ({names[chk.constraint]})"))

    print("\n5. The reading of kappa (mu = 0.5): goal errors (%) against the paper's, in its order")
    kappas = np.round(np.arange(0.930, 0.9605, 0.001), 3)
    worst = []
    for k in kappas:
        err = relative_errors(least_work_goal(dataclasses.replace(sp, friction=Friction(sp.mu, float(k)))).psi) * 100
        worst.append(np.abs(err).max())
        if round(k * 1000) % 5 == 0 or 0.943 <= k <= 0.948:
            print(f"   kappa {k:.3f} (kappa mu {0.5 * k:.4f})  errors {np.array2string(err, precision=2)}"
                  f"  max {worst[-1]:.2f}")
    best = kappas[int(np.argmin(worst))]
    print(f"   smallest largest error at kappa = {best:.3f} ({min(worst):.2f} %); all four within 0.5 % for kappa in "
          f"[{kappas[np.array(worst) < 0.5].min():.3f}, {kappas[np.array(worst) < 0.5].max():.3f}]")


if __name__ == "__main__":
    main()
