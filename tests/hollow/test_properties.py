"""Property tests over random rings, materials, friction and finger placements."""

import numpy as np
from conftest import hollow_dict
from hollow_checker import DirectModel
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.hollow.motion import check_segment
from fingerlift.output import dumps
from fingerlift.plan import plan


@st.composite
def scenarios(draw):
    width = draw(st.floats(0.06, 0.2))
    height = width * draw(st.floats(0.5, 1.5))
    nodes = draw(st.integers(24, 64))
    d = hollow_dict(
        seed=draw(st.integers(0, 1000)),
        object={"width": width, "height": height, "nodes": nodes,
                "wall": draw(st.floats(0.001, 0.003)) * min(width, height) / 0.06 / 2,
                "depth": draw(st.floats(0.005, 0.02))},
        material={"young": 10 ** draw(st.floats(6, 8)), "density": draw(st.floats(200, 2000))},
        grasp={"mu": draw(st.floats(0.2, 1.5)), "kappa": draw(st.floats(0.5, 1.0)),
               "fingers": [[-width / 2, height / 2], [width / 2, height / 2]]},
        planner={"max_iterations": 2000},
    )
    base = fl.Scenario.from_dict(d)
    supports = set(base.support_nodes)
    i = draw(st.integers(0, nodes - 1).filter(lambda k: k not in supports))
    j = draw(st.integers(0, nodes - 1).filter(lambda k: k not in supports and k != i))
    return base.replace(grasp={"fingers": [base.outline[i].tolist(), base.outline[j].tolist()]})


def dense_lift_off(space, goal, span=5.0, n=20001):
    betas = np.sort(np.concatenate([np.linspace(-span, span, n), np.linspace(-span / 20, span / 20, n)]))
    psi = goal.psi_c + betas[:, None] * goal.v2
    ok = space.is_valid(psi)
    return psi[ok]


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
def test_random_scenarios_obey_the_invariants(sc):
    r = plan(sc, do_replay=False)
    sp_, g = r.space, r.goal
    feasible_scan = dense_lift_off(sp_, g)
    if not g.feasible:
        assert len(feasible_scan) == 0  # every reported infeasibility is real
        return
    assert sp_.is_valid(g.psi)
    assert np.abs(sp_.support_forces(g.psi)).max() < 1e-8 * sp_.weight
    if len(feasible_scan):
        assert g.work <= sp_.work(feasible_scan).min() * (1 + 1e-9)
    # the straight-line verdict agrees with dense sampling
    ts = np.linspace(0, 1, 2001)
    dense_ok = sp_.is_valid(ts[:, None] * g.psi).all()
    if r.straight.valid:
        assert dense_ok
    elif not dense_ok:
        first = ts[np.argmin(sp_.is_valid(ts[:, None] * g.psi))]
        assert r.straight.t_exit <= first + 1e-12
    if r.feasible:
        path = r.path.path
        for a, b in zip(path[:-1], path[1:]):
            assert check_segment(sp_, a, b).valid
        assert DirectModel(sc.build_object(), sp_).check_path(path, samples=25) == []
        assert dumps(plan(sc, do_replay=False).to_json()) == dumps(r.to_json())
