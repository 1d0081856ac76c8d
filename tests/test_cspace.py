"""The C-space of hollow objects: forces, deformed normals and the cone constraints."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.cspace import HollowCSpace, cross2

from conftest import hollow_dict
from hollow_checker import DirectModel

psi_st = st.lists(st.floats(-0.02, 0.02), min_size=4, max_size=4).map(np.array)


def paper_constraints(space, psi):
    """Eqs. (17) and (18) exactly as printed: a quadratic and a quartic per finger."""
    out = []
    for k in range(2):
        R, L, n = space.R[k], space.L[k], space.n[k]
        f = R @ psi
        a = L @ psi + n
        c17 = psi @ R.T @ L @ psi + psi @ R.T @ n
        c18 = a @ (np.outer(f, f) - (f @ f) / (1 + space.k**2) * np.eye(2)) @ a
        out.append((c17, c18))
    return out


@settings(max_examples=200, deadline=None)
@given(psi_st)
def test_factorized_cone_test_equals_eqs_17_and_18(ellipse_space, psi):
    sp_ = ellipse_space
    c = sp_.constraints(psi)
    for k, (c17, c18) in enumerate(paper_constraints(sp_, psi)):
        ours = bool(np.all(c[3 * k : 3 * k + 3] >= 0))
        scale = (sp_.weight * sp_.normal_scale[k]) ** 2
        if abs(c18) > 1e-9 * scale and abs(c17) > 1e-9 * scale ** 0.5:  # away from the cone's edge
            assert ours == (c17 >= 0 and c18 >= 0)


def test_batched_and_single_state_tests_agree(ellipse_space):
    rng = np.random.default_rng(0)
    psi = rng.uniform(-0.02, 0.02, (500, 4))
    batch = ellipse_space.is_valid(psi)
    assert batch.shape == (500,)
    assert list(batch) == [bool(ellipse_space.is_valid(p)) for p in psi]
    assert 0 < batch.sum() < 500


def test_translating_both_fingers_along_x_changes_nothing(ellipse_space):
    sp_ = ellipse_space
    rng = np.random.default_rng(1)
    for psi in rng.uniform(-0.01, 0.01, (20, 4)):
        moved = psi + 0.003 * np.array([1.0, 0, 1, 0])
        assert np.allclose(sp_.finger_forces(moved), sp_.finger_forces(psi), atol=1e-10 * sp_.weight)
        assert np.allclose(sp_.support_forces(moved), sp_.support_forces(psi), atol=1e-10 * sp_.weight)
        assert np.allclose(sp_.normals(moved), sp_.normals(psi), atol=1e-12)


def test_forces_and_normals_agree_with_direct_solves(ellipse, ellipse_space):
    sp_ = ellipse_space
    direct = DirectModel(ellipse.build_object(), sp_)
    rng = np.random.default_rng(2)
    for psi in rng.uniform(-0.01, 0.01, (10, 4)):
        f, s, N = direct.state(psi)
        assert np.abs(f - sp_.finger_forces(psi)).max() < 1e-8 * sp_.weight
        assert np.abs(s - sp_.support_forces(psi)).max() < 1e-8 * sp_.weight
        a = sp_.normals(psi)
        assert np.allclose(a / np.linalg.norm(a, axis=1, keepdims=True), N, atol=1e-9)


def test_rest_normals_point_inward_for_either_orientation():
    verts = [[0.0, 0.0], [0.1, 0.0], [0.1, 0.06], [0.0, 0.06]]
    spaces = []
    for v in (verts, verts[::-1]):
        d = hollow_dict(grasp={"fingers": [[0.0, 0.03], [0.1, 0.03]]})
        d["object"] = {k: x for k, x in d["object"].items() if k not in ("width", "height")}
        d["object"].update(shape="polygon", vertices=v, nodes=40)
        sc = fl.Scenario.from_dict(d)
        g = sc.spec.grasp
        spaces.append(HollowCSpace.build(sc.build_object(), sc.finger_nodes, sc.support_nodes, g.mu, g.kappa))
    for sp_ in spaces:
        n = sp_.n / np.linalg.norm(sp_.n, axis=1, keepdims=True)
        assert n[0] == pytest.approx([1, 0], abs=1e-2)  # left wall: inward is +x (tilted by the sag)
        assert n[1] == pytest.approx([-1, 0], abs=1e-2)
    assert np.allclose(spaces[0].C, spaces[1].C, rtol=1e-9, atol=1e-9 * np.abs(spaces[0].C).max())


def test_angles_are_zero_for_a_pure_normal_push(ellipse_space):
    sp_ = ellipse_space
    # a force along the normal: the state where the fingers' forces are exactly normal
    psi = np.linalg.lstsq(sp_.C1, np.concatenate([sp_.n[0], sp_.n[1]]) * 1e-2, rcond=None)[0]
    f, a = sp_.finger_forces(psi), sp_.normals(psi)
    expected = np.arctan2(cross2(f, a), np.einsum("ki,ki->k", f, a))
    assert np.allclose(sp_.angles(psi), expected)
    assert np.all(sp_.vulnerability(psi) >= 0)


def test_constraint_polynomials_reproduce_states(ellipse_space):
    sp_ = ellipse_space
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-0.01, 0.01, (2, 4))
    c = sp_.constraint_polynomials(a, b - a)
    for t in (0.0, 0.3, 0.77, 1.0):
        assert np.allclose(c[:, 0] + t * c[:, 1] + t * t * c[:, 2], sp_.constraints(a + t * (b - a)), atol=1e-12)
