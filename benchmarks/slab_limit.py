"""The slab limit: a thin 3-D slab against the 2-D plane-stress solid on the same outline.

The slab is 60 x 40 mm, 2 mm deep (E = 200 kPa, rho = 200 kg/m^3), a structured P1 tetrahedral
mesh with two cells through the depth, and the 2-D solid has the same boundary nodes
(tests/solid3d/slabs.py). Printed:

1. **Load scaling, elastic**: both squeezed by equal and opposite line loads of 10 W on their
   side node lines at y = 20 mm: the height change at x = 0 and the width change at y = 30 mm of
   the 3-D slab over those of the 2-D plane-stress solid and of the 2-D plane-strain solid, for
   nu = 0.3, boundary spacings 2 and 1 mm and depths 2 and 10 mm.
2. **Contact**: both pressed by two fingertips of radius 10 mm (cylinders along z in 3-D), mu = 0.8,
   from the touching start at the side nodes at y = 20 mm: one press of 0.25 mm per finger (in 3-D
   one implicit step), the finger force and the contact points of finger 1; then the 3-D squeeze
   of 1 mm in four steps, or the error that stops it.
3. **The 2-D press against the mesh**: the same 0.25 mm press of the 2-D solid alone, boundary
   spacings 2 and 1 mm: the finger force and the patch (how much a barely resolved patch's
   force depends on the discretization).

4. **The 2-D plan** of the slab (the 2-D side of the plan test), its goal and work.

5. With ``--pressed [SPACING_MM ...]`` only: the comparison of
   tests/solid3d/test_slab_limit.py::test_pressed_slab_matches_the_plane_stress_solid (squeeze 1 mm
   per finger, in 3-D four equal steps, then lift 0.5 mm; default spacing 2 mm): each finger's force
   in both models, their difference relative to the 2-D normal force, and the patches.

Run ``python benchmarks/slab_limit.py [--plan-only | --pressed [SPACING_MM ...]]`` (about three
minutes of CPU without the flags).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE / "tests" / "solid3d"))

from slabs import patch_2d, patch_3d, plane_strain_solid, press_2d, press_3d, slab_pair  # noqa: E402
from test_slab_limit import (DEPTH, FINGER_Y, HEIGHT, MU, R, WIDTH, squeeze_response_2d,  # noqa: E402
                             squeeze_response_3d)

from fingerlift.solid3d.contact import SLIP  # noqa: E402
from fingerlift.solid3d.model import ContactError  # noqa: E402


def elastic() -> None:
    print("1. elastic squeeze by line loads of 10 W (nu = 0.3): 3-D / 2-D")
    print("| depth (mm) | spacing (mm) | 3-D nodes | height: / plane stress | width: / plane stress "
          "| height: / plane strain | width: / plane strain |")
    print("|---|---|---|---|---|---|---|")
    for depth, spacing, layers in ((0.002, 0.002, 2), (0.002, 0.001, 2), (0.010, 0.002, 4)):
        obj3, obj2 = slab_pair(WIDTH, HEIGHT, depth, spacing=spacing, layers=layers, poisson=0.3)
        P = 10 * obj2.weight
        r3 = squeeze_response_3d(obj3, P)
        r2 = squeeze_response_2d(obj2, P)
        rs = squeeze_response_2d(plane_strain_solid(obj2), P)
        a, b = r3 / r2, r3 / rs
        print(f"| {depth * 1e3:g} | {spacing * 1e3:g} | {obj3.n:,} | {a[0]:.4f} | {a[1]:.4f} | {b[0]:.4f} | {b[1]:.4f} |")


def contact() -> None:
    obj3, obj2 = slab_pair(WIDTH, HEIGHT, DEPTH, spacing=0.002, layers=2, poisson=0.3)
    W = obj2.weight
    s = 0.00025
    m2, (st2,) = press_2d(obj2, [[-WIDTH / 2, FINGER_Y], [WIDTH / 2, FINGER_Y]], R, MU, [[[s, 0], [-s, 0]]])
    t0 = time.process_time()
    m3, (st3,) = press_3d(obj3, [[-WIDTH / 2, FINGER_Y, 0], [WIDTH / 2, FINGER_Y, 0]], R, MU,
                          [[[s, 0, 0], [-s, 0, 0]]], fixed=1)
    cpu = time.process_time() - t0
    f2, f3 = st2.finger_force(0), st3.finger_force(0)
    a2, n2 = patch_2d(m2, st2, 0)
    a3, n3 = patch_3d(m3, st3, 0)
    k = st3.finger == 0
    y = st3.points(m3)[k, 1]
    print(f"\n2. press of {s * 1e3:g} mm per finger (nu = 0.3, spacing 2 mm, depth 2 mm), W = {W * 1e3:.3f} mN")
    print("| model | F_x / W | F_y / W | contact points | slipping | patch half-width (mm) | contact heights (mm) |")
    print("|---|---|---|---|---|---|---|")
    print(f"| 2-D plane stress | {f2[0] / W:.3f} | {f2[1] / W:.4f} | {n2} | {len(st2.slipping)} | {a2 * 1e3:.3f} "
          f"| {FINGER_Y * 1e3:g} (the node) |")
    print(f"| 3-D slab, one step | {f3[0] / W:.3f} | {f3[1] / W:.4f} | {int(k.sum())} | "
          f"{int(np.sum(st3.mode[k] == SLIP))} | {a3 * 1e3:.3f} | {', '.join(f'{v:.3f}' for v in np.unique(np.round(y * 1e3, 3)))} |")
    print(f"3-D F_x over 2-D F_x: {f3[0] / f2[0]:.3f}; the 3-D step took {cpu:.1f} s of CPU")
    t0 = time.process_time()
    try:
        press_3d(obj3, [[-WIDTH / 2, FINGER_Y, 0], [WIDTH / 2, FINGER_Y, 0]], R, MU,
                 [[[0.001, 0, 0], [-0.001, 0, 0]]], fixed=4)
        print("3-D squeeze of 1 mm in four steps: reached")
    except ContactError as e:
        print(f"3-D squeeze of 1 mm in four steps: stopped ({e}) after {time.process_time() - t0:.0f} s of CPU")


def press_2d_refined() -> None:
    s = 0.00025
    print(f"\n3. 2-D press of {s * 1e3:g} mm per finger against the boundary spacing (nu = 0.3)")
    print("| spacing (mm) | boundary nodes | F_x / W | F_y / W | contact points | patch half-width (mm) |")
    print("|---|---|---|---|---|---|")
    for spacing in (0.002, 0.001):
        _, obj2 = slab_pair(WIDTH, HEIGHT, DEPTH, spacing=spacing, layers=1, poisson=0.3)
        W = obj2.weight
        m2, (st2,) = press_2d(obj2, [[-WIDTH / 2, FINGER_Y], [WIDTH / 2, FINGER_Y]], R, MU, [[[s, 0], [-s, 0]]])
        f = st2.finger_force(0)
        a, n = patch_2d(m2, st2, 0)
        print(f"| {spacing * 1e3:g} | {obj2.n_boundary} | {f[0] / W:.3f} | {f[1] / W:.4f} | {n} | {a * 1e3:.3f} |")


def plan_2d() -> None:
    """The 2-D side of tests/solid3d/test_slab_limit.py::test_slab_plans_agree (the 3-D side takes
    more than 20 minutes to fail: it is not run here)."""
    from fingerlift.fem.rest import solid_rest
    from fingerlift.scenario import load_scenario
    from fingerlift.solid.contact import BoundaryModel
    from fingerlift.solid.plan import plan_solid
    from fingerlift.solid.space import SolidSpace

    sc2 = load_scenario(HERE / "tests" / "solid3d" / "slab_2d.toml")
    _, obj2 = slab_pair(WIDTH, HEIGHT, DEPTH, spacing=0.002, layers=2, poisson=0.3)
    g = sc2.grasp
    t0 = time.process_time()
    p = plan_solid(sc2, space=SolidSpace.of(sc2, (obj2, BoundaryModel.of(obj2, g.friction, g.finger_radius), solid_rest(obj2))))
    s, l = p.goal.phi
    print(f"\n4. 2-D solid plan of tests/solid3d/slab_2d.toml on the slab's mesh: feasible {p.feasible}, "
          f"goal (s, l) = ({s * 1e3:.4f}, {l * 1e3:.4f}) mm, work {p.work * 1e6:.3f} uJ, "
          f"contacts at the goal {p.goal.contacts}, {time.process_time() - t0:.1f} s of CPU")


def pressed(spacing: float) -> None:
    obj3, obj2 = slab_pair(WIDTH, HEIGHT, DEPTH, spacing=spacing, layers=2, poisson=0.3)
    sq, lift = 0.001, 0.0005
    m2, (_, st2) = press_2d(obj2, [[-WIDTH / 2, FINGER_Y], [WIDTH / 2, FINGER_Y]], R, MU,
                            [[[sq, 0], [-sq, 0]], [[0, lift], [0, lift]]])
    t0 = time.process_time()
    try:
        m3, (_, st3) = press_3d(obj3, [[-WIDTH / 2, FINGER_Y, 0], [WIDTH / 2, FINGER_Y, 0]], R, MU,
                                [[[sq, 0, 0], [-sq, 0, 0]], [[0, lift, 0], [0, lift, 0]]], fixed=4)
    except ContactError as e:
        print(f"\n5. spacing {spacing * 1e3:g} mm: the 3-D squeeze and lift stopped ({e}) after "
              f"{time.process_time() - t0:.0f} s of CPU")
        return
    cpu = time.process_time() - t0
    print(f"\n5. squeeze {sq * 1e3:g} mm and lift {lift * 1e3:g} mm, spacing {spacing * 1e3:g} mm "
          f"({len(obj3.nodes)} 3-D nodes; the 3-D motions took {cpu:.0f} s of CPU)")
    print("| finger | 2-D F (mN) | 3-D F (mN) | dF_x / F_x(2-D) | dF_y / F_x(2-D) | 2-D patch (mm, points) | "
          "3-D patch (mm, points) | 3-D slipping |")
    print("|---|---|---|---|---|---|---|---|")
    for j in range(2):
        f2, f3 = st2.finger_force(j), st3.finger_force(j)
        (a2, n2), (a3, n3) = patch_2d(m2, st2, j), patch_3d(m3, st3, j)
        k = st3.finger == j
        print(f"| {j + 1} | ({f2[0] * 1e3:.3f}, {f2[1] * 1e3:.3f}) | ({f3[0] * 1e3:.3f}, {f3[1] * 1e3:.3f}, "
              f"{f3[2] * 1e3:.3f}) | {(f3[0] - f2[0]) / abs(f2[0]):+.2%} | {(f3[1] - f2[1]) / abs(f2[0]):+.2%} | "
              f"{a2 * 1e3:.3f}, {n2} | {a3 * 1e3:.3f}, {n3} | {int(np.sum(st3.mode[k] == SLIP))} |")


if __name__ == "__main__":
    if "--pressed" in sys.argv:
        args = sys.argv[sys.argv.index("--pressed") + 1:]
        for sp_mm in [float(a) for a in args] or [2.0]:
            pressed(sp_mm * 1e-3)
        sys.exit(0)
    if "--plan-only" not in sys.argv:
        elastic()
        contact()
        press_2d_refined()
    plan_2d()
