"""The event-driven frictional contact of solids (Section IV-A), against an independent
small-step incremental solver on the full mesh."""

from __future__ import annotations

import numpy as np
import pytest
from contact_reference import Incremental, as_report, motion, small_ellipse
from solid_checker import check_state

from fingerlift.solid.contact import FREE, SLIP, STICK, TABLE, aggregate_forces
from fingerlift.solid.events import simulate, touching_state


@pytest.fixture(scope="module")
def ellipse():
    return small_ellipse()


def test_touching_start_carries_no_finger_force(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    W = obj.weight
    assert np.abs(st.force[list(fingers)]).max() <= 1e-9 * W
    assert np.allclose(st.force[rest.table_nodes, 1], rest.table_forces, rtol=0, atol=1e-9 * W)
    P = model.reference + st.u
    for j, i in enumerate(fingers):
        assert np.linalg.norm(P[i] - st.centres[j]) == pytest.approx(model.radius, rel=1e-12)
    check_state(*as_report(model, st), obj)


@pytest.mark.parametrize("moves", [
    [(0.012, 0.0), (0.0, 0.02)],          # squeeze, then lift: sticking, the table released
    [(0.006, 0.0), (0.0, 0.007)],         # a lighter squeeze: the lift slips, a node joins slipping
    [(0.008, 0.0), (0.0, -0.004), (0.003, 0.01)],  # push down (slip), then squeeze while lifting
])
def test_event_driven_matches_incremental(ellipse, moves):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    ref = Incremental(obj, rest, model.mu, model.radius, fingers, st.centres)
    scale = np.abs(rest.displacement).max()
    for squeeze, lift in moves:
        target = motion(st, squeeze, lift)
        seg = simulate(model, st, target)
        assert seg.t == 1.0, seg.violation
        st = seg.state
        check_state(*as_report(model, st), obj)
        ref.run(target, 400)
        u = model.full_displacement(st)
        du = np.abs(u - ref.u).max() / max(np.abs(u).max(), scale)
        assert du <= 1e-2, f"displacements differ by {du:.2%}"
        for j in range(2):
            f, fr = st.finger_force(j), ref.F[ref.sets()[0][j]].sum(axis=0)
            assert np.linalg.norm(f - fr) <= 1e-2 * max(np.linalg.norm(f), obj.weight)
        fingers_ref, table_ref, slip_ref = ref.sets()
        for j in range(2):
            assert len(set(st.nodes_of(j)) ^ set(fingers_ref[j])) <= 1
        assert len(set(st.table_nodes) ^ set(table_ref)) <= 1
        assert len(set(st.slipping) ^ set(slip_ref)) <= 1


def test_slip_occurs_and_is_on_the_cone_edge(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    st = simulate(model, st, motion(st, 0.006, 0.0)).state
    seg = simulate(model, st, motion(st, 0.0, 0.007))
    assert seg.t == 1.0 and seg.events > 0
    slipped = [s for l0, s, l1 in seg.steps if len(s.slipping)]
    assert slipped, "the light squeeze should slip when lifting"
    for s in slipped + [seg.state]:
        check_state(*as_report(model, s), obj)


def test_kappa_stops_at_the_narrowed_cone(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    st = simulate(model, st, motion(st, 0.006, 0.0), kappa=0.9).state
    seg = simulate(model, st, motion(st, 0.0, 0.007), kappa=0.9)
    assert seg.t < 1.0 and "kappa" in seg.violation
    agg = aggregate_forces(model, seg.state)
    k = 0.9 * model.mu
    margins = k * agg[:, 1] - np.abs(agg[:, 0])
    assert margins.min() == pytest.approx(0.0, abs=1e-8 * obj.weight)
    check_state(*as_report(model, seg.state, kappa=0.9), obj)


def test_releasing_the_fingers_leaves_the_object_at_rest(ellipse):
    """With no finger contact and a frictionless table the x-translation is free: it is held."""
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    seg = simulate(model, st, motion(st, -0.01, 0.005))
    assert seg.t == 1.0
    end = seg.state
    assert len(end.nodes_of(0)) == len(end.nodes_of(1)) == 0
    assert np.array_equal(end.mode == TABLE, st.mode == TABLE)
    assert np.allclose(end.u, st.u, rtol=0, atol=1e-9 * model.size)


def test_dense_output_lies_on_the_trajectory(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    target = motion(st, 0.004, 0.01)
    seg = simulate(model, st, target)
    for lam in (0.25, 0.5, 0.75):
        mid = seg.state_at(lam)
        direct = simulate(model, st, st.centres + lam * (target - st.centres)).state
        assert np.allclose(mid.u, direct.u, rtol=0, atol=1e-9 * np.abs(st.u).max())
        assert np.array_equal(mid.mode, direct.mode)
        assert mid.work == pytest.approx(direct.work, rel=1e-6, abs=1e-12)
        check_state(*as_report(model, mid), obj)


def test_modes_are_consistent(ellipse):
    obj, rest, model, fingers = ellipse
    st = touching_state(model, rest, fingers)
    seg = simulate(model, st, motion(st, 0.004, 0.015))
    s = seg.state
    assert set(np.unique(s.mode)) <= {FREE, TABLE, STICK, SLIP}
    assert np.all((s.finger >= 0) == (s.mode >= STICK))
    assert np.all(s.force[s.mode == FREE] == 0)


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
