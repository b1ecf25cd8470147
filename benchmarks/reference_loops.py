"""The six closed loops of uuvlib written as python-control ``nlsys`` systems.

These are the *baseline* for ``benchmarks/run.py``: the same plant, the same
believed model and gains as a uuvlib controller, but in continuous time and
integrated by ``control.input_output_response`` (``scipy.integrate.solve_ivp``).
They are benchmark fixtures, not library code.

Continuous-time versions of the discrete controllers:

* plant (all loops): ``p' = v + v_c``,
  ``v' = (alpha sat(T) - mu1 v|v| - mu2 v|v|^3) / m`` with the *true* parameters;
* PID: integrator state ``I``, ``I' = e + (T_unsat - T)/k_i`` (back-calculation
  at the same rate as uuvlib's ``I += Ts/k_i (T_unsat - T)`` per sample),
  ``T = sat(-k_p e - k_i I - k_d v)``;
* Backstepping, feedback linearization, sliding mode: static laws (no state);
* LQR: ``x_I' = e + (T_unsat - T)/K_1``, ``T = sat(-K x)``;
* MRAC: states ``x_I``, ``x_ref`` (3), ``Theta_hat`` (3);
  ``x_ref' = A_ref x_ref + B_ref r + L_nu (x - x_ref) + B (T - T_unsat)`` (hedge),
  ``Theta_hat' = Proj(Theta_hat, Gamma Phi mu e^T P_nu^-1 B)`` with the
  "derived" projection of eq. (12) (which keeps ``|Theta_i| <= Theta_max_i``
  in continuous time, so no clipping is needed), ``e = x - x_ref``.

Three constructions are offered:

* :func:`sampled_loop` -- the *same* sampled-data loop as ``uuvlib.simulate``
  as one discrete-time ``nlsys`` (``dt = Ts``): each step applies the
  discrete controller of uuvlib (trapezoidal integrators, back-calculation,
  MRAC's first-order-hold reference model, Euler + clip for ``Theta_hat``) and
  one classical RK4 step of the plant with the thrust held.  It reproduces
  uuvlib's samples to rounding error, so it is the like-for-like baseline;
* :func:`closed_loop` -- one continuous-time closed-loop ``nlsys`` (continuous
  versions of the controllers, below), integrated by ``solve_ivp``: a
  *different*, continuous-time loop, and the fastest way to get a closed-loop
  response out of python-control;
* :func:`interconnected_loop` -- the continuous plant ``nlsys`` and controller
  ``nlsys`` joined by ``control.interconnect`` (the idiomatic block-diagram way).

Both take a uuvlib controller instance only to read its believed model and
gains (and, for MRAC, its design matrices); the laws themselves are written
out here with ``math`` on floats.
"""

from __future__ import annotations


import control as ct
import numpy as np

import uuvlib as uv
from uuvlib._jit import on_arrays
from uuvlib.plant import f as _plant_f

plant_f = on_arrays(_plant_f)     # the plain-Python plant: the baseline pays no call into compiled code

__all__ = ["sampled_loop", "closed_loop", "interconnected_loop", "run", "run_sampled", "PLANT_STATES"]

PLANT_STATES = ("p", "v")


def _sat(u, lim):
    return lim if u > lim else (-lim if u < -lim else u)


# ---------------------------------------------------------------------------
# controller pieces: (state names, law(xc, r, p, v) -> (T, xc_dot))
# ---------------------------------------------------------------------------
def _pid(c):
    kp, ki, kd, Tm = c.kp, c.ki, c.kd, c.model.T_max
    if c.sigma is not None or c.antiwindup != "back-calculation":
        raise NotImplementedError("reference PID loop: sigma=None, antiwindup='back-calculation' only")

    def law(xc, r, p, v):
        e = p - r
        Tu = -kp * e - ki * xc[0] - kd * v
        T = _sat(Tu, Tm)
        # I' = e + (T_unsat - T)/k_i
        return T, [e + ((Tu - T) / ki if ki > 0 else 0.0)]

    return ("I",), law


def _backstepping(c):
    mdl = c.model
    m, mu1, mu2, alpha, vc, Tm = mdl.m, mdl.mu1, mdl.mu2, mdl.alpha, mdl.v_c, mdl.T_max
    k1, k2 = c.k1, c.k2

    def law(xc, r, p, v):
        e = p - r
        zeta = -vc - k1 * e
        zeta_dot = -k1 * (v + vc)
        av = abs(v)
        Tu = (m * (-e + zeta_dot - k2 * (v - zeta)) + mu1 * v * av + mu2 * v * av ** 3) / alpha
        return _sat(Tu, Tm), []

    return (), law


def _feedback_linearization(c):
    mdl = c.model
    m, mu1, mu2, alpha, vc, Tm = mdl.m, mdl.mu1, mdl.mu2, mdl.alpha, mdl.v_c, mdl.T_max
    k1, k2 = c.k1, c.k2

    def law(xc, r, p, v):
        nu = -k1 * (p - r) - k2 * (v + vc)
        av = abs(v)
        Tu = (mu1 * v * av + mu2 * v * av ** 3 + m * nu) / alpha
        return _sat(Tu, Tm), []

    return (), law


def _sliding_mode(c):
    vc, Tm = c.model.v_c, c.model.T_max
    k_s, beta0, eps = c.k_s, c.beta0, c.eps
    mu1, mu2, m_max, a_min, vcm = c.mu1_max, c.mu2_max, c.m_max, c.alpha_min, c.v_c_max

    def law(xc, r, p, v):
        s = v + vc + k_s * (p - r)
        av = abs(v)
        rho = (mu1 * av * av + mu2 * av ** 4 + k_s * m_max * (av + vcm)) / a_min
        Tu = -(rho + beta0) * _sat(s / eps, 1.0)
        return _sat(Tu, Tm), []

    return (), law


def _lqr(c):
    k1, k2, k3 = (float(k) for k in c.K)
    Tm = c.model.T_max
    if c.antiwindup != "back-calculation":
        raise NotImplementedError("reference LQR loop: antiwindup='back-calculation' only")

    def law(xc, r, p, v):
        Tu = -(k1 * xc[0] + k2 * p + k3 * v)
        T = _sat(Tu, Tm)
        # x_I' = e + (T_unsat - T)/K_1
        return T, [(p - r) + (Tu - T) / k1]

    return ("x_I",), law


def _mrac(c):
    if c.antiwindup != "back-calculation" or c.e0 != 0.0:
        raise NotImplementedError("reference MRAC loop: antiwindup='back-calculation', e0=0 only")
    d = c.design
    k1, k2, k3 = (float(k) for k in d.K)
    Aref = [[float(a) for a in row] for row in d.A_ref]
    L = [[float(a) for a in row] for row in d.L_nu]
    PinvB = [float(a) for a in np.linalg.solve(d.P_nu, d.B).ravel()]
    G = [[float(a) for a in row] for row in c.Gamma]
    tmax = [float(a) for a in c.theta_max]
    eps, b, Tm, hedge = c.eps, float(d.b), c.model.T_max, c.hedge
    Bref = (-1.0, 0.0, 0.0)

    def law(xc, r, p, v):
        xI = xc[0]
        xr = xc[1:4]
        th = xc[4:7]
        x = (xI, p, v)
        u_lqr = -(k1 * xI + k2 * p + k3 * v)
        av = abs(v)
        Phi = (u_lqr, v * av, v * av ** 3)
        Tu = u_lqr - (th[0] * Phi[0] + th[1] * Phi[1] + th[2] * Phi[2])
        T = _sat(Tu, Tm)
        dT = (T - Tu) if hedge else 0.0
        e = [x[i] - xr[i] for i in range(3)]
        # x_ref' = A_ref x_ref + B_ref r + L_nu e + B (T - T_unsat)
        xr_dot = [sum(Aref[i][j] * xr[j] + L[i][j] * e[j] for j in range(3)) + Bref[i] * r for i in range(3)]
        xr_dot[2] += b * dT
        # Theta_hat' = Proj(Theta_hat, Gamma Phi (e^T P^-1 B))          (10)
        s = e[0] * PinvB[0] + e[1] * PinvB[1] + e[2] * PinvB[2]
        th_dot = []
        for i in range(3):
            y = s * (G[i][0] * Phi[0] + G[i][1] * Phi[1] + G[i][2] * Phi[2])
            tm2 = tmax[i] * tmax[i]
            f = ((1.0 + eps) * th[i] * th[i] - tm2) / (eps * tm2)
            th_dot.append((1.0 - f) * y if (f > 0.0 and y * th[i] > 0.0) else y)
        # x_I' = e + (T_unsat - T)/K_1
        xI_dot = (p - r) + (Tu - T) / k1
        return T, [xI_dot] + xr_dot + th_dot

    names = ("x_I", "xr_I", "xr_p", "xr_v", "th_u", "th_1", "th_2")
    return names, law


_LAWS = {uv.PID: _pid, uv.Backstepping: _backstepping, uv.FeedbackLinearization: _feedback_linearization,
         uv.SlidingMode: _sliding_mode, uv.LQR: _lqr, uv.MRAC: _mrac}


def _law(ctrl):
    try:
        return _LAWS[type(ctrl)](ctrl)
    except KeyError:
        raise TypeError(f"no reference loop for {type(ctrl).__name__}") from None


def _plant_rhs(truth):
    m, mu1, mu2, alpha, vc, Tm = (float(truth.m), float(truth.mu1), float(truth.mu2), float(truth.alpha),
                                  float(truth.v_c), float(truth.T_max))

    def f(p, v, T):
        # the plant of uuvlib, written once (uuvlib.plant.f), with the thrust saturated
        return plant_f(p, v, _sat(T, Tm), m, mu1, mu2, alpha, vc)

    return f


def closed_loop(ctrl, truth) -> ct.NonlinearIOSystem:
    """One closed-loop ``nlsys``: input ``r``, states ``(p, v, controller states)``, outputs ``(p, v, T)``."""
    names, law = _law(ctrl)
    plant = _plant_rhs(truth)

    def updfcn(t, x, u, params):
        p, v = x[0], x[1]
        T, xc_dot = law(x[2:], u[0], p, v)
        pd, vd = plant(p, v, T)
        return [pd, vd] + xc_dot

    def outfcn(t, x, u, params):
        T, _ = law(x[2:], u[0], x[0], x[1])
        return [x[0], x[1], T]

    return ct.nlsys(updfcn, outfcn, states=list(PLANT_STATES) + list(names), inputs=["r"],
                    outputs=["p", "v", "T"], name=f"loop_{type(ctrl).__name__}")


def interconnected_loop(ctrl, truth) -> ct.InterconnectedSystem:
    """Plant ``nlsys`` (input T) and controller ``nlsys`` (inputs r, p, v) joined by ``interconnect``."""
    names, law = _law(ctrl)
    plant_f = _plant_rhs(truth)

    plant = ct.nlsys(lambda t, x, u, params: list(plant_f(x[0], x[1], u[0])),
                     lambda t, x, u, params: [x[0], x[1]],
                     states=list(PLANT_STATES), inputs=["T"], outputs=["p", "v"], name="plant")
    if names:
        controller = ct.nlsys(lambda t, x, u, params: law(x, u[0], u[1], u[2])[1],
                              lambda t, x, u, params: [law(x, u[0], u[1], u[2])[0]],
                              states=list(names), inputs=["r", "p", "v"], outputs=["T"], name="controller")
    else:
        controller = ct.nlsys(None, lambda t, x, u, params: [law((), u[0], u[1], u[2])[0]],
                              inputs=["r", "p", "v"], outputs=["T"], name="controller")
    return ct.interconnect([plant, controller], inplist=["r"], outlist=["p", "v", "T"],
                           name=f"interconnect_{type(ctrl).__name__}")


def run(sys, t, reference=1.0, **solve_ivp_kwargs):
    """``control.input_output_response`` of ``sys`` with ``t_eval = t``.

    Every loop starts from rest with zero controller states (MRAC: ``x_ref(0) = x(0) = 0``,
    ``Theta_hat(0) = 0``, as uuvlib).  Returns the ``TimeResponseData``;
    ``.outputs`` is ``(3, len(t))`` = (p, v, T).
    """
    x0 = np.zeros(sys.nstates)
    return ct.input_output_response(sys, t, reference, x0, evaluation_times=t,
                                    solve_ivp_kwargs=solve_ivp_kwargs or None)


# ---------------------------------------------------------------------------
# the sampled-data loop of uuvlib.simulate as a discrete-time nlsys
# ---------------------------------------------------------------------------
def _pid_step(c):
    kp, ki, kd, Tm, Ts = c.kp, c.ki, c.kd, c.model.T_max, c.Ts
    if c.sigma is not None or c.antiwindup != "back-calculation":
        raise NotImplementedError("reference PID loop: sigma=None, antiwindup='back-calculation' only")

    def step(xc, r, p, v):
        I, e_prev = xc[0], xc[1]
        e = p - r
        # trapezoidal integral, then back-calculation
        I = I + Ts / 2.0 * (e + e_prev)
        Tu = -kp * e - ki * I - kd * v
        T = _sat(Tu, Tm)
        if ki > 0:
            I = I + Ts / ki * (Tu - T)
        return T, [I, e]

    return ("I", "e_prev"), step


def _static_step(make_law):
    def build(c):
        _, law = make_law(c)
        return (), law
    return build


def _lqr_step(c):
    k1, k2, k3 = (float(k) for k in c.K)
    Tm, Ts = c.model.T_max, c.Ts
    if c.antiwindup != "back-calculation":
        raise NotImplementedError("reference LQR loop: antiwindup='back-calculation' only")

    def step(xc, r, p, v):
        xI, e_prev = xc[0], xc[1]
        e = p - r
        xI = xI + Ts / 2.0 * (e + e_prev)
        Tu = -(k1 * xI + k2 * p + k3 * v)
        T = _sat(Tu, Tm)
        xI = xI + Ts / k1 * (Tu - T)
        return T, [xI, e]

    return ("x_I", "e_prev"), step


def _mrac_step(c):
    if c.antiwindup != "back-calculation" or c.e0 != 0.0:
        raise NotImplementedError("reference MRAC loop: antiwindup='back-calculation', e0=0 only")
    from uuvlib.mrac import _reference_model_steps

    d = c.design
    K = np.asarray(d.K, dtype=float)
    PinvB = np.linalg.solve(d.P_nu, d.B).ravel()
    G, tmax, eps, Tm, Ts, hedge = c.Gamma, c.theta_max, c.eps, c.model.T_max, c.Ts, c.hedge
    # normalized gradient: divide by 1 + c_n Phi^T Gamma Phi, c_n = normalize Ts kappa; sigma-modification
    c_n, sigma_mod = c.normalize * Ts * c.kappa, c.sigma_mod
    # z_k = Phi z_{k-1} + (G1 - G2) w_{k-1} + G2 w_k + G1_dT dT_{k-1},  w = (y_c, x_I, p, v)
    Phi, G1, G2 = _reference_model_steps(c.b, tuple(c.Q.ravel().tolist()), c.R, c.nu, Ts)
    Gw0, Gw1, GdT = (G1 - G2)[:, :4], G2[:, :4], G1[:, 4]

    def step(xc, r, p, v):
        xI, e_prev, started = xc[0], xc[1], xc[2]
        xr, th, carry = xc[3:6], xc[6:9], xc[9:12]
        e_pos = p - r
        xI = xI + Ts / 2.0 * (e_pos + e_prev)
        x = np.array([xI, p, v])
        w = np.array([r, xI, p, v])
        xr = x if started == 0.0 else carry + Gw1 @ w
        u_lqr = -K @ x
        Phi_x = np.array([u_lqr, v * abs(v), v * abs(v) ** 3])
        Tu = u_lqr - th @ Phi_x
        T = _sat(Tu, Tm)
        e = x - xr
        y = (G @ Phi_x) * (e @ PinvB) / (1.0 + c_n * Phi_x @ G @ Phi_x) - sigma_mod * th
        # Proj, equations (11)-(12) ("derived"), Euler step, clip
        f = ((1.0 + eps) * th * th - tmax * tmax) / (eps * tmax * tmax)
        y = np.where((f > 0.0) & (y * th > 0.0), (1.0 - f) * y, y)
        th = np.clip(th + Ts * y, -tmax, tmax)
        xI = xI + Ts / K[0] * (Tu - T)
        dT = (T - Tu) if hedge else 0.0
        carry = Phi @ xr + Gw0 @ np.array([r, xI, p, v]) + GdT * dT
        return T, [xI, e_pos, 1.0, *xr, *th, *carry]

    names = ("x_I", "e_prev", "started") + tuple(f"xr_{i}" for i in range(3)) + tuple(
        f"th_{i}" for i in range(3)) + tuple(f"carry_{i}" for i in range(3))
    return names, step


_STEPS = {uv.PID: _pid_step, uv.Backstepping: _static_step(_backstepping),
          uv.FeedbackLinearization: _static_step(_feedback_linearization),
          uv.SlidingMode: _static_step(_sliding_mode), uv.LQR: _lqr_step, uv.MRAC: _mrac_step}


def _rk4_plant(truth, h, substeps):
    """``substeps`` classical RK4 steps of :func:`_plant_rhs` with the thrust held."""
    rhs = _plant_rhs(truth)

    def step(p, v, T):
        for _ in range(substeps):
            _, k1 = rhs(p, v, T)
            v2 = v + h / 2.0 * k1
            _, k2 = rhs(p, v2, T)
            v3 = v + h / 2.0 * k2
            _, k3 = rhs(p, v3, T)
            v4 = v + h * k3
            _, k4 = rhs(p, v4, T)
            # p' = v + v_c does not depend on p: its stages are the v stages plus v_c
            p = p + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4) + h * float(truth.v_c)
            v = v + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return p, v

    return step


def sampled_loop(ctrl, truth, substeps=1) -> ct.NonlinearIOSystem:
    """The sampled-data loop of ``uuvlib.simulate`` as one discrete-time ``nlsys`` (``dt = ctrl.Ts``).

    States ``(p, v, controller memory)``, input ``r``, outputs ``(p, v, T)``;
    ``substeps`` RK4 steps of the plant per sample (uuvlib's default for the
    benchmark vehicle is 1).
    """
    try:
        names, law = _STEPS[type(ctrl)](ctrl)
    except KeyError:
        raise TypeError(f"no reference loop for {type(ctrl).__name__}") from None
    plant = _rk4_plant(truth, ctrl.Ts / substeps, substeps)
    Tm = float(truth.T_max)

    def updfcn(t, x, u, params):
        T, xc = law(x[2:], u[0], x[0], x[1])
        p, v = plant(x[0], x[1], T)
        return [p, v] + list(xc)

    def outfcn(t, x, u, params):
        T, _ = law(x[2:], u[0], x[0], x[1])
        return [x[0], x[1], _sat(T, Tm)]

    return ct.nlsys(updfcn, outfcn, states=list(PLANT_STATES) + list(names), inputs=["r"],
                    outputs=["p", "v", "T"], dt=ctrl.Ts, name=f"sampled_{type(ctrl).__name__}")


def run_sampled(sys, t, reference=1.0):
    """``control.input_output_response`` of a discrete-time :func:`sampled_loop` from rest."""
    return ct.input_output_response(sys, t, reference, np.zeros(sys.nstates))
