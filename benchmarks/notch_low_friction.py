"""The flat-side notch at low friction: a 60 mm square (15 mm between boundary nodes, E = 200 kPa)
squeezed at the mid-side nodes of its left and right sides by 5 mm fingertips by 3 mm, then from the
squeezed state lifted by both fingertips by 5 mm, and by the left one alone by 3 mm while the right
one holds (the motions of tests/solid/test_between_nodes.py). For each mu it prints how far each
motion got (1 = complete) and why it stopped, the deepest cut of a boundary segment into a fingertip
(relative to the size), how many of the reported states fail the checker
(tests/solid/solid_checker.py) and the CPU time (time.process_time) of the three motions.

It exits with status 1 if a motion listed in ``EXPECTED`` as completing stops early, or a reported
state fails the checker; the known limits (mu = 0.1: lifting both fingertips, and lifting one while
the other holds, find no consistent contact modes) are printed, not failed.

    PYTHONPATH=src python benchmarks/notch_low_friction.py [mu ...]     (default 0 0.1 0.2 0.3)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "solid"))

from contact_outcomes import checker_failures
from test_between_nodes import deepest_cut, square_block

from fingerlift.fem.rest import solid_rest
from fingerlift.scenario import Friction
from fingerlift.solid.contact import BoundaryModel
from fingerlift.solid.events import simulate, touching_state


#: The motions (squeeze, lift both, lift one) expected to complete at each friction coefficient.
EXPECTED = {0.0: (True, True, True), 0.1: (True, False, False), 0.2: (True, True, True), 0.3: (True, True, True)}


def main(mus) -> int:
    obj, outline = square_block()
    rest = solid_rest(obj)
    nodes = tuple(int(np.argmin(np.linalg.norm(outline - p, axis=1))) for p in ([0.0, 0.03], [0.06, 0.03]))
    print(f"{'mu':>4} {'squeeze':>8} {'lift both':>10} {'lift one':>9} {'cut/size':>9} {'checker':>8} {'CPU s':>6}  stopped")
    failed = []
    for mu in mus:
        model = BoundaryModel.of(obj, Friction(mu), 5e-3)
        t0 = time.process_time()
        start = touching_state(model, rest, nodes)
        squeeze = simulate(model, start, start.centres + np.array([[3e-3, 0.0], [-3e-3, 0.0]]))
        runs = [squeeze]
        if squeeze.t == 1.0:
            st = squeeze.state
            runs += [simulate(model, st, st.centres + np.array([[0.0, 5e-3], [0.0, 5e-3]])),
                     simulate(model, st, st.centres + np.array([[0.0, 3e-3], [0.0, 0.0]]))]
        cpu = time.process_time() - t0
        states = [start] + [s for seg in runs for _, s, _ in seg.steps] + [seg.state for seg in runs]
        cut = max(deepest_cut(model, s) for s in states) / model.size
        ts = [f"{seg.t:.3f}" for seg in runs] + ["-"] * (3 - len(runs))
        why = "; ".join(f"{name}: {seg.violation}" for name, seg in zip(("squeeze", "lift both", "lift one"), runs)
                        if seg.violation)
        bad = checker_failures(model, obj, states)
        print(f"{mu:4.2f} {ts[0]:>8} {ts[1]:>10} {ts[2]:>9} {cut:9.1e} {bad:>4}/{len(states):<3} "
              f"{cpu:6.1f}  {why}", flush=True)
        expect = EXPECTED.get(mu, (True, True, True))
        failed += [f"mu = {mu:g}, {name}: {seg.violation}" for name, seg, want in
                   zip(("squeeze", "lift both", "lift one"), runs, expect) if want and seg.t < 1.0]
        if len(runs) < 3 and any(expect[len(runs):]):
            failed.append(f"mu = {mu:g}: the lifts were not tried (the squeeze stopped)")
        if bad:
            failed.append(f"mu = {mu:g}: {bad} states fail the checker")
    for line in failed:
        print(f"FAILED {line}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main([float(a) for a in sys.argv[1:]] or [0.0, 0.1, 0.2, 0.3]))
