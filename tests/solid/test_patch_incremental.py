"""Event-driven vs small-step incremental solve on a graded mesh, where a fingertip's patch
spans several nodes: the segments include patch growth, slip onset and slip reversal."""

from __future__ import annotations

import numpy as np
import pytest
from contact_reference import Incremental, as_report, motion
from solid_checker import check_state

from fingerlift.fem.rest import solid_rest
from fingerlift.scenario import Friction, Scenario
from fingerlift.solid.contact import SLIP, BoundaryModel
from fingerlift.solid.events import simulate, touching_state


@pytest.fixture(scope="module")
def graded():
    d = {"name": "patch", "object": {"kind": "solid", "shape": "ellipse", "width": 0.10, "height": 0.07, "nodes": 22,
                                     "depth": 0.02, "grading": True, "patch_nodes": 4, "grading_growth": 0.5},
         "material": {"young": 1e5, "poisson": 0.3, "density": 600.0},
         "grasp": {"mu": 0.5, "kappa": 0.9, "fingers": [[-0.05, 0.035], [0.05, 0.035]], "finger_radius": 0.01}}
    sc = Scenario.from_dict(d)
    obj = sc.build_object()
    return sc, obj, solid_rest(obj), BoundaryModel.of(obj, Friction(0.5), 0.01)


@pytest.mark.slow  # the dense full-mesh reference takes ~20 s
def test_graded_event_driven_matches_incremental_through_growth_slip_and_reversal(graded):
    sc, obj, rest, model = graded
    st = touching_state(model, rest, sc.finger_nodes)
    ref = Incremental(obj, rest, model.mu, model.radius, sc.finger_nodes, st.centres)
    scale = np.abs(rest.displacement).max()
    seen = {"growth": 0, "onset": False, "reversal": False}
    sigma_seen = {}
    for squeeze, lift in [(0.002, 0.0), (0.0, 0.002), (0.0, -0.002)]:  # squeeze, lift, push back down
        target = motion(st, squeeze, lift)
        seg = simulate(model, st, target)
        assert seg.t == 1.0, seg.violation
        for _, s0, _ in seg.steps + [(None, seg.state, None)]:
            seen["growth"] = max(seen["growth"], min(len(s0.nodes_of(j)) for j in range(2)))
            for i in s0.slipping:
                seen["onset"] = True
                if sigma_seen.get(int(i), s0.sigma[i]) != s0.sigma[i]:
                    seen["reversal"] = True
                sigma_seen[int(i)] = s0.sigma[i]
        st = seg.state
        check_state(*as_report(model, st), obj)
        ref.run(target, 200)
        u = model.full_displacement(st)
        du = np.abs(u - ref.u).max() / max(np.abs(u).max(), scale)
        assert du <= 1e-2, f"displacements differ by {du:.2%}"
        fingers_ref, table_ref, slip_ref = ref.sets()
        for j in range(2):
            f, fr = st.finger_force(j), ref.F[fingers_ref[j]].sum(axis=0)
            assert np.linalg.norm(f - fr) <= 2e-2 * max(np.linalg.norm(f), obj.weight)
            assert len(set(st.nodes_of(j)) ^ set(fingers_ref[j])) <= 1
        assert len(set(st.slipping) ^ set(slip_ref)) <= 2
    assert seen["growth"] >= 4 and seen["onset"] and seen["reversal"], seen
