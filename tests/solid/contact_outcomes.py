"""The outcomes of the solid contact motions, as one JSON line: for the flat-side notch
(:func:`test_between_nodes.notch_motions`) at each friction coefficient given, every motion's
completed fraction (to 1e-6), why it stopped, its final contact set (node modes, segment contacts
and their modes) and the fingers' total force (to 1e-6 of the weight), and how many of its states
fail the independent checker. Run in a subprocess under different NumPy CPU dispatch and BLAS
kernel settings by tests/solid/test_events.py, which compares the lines.

    PYTHONPATH=src python tests/solid/contact_outcomes.py [mu ...]     (default 0 0.2 0.3)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from solid_checker import check_state  # noqa: E402
from test_between_nodes import notch_motions  # noqa: E402

from fingerlift.solid.segments import segment_contacts_json  # noqa: E402


def checker_failures(model, obj, states) -> int:
    """How many of ``states`` fail the independent checker (tests/solid/solid_checker.py)."""
    bad = 0
    for st in states:
        plan = {"mu": model.mu, "kappa": 1.0, "finger_radius": model.radius, "feasible": False,
                "basis": {"s": [1.0, 0, 0, 0], "l": [0, 1.0, 0, 0]}, "finger_centres": st.centres.tolist()}
        state = {"phi": [0.0, 0.0], "displacement": model.full_displacement(st), "forces": model.full_forces(st),
                 "finger_contacts": [st.nodes_of(0), st.nodes_of(1)], "table_contacts": st.table_nodes,
                 "slipping": st.slipping, "segment_contacts": segment_contacts_json(model, st)}
        try:
            check_state(plan, state, obj)
        except AssertionError:
            bad += 1
    return bad


def outcomes(mus) -> dict:
    out = {}
    for mu in mus:
        model, obj, start, motions = notch_motions(mu)
        rows = []
        for seg in motions:
            st = seg.state
            total = (st.finger_force(0) + st.finger_force(1)) / model.weight
            states = [s for _, s, _ in seg.steps] + [st]
            rows.append({
                "t": round(float(seg.t), 6), "violation": seg.violation,
                "nodes": {str(int(i)): [int(st.mode[i]), int(st.finger[i])] for i in np.flatnonzero(st.mode != 0)},
                "segments": sorted([int(a), int(b), int(c)] for a, b, c in zip(st.seg_first, st.seg_finger, st.seg_mode)),
                "finger_force_over_weight": [round(float(v), 6) + 0.0 for v in total],
                "checker_failures": checker_failures(model, obj, states)})
        out[f"{mu:g}"] = rows
    return out


if __name__ == "__main__":
    print(json.dumps(outcomes([float(a) for a in sys.argv[1:]] or [0.0, 0.2, 0.3]), sort_keys=True))
