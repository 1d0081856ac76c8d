"""A rigid sphere pressed on a large block: Hertz's contact radius and peak pressure
(a = (3 F R / 4 E*)^(1/3), p0 = 3 F / (2 pi a^2), E* = E / (1 - nu^2)).

Nearly frictionless: mu = 0.05. With no friction at all, nothing but the curvature of the
fingertip holds the block's horizontal translations on the frictionless table (the tensor mesh's
tetrahedra are not symmetric, so the sphere's net horizontal force is not exactly zero), and the
linearized steps do not carry that curvature; a little friction holds them. Its effect on the
normal pressure is of the order mu (1 - 2 nu) / (2 (1 - nu)) < 1.5 % (Spence's partial-slip
Hertz problem), well inside the tolerances."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from blocks3d import Block
from fingerlift.scenario import Friction
from fingerlift.solid3d import checker
from fingerlift.solid3d.contact import ContactModel, solve_step
from fingerlift.solid3d.model import Fingertip
from fingerlift.solid3d.tracking import rest_state, touching_start

E, NU, R, MU = 1e5, 0.3, 0.01, 0.05
STEPS = 8


def _lines(half: float, n: int, power: float) -> np.ndarray:
    s = np.linspace(-1.0, 1.0, 2 * n + 1)
    return half * np.sign(s) * np.abs(s) ** power


def hertz_fit(n: int, power: float, depth: int, steps: int = STEPS):
    """Press the sphere into the top of a graded block (2 n cells across, ``depth`` cells deep, in
    ``steps`` equal steps); returns (a, p0) measured and Hertz's (m, Pa)."""
    half = 0.02
    y = 0.02 - 0.02 * (np.linspace(1.0, 0.0, depth + 1) ** power)
    obj = Block(_lines(half, n, power), np.unique(y), _lines(half, n, power), young=E, poisson=NU, density=1.0)
    model = ContactModel.of(obj, [Fingertip(R)], Friction(MU))
    rest = rest_state(model)
    top = int(np.argmin(np.linalg.norm(obj.nodes - [0.0, obj.nodes[:, 1].max(), 0.0], axis=1)))
    start = touching_start(model, rest, [top])
    d = 0.4e-3  # indentation (m): a = sqrt(R d) = 2 mm
    state = start
    for k in range(1, steps + 1):
        state = solve_step(model, state, start.centres - [[0.0, d * k / steps, 0.0]])
    checker.check_state(state.to_json(), obj, MU, [R])
    F = -state.finger_force(0)[1]
    # pressure at the top nodes: nodal force over the tributary (one third of each triangle) area
    Fn = state.nodal_forces[:, 1]
    T = obj.surface
    P = obj.nodes
    topface = np.all(np.isclose(P[T, 1], P[:, 1].max()), axis=1)
    area = np.zeros(len(P))
    for t in T[topface]:
        area[t] += 0.5 * np.linalg.norm(np.cross(P[t[1]] - P[t[0]], P[t[2]] - P[t[0]])) / 3
    on = np.flatnonzero(area > 0)
    r = np.linalg.norm(P[on][:, [0, 2]], axis=1)
    p = -Fn[on] / area[on]
    # fit p0 sqrt(1 - r^2 / a^2) (least squares in p0 for each a, the best a)
    best = None
    for a in np.linspace(0.5e-3, 4e-3, 3501):
        shape = np.sqrt(np.clip(1 - (r / a) ** 2, 0, None))
        p0 = float(shape @ p) / max(float(shape @ shape), 1e-300)
        err = float(np.sum((p - p0 * shape) ** 2))
        if best is None or err < best[0]:
            best = (err, a, p0)
    Es = E / (1 - NU**2)
    a_h = (3 * F * R / (4 * Es)) ** (1 / 3)
    return best[1], best[2], a_h, 3 * F / (2 * np.pi * a_h**2)


def one_blas_thread():
    """BLAS on one thread where threadpoolctl is there: the contact Newton iteration's dense solves
    (a few hundred unknowns) ran several times slower with OpenBLAS's threads on a shared two-core machine."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


def test_hertz_radius():
    """The contact radius on a small graded block, four steps of the press (default run)."""
    with one_blas_thread():
        a, p0, a_h, p0_h = hertz_fit(6, 2.0, 6, steps=4)
    print(f"Hertz, 6 x 6 graded block, 4 steps: a {a * 1e3:.3f} mm (Hertz {a_h * 1e3:.3f}), "
          f"p0 {p0 / 1e3:.2f} kPa (Hertz {p0_h / 1e3:.2f})")
    assert abs(a / a_h - 1) <= 0.05


@pytest.mark.slow
def test_hertz_coarse():
    with one_blas_thread():
        a, p0, a_h, p0_h = hertz_fit(6, 2.0, 6)
    print(f"Hertz, 6 x 6 graded block, {STEPS} steps: a {a * 1e3:.3f} mm (Hertz {a_h * 1e3:.3f}), "
          f"p0 {p0 / 1e3:.2f} kPa (Hertz {p0_h / 1e3:.2f})")
    assert abs(a / a_h - 1) <= 0.05
    # three grid lines across the patch: the nodal pressures resolve the peak only to 15 %
    assert abs(p0 / p0_h - 1) <= 0.15


NOT_CONVERGING = ("on the 6,875-node graded block the first press converges (23 geometry iterations), but in the "
                  "second the contact Newton iteration of the first geometry iteration fails from all eight starts, "
                  "the proximal-point ones included (residuals 1e-3 to 5e-2 of the weight; docs/contact3d.md, "
                  "'Not done yet')")


@pytest.mark.slow
@pytest.mark.xfail(reason=NOT_CONVERGING, strict=False)
def test_hertz_graded():
    a, p0, a_h, p0_h = hertz_fit(12, 2.0, 10)
    assert abs(a / a_h - 1) <= 0.05
    assert abs(p0 / p0_h - 1) <= 0.05
