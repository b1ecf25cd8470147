"""Analysis of the sampled adaptive law of :class:`uuvlib.MRAC` (chapter 6, ERRATA E18).

The adaptive law (10) is updated by forward Euler once per sample.  With the notes'
observer gain ``L_nu ~ 1000 I`` the observer error settles within a fraction of a sample,
so the error read at sample k is the quasi-static response to the model error held over
the previous sample,

    e_k ~ -(L_nu - A_ref)^-1 B Lambda dTheta_{k-1}^T Phi,

and ``g_k = e_k^T P_nu^-1 B ~ -kappa Lambda dTheta_{k-1}^T Phi`` with
``kappa = |(P_nu^-1 B)^T (L_nu - A_ref)^-1 B|``.  The Euler step is therefore

    dTheta_{k+1} = dTheta_k - a (Gamma Phi Phi^T / Phi^T Gamma Phi) dTheta_{k-1},
    a = Lambda Ts kappa Phi^T Gamma Phi / (1 + c Ts kappa Phi^T Gamma Phi)

(``c`` = ``MRAC.normalize``).  Along ``Gamma Phi`` this is ``z^2 - z + a = 0``: stable iff
``a < 1`` (complex roots of modulus ``sqrt(a)`` for ``a > 1/4``), monotone iff ``a <= 1/4``.
The one-sample delay is why the limit is 1 and not the 2 of a delay-free gradient step.

For a Gamma slider: ``run_step_ratio(result).max()`` of the run on screen against
``STEP_LIMIT`` says whether that run crossed the limit, and ``gamma_scale_limit(ctrl, Phi, Lam)``
gives the factor on Gamma at which it would (``inf`` with the default normalization).
"""

from __future__ import annotations

import numpy as np

#: The sampled adaptive loop is stable iff the step ratio ``a`` is below this (chapter 6).
STEP_LIMIT = 1.0
#: ... and does not oscillate from sample to sample iff ``a`` is at most this.
MONOTONE_LIMIT = 0.25


def kappa(ctrl):
    """``kappa = |(P_nu^-1 B)^T (L_nu - A_ref)^-1 B|`` of an MRAC controller (its design)."""
    d = ctrl.design
    B = d.B.ravel()
    w = np.linalg.solve(d.P_nu, B)
    return float(abs(w @ np.linalg.solve(d.L_nu - d.A_ref, B)))


def regressor(ctrl, integrator, p, v):
    """``Phi = (u_lqr, v|v|, v|v|^3)`` with ``u_lqr = -K (x_I, p, v)``; last axis of length 3."""
    integrator, p, v = (np.asarray(a, dtype=float) for a in (integrator, p, v))
    k1, k2, k3 = ctrl.K
    u_lqr = -(k1 * integrator + k2 * p + k3 * v)
    f1 = v * np.abs(v)
    return np.stack(np.broadcast_arrays(u_lqr, f1, f1 * v * v), axis=-1)


def step_ratio(ctrl, Phi, Lam=1.0, normalize=None):
    """The per-sample gain ``a`` of the Euler-updated adaptive law for the regressor ``Phi``.

    ``a = Lambda s / (1 + c s)``, ``s = Ts kappa Phi^T Gamma Phi``, ``c = normalize``
    (default: the controller's ``normalize``, 0 if it has none).  The discrete adaptive
    loop is stable iff ``a < STEP_LIMIT = 1``.  ``Lambda`` is the true
    ``(alpha/m)/b``; while the thrust saturates with hedging on, the reference model moves
    instead of the plant and the loop sees ``Lambda = 1``.

    Parameters
    ----------
    ctrl : MRAC
    Phi : array_like, last axis of length 3
    Lam : float or array_like broadcasting against ``Phi[..., 0]``
    normalize : float >= 0, optional
    """
    Phi = np.asarray(Phi, dtype=float)
    if Phi.shape[-1:] != (3,):
        raise ValueError(f"Phi must have a last axis of length 3; got shape {Phi.shape}")
    c = float(getattr(ctrl, "normalize", 0.0) if normalize is None else normalize)
    if not c >= 0.0:
        raise ValueError(f"normalize must be >= 0; got {normalize!r}")
    s = ctrl.Ts * kappa(ctrl) * np.einsum("...i,ij,...j->...", Phi, ctrl.Gamma, Phi)
    return np.asarray(Lam, dtype=float) * s / (1.0 + c * s)


def loop_poles(a):
    """Roots of ``z^2 - z + a`` (the sampled adaptive loop along ``Gamma Phi``), shape (..., 2)."""
    a = np.asarray(a, dtype=complex)
    root = np.sqrt(1.0 - 4.0 * a)
    return np.stack([(1.0 + root) / 2.0, (1.0 - root) / 2.0], axis=-1)


def run_step_ratio(res):
    """``a`` at every recorded sample of an MRAC run (``Lambda`` of the true vehicle).

    ``Phi`` is rebuilt from the recorded measured state and integrator (after anti-windup,
    so during saturation ``u_lqr`` is off by ``Ts (T_unsat - T)``, 1 % of the excess).
    Shape of ``res.p``.
    """
    ctrl = res.controller
    p = getattr(res, "p_meas", res.p)
    v = getattr(res, "v_meas", res.v)
    Phi = regressor(ctrl, res.signals["integrator"], p, v)
    lam = np.asarray(res.plant.b / ctrl.b, dtype=float)
    if lam.ndim == 1:
        lam = lam[:, None]
    return step_ratio(ctrl, Phi, lam)


def gamma_scale_limit(ctrl, Phi, Lam=1.0):
    """Largest factor ``g`` such that ``g * Gamma`` keeps ``a < 1`` for every row of ``Phi``.

    ``inf`` when normalization alone keeps ``a < 1`` (``Lambda < normalize``).
    """
    c = float(getattr(ctrl, "normalize", 0.0))
    s = np.max(np.atleast_1d(step_ratio(ctrl, Phi, 1.0, normalize=0.0)))
    lam = float(np.max(Lam))
    # a(g) = lam g s / (1 + c g s) < 1  <=>  g s (lam - c) < 1
    if lam <= c or s == 0.0:
        return float("inf")
    return float(1.0 / (s * (lam - c)))


def one_sample_changes(res):
    """Largest one-sample change of each ``Theta_hat_i`` in units of ``Theta_max_i``: shape (..., 3)."""
    th = np.asarray(res.signals["theta_hat"], dtype=float)
    return np.max(np.abs(np.diff(th, axis=-2)), axis=-2) / res.controller.theta_max


def normalized_distance(ctrl, truth, theta_hat):
    """``||(Theta_hat - Theta*) / Theta_max||`` along the last axis."""
    star = ctrl.ideal_theta(truth)
    th = np.asarray(theta_hat, dtype=float)
    if th.ndim == 3:
        star = star[:, None, :]
    return np.linalg.norm((th - star) / ctrl.theta_max, axis=-1)


def design_response(ctrl, t, r):
    """``p`` of the designed closed loop ``x' = A_ref x + B_ref y_c`` (zero-order hold on ``r``), shape of ``t``."""
    from scipy.linalg import expm

    t = np.asarray(t, dtype=float)
    r = np.broadcast_to(np.asarray(r, dtype=float), t.shape)
    h = float(t[1] - t[0])
    M = np.zeros((4, 4))
    M[:3, :3] = ctrl.design.A_ref * h
    M[:3, 3] = np.array([-1.0, 0.0, 0.0]) * h
    E = expm(M)
    Phi, G = E[:3, :3], E[:3, 3]
    x = np.zeros(3)
    out = np.empty(t.shape)
    for k in range(t.size):
        out[k] = x[1]
        x = Phi @ x + G * r[k]
    return out


def tracking_scores(res, p_design, tail):
    """``(max |p - p_design|, rms dT/dt)`` over the last ``tail`` seconds (per vehicle for a batch)."""
    late = res.t >= res.t[-1] - tail
    dev = np.max(np.abs(res.p - p_design)[..., late], axis=-1)
    dTdt = np.diff(res.thrust, axis=-1) / (res.t[1] - res.t[0])
    rms = np.sqrt(np.mean(dTdt[..., late[1:]] ** 2, axis=-1))
    return dev, rms


def scalar_mrac(a, b, a_m, b_m, gamma, ell=0.0, reference=1.0, t_final=40.0, dt=1e-3):
    """The classic first MRAC example, with an optional observer gain (chapter 6 warm-up).

    Plant ``x' = a x + b u`` (``a`` unknown, sign of ``b`` known), reference model
    ``x_m' = a_m x_m + b_m r + ell (x - x_m)`` (``ell = 0``: standard MRAC), control
    ``u = k_x x + k_r r``, error ``e = x - x_m``, adaptive law
    ``k_x' = -gamma x e sgn(b)``, ``k_r' = -gamma r e sgn(b)``.  The ideal gains
    ``k_x* = (a_m - a)/b``, ``k_r* = b_m/b`` make the plant the reference model.
    Integrated with forward Euler at ``dt`` (small against every time constant used).

    Returns a dict of arrays ``t, x, x_m, e, u, k_x, k_r`` and the floats ``k_x_star``, ``k_r_star``.
    """
    for name, val in (("b", b), ("dt", dt), ("t_final", t_final)):
        if not (np.isfinite(val) and val != 0.0):
            raise ValueError(f"{name} must be a nonzero finite number; got {val!r}")
    if not a_m < 0.0:
        raise ValueError(f"a_m must be < 0 (a stable reference model); got {a_m!r}")
    if not (gamma >= 0.0 and ell >= 0.0):
        raise ValueError(f"gamma and ell must be >= 0; got {gamma!r}, {ell!r}")
    n = int(round(t_final / dt))
    t = np.arange(n + 1) * dt
    r = np.array([reference(tk) for tk in t]) if callable(reference) else np.full(t.shape, float(reference))
    out = {k: np.empty(n + 1) for k in ("x", "x_m", "e", "u", "k_x", "k_r")}
    x = x_m = k_x = k_r = 0.0
    sb = np.sign(b)
    for k in range(n + 1):
        e = x - x_m
        u = k_x * x + k_r * r[k]
        for key, val in (("x", x), ("x_m", x_m), ("e", e), ("u", u), ("k_x", k_x), ("k_r", k_r)):
            out[key][k] = val
        dx = a * x + b * u
        dxm = a_m * x_m + b_m * r[k] + ell * e
        dkx = -gamma * x * e * sb
        dkr = -gamma * r[k] * e * sb
        x, x_m, k_x, k_r = x + dt * dx, x_m + dt * dxm, k_x + dt * dkx, k_r + dt * dkr
    out["t"] = t
    out["r"] = r
    out["k_x_star"] = (a_m - a) / b
    out["k_r_star"] = b_m / b
    return out
