"""Property test: on random solid shapes and placements, graded meshes give patches of more
than 3 nodes at the load scale of the grading estimate (the weight), and every state passes
the checker."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from contact_reference import as_report, motion
from solid_checker import check_state

from fingerlift.errors import ScenarioError
from fingerlift.fem.rest import solid_rest
from fingerlift.scenario import Friction, Scenario
from fingerlift.solid.contact import BoundaryModel, ContactError
from fingerlift.solid.events import simulate, touching_state


@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(size=st.floats(0.06, 0.12), aspect=st.floats(0.5, 0.9), young=st.sampled_from([5e4, 1e5, 3e5]),
       radius=st.floats(0.006, 0.02), height=st.floats(0.4, 0.6), mu=st.floats(0.3, 1.0))
def test_random_graded_solids_make_patches_of_more_than_three_nodes(size, aspect, young, radius, height, mu):
    w, h = size, size * aspect
    x = w / 2 * np.sqrt(1 - (2 * height - 1) ** 2)
    d = {"name": "random", "object": {"kind": "solid", "shape": "ellipse", "width": w, "height": h, "nodes": 40,
                                      "depth": 0.02, "grading": True, "patch_nodes": 6},
         "material": {"young": young, "poisson": 0.3, "density": 600.0},
         "grasp": {"mu": mu, "kappa": 0.9, "fingers": [[-x, h * height], [x, h * height]], "finger_radius": radius}}
    try:
        sc = Scenario.from_dict(d)
    except ScenarioError:
        return  # a fingertip wider than the coarse spacing allows, or a finger off the outline
    obj = sc.build_object()
    model = BoundaryModel.of(obj, Friction(mu), radius)
    try:
        stt = touching_state(model, solid_rest(obj), sc.finger_nodes)
    except ContactError as exc:  # a large fingertip low on a flat object: refused, rightly, before any motion
        assume("would cut" not in str(exc))
        raise
    step = 0.05 * sc.grading.half_widths[:2].min()
    for _ in range(400):  # squeeze until each finger pushes with the weight (the grading's load)
        if min(np.linalg.norm(stt.finger_force(j)) for j in range(2)) >= obj.weight:
            break
        seg = simulate(model, stt, motion(stt, step, 0.0))
        assert seg.t == 1.0, seg.violation
        stt = seg.state
    sizes = [len(stt.nodes_of(j)) for j in range(2)]
    assert min(sizes) > 3, sizes
    check_state(*as_report(model, stt), obj)
    seg = simulate(model, stt, motion(stt, 0.0, 5 * step))  # then lift a little: stick and slip
    check_state(*as_report(model, seg.state), obj)
