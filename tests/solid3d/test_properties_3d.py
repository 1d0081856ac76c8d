"""Property tests: random box and ellipsoid-like objects, sizes and fingertip placements; every
state of a squeeze and lift passes the independent checker, and no surface node enters a
fingertip or the table by more than 1e-9 of the size."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from blocks3d import Block, ellipsoid_map
from fingerlift.scenario import Friction
from fingerlift.solid3d import checker
from fingerlift.solid3d.contact import ContactModel
from fingerlift.solid3d.model import ContactError, Fingertip
from fingerlift.solid3d.tracking import rest_state, touching_start, track


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sx=st.floats(0.04, 0.08), sy=st.floats(0.03, 0.06), sz=st.floats(0.03, 0.06), round_=st.booleans(),
       height=st.floats(0.35, 0.65), depth=st.floats(-0.3, 0.3), radius=st.floats(0.006, 0.015),
       mu=st.floats(0.2, 1.0))
def test_every_state_passes_the_checker(sx, sy, sz, round_, height, depth, radius, mu):
    mapping = ellipsoid_map([sx / 2, sy / 2, sz / 2]) if round_ else None
    obj = Block(np.linspace(-sx / 2, sx / 2, 4), np.linspace(0, sy, 4), np.linspace(-sz / 2, sz / 2, 4), mapping=mapping)
    model = ContactModel.of(obj, [Fingertip(radius), Fingertip(radius)], Friction(mu))
    rest = rest_state(model)
    P = obj.nodes + rest.u
    sn = obj.surface_nodes()
    target = np.array([0.0, height * np.ptp(P[:, 1]), depth * sz])
    left = sn[P[sn, 0] <= P[sn, 0].min() + 1e-9]
    right = sn[P[sn, 0] >= P[sn, 0].max() - 1e-9]
    ends = [int(left[np.argmin(np.linalg.norm(P[left, 1:] - target[1:], axis=1))]),
            int(right[np.argmin(np.linalg.norm(P[right, 1:] - target[1:], axis=1))])]
    try:
        start = touching_start(model, rest, ends)
    except ContactError:
        return  # a fingertip that cannot be placed there (it would cut the table or the object)
    c0 = start.centres
    squeeze = np.array([0.002, 0, 0, -0.002, 0, 0])
    # A motion may stop with a ContactError (the grasp does not hold the object, or the contact
    # Newton iteration does not converge: docs/contact3d.md, "Not done yet"); the property is that
    # every state the solver does report is a right one.
    states = [start]
    try:
        states += track(model, start, c0, np.zeros(6), squeeze, fixed=2)[1:]
        states += track(model, states[-1], c0, squeeze, squeeze + [0, 0.003, 0, 0, 0.003, 0], fixed=2)[1:]
    except ContactError:
        pass  # the states reached are still checked
    L = obj.size
    for s in states:
        P = obj.nodes + s.u
        assert P[sn, 1].min() >= -1e-9 * L
        for j in range(2):
            assert np.linalg.norm(P[sn] - s.centres[j], axis=1).min() >= radius - 1e-9 * L
    checker.check_states([s.to_json() for s in states], obj, mu, [radius, radius])
