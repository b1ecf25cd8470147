"""The notes' printed numbers of sections 9.1.2-9.1.3, pinned to printed precision (ERRATA E9, E14)."""

import numpy as np
import pytest

import uuvlib as uv

K_PRINTED = np.array([10.0000, 45.9539, 105.5881])
A_REF_PRINTED = np.array([[0, 1, 0], [0, 0, 1], [-10, -44.82, -100.45]])
P_NU_PRINTED = np.array([[1, 0.0004, -0.005], [0.0004, 0.9997, -0.0219], [-0.005, -0.0219, 0.9054]])
L_NU_PRINTED = np.array([[1001, 0.4, -5], [0.4, 1001, -21.9], [-5, -21.9, 906.4]])


def test_printed_K_is_the_lqr_for_b_equal_alpha_over_m():
    d = uv.mrac_design(b=0.08)
    np.testing.assert_allclose(d.K, K_PRINTED, atol=5e-5)
    # ... and not the gain of B = (0, 0, 1)
    assert np.abs(uv.mrac_design(b=1.0).K - K_PRINTED).max() > 1.0


def test_printed_A_ref_P_nu_L_nu_come_from_b_equal_1():
    d = uv.mrac_design(b=1.0)
    np.testing.assert_allclose(d.A_ref, A_REF_PRINTED, atol=5e-3)
    np.testing.assert_allclose(d.P_nu, P_NU_PRINTED, atol=6e-5)
    # L_nu is printed to four significant figures (1000.74 -> 1001)
    np.testing.assert_allclose(d.L_nu, L_NU_PRINTED, rtol=5e-4, atol=0.06)
    # the printed A_ref is not A - B K with the printed K and B = (0, 0, 1)
    A_notes = uv.lqr.A_AUG - uv.lqr.b_matrix(1.0) @ K_PRINTED[None, :]
    assert np.abs(A_notes - A_REF_PRINTED).max() > 1.0
    # and the b = 0.08 design has a very different A_ref
    assert np.abs(uv.mrac_design(b=0.08).A_ref - A_REF_PRINTED).max() > 10.0


@pytest.mark.parametrize("b", [0.08, 1.0])
def test_design_satisfies_its_riccati_equation_and_the_lyapunov_identity(b):
    d = uv.mrac_design(b=b)
    P, A, Rinv = d.P_nu, d.A_ref, np.linalg.inv(d.R_nu)
    # (9): P A_ref^T + A_ref P - P R^-1 P + Q_nu = 0
    np.testing.assert_allclose(P @ A.T + A @ P - P @ Rinv @ P + d.Q_nu, 0, atol=1e-6 * np.abs(d.Q_nu).max())
    # the identity behind V' <= 0:  P^-1 (A_ref - L) + (A_ref - L)^T P^-1 = -(P^-1 Q_nu P^-1 + R_nu^-1)
    Pinv = np.linalg.inv(P)
    Ae = A - d.L_nu
    lhs = Pinv @ Ae + Ae.T @ Pinv
    np.testing.assert_allclose(lhs, -(Pinv @ d.Q_nu @ Pinv + Rinv), rtol=1e-6, atol=1e-6)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    assert np.all(np.linalg.eigvals(Ae).real < 0)


def test_mrac_default_is_the_consistent_b_alpha_over_m_design():
    c = uv.MRAC(uv.VehicleParams())
    assert c.b == pytest.approx(0.08)
    np.testing.assert_allclose(c.K, K_PRINTED, atol=5e-5)
    np.testing.assert_allclose(c.design.A_ref, uv.lqr.A_AUG - c.design.B @ c.K[None, :])
    # the ideal parameters of the nominal vehicle lie inside the default bounds, not inside |Theta_i| <= 2 (E11)
    star = c.ideal_theta(uv.VehicleParams().corners(0.2))
    assert np.all(np.abs(star) < c.theta_max / np.sqrt(1 + c.eps))
    assert np.all(np.abs(star[:, 1:]) > 2.0)


def test_projection_operator_threshold_and_continuity():
    tmax, eps = np.array([2.0]), 0.1
    edge = 2.0 / np.sqrt(1 + eps)
    below, above = uv.proj([edge - 1e-9], [1.0], tmax, eps), uv.proj([edge + 1e-9], [1.0], tmax, eps)
    assert abs(below[0] - above[0]) < 1e-6                         # continuous at f = 0
    assert uv.proj([2.0], [1.0], tmax, eps)[0] == pytest.approx(0.0, abs=1e-12)   # stops at the bound
    assert uv.proj([2.0], [-1.0], tmax, eps)[0] == -1.0           # inward motion is free
    # the printed threshold theta_max/sqrt(1 + eps^2) makes the factor jump (E10)
    edge_n = 2.0 / np.sqrt(1 + eps ** 2)
    jb = uv.proj([edge_n - 1e-9], [1.0], tmax, eps, variant="notes")[0]
    ja = uv.proj([edge_n + 1e-9], [1.0], tmax, eps, variant="notes")[0]
    assert jb - ja == pytest.approx((1 - eps) / (1 + eps ** 2), rel=1e-6)
