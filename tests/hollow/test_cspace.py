"""The C-space of hollow objects: forces, deformed normals and the cone constraints."""

import numpy as np
import pytest
from conftest import circle_ring, hollow_dict
from hollow_checker import DirectModel
from hypothesis import given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.fem.mechanics import PinnedFlexibility
from fingerlift.hollow.cspace import HollowCSpace, PreparedRing, cross2
from fingerlift.scenario import Friction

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
        g = sc.grasp
        spaces.append(HollowCSpace.build(sc.build_object(), sc.finger_nodes, sc.support_nodes, g.friction))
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


# -- the prepared flexibility against a fresh condensation per placement ---------------------
def shared_placements(n, supports, count, seed=0):
    """Fingers next to a support (one and two nodes away), on neighbouring nodes, and a random sample."""
    sup = set(supports)
    free = [i for i in range(n) if i not in sup]
    near = {(s + d) % n for s in supports for d in (-2, -1, 1, 2)} - sup
    pairs = {(a, b) for a in near for b in free[::3] if a != b}
    pairs |= {(i, (i + 1) % n) for i in free if (i + 1) % n not in sup}  # neighbouring nodes
    rng = np.random.default_rng(seed)
    pairs |= {tuple(int(x) for x in rng.choice(free, 2, replace=False)) for _ in range(count)}
    return sorted(pairs)


def circle_on_table(n=24):
    """The conftest circle on two supports straddling its lowest node (node 3n/4)."""
    return circle_ring(n), (3 * n // 4 - 1, 3 * n // 4 + 1)


# Relative to each array's max-abs. Largest disagreements over every placement of the ellipse:
# C 4.8e-10, L 1.2e-10, response 7.8e-10, J 3.9e-9. Both constructions carry round-off of up to
# cond(K_ff) eps = 7e7 * 2.2e-16 = 1.6e-8 relative; the reference's J comes from C u_0 + F_0, a
# cancellation, while held_model's is statics (test_table_forces_are_the_lever_rule).
MODEL_RTOL = {"C": 1e-9, "J": 5e-9, "n": 1e-12, "L": 1e-9, "response": 2e-9}


@pytest.mark.parametrize("ring", ["ellipse", "circle"])
def test_held_model_equals_the_condensation_on_many_placements(ring, ellipse):
    if ring == "ellipse":
        obj, supports, count = ellipse.build_object(), ellipse.support_nodes, 120
    else:
        (obj, supports), count = circle_on_table(24), 200
    pre = PreparedRing.of(obj, supports)
    pairs = shared_placements(obj.n, supports, count)
    assert any(abs(a - b) == 1 for a, b in pairs) and any(min(abs(a - s) for s in supports) == 1 for a, _ in pairs)
    worst = dict.fromkeys(MODEL_RTOL, 0.0)
    for pair in pairs:
        new = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre)
        ref = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre, reference=True)
        for key in MODEL_RTOL:
            a, b = getattr(new, key), getattr(ref, key)
            worst[key] = max(worst[key], float(np.abs(a - b).max() / np.abs(b).max()))
    assert all(worst[k] <= MODEL_RTOL[k] for k in MODEL_RTOL), worst


def test_table_forces_are_the_lever_rule(ellipse):
    # J carries the weight and its moment about the supports: statics, whatever the placement
    obj, (s1, s2) = ellipse.build_object(), ellipse.support_nodes
    pre = PreparedRing.of(obj, (s1, s2))
    J = HollowCSpace.build(obj, (30, 90), (s1, s2), Friction(0.8, 0.9), prepared=pre).J
    G = pre.G[1::2]  # (n,), downward
    x = obj.nodes[:, 0]
    assert J.sum() == pytest.approx(-G.sum(), rel=1e-13)
    assert J[0] * x[s1] + J[1] * x[s2] == pytest.approx(-(G * x).sum(), abs=1e-13 * obj.weight * np.ptp(x))
    assert np.array_equal(J, pre.table_forces)


def test_a_finger_on_a_support_or_both_on_one_node_use_the_condensation(ellipse):
    obj, supports = ellipse.build_object(), ellipse.support_nodes
    pre = PreparedRing.of(obj, supports)
    for pair in ((supports[0], 40), (40, 40)):
        a = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre)
        b = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre, reference=True)
        assert np.array_equal(a.C, b.C) and np.array_equal(a.response, b.response)


def test_sparse_flexibility_for_large_rings_gives_the_same_model(ellipse, monkeypatch):
    obj, supports = ellipse.build_object(), ellipse.support_nodes
    dense = PreparedRing.of(obj, supports)
    monkeypatch.setattr(PinnedFlexibility, "DENSE_MAX_DOFS", 0)
    sparse = PreparedRing.of(obj, supports)
    assert sparse.flexibility._dense is None
    for pair in ((3, 50), (59, 60), (1, 118)):
        a = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=dense)
        b = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=sparse)
        for key in ("C", "L", "response"):
            assert np.abs(getattr(a, key) - getattr(b, key)).max() <= 1e-9 * np.abs(getattr(a, key)).max()


def reference_quadratic_forms(space):
    """The cone constraints' Q_j, b_j one finger at a time, as eqs. (17, 18) factorize (a straight loop)."""
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])  # f x a = f^T J a
    sym = lambda m: 0.5 * (m + m.T)  # noqa: E731
    Q, b = np.zeros((6, 4, 4)), np.zeros((6, 4))
    for k in range(2):
        R, L, n = space.R[k], space.L[k], space.n[k]
        Qd, bd = sym(L.T @ R), R.T @ n  # a.f
        Qx, bx = sym(R.T @ J @ L), R.T @ (J @ n)  # f x a
        s = 1.0 / (np.linalg.norm(n) * space.weight)
        for j, (Qj, bj) in enumerate(((space.k * Qd - Qx, space.k * bd - bx), (space.k * Qd + Qx, space.k * bd + bx),
                                      (Qd, bd))):
            Q[3 * k + j], b[3 * k + j] = s * Qj, s * bj
    return Q, b


def test_quadratic_forms_equal_the_per_finger_loop(ellipse):
    obj, supports = ellipse.build_object(), ellipse.support_nodes
    pre = PreparedRing.of(obj, supports)
    for pair in shared_placements(obj.n, supports, 20)[::5]:
        sp_ = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre)
        Q, b, c = sp_.quadratic_forms
        Q_ref, b_ref = reference_quadratic_forms(sp_)
        assert np.abs(Q[:6] - Q_ref).max() <= 1e-13 * np.abs(Q_ref).max()
        assert np.abs(b[:6] - b_ref).max() <= 1e-13 * np.abs(b_ref).max()
        assert np.array_equal(b[6:], sp_.C2 / sp_.weight) and np.array_equal(c[6:], sp_.J / sp_.weight)
        assert not Q[6:].any() and not c[:6].any()


def test_lift_off_line_in_closed_form_equals_the_svd_route(ellipse):
    obj, supports = ellipse.build_object(), ellipse.support_nodes
    pre = PreparedRing.of(obj, supports)
    for pair in shared_placements(obj.n, supports, 40):
        sp_ = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre)
        psi_c, v2 = sp_.lift_off_line
        C2, J = sp_.C2, sp_.J
        ref = -C2.T @ np.linalg.solve(C2 @ C2.T, J)  # eq. (20)
        assert np.abs(psi_c - ref).max() <= 1e-9 * np.abs(ref).max()
        assert np.abs(C2 @ psi_c + J).max() <= 1e-9 * sp_.weight  # lifts off (eq. 19)
        assert abs(np.linalg.norm(v2) - 1) < 1e-14 and abs(v2 @ sp_.V1) < 1e-14
        assert np.abs(C2 @ v2).max() <= 1e-9 * np.abs(C2).max()
        svd = sp_._V2_svd()
        if abs(v2[1] + v2[3]) > 1e-6:  # the orientation is decided (else round-off may flip either)
            assert np.abs(v2 - svd).max() < 1e-9
        else:
            assert min(np.abs(v2 - svd).max(), np.abs(v2 + svd).max()) < 1e-9


def reference_start_cone(space):
    """The start cone's max-min direction from the quadratic forms' linear terms, plainly."""
    A = space.constraint_polynomials(np.zeros((3, 4)), space.U.T)[:, :6, 1].T  # (6, 3) linear terms
    norms = np.linalg.norm(A, axis=1)
    A = A[norms > 1e-12 * norms.max()] / norms[norms > 1e-12 * norms.max(), None]
    m = len(A)
    j, k = np.triu_indices(m, 1)
    cands = [A, A[j] + A[k]]
    trip = np.array([(a, b, c) for a in range(m) for b in range(a + 1, m) for c in range(b + 1, m)]).reshape(-1, 3)
    if len(trip):
        ray = np.cross(A[trip[:, 0]] - A[trip[:, 1]], A[trip[:, 0]] - A[trip[:, 2]])
        cands += [ray, -ray]
    q = np.vstack(cands)
    size = np.linalg.norm(q, axis=1)
    q = q[size > 1e-12] / size[size > 1e-12, None]
    scores = (q @ A.T).min(axis=1)
    best = int(np.argmax(scores))
    return q[best], float(scores[best])


def test_start_cone_method_equals_the_plain_max_min(ellipse):
    obj, supports = ellipse.build_object(), ellipse.support_nodes
    pre = PreparedRing.of(obj, supports)
    for pair in shared_placements(obj.n, supports, 60):
        sp_ = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre)
        (q, margin), (q_ref, margin_ref) = sp_.start_cone(), reference_start_cone(sp_)
        assert np.abs(q - q_ref).max() <= 1e-12 and abs(margin - margin_ref) <= 1e-12  # unit vectors, cosines


def test_cone_slopes_and_lift_off_polynomials_equal_the_quadratic_forms(ellipse):
    obj, supports = ellipse.build_object(), ellipse.support_nodes
    pre = PreparedRing.of(obj, supports)
    rng = np.random.default_rng(6)
    for pair in shared_placements(obj.n, supports, 20)[::4]:
        sp_ = HollowCSpace.build(obj, pair, supports, Friction(0.8, 0.9), prepared=pre)
        Q, b, _ = sp_.quadratic_forms
        D = rng.normal(size=(4, 5)) * 1e-3
        ref = b[:6] @ D
        assert np.abs(sp_.cone_slopes(D) - ref).max() <= 1e-12 * np.abs(ref).max()
        work, values, slopes = sp_.lift_off_polynomials
        psi_c, v2 = sp_.lift_off_line
        ref = sp_.constraint_polynomials(psi_c, v2)[:6]
        assert np.abs(values - ref).max() <= 1e-12 * np.abs(ref).max()
        ref = np.column_stack([b[:6] @ psi_c, b[:6] @ v2])
        assert np.abs(slopes - ref).max() <= 1e-12 * np.abs(ref).max()
        for beta in (-0.01, 0.0, 0.02):
            psi = psi_c + beta * v2
            assert work @ [1.0, beta, beta * beta] == pytest.approx(sp_.work(psi), rel=1e-12)


def test_mu_and_kappa_enter_as_one_friction_value(ellipse):
    """The space holds the scenario's Friction whole (mu, kappa and the narrowed slope read from it),
    and refuses a bare mu, which would otherwise be taken for kappa's place far from here."""
    from fingerlift.hollow.table import TableSpace

    obj, g = ellipse.build_object(), ellipse.grasp
    space = HollowCSpace.build(obj, ellipse.finger_nodes, ellipse.support_nodes, g.friction)
    assert space.friction == g.friction
    assert (space.mu, space.kappa, space.k) == (g.mu, g.kappa, g.kappa * g.mu)
    with pytest.raises(TypeError, match="Friction"):
        HollowCSpace.build(obj, ellipse.finger_nodes, ellipse.support_nodes, g.mu)
    with pytest.raises(TypeError, match="Friction"):
        TableSpace.build(obj, ellipse.finger_nodes, g.mu)
