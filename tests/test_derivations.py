"""Every control law in uuvlib against its sympy derivation from the notes' definitions.

Each test derives the law symbolically (the Lyapunov argument of its section),
lambdifies it, and compares it with ``update()`` on random, unsaturated states
of the exact model.
"""

import numpy as np
import pytest
import sympy as sp

import uuvlib as uv

p, v, r, v_c, T = sp.symbols("p v r v_c T", real=True)
m, mu1, mu2, alpha = sp.symbols("m mu_1 mu_2 alpha", positive=True)
k1, k2, kp, kd, ki, ks, beta0, eps = sp.symbols("k_1 k_2 k_p k_d k_i k_s beta_0 epsilon", positive=True)

# section 1: m v' = -mu1 v|v| - mu2 v|v|^3 + alpha T,  p' = v + v_c
V_DOT_EXPR = (-mu1 * v * sp.Abs(v) - mu2 * v * sp.Abs(v) ** 3 + alpha * T) / m
P_DOT_EXPR = v + v_c
e = p - r
NUM = dict(m=10.0, mu1=25.0, mu2=15.0, alpha=0.8)
BIG = uv.VehicleParams(T_max=1e9, v_c=0.3)   # no saturation, a believed current


def subs_model(expr, model):
    return expr.subs({m: model.m, mu1: model.mu1, mu2: model.mu2, alpha: model.alpha, v_c: model.v_c})


def random_states(rng, n=200):
    return rng.uniform(-3, 3, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-5, 5, n)


def test_pid_lyapunov_and_law(rng):
    gamma = sp.Symbol("gamma", positive=True)
    T_pd = -kp * e - kd * v
    V = gamma / 2 * e ** 2 + m / 2 * v ** 2
    Vdot = sp.diff(V, p) * P_DOT_EXPR.subs(v_c, 0) + sp.diff(V, v) * V_DOT_EXPR.subs(T, T_pd)
    Vdot = sp.expand(Vdot)
    # gamma = alpha k_p makes the cross term (p - p_r) v vanish
    cross = sp.Poly(Vdot, p).coeff_monomial(p)
    g = sp.solve(sp.Eq(cross.coeff(v), 0), gamma)
    assert g == [alpha * kp]
    Vdot_g = sp.simplify(Vdot.subs(gamma, alpha * kp))
    assert sp.simplify(Vdot_g - (-mu1 * v ** 2 * sp.Abs(v) - mu2 * v ** 2 * sp.Abs(v) ** 3 - alpha * kd * v ** 2)) == 0
    # the law (2) with the integral state I: T = -kp e - kd v - ki I
    I = sp.Symbol("I", real=True)
    law = sp.lambdify((p, v, r, I, kp, ki, kd), -kp * e - kd * v - ki * I)
    ps, vs, rs = random_states(rng)
    for k in range(20):
        gains = dict(kp=rng.uniform(1, 50), ki=rng.uniform(0.1, 10), kd=rng.uniform(1, 50))
        c = uv.PID(BIG, 0.01, **gains)
        c.reset()
        T_lib = c.update((ps[k], vs[k]), rs[k])
        # first sample after reset: I = Ts/2 (e_0 + 0) (the notes start error_d1 at 0)
        I0 = 0.01 / 2 * (ps[k] - rs[k])
        assert T_lib == pytest.approx(law(ps[k], vs[k], rs[k], I0, gains["kp"], gains["ki"], gains["kd"]), rel=1e-12)


def test_backstepping_law_from_V2(rng):
    zeta = -v_c - k1 * e
    zeta_dot = sp.diff(zeta, p) * P_DOT_EXPR        # r, v_c constant
    assert sp.simplify(zeta_dot - (-k1 * (v + v_c))) == 0
    V1 = e ** 2 / 2
    V2 = V1 + (v - zeta) ** 2 / 2
    V2dot = sp.diff(V2, p) * P_DOT_EXPR + sp.diff(V2, v) * V_DOT_EXPR
    # choose T so that V2' = -k1 e^2 - k2 (v - zeta)^2
    T_sol = sp.solve(sp.Eq(V2dot, -k1 * e ** 2 - k2 * (v - zeta) ** 2), T)
    assert len(T_sol) == 1
    T_bs = T_sol[0]
    notes = m / alpha * (-e + mu1 / m * v * sp.Abs(v) + mu2 / m * v * sp.Abs(v) ** 3 + zeta_dot - k2 * (v - zeta))
    assert sp.simplify(T_bs - notes) == 0
    law = sp.lambdify((p, v, r, k1, k2), subs_model(T_bs, BIG))
    ps, vs, rs = random_states(rng)
    for k in range(50):
        g = dict(k1=rng.uniform(0.1, 5), k2=rng.uniform(0.1, 5))
        c = uv.Backstepping(BIG, **g)
        assert c.update((ps[k], vs[k]), rs[k]) == pytest.approx(law(ps[k], vs[k], rs[k], g["k1"], g["k2"]), rel=1e-10)
    # arrays: one call for all states
    c = uv.Backstepping(BIG, k1=1.3, k2=0.7)
    np.testing.assert_allclose(c.update((ps, vs), rs), law(ps, vs, rs, 1.3, 0.7), rtol=1e-10)


def test_feedback_linearization_law(rng):
    x1, x2 = e, P_DOT_EXPR
    nu = -k1 * x1 - k2 * x2
    T_fl = sp.solve(sp.Eq(V_DOT_EXPR, nu), T)[0]     # makes x2' = nu
    notes = m / alpha * (mu1 / m * v * sp.Abs(v) + mu2 / m * v * sp.Abs(v) ** 3 + nu)
    assert sp.simplify(T_fl - notes) == 0
    # closed loop: x1'' + k2 x1' + k1 x1 = 0
    x1dd = V_DOT_EXPR.subs(T, T_fl)
    assert sp.simplify(x1dd + k2 * x2 + k1 * x1) == 0
    law = sp.lambdify((p, v, r, k1, k2), subs_model(T_fl, BIG))
    ps, vs, rs = random_states(rng)
    c = uv.FeedbackLinearization(BIG, k1=2.0, k2=0.9)
    np.testing.assert_allclose(c.update((ps, vs), rs), law(ps, vs, rs, 2.0, 0.9), rtol=1e-10)
    w = uv.FeedbackLinearization.from_natural_frequency(BIG, omega_n=2.0, damping=0.7)
    assert (w.k1, w.k2) == pytest.approx((4.0, 2.8))


def test_sliding_mode_law_and_bound(rng):
    s = P_DOT_EXPR + ks * e
    sdot = sp.diff(s, p) * P_DOT_EXPR + sp.diff(s, v) * V_DOT_EXPR
    # s s' = alpha/m [s T + s/alpha (-mu1 v|v| - mu2 v|v|^3 + k_s m (v + v_c))]   (the notes drop T, E5)
    assert sp.simplify(s * sdot - alpha / m * (s * T + s / alpha * (-mu1 * v * sp.Abs(v) - mu2 * v * sp.Abs(v) ** 3
                                                                     + ks * m * (v + v_c)))) == 0
    mdl = uv.VehicleParams(T_max=1e9)
    c = uv.SlidingMode(mdl, k_s=1.5, beta0=4.0, eps=0.2, spread=0.2, v_c_max=0.5)
    a_min, m_max, mu1_max, mu2_max = 0.8 * 0.8, 1.2 * 10, 1.2 * 25, 1.2 * 15
    rho = (mu1_max * v ** 2 + mu2_max * v ** 4 + ks * m_max * (sp.Abs(v) + 0.5)) / a_min
    T_sm = -(rho + beta0) * sp.Max(-1, sp.Min(1, s / eps))
    law = sp.lambdify((p, v, r), T_sm.subs({ks: 1.5, beta0: 4.0, eps: 0.2, v_c: 0.0}))
    ps, vs, rs = random_states(rng)
    np.testing.assert_allclose(c.update((ps, vs), rs), law(ps, vs, rs), rtol=1e-10)
    # rho bounds the uncertain term for every +-20 % vehicle and |v_c| <= 0.5 (derived variant) ...
    vg = np.linspace(-1.5, 1.5, 301)
    for corner in range(16):
        tr = uv.VehicleParams().corners(0.2)[corner]
        worst = (tr.mu1 * vg ** 2 + tr.mu2 * vg ** 4 + 1.5 * tr.m * (np.abs(vg) + 0.5)) / tr.alpha
        assert np.all(c.rho_of(vg) >= worst - 1e-9)
    # ... while the notes' rho (nominal mu1, mu2) does not bound it for a high-drag vehicle (E7)
    cn = uv.SlidingMode(mdl, k_s=1.5, beta0=4.0, eps=0.2, rho="notes")
    tr = uv.VehicleParams(mu1=30.0, mu2=18.0, alpha=0.64, m=8.0)
    worst = (tr.mu1 * vg ** 2 + tr.mu2 * vg ** 4 + 1.5 * 12.0 * (np.abs(vg) + 0.5)) / 0.64
    assert np.any(cn.rho_of(vg) < worst)


def test_lqr_law_is_minus_K_x(rng):
    c = uv.LQR(BIG)
    ps, vs, rs = random_states(rng, 30)
    for k in range(30):
        c.reset()
        I_true = rng.uniform(-2, 2)
        c.integrator, c.error_d1 = I_true, 0.0
        T_lib = c.update((ps[k], vs[k]), rs[k])
        I_next = I_true + 0.01 / 2 * (ps[k] - rs[k])
        assert T_lib == pytest.approx(-(c.K @ np.array([I_next, ps[k], vs[k]])), rel=1e-12)
    # the gain satisfies the Riccati equation of section 8.2
    A, B = uv.lqr.A_AUG, uv.lqr.b_matrix(BIG.b)
    import scipy.linalg as sla
    P = sla.solve_continuous_are(A, B, uv.lqr.Q_NOTES, np.array([[0.02]]))
    np.testing.assert_allclose(c.K, (B.T @ P / 0.02).ravel(), rtol=1e-8)


def test_mrac_law_and_adaptive_sign(rng):
    """u = u_lqr - Theta_hat^T Phi, and the + sign of the adaptive law cancels the cross term of V'."""
    # scalar-input error model: e' = A_e e - B Lambda dTheta^T Phi,  V = e^T P^-1 e + Lambda dTheta^T Gamma^-1 dTheta
    n = 3
    e_s = sp.Matrix(sp.symbols("e1:4", real=True))
    dth = sp.Matrix(sp.symbols("d1:4", real=True))
    Phi = sp.Matrix(sp.symbols("phi1:4", real=True))
    Lam = sp.Symbol("Lambda", positive=True)
    Pinv = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"q{min(i, j)}{max(i, j)}"))
    Gam = sp.diag(*sp.symbols("g1:4", positive=True))
    B = sp.Matrix([0, 0, sp.Symbol("b", positive=True)])
    edot_cross = -B * Lam * (dth.T * Phi)[0]
    thetadot = Gam * Phi * (e_s.T * Pinv * B)[0]           # the law (10) with mu = 1, no projection
    cross = 2 * (e_s.T * Pinv * edot_cross)[0] + 2 * Lam * (dth.T * Gam.inv() * thetadot)[0]
    assert sp.simplify(cross) == 0
    # the library's control: a random state and estimate
    c = uv.MRAC(BIG)
    for k in range(20):
        c.reset()
        pk, vk, rk = rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-2, 2)
        c.update((pk, vk), rk)                             # initializes x_ref, theta_hat = 0
        th = rng.uniform(-1, 1, 3) * c.theta_max * 0.5
        c.theta_hat = th.copy()
        pk2, vk2 = pk + 0.01, vk - 0.02
        T_lib = c.update((pk2, vk2), rk)
        x = np.array([c.integrator, pk2, vk2])
        u_lqr = -c.K @ x
        phi = np.array([u_lqr, vk2 * abs(vk2), vk2 * abs(vk2) ** 3])
        assert T_lib == pytest.approx(u_lqr - th @ phi, rel=1e-10)
