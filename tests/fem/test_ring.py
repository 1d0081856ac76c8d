"""The ring model against closed forms: pinched ring, uniform stretch, rigid motions, gravity."""

import numpy as np
import pytest
import scipy.linalg as la
from conftest import circle_ring

from fingerlift.constants import GRAVITY
from fingerlift.fem.mechanics import rigid_modes


def pinch(obj):
    """Diameter changes of a ring pinched by unit forces at nodes 0 and n/2 (along x)."""
    n = obj.n
    K = obj.stiffness().toarray()
    N = rigid_modes(obj.nodes)
    F = np.zeros(2 * n)
    F[0], F[2 * (n // 2)] = -1.0, 1.0
    u = np.linalg.solve(K + K.diagonal().mean() * N @ N.T, F)  # self-equilibrated load: rigid part pinned
    u -= N @ (N.T @ u)
    shorten = u[2 * (n // 2)] - u[0]
    lengthen = u[2 * (n // 4) + 1] - u[2 * (3 * n // 4) + 1]
    return shorten, lengthen


def test_pinched_ring_closed_form_within_1_percent_at_200_nodes():
    obj = circle_ring(200)
    R, EI = 0.05, obj.bending_stiffness
    shorten, lengthen = pinch(obj)
    # thin ring, two opposite loads W: (pi/4 - 2/pi) W R^3 / EI and (2/pi - 1/2) W R^3 / EI
    assert shorten == pytest.approx((np.pi / 4 - 2 / np.pi) * R**3 / EI, rel=0.01)
    assert lengthen == pytest.approx((2 / np.pi - 0.5) * R**3 / EI, rel=0.01)


def test_pinched_ring_converges_at_second_order():
    errors = []
    for n in (40, 80, 160):
        obj = circle_ring(n, wall=1e-4)  # very thin: the stretching correction is ~1e-7
        exact = (np.pi / 4 - 2 / np.pi) * 0.05**3 / obj.bending_stiffness
        errors.append(abs(pinch(obj)[0] / exact - 1))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.8), orders


def test_uniform_stretch_energy_is_exact():
    obj = circle_ring(64)
    eps = 1e-3
    c = obj.nodes - obj.nodes.mean(axis=0)
    u = (eps * c).ravel()  # uniform stretch: every segment elongates by eps, no angle changes
    U = 0.5 * u @ obj.stiffness() @ u
    assert U == pytest.approx(0.5 * obj.axial_stiffness * eps**2 * obj.length, rel=1e-12)


def test_inextensional_ovalization_energy_matches_thin_ring_theory():
    n, R, a = 128, 0.05, 1e-4
    obj = circle_ring(n, R=R)
    th = 2 * np.pi * np.arange(n) / n
    er = np.column_stack([np.cos(th), np.sin(th)])
    et = np.column_stack([-np.sin(th), np.cos(th)])
    # u_r = a cos 2th, u_t = -a/2 sin 2th: no stretch, change of curvature -3 a cos(2th) / R^2
    u = (a * (np.cos(2 * th)[:, None] * er - 0.5 * np.sin(2 * th)[:, None] * et)).ravel()
    U = 0.5 * u @ obj.stiffness() @ u
    assert U == pytest.approx(9 * np.pi * obj.bending_stiffness * a**2 / (2 * R**3), rel=0.01)


def test_exactly_three_zero_eigenvalues_spanned_by_rigid_modes():
    obj = circle_ring(40)
    K = obj.stiffness().toarray()
    assert np.allclose(K, K.T)
    lam = la.eigvalsh(K)
    assert np.sum(np.abs(lam) < 1e-9 * lam.max()) == 3
    assert lam[3] > 1e-9 * lam.max()
    N = rigid_modes(obj.nodes)
    assert np.abs(K @ N).max() < 1e-9 * np.abs(K).max()


def test_stiffness_scales_with_depth_and_modulus():
    a, b = circle_ring(24, depth=0.01, E=1e9), circle_ring(24, depth=0.03, E=2e9)
    Ka, Kb = a.stiffness().toarray(), b.stiffness().toarray()
    assert np.abs(Kb - 6 * Ka).max() <= 1e-12 * np.abs(Kb).max()


def test_gravity_total_is_rho_g_w_h_length(ellipse):
    obj = ellipse.build_object()
    G = obj.gravity()
    assert np.all(G[0::2] == 0)
    assert -G.sum() == pytest.approx(1000 * GRAVITY * 0.012 * 0.0018 * obj.length, rel=1e-12)
    # the ellipse's perimeter (Ramanujan) within the discretization error
    a, b = 0.082, 0.059
    ramanujan = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))
    assert obj.length == pytest.approx(ramanujan, rel=1e-3)
