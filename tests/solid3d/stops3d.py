"""Which motions of the property test (test_properties_3d.py) stop, and why (a script, not a test).

    PYTHONPATH=src python tests/solid3d/stops3d.py SEED N

draws N parameter sets of the property test's strategy from ``numpy.random.default_rng(SEED)``,
runs the test's squeeze and lift on each and prints every motion that stops with a
``ContactError``: its parameters, the error and, in the last state reached, each finger's
points, how many slip and |F_t| / (mu F_n) of its aggregate force (1: on the cone's edge, the
object slipping out). The counts at the end: draws, tracked motions, stops.
"""

from __future__ import annotations

import sys

import numpy as np

import test_properties_3d as tp
from fingerlift.solid3d import tracking
from fingerlift.solid3d.contact import SLIP, aggregate
from fingerlift.solid3d.model import ContactError


def main(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    last: dict = {}
    solve = tracking.solve_step

    def step(model, prev, centres):
        last["model"], last["state"] = model, solve(model, prev, centres)
        return last["state"]

    tracking.solve_step = step
    track, tracked, stops = tp.track, [0], [0]

    def tracking_motion(model, start, *a, **k):
        last.update(state=start, model=model)
        try:
            return track(model, start, *a, **k)
        except ContactError as e:
            stops[0] += 1
            s, m = last["state"], last["model"]
            print(f"  stop: {e}")
            for j in range(2):
                modes = s.mode[s.finger == j]
                Fn, Ft = aggregate(m, s, j)
                print(f"    finger {j + 1}: {len(modes)} points, {int(np.sum(modes == SLIP))} slipping, "
                      f"|F_t| / mu F_n = {Ft / max(m.mu * Fn, 1e-300):.2f}, table {s.table_force:.3g} N, W {m.weight:.3g} N")
            raise

    tp.track = tracking_motion
    check = tp.checker.check_states

    def checked(states, *a, **k):
        tracked[0] += 1
        return check(states, *a, **k)

    tp.checker.check_states = checked
    for i in range(n):
        p = dict(sx=rng.uniform(0.04, 0.08), sy=rng.uniform(0.03, 0.06), sz=rng.uniform(0.03, 0.06),
                 round_=bool(rng.integers(2)), height=rng.uniform(0.35, 0.65), depth=rng.uniform(-0.3, 0.3),
                 radius=rng.uniform(0.006, 0.015), mu=rng.uniform(0.2, 1.0))
        before = stops[0]
        tp.test_every_state_passes_the_checker.hypothesis.inner_test(**p)
        if stops[0] > before:
            print(f"draw {i}: {p}")
    print(f"{n} draws, {tracked[0]} tracked motions, {stops[0]} stopped")


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]))
