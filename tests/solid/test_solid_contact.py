"""The contact model of solids (fingerlift.solid.contact): the rates of a contact state against
finite differences of its equilibrium. The event-driven algorithm along a motion, checked against
the independent small-step incremental solver, is tests/solid/test_events.py."""

from __future__ import annotations

import numpy as np

from fingerlift.solid.contact import SLIP


def test_rates_with_slipping_segment_contacts_match_finite_differences():
    """The rates of a state with slipping segment contacts (the notch's flanks at mu = 0.3, lifting
    one fingertip while the other holds) against central differences of the equilibrium itself
    (:func:`solve_state` at the centres moved by +-1e-6 of the motion): du, the segment forces'
    rates and dxi agree to 1e-4 of their scale. Without the turn of the slipping forces with their
    segments the forces' rates were wrong by their own size, and the motion crept at an event whose
    cone edge the rates said receded (on some CPUs past 1000 steps)."""
    from test_between_nodes import notch_motions

    from fingerlift.solid.contact import solve_state, state_rates

    model, obj, _, (squeeze, _, one) = notch_motions(0.3)
    cdot = one.target - one.start
    picked = [s for _, s, _ in one.steps if np.any(s.seg_mode == SLIP)]
    assert len(picked) >= 3
    h = 1e-6
    for st in picked[:4]:
        rt = state_rates(model, st, cdot)
        plus, minus = (solve_state(model, st, st.centres + s * h * cdot) for s in (1, -1))
        du = (plus.u - minus.u) / (2 * h)
        dS = (plus.seg_force - minus.seg_force) / (2 * h)
        dxi = (plus.seg_xi - minus.seg_xi) / (2 * h)
        assert np.abs(rt.du - du).max() <= 1e-4 * np.abs(du).max()
        assert np.abs(rt.dS - dS).max() <= 1e-4 * max(np.abs(dS).max(), model.weight)
        assert np.abs(rt.dxi - dxi).max() <= 1e-4 * max(np.abs(dxi).max(), 1e-3)
