"""The event-driven contact algorithm (fingerlift.solid.events) against an independent small-step
incremental solver on the full mesh (tests/solid/contact_reference.py: the same contact sets and
forces, slip on the cone edge, the narrowed cone's stop, dense output on the trajectory), and the
same outcomes on any CPU.

NumPy's sums and OpenBLAS's products differ at round-off from one CPU (and one kernel choice) to
another; the mode decisions must not follow them. The slow test reruns the notch motions of
tests/solid/test_between_nodes.py in subprocesses under several NumPy CPU dispatch and BLAS kernel
settings (tests/solid/contact_outcomes.py) and compares what they report: completion, why a
motion stopped, the final contact set and the fingers' forces, and checker failures.

The fast tests pin behaviour of the module that the other contact tests leave open (found by the
mutation runner, tools/mutants.py; docs/mutation.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from contact_reference import Incremental, as_report, motion, small_ellipse
from solid_checker import check_state

from fingerlift.solid.contact import FREE, SLIP, STICK, TABLE, ContactError, aggregate_forces
from fingerlift.solid.events import simulate, touching_state

HERE = Path(__file__).resolve().parent
SRC = HERE.parents[1] / "src"

#: The settings tried (besides the machine's default): one BLAS thread or two, the Haswell,
#: Sandybridge and Nehalem kernels of OpenBLAS, and NumPy's SIMD dispatch without its AVX2/FMA3
#: group (``X86_V3``, NumPy >= 2.4; older NumPy names the features, AVX2 and FMA3) or AVX-512.
#: A name NumPy does not know, or a feature the CPU lacks, changes nothing, harmlessly; so
#: :func:`test_the_dispatch_settings_take_effect` checks that the NumPy setting does change the
#: kernels on a CPU that has them.
NO_AVX2 = "X86_V3 X86_V4 AVX2 FMA3 AVX512F AVX512_SKX"
SETTINGS = [
    {"OPENBLAS_NUM_THREADS": "1"},
    {"OPENBLAS_CORETYPE": "Haswell"},
    {"OPENBLAS_CORETYPE": "Sandybridge", "OPENBLAS_NUM_THREADS": "1"},
    {"NPY_DISABLE_CPU_FEATURES": NO_AVX2, "OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_NUM_THREADS": "1"},
    {"NPY_DISABLE_CPU_FEATURES": NO_AVX2, "OPENBLAS_CORETYPE": "Nehalem"},
]


def environment(extra: dict) -> dict:
    """This process's environment without its own dispatch settings, with ``extra`` and src first."""
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
    env.update(extra)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")])
    return env


def dispatch(extra: dict) -> dict:
    """NumPy's enabled SIMD features and OpenBLAS's kernel under ``extra``, asked of a subprocess."""
    code = ("import json, numpy as np\n"
            "from numpy._core._multiarray_umath import __cpu_features__ as f\n"
            "from threadpoolctl import threadpool_info\n"
            "blas = [i.get('architecture') for i in threadpool_info() if i.get('internal_api') == 'openblas']\n"
            "print(json.dumps({'numpy': sorted(k for k, v in f.items() if v), 'openblas': blas}))")
    out = subprocess.run([sys.executable, "-c", code], env=environment(extra), capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


def outcomes(extra: dict) -> dict:
    out = subprocess.run([sys.executable, str(HERE / "contact_outcomes.py")], env=environment(extra), capture_output=True,
                         text=True, timeout=1800)
    assert out.returncode == 0, f"{extra}: {out.stderr[-2000:]}"
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow  # a minute of CPU per setting
def test_contact_outcomes_do_not_depend_on_cpu_dispatch_or_blas_kernels():
    """Every setting gives the default's outcomes; and those are the physics the tests assert: every
    notch motion at mu = 0, 0.2 and 0.3 completes, no state fails the checker, and lifted by both
    fingertips the fingers carry the weight."""
    ref = outcomes({})
    for mu, rows in ref.items():
        for row in rows:
            assert row["t"] == 1.0 and row["violation"] is None, (mu, row)
            assert row["checker_failures"] == 0, (mu, row)
        assert rows[1]["finger_force_over_weight"] == pytest.approx([0.0, 1.0], abs=1e-6)
    for extra in SETTINGS:
        assert outcomes(extra) == ref, extra


def test_the_dispatch_settings_take_effect():
    """The settings the slow test compares really change the kernels: on a CPU with AVX2 (NumPy's
    X86_V3 group) the NumPy setting turns that dispatch off, and OpenBLAS runs the kernel named."""
    pytest.importorskip("threadpoolctl")
    default = dispatch({})
    off = dispatch({"NPY_DISABLE_CPU_FEATURES": NO_AVX2, "OPENBLAS_CORETYPE": "Sandybridge"})
    if "X86_V3" in default["numpy"]:
        assert "X86_V3" not in off["numpy"]
    elif "AVX2" in default["numpy"]:
        assert "AVX2" not in off["numpy"]
    assert [a.lower() for a in off["openblas"]] == ["sandybridge"] * len(off["openblas"])


def test_a_fingertip_on_a_node_that_touches_the_table_is_refused_with_that_reason():
    """A finger placed on a table contact (or on the other finger's node) is refused, and the
    message names that cause rather than a consequence (a fingertip cutting into the table)."""
    obj, rest, model, fingers = small_ellipse()
    table = int(np.asarray(rest.table_nodes)[0])
    with pytest.raises(ContactError, match="touches the table or the other finger"):
        touching_state(model, rest, (table, fingers[1]))
    with pytest.raises(ContactError, match="touches the table or the other finger"):
        touching_state(model, rest, (fingers[0], fingers[0]))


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


def test_a_fingertip_leaving_a_corner_for_the_segment_behind_it_slides_on_and_nothing_enters_it():
    """Squeezed lightly and lifted at mu = 0.1, a 3 mm fingertip riding on the corner node i of the
    24-node ellipse hands its contact over to a point at the far end (xi = 1) of the segment
    (i - 1, i) and slides along it toward i - 1. The node it left, now free, sits on the
    segment's tangent at the fingertip's distance R (not inside it): it must not be taken for a
    new contact. Checked independently at every state: the state checker; both ends of every
    touched segment at sqrt(R^2 + (s L)^2) from the centre, s L their distance along the segment
    from the contact point (tangency); and no free node inside a fingertip.
    (Pins mutant events:0208 of docs/mutation.md: the exempted end taken as i - 2 instead.)"""
    obj, rest, model, fingers = small_ellipse(mu=0.1, radius=0.003)
    R, nb = model.radius, model.nb
    st = touching_state(model, rest, fingers)
    seg = simulate(model, st, motion(st, 0.002, 0.002))
    assert seg.t == 1.0 and seg.violation is None, seg.violation
    states = [s for _, s, _ in seg.steps] + [seg.state]
    corner = fingers[0]
    handed = [s for s in states if s.n_segments and len(s.nodes_of(0)) == 0]
    assert handed, "the fingertip should leave its corner node for a segment"
    first = (corner - 1) % nb
    assert {int(f) for s in handed for f in s.seg_first} == {first}
    assert handed[0].seg_xi[0] >= 1 - 1e-6 and handed[-1].seg_xi[0] < 0.9  # made at the far end, slid toward i - 1
    assert all(s.seg_mode[0] == SLIP for s in handed)
    for s in states:
        check_state(*as_report(model, s), obj)
        P = model.reference + s.u
        for k in range(s.n_segments):
            c, a, b = s.centres[s.seg_finger[k]], P[s.seg_first[k]], P[(s.seg_first[k] + 1) % nb]
            L, xi = np.linalg.norm(b - a), float(s.seg_xi[k])
            assert np.linalg.norm(a - c) == pytest.approx(np.hypot(R, xi * L), abs=1e-6 * R)
            assert np.linalg.norm(b - c) == pytest.approx(np.hypot(R, (1 - xi) * L), abs=1e-6 * R)
        for j in range(2):
            free = np.flatnonzero(~((s.finger == j) & (s.mode >= STICK)))
            assert np.linalg.norm(P[free] - s.centres[j], axis=1).min() >= R - 10 * model.tol_x


def test_a_fingertip_reaching_a_node_from_its_segment_takes_both_flanks_inside_their_cones():
    """At mu = 0.05 two 3 mm fingertips on the 40-node ellipse, squeezed by 8 mm while pushed down
    by 4 mm, slip over the boundary on contact points between nodes; near the end finger 2's point
    reaches a node and the segment beyond it is touched too: the modes of the three contact
    points cycle and are enumerated. The combination taken must be admissible now, not only by
    its rates: every state passes the checker (contact points on their segments, forces pushing
    and inside their cones, equilibrium), the touched segments stay tangent to the fingertips,
    and finger 2 ends holding both flanks of the node, slipping apart.
    (Pins mutant events:0535 of docs/mutation.md: admissibility dropped where there are contact
    points between nodes: it kept a point 2.4 segment lengths off its segment.)"""
    obj, rest, model, fingers = small_ellipse(nb=40, mu=0.05, radius=0.003)
    R, nb = model.radius, model.nb
    st = touching_state(model, rest, fingers)
    seg = simulate(model, st, motion(st, 0.008, -0.004))
    assert seg.t == 1.0 and seg.violation is None, seg.violation
    for s in [s for _, s, _ in seg.steps] + [seg.state]:
        check_state(*as_report(model, s), obj)
        P = model.reference + s.u
        for k in range(s.n_segments):
            c, a, b = s.centres[s.seg_finger[k]], P[s.seg_first[k]], P[(s.seg_first[k] + 1) % nb]
            slack = model.tol_x / np.linalg.norm(b - a)  # on its segment to the length tolerance
            assert -slack <= s.seg_xi[k] <= 1 + slack
            x = a + s.seg_xi[k] * (b - a)
            assert np.linalg.norm(x - c) == pytest.approx(R, abs=1e-6 * R)  # the point on the circle
            assert abs((x - c) @ (b - a)) <= 1e-6 * R * np.linalg.norm(b - a)  # and the segment tangent there
    end = seg.state
    two = end.segments_of(1)
    assert len(two) == 2 and len(end.nodes_of(1)) == 0
    assert sorted((int(end.seg_first[k]) + 1) % nb for k in two)[0] in end.seg_first[two]  # adjacent segments
    assert np.all(end.seg_mode[two] == SLIP) and end.seg_sigma[two].sum() == 0  # slipping apart
    total = end.finger_force(0) + end.finger_force(1) + end.force[end.table_nodes].sum(axis=0)
    assert total[1] == pytest.approx(obj.weight, rel=1e-8)  # the weight carried by fingers and table


def _checked(model, obj, seg):
    """The checker's refusals of every tracked state of a motion, its last state included."""
    bad = []
    for t, s in [(t, s) for t, s, _ in seg.steps] + [(seg.t, seg.state)]:
        try:
            check_state(*as_report(model, s), obj)
        except AssertionError as exc:
            bad.append((round(float(t), 4), str(exc)))
    return bad


def test_no_node_of_a_motion_enters_a_fingertip_it_does_not_touch():
    """A small fingertip (R = 3 mm) on a coarse soft outline (24 nodes, E = 2e4 Pa, mu = 0.4),
    squeezed by 10 mm and lifted by 20 mm: where the event location missed a node reaching the
    fingertip (node 16 ended 1.22 mm inside fingertip 1 at t = 0.90, with no event), the motion
    now stops before it, and every state it reports passes the independent checker."""
    from fingerlift.solid.events import node_inside_fingertip

    obj, rest, model, f = small_ellipse(nb=24, mu=0.4, radius=0.003, young=2e4)
    st = touching_state(model, rest, f)
    seg = simulate(model, st, motion(st, 0.01, 0.02))
    assert all(node_inside_fingertip(model, s) is None for _, s, _ in seg.steps)
    assert node_inside_fingertip(model, seg.state) is None
    assert _checked(model, obj, seg) == []
    # it stops, and says why (a state after this one would have node 16 inside fingertip 1)
    assert 0.5 < seg.t < 1.0 and "would enter fingertip" in seg.violation


@pytest.mark.xfail(strict=True, reason="known limit: a fingertip resting on a node of a coarse outline can turn "
                   "the segment behind the node into its circle without an event (the checker's 'rides on node "
                   "into segment'); the events do not yet monitor a segment's distance from a fingertip behind "
                   "a node contact")
def test_no_segment_of_a_motion_enters_a_fingertip_behind_its_node_contact():
    obj, rest, model, f = small_ellipse(nb=24, mu=0.05, radius=0.003, young=2e5)
    st = touching_state(model, rest, f)
    seg = simulate(model, st, motion(st, 0.01, 0.02))
    assert _checked(model, obj, seg) == []
