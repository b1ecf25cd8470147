"""Property-based tests (hypothesis): saturation, projection, Lyapunov decrease, determinism.

Every property runs a fixed, derandomized set of examples (``derandomize=True``,
no example database), so CI sees the same examples on every run.  The Lyapunov
properties run the *sampled-data* loop of :func:`uuvlib.simulate` (controller
every Ts = 0.01 s, thrust held, plant integrated by RK4 in between), which is
only approximately the continuous-time loop of the notes; each tolerance below
says where it comes from.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import uuvlib as uv

TS = 0.01


def props(n):
    """Deterministic hypothesis settings with ``n`` examples.

    No shrink phase: shrinking a failing closed-loop example can take minutes, and
    with ``derandomize=True`` the reported failing example is reproducible as is.
    """
    return settings(max_examples=n, deadline=None, derandomize=True, database=None, print_blob=False,
                    phases=(Phase.explicit, Phase.generate),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def real(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def log_real(lo_exp, hi_exp):
    return real(lo_exp, hi_exp).map(lambda x: 10.0 ** x)


# ---------------------------------------------------------------------------
# strategies: a believed model and a controller with gains in their allowed ranges
# ---------------------------------------------------------------------------
@st.composite
def believed_models(draw):
    return uv.VehicleParams(m=draw(real(1.0, 50.0)), mu1=draw(real(0.5, 100.0)), mu2=draw(real(0.5, 100.0)),
                            alpha=draw(real(0.1, 2.0)), T_max=draw(real(0.5, 200.0)), v_c=draw(real(-2.0, 2.0)))


ANTIWINDUP = st.sampled_from(("back-calculation", "notes", "none"))


@st.composite
def controllers(draw, classes=uv.CONTROLLERS):
    C = draw(st.sampled_from(classes))
    model = draw(believed_models())
    if C is uv.PID:
        sigma = draw(st.one_of(st.none(), real(0.005, 1.0)))
        return C(model, TS, kp=draw(real(0.0, 1e3)), ki=draw(real(0.0, 1e2)), kd=draw(real(0.0, 1e3)),
                 sigma=sigma, antiwindup=draw(ANTIWINDUP))
    if C in (uv.Backstepping, uv.FeedbackLinearization):
        return C(model, TS, k1=draw(log_real(-2, 3)), k2=draw(log_real(-2, 3)))
    if C is uv.SlidingMode:
        return C(model, TS, k_s=draw(log_real(-2, 2)), beta0=draw(log_real(-1, 3)), eps=draw(log_real(-3, 0)),
                 spread=draw(real(0.0, 0.9)), v_c_max=draw(real(0.0, 2.0)),
                 rho=draw(st.sampled_from(("derived", "notes"))))
    Q = np.diag([draw(log_real(-2, 3)), 0.0, draw(log_real(-1, 4))])
    R = draw(log_real(-4, 0))
    if C is uv.LQR:
        return C(model, TS, Q=Q, R=R, antiwindup=draw(ANTIWINDUP))
    g = draw(log_real(-3, 1))
    return C(model, TS, Q=Q, R=R, nu=draw(log_real(-4, 0)), Gamma=(g * 1e3, g * 1e6, g * 1e7),
             theta_max=tuple(draw(real(0.1, 100.0)) for _ in range(3)), eps=draw(log_real(-2, 0)),
             e0=draw(real(0.0, 0.01)), hedge=draw(st.booleans()), antiwindup=draw(ANTIWINDUP))


STATE = st.tuples(real(-1e3, 1e3), real(-20.0, 20.0), real(-1e3, 1e3))   # (p, v, r)


# ---------------------------------------------------------------------------
# 1. |T| <= T_max for every controller and every state (floats and arrays)
# ---------------------------------------------------------------------------
@props(300)
@given(ctrl=controllers(), states=st.lists(STATE, min_size=1, max_size=6))
def test_thrust_never_exceeds_T_max_float_states(ctrl, states):
    """A sequence of states (the controllers have memory), each a float triple (p, v, r)."""
    ctrl.reset()
    for p, v, r in states:
        T = ctrl.update((p, v), r)
        assert np.ndim(T) == 0
        assert abs(T) <= ctrl.model.T_max, (p, v, r, T)     # also fails for NaN


@props(150)
@given(ctrl=controllers(), n=st.integers(1, 5), data=st.data())
def test_thrust_never_exceeds_T_max_array_states(ctrl, n, data):
    ctrl.reset()
    for _ in range(data.draw(st.integers(1, 4))):
        rows = data.draw(st.lists(STATE, min_size=n, max_size=n))
        p, v, r = (np.array(c, dtype=float) for c in zip(*rows))
        T = ctrl.update((p, v), float(r[0]))
        T = np.asarray(T, dtype=float)
        assert T.shape in ((), (n,))
        assert np.all(np.abs(T) <= ctrl.model.T_max), (p, v, T)


# ---------------------------------------------------------------------------
# 2. the projection operator, equations (11)-(12)
# ---------------------------------------------------------------------------
def factor(theta, y, tmax, eps, variant):
    """``proj/y``: the factor 1 - f where the projection acts, 1 elsewhere."""
    return float(uv.proj(np.array([theta]), np.array([y]), np.array([tmax]), eps, variant)[0] / y)


@props(200)
@given(tmax=log_real(-2, 2), eps=log_real(-3, 0), y=log_real(-3, 3), sign=st.sampled_from((-1.0, 1.0)))
def test_proj_factor_is_continuous_at_the_inner_edge(tmax, eps, y, sign):
    """Derived variant: 1 - f is 1 inside and falls continuously from the edge |theta| = tmax/sqrt(1+eps)."""
    edge, d = sign * tmax / np.sqrt(1.0 + eps), 1e-9
    # outward y (y theta > 0), so the projection is allowed to act
    inside, outside = factor(edge * (1 - d), sign * y, tmax, eps, "derived"), factor(edge * (1 + d), sign * y, tmax, eps, "derived")
    assert inside == 1.0
    # |df/dtheta| = 2 (1+eps)|theta| / (eps tmax^2) = 2 sqrt(1+eps)/(eps tmax) at the edge, theta moves by 2 d |edge|:
    # |jump| <= 4 d / eps to first order; allow twice that
    assert abs(inside - outside) <= 8 * d / eps + 1e-12


@props(200)
@given(tmax=log_real(-2, 2), eps=real(1e-3, 0.9), y=log_real(-3, 3), sign=st.sampled_from((-1.0, 1.0)))
def test_proj_factor_of_the_printed_threshold_jumps(tmax, eps, y, sign):
    """variant="notes" switches at tmax/sqrt(1+eps^2), where 1 - f jumps by (1-eps)/(1+eps^2) (ERRATA.md, E10)."""
    edge, d = sign * tmax / np.sqrt(1.0 + eps * eps), 1e-9
    inside, outside = factor(edge * (1 - d), sign * y, tmax, eps, "notes"), factor(edge * (1 + d), sign * y, tmax, eps, "notes")
    assert inside == 1.0
    jump = (1 - eps) / (1 + eps * eps)
    assert inside - outside == pytest.approx(jump, abs=8 * 1e-9 / eps + 1e-9)
    assert jump > 0.05


@st.composite
def proj_cases(draw, n=3):
    tmax = np.array([draw(log_real(-2, 2)) for _ in range(n)])
    theta = np.array([draw(real(-2.0, 2.0)) for _ in range(n)]) * tmax
    y = np.array([draw(real(-1e3, 1e3)) for _ in range(n)])
    return tmax, theta, y


@props(300)
@given(case=proj_cases(), eps=log_real(-3, 0), w=st.lists(real(-1.0, 1.0), min_size=3, max_size=3),
       variant=st.sampled_from(("derived", "notes")))
def test_proj_never_points_away_from_any_inner_point(case, eps, w, variant):
    """(theta - theta*) . (proj(theta, y) - y) <= 0 for every theta* with |theta*_i| <= tmax_i/sqrt(1+eps).

    Element by element, so also for the sum.  The notes variant keeps this for eps < 1
    (there its threshold lies outside the inner set, where f > 0).
    """
    tmax, theta, y = case
    if variant == "notes":
        eps = min(eps, 0.99)
    star = np.asarray(w) * tmax / np.sqrt(1.0 + eps)
    P = uv.proj(theta, y, tmax, eps, variant)
    # the float path (what MRAC.update uses, one component at a time) is the same operator
    for i in range(3):
        assert uv.proj(float(theta[i]), float(y[i]), float(tmax[i]), eps, variant) == P[i]
    terms = (theta - star) * (P - y)
    scale = 1e-12 * np.maximum(1.0, np.abs(y)) * np.maximum(1.0, tmax)
    assert np.all(terms <= scale), terms
    assert terms.sum() <= scale.sum()


@props(300)
@given(case=proj_cases(), eps=log_real(-3, 0), over=real(1.0, 3.0), variant=st.sampled_from(("derived", "notes")))
def test_proj_outward_component_vanishes_at_and_beyond_the_bound(case, eps, over, variant):
    """At |theta_i| = tmax_i (and beyond) proj_i never points outward, so the continuous flow cannot leave."""
    tmax, theta, y = case
    sgn = np.where(theta >= 0, 1.0, -1.0)
    for th in (sgn * tmax, sgn * tmax * over):
        out = sgn * uv.proj(th, y, tmax, eps, variant)
        # at the bound f = 1 up to rounding of ((1+eps) t^2 - t^2)/(eps t^2): |1 - f| y ~ 1e-16 |y| / eps
        assert np.all(out <= 1e-12 * np.maximum(1.0, np.abs(y))), (th, y, out)
    # inward components are never touched
    inward = -sgn * np.abs(y)
    np.testing.assert_array_equal(uv.proj(sgn * tmax, inward, tmax, eps, variant), inward)


@props(20)
@given(seed=st.integers(0, 2 ** 31 - 1), tm=st.tuples(real(0.05, 3.0), real(1.0, 60.0), real(1.0, 40.0)),
       g=log_real(-1, 1), amp=real(0.5, 5.0))
def test_mrac_estimates_stay_in_their_bounds_along_closed_loop_runs(seed, tm, g, amp):
    nom = uv.VehicleParams()
    truth = uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=seed)
    c = uv.MRAC(nom, Gamma=(g * 1e3, g * 1e6, g * 1e7), theta_max=tm)
    res = uv.simulate(c, truth, uv.square_wave(amp, 10.0), t_final=20.0)
    th = res.signals["theta_hat"]
    assert th.shape == (res.t.size, 3)
    assert np.all(np.abs(th) <= np.asarray(tm))


# ---------------------------------------------------------------------------
# 3. Lyapunov functions along sampled-data closed loops: exact model, no current, no saturation
# ---------------------------------------------------------------------------
BIG = uv.VehicleParams(T_max=1e6)     # controller and plant: thrust never saturates
# values of V below 1e-10 V(0) are rounding noise of e = p - r (about 1e-16 |r|), not dynamics
FLOOR = 1e-10


def increments(V):
    """``(V_{k+1} - V_k, V_k)`` on the samples where V is above the rounding floor."""
    dV, Vk = np.diff(V), V[:-1]
    keep = Vk > FLOOR * V[0]
    return dV[keep], Vk[keep]


# a step of 5 cm to 50 cm either way, and a small initial velocity
SMALL = dict(step=st.tuples(real(0.05, 0.5), st.sampled_from((-1.0, 1.0))).map(lambda t: t[0] * t[1]),
             v0=real(-0.2, 0.2))


@props(100)
@given(kp=real(0.5, 120.0), kd=real(1.0, 150.0), **SMALL)
def test_pd_lyapunov_function_does_not_increase(kp, kd, step, v0):
    """Section 2: V = alpha kp/2 e^2 + m/2 v^2 with PD (PID, ki = 0); V' = -mu1 v^2|v| - mu2 v^2|v|^3 - alpha kd v^2.

    Sampled data: with T_k = -kp e_k - kd v_k held for Ts, to leading order
    ``dV_k = -alpha Ts D v_k^2 + alpha b kd kp Ts^2 e_k v_k / 2`` with
    ``D = kd - Ts (kp + b kd^2)/2``, b = alpha/m.  Its largest value relative to V_k
    (at a turning point, v_k small) is ``b^2 kd^2 kp Ts^3 / (8 D)``: about 1e-5 for
    the default gains.  Measured over 400 random runs, the largest per-sample
    increase was 0.9996 of that bound; we allow twice it.
    """
    mdl = BIG
    res = uv.simulate(uv.PID(mdl, TS, kp=kp, ki=0.0, kd=kd), mdl, step, t_final=20.0, x0=(0.0, v0))
    V = mdl.alpha * kp / 2 * res.e ** 2 + mdl.m / 2 * res.v ** 2
    b = mdl.b
    D = kd - TS * (kp + b * kd ** 2) / 2
    assert D > 0
    dV, Vk = increments(V)
    assert np.all(dV <= 2 * b * b * kd ** 2 * kp * TS ** 3 / (8 * D) * Vk)
    assert V[-1] < V[0]


@props(100)
@given(k1=real(0.05, 6.0), k2=real(0.1, 6.0), **SMALL)
def test_feedback_linearization_lyapunov_function_does_not_increase(k1, k2, step, v0):
    """Section 4: V = k1 x1^2/2 + x2^2/2, V' = -k2 x2^2 for the exact model.

    Sampled data: the drag is cancelled only at the samples; with g_k = drag'(v_k)/m
    the leading-order per-sample increase relative to V_k is
    ``k1 (k2 + g_k)^2 Ts^3 / (8 D_k)``, ``D_k = k2 - Ts (k1 + k2^2 + g_k k2)/2``
    (the PD bound with b kp -> k1, b kd -> k2, plus the drag hold).  Measured max:
    0.9997 of it over 400 random runs; we allow twice it.
    """
    mdl = BIG
    res = uv.simulate(uv.FeedbackLinearization(mdl, TS, k1=k1, k2=k2), mdl, step, t_final=20.0, x0=(0.0, v0))
    V = k1 * res.e ** 2 / 2 + res.v ** 2 / 2
    av = np.abs(res.v[:-1])
    g = (2 * mdl.mu1 * av + 4 * mdl.mu2 * av ** 3) / mdl.m
    D = k2 - TS * (k1 + k2 ** 2 + g * k2) / 2
    assert np.all(D > 0)
    bound = k1 * (k2 + g) ** 2 * TS ** 3 / (8 * D)
    dV = np.diff(V)
    keep = V[:-1] > FLOOR * V[0]
    assert np.all(dV[keep] <= 2 * bound[keep] * V[:-1][keep])
    assert V[-1] < V[0]


@props(100)
@given(k1=real(0.1, 5.0), k2=real(0.1, 10.0), **SMALL)
def test_backstepping_lyapunov_function_decreases(k1, k2, step, v0):
    """Section 3: V2 = e^2/2 + (v - zeta)^2/2, V2' = -k1 e^2 - k2 (v - zeta)^2 <= -2 min(k1, k2) V2.

    Here the decrease is strict, so no tolerance is needed: every sample must lose at
    least half of the continuous-time rate, ``V_{k+1} - V_k <= -min(k1, k2) Ts V_k``
    (measured: at least 1.88 min(k1, k2) Ts V_k over 300 random runs).  The steps are
    small (|zeta| = k1 |e| <= 2.5 m/s) so that the sampled drag cancellation stays accurate.
    """
    mdl = BIG
    res = uv.simulate(uv.Backstepping(mdl, TS, k1=k1, k2=k2), mdl, step, t_final=20.0, x0=(0.0, v0))
    V = res.e ** 2 / 2 + (res.v - res.signals["zeta"]) ** 2 / 2
    dV, Vk = increments(V)
    assert np.all(dV <= -min(k1, k2) * TS * Vk)


@props(100)
@given(k_s=real(0.1, 2.0), beta0=real(0.5, 10.0), eps=real(0.05, 0.5), rho=st.sampled_from(("derived", "notes")),
       **SMALL)
def test_sliding_mode_s_decreases_outside_the_boundary_layer(k_s, beta0, eps, rho, step, v0):
    """Section 5: outside the layer |s|' <= -(alpha/m) beta0.

    Sampled: every sample with |s_k| > eps must bring |s| down by at least half the
    continuous-time amount (alpha/m) beta0 Ts (measured: at least 1.18 times it).
    Valid while one sample cannot jump across the layer, Ts (alpha/m)(rho + beta0) < 2 eps:
    hence small steps (|k_s e| <= 1 m/s) and eps >= 0.05; with larger steps and
    eps ~ 0.02 the sampled sign law chatters across the layer (measured), which
    is a property of sampling, not of the law.
    """
    mdl = BIG
    c = uv.SlidingMode(mdl, TS, k_s=k_s, beta0=beta0, eps=eps, rho=rho)
    res = uv.simulate(c, mdl, step, t_final=10.0, x0=(0.0, v0))
    s = np.abs(res.signals["s"])
    outside = s[:-1] > eps
    assert np.all(np.diff(s)[outside] <= -0.5 * mdl.b * beta0 * TS)
    # ... and the layer is reached within the notes' reaching time (|s0| - eps)/((alpha/m) beta0), plus a sample
    if outside[0]:
        reach = res.t[np.argmax(s <= eps)]
        assert s[-1] <= eps
        assert reach <= (s[0] - eps) / (mdl.b * beta0) + TS


def mrac_V(Ts, seed, g, step, p0, v0, t_final):
    nom = BIG
    truth = nom.perturbed(0.2, seed=seed)
    c = uv.MRAC(nom, Ts, Gamma=(g * 1e3, g * 1e6, g * 1e7))
    res = uv.simulate(c, truth, step, t_final=t_final, x0=(p0, v0))
    return c.lyapunov(truth, res.signals["e"], res.signals["theta_hat"])


MRAC_CASE = dict(seed=st.integers(0, 2 ** 31 - 1), g=log_real(-1, 1), step=real(-1.0, 1.0),
                 p0=real(-0.5, 0.5), v0=real(-0.3, 0.3))


@props(40)
@given(**MRAC_CASE)
def test_mrac_lyapunov_function_is_non_increasing_up_to_sampling(seed, g, step, p0, v0):
    """Sections 8-9: V = e^T P_nu^-1 e + Lambda dTheta^T Gamma^-1 dTheta, V' = -e^T(...)e <= 0.

    A +-20 % vehicle, Gamma scaled by g in [0.1, 10].  The adaptive law is forward
    Euler on the error sampled once per Ts while the plant and the (exactly
    integrated) reference model run continuously in between, so V_{k+1} - V_k is
    only approximately int V' dt.  Measured over 100 random runs of this kind:

    * start-up (first 10 samples; e(0) = 0 because x_ref starts at x, then e jumps
      to its quasi-steady value within a sample): per-sample increases up to 1.0e-2 V_k,
      largest for the largest Gamma;
    * afterwards: at most 7.1e-5 V_k per sample;
    * all increases of a run together: at most 2.1e-2 V(0).

    Allowed: 1e-3 V_k per sample after the first 10 samples, and 5e-2 V(0) for all
    increases together (so V never exceeds 1.05 V(0); V(t_final) <= V(0) itself is
    not guaranteed: when the estimates barely move, the start-up increase is not
    yet paid back -- 2 of 80 runs).  That these increases are discretization and
    not a wrong sign in the law is checked next: they shrink >= 4x per halving of Ts.
    """
    V = mrac_V(TS, seed, g, step, p0, v0, 20.0)
    dV = np.diff(V)
    assert np.all(dV[10:] <= 1e-3 * V[10:-1])
    assert np.sum(np.maximum(dV, 0.0)) <= 5e-2 * V[0]


# (seed, g, step, p0, v0): runs that do show per-sample increases at Ts = 0.01 (from a random search)
INCREASING = [(944, 6.23, 0.55, -0.27, -0.12), (625, 5.59, -0.99, 0.32, 0.18), (467, 1.02, 0.11, 0.5, 0.18),
              (700, 9.5, -0.57, -0.34, 0.07), (808, 1.81, 0.03, 0.0, -0.15), (720, 0.1, 0.66, -0.35, -0.14)]


@pytest.mark.parametrize("case", INCREASING, ids=lambda c: f"seed{c[0]}")
def test_mrac_lyapunov_increases_vanish_as_the_sample_period_shrinks(case):
    """Each halving of Ts shrinks the largest per-sample increase of V at least 4x (measured 5x-40x)."""
    worst = [float(np.max(np.diff(V) / V[:-1])) for V in
             (mrac_V(Ts, *case, t_final=5.0) for Ts in (0.01, 0.005, 0.0025))]
    assert worst[0] > 0.0                      # the case does exercise the tolerance
    assert worst[1] <= worst[0] / 4
    assert worst[2] <= max(worst[1], 0.0) / 4 + 1e-12


# ---------------------------------------------------------------------------
# 4. determinism, and a batch is its single runs
# ---------------------------------------------------------------------------
@props(100)
@given(n=st.integers(1, 50), spread=real(0.0, 0.99), seed=st.integers(0, 2 ** 63 - 1), v_c=real(-1.0, 1.0))
def test_sample_and_perturbed_are_reproducible_bit_for_bit(n, spread, seed, v_c):
    a = uv.VehicleParams.sample(n, spread, seed=seed, v_c=v_c)
    b = uv.VehicleParams.sample(n, spread, seed=seed, v_c=v_c)
    for f in ("m", "mu1", "mu2", "alpha", "T_max", "v_c"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a == b and a.n == n
    nom = uv.VehicleParams(v_c=v_c)
    assert nom.perturbed(spread, seed=seed) == nom.perturbed(spread, seed=seed)
    # and within the box
    for f, (lo, hi) in nom.bounds(spread).items():
        assert np.all((lo <= getattr(a, f)) & (getattr(a, f) <= hi))


@props(12)
@given(C=st.sampled_from(uv.CONTROLLERS), seed=st.integers(0, 2 ** 31 - 1), v_c=real(-0.8, 0.8),
       amp=real(0.1, 10.0))
def test_simulate_is_reproducible_bit_for_bit(C, seed, v_c, amp):
    """Same inputs, same arrays; a second run of the *same* controller object too (reset() clears all memory)."""
    nom = uv.VehicleParams()
    truth = uv.VehicleParams(v_c=v_c).perturbed(0.2, seed=seed)
    ctrl = C(nom)
    runs = [uv.simulate(c, truth, uv.square_wave(amp, 4.0), t_final=6.0) for c in (ctrl, ctrl, C(nom))]
    for other in runs[1:]:
        for name in ("t", "p", "v", "thrust", "r"):
            np.testing.assert_array_equal(getattr(other, name), getattr(runs[0], name), err_msg=name)
        assert other.signals.keys() == runs[0].signals.keys()
        for name in runs[0].signals:
            np.testing.assert_array_equal(other.signals[name], runs[0].signals[name], err_msg=name)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
@props(6)
@given(n=st.integers(2, 4), seed=st.integers(0, 2 ** 31 - 1), v_c=real(-0.8, 0.8), amp=real(0.1, 10.0))
def test_batch_equals_its_single_runs(C, n, seed, v_c, amp):
    """rtol 1e-12, and atol 1e-12 (m, m/s, N): a sum may round differently in the vectorized path near 0.

    ``substeps`` is fixed: the automatic choice follows the fastest vehicle, so a batch
    may integrate a slow vehicle with more RK4 steps than its single run would.
    """
    nom = uv.VehicleParams()
    batch = uv.VehicleParams.sample(n, 0.2, seed=seed, v_c=v_c)
    ref = uv.square_wave(amp, 4.0)
    rb = uv.simulate(C(nom), batch, ref, t_final=6.0, substeps=2)
    for i in range(n):
        rs = uv.simulate(C(nom), batch[i], ref, t_final=6.0, substeps=2)
        for name in ("p", "v", "thrust"):
            np.testing.assert_allclose(getattr(rb, name)[i], getattr(rs, name), rtol=1e-12, atol=1e-12, err_msg=name)
        for name, arr in rs.signals.items():
            np.testing.assert_allclose(rb.signals[name][i], arr, rtol=1e-12, atol=1e-12, err_msg=name)
