"""The controllers of the notes, sections 2-6, behind one interface.

Every controller is built from what it *believes* about the vehicle (a scalar
:class:`~uuvlib.VehicleParams`, including the current ``model.v_c`` it
believes) and the sample period ``Ts``.  Then

>>> ctrl.reset()
>>> T = ctrl.update((p, v), r)

``p`` and ``v`` are floats, or arrays of shape ``(n,)`` for a batch of
vehicles; the returned thrust is saturated to ``+-model.T_max``.  The laws are
written with arithmetic operators only, so one code path serves floats (fast,
for a live slider) and arrays (vectorized, for a Monte Carlo run).

Sign conventions: ``e = p - r`` (section 1, ``e = p - p_r``), and
``p_r' = p_r'' = 0`` as the notes assume.
"""

from __future__ import annotations

import math

import numpy as np

from . import _validate as V
from .params import VehicleParams

ANTIWINDUP = ("back-calculation", "notes", "none")


def sat(u, limit):
    """Saturate ``u`` to ``[-limit, limit]`` (floats stay floats)."""
    if isinstance(u, float):
        return limit if u > limit else (-limit if u < -limit else u)
    # two ufuncs: several times cheaper per call than np.clip on the arrays of a batch
    return np.minimum(np.maximum(u, -limit), limit)


def _abs(x):
    return math.fabs(x) if isinstance(x, float) else np.abs(x)


class Controller:
    """Base class: ``reset()``, ``update(x, r) -> T``, ``replace(**gains)``.

    Subclasses define ``name``, ``gain_names`` and ``internals`` (the names of
    the internal signals that :func:`uuvlib.simulate` records, e.g. the
    integrator state).
    """

    name = "controller"
    gain_names: tuple = ()
    internals: tuple = ()

    def __init__(self, model: VehicleParams, Ts: float):
        if not isinstance(model, VehicleParams):
            raise TypeError(f"model must be a uuvlib.VehicleParams (what the controller believes); "
                            f"got {type(model).__name__}")
        if model.is_batch:
            raise ValueError(f"model must be a single vehicle (scalar VehicleParams); got a batch of n={model.n}. "
                             "Pass the batch as the plant to simulate() instead.")
        self.model = model
        self.Ts = V.positive("Ts", Ts, "s")
        self.signals = {}

    # the gains as a dict, and a copy with some changed (for sliders)
    @property
    def gains(self) -> dict:
        return {k: getattr(self, k) for k in self.gain_names}

    def replace(self, **changes) -> "Controller":
        """A new controller of the same kind with some gains (or ``model``, ``Ts``) changed."""
        kwargs = dict(self.gains, model=self.model, Ts=self.Ts)
        kwargs.update(self._extra_kwargs())
        unknown = set(changes) - set(kwargs)
        if unknown:
            raise TypeError(f"{type(self).__name__} has no parameter(s) {sorted(unknown)}; "
                            f"it takes {sorted(kwargs)}")
        kwargs.update(changes)
        return type(self)(**kwargs)

    def _extra_kwargs(self) -> dict:
        return {}

    def reset(self):
        """Clear the controller's memory (integrators, filters, estimates)."""
        self.signals = {}

    def update(self, x, r):
        """Thrust (N) for the state ``x = (p, v)`` (m, m/s) and reference ``r`` (m)."""
        raise NotImplementedError

    def __repr__(self):
        g = ", ".join(f"{k}={v!r}" if not isinstance(v, np.ndarray) else f"{k}=array{v.shape}"
                      for k, v in self.gains.items())
        return f"{type(self).__name__}(Ts={self.Ts}, {g})"


def _mismatch(model, truth):
    """``(v_c_believed - v_c, T* true, T* believed)`` at the true station-keeping velocity."""
    v_eq = -np.asarray(truth.v_c, dtype=float)
    return model.v_c - truth.v_c, truth.drag(v_eq) / truth.alpha, model.drag(v_eq) / model.alpha


# ---------------------------------------------------------------------------
# Section 2: PID
# ---------------------------------------------------------------------------
class PID(Controller):
    """PID control of section 2, equation (2), with the notes' discrete-time details.

    ``T = -k_p e - k_i int(e) - k_d v``, with ``e = p - r``; the integral is the
    trapezoidal rule and the thrust is saturated at ``model.T_max``.

    Parameters
    ----------
    model : VehicleParams
        What the controller believes (only ``T_max`` is used).
    Ts : float, s
        Sample period.
    kp : float, N/m, >= 0
    ki : float, N/(m s), >= 0
    kd : float, N s/m, >= 0
    sigma : float or None, s
        ``None`` (default): the derivative term uses the measured velocity
        ``v``, as in the notes' listing.  A number: a dirty derivative of the
        position with bandwidth ``1/sigma``,
        ``d_k = beta d_{k-1} + 2/(2 sigma + Ts) (p_k - p_{k-1})``,
        ``beta = (2 sigma - Ts)/(2 sigma + Ts)``; it estimates ``e' = v + v_c``.
    antiwindup : {"back-calculation", "notes", "none"}
        "back-calculation" (default): after saturation,
        ``I += Ts/k_i (T_unsat - T)``, which moves ``T_unsat`` back toward
        the limit.  "notes": the listing of section 2 verbatim, which
        integrates only while ``|v| < 0.5`` and applies
        ``I += Ts/k_i (T - T_unsat)`` -- a sign that *feeds* windup with
        ``e = p - r`` (see ERRATA.md, E3 and E4).  "none": plain integrator.

    Notes
    -----
    Default gains (kp=40, ki=8, kd=40): linearized at ``v = 0`` the loop is
    ``s^3 + b k_d s^2 + b k_p s + b k_i`` with ``b = alpha/m = 0.08``.  A 1 m
    step asks for 40 N (< T_max), overshoots about 19 % (the PID zero at
    ``-k_i/k_p``) and settles (2 %) in about 14 s; integral action removes the
    error due to a current on all +-20 % corners.  Found by a grid search over
    kp, ki, kd that minimized the 2 % settling time with peak thrust <= T_max.
    """

    name = "PID"
    gain_names = ("kp", "ki", "kd", "sigma", "antiwindup")
    internals = ("integrator", "T_unsat")

    def __init__(self, model, Ts=0.01, kp=40.0, ki=8.0, kd=40.0, sigma=None, antiwindup="back-calculation"):
        super().__init__(model, Ts)
        self.kp = V.nonnegative("kp", kp, "N/m")
        self.ki = V.nonnegative("ki", ki, "N/(m s)")
        self.kd = V.nonnegative("kd", kd, "N s/m")
        self.sigma = None if sigma is None else V.positive("sigma", sigma, "s")
        self.antiwindup = V.choice("antiwindup", antiwindup, ANTIWINDUP)
        if self.sigma is not None:
            # beta = (2 sigma - Ts)/(2 sigma + Ts), section 2 listing
            self._beta = (2.0 * self.sigma - self.Ts) / (2.0 * self.sigma + self.Ts)
            self._gain2 = 2.0 / (2.0 * self.sigma + self.Ts)
        self.reset()

    def reset(self):
        super().reset()
        self.integrator = 0.0   # int(e) dt, m s
        self.error_d1 = 0.0     # e at the previous sample (the notes start it at 0)
        self.p_d1 = None        # p at the previous sample, for the dirty derivative
        self.pdot = 0.0

    def update(self, x, r):
        p, v = x
        Ts = self.Ts
        # e = p - p_r
        error = p - r
        # trapezoidal rule: I_k = I_{k-1} + Ts/2 (e_k + e_{k-1})
        increment = (Ts / 2.0) * (error + self.error_d1)
        if self.antiwindup == "notes":
            # the notes' "crude anti-windup": integrate only while |v| < 0.5 m/s
            increment = increment * (_abs(v) < 0.5)
        self.integrator = self.integrator + increment
        self.error_d1 = error
        if self.sigma is None:
            d = v
        else:
            if self.p_d1 is None:   # start the filter without a derivative kick
                self.p_d1 = p
            # d_k = beta d_{k-1} + 2/(2 sigma + Ts) (p_k - p_{k-1})
            self.pdot = self._beta * self.pdot + self._gain2 * (p - self.p_d1)
            self.p_d1 = p
            d = self.pdot
        # T = -k_p e - k_i int(e) - k_d v        (2)
        T_unsat = -self.kp * error - self.ki * self.integrator - self.kd * d
        T = sat(T_unsat, self.model.T_max)
        if self.ki > 0.0:
            if self.antiwindup == "back-calculation":
                # I += Ts/k_i (T_unsat - T): since T = -k_i I + ..., this pulls T_unsat toward T
                self.integrator = self.integrator + (Ts / self.ki) * (T_unsat - T)
            elif self.antiwindup == "notes":
                # section 2 listing, verbatim: I += Ts/k_i (T - T_unsat)
                self.integrator = self.integrator + (Ts / self.ki) * (T - T_unsat)
        self.signals = {"integrator": self.integrator, "T_unsat": T_unsat}
        return T


# ---------------------------------------------------------------------------
# Section 3: backstepping
# ---------------------------------------------------------------------------
class Backstepping(Controller):
    """Backstepping control of section 3.

    ``zeta = -v_c - k_1 e`` (virtual control for ``v``),
    ``zeta' = -k_1 (v + v_c)``,
    ``T = m/alpha (-e + mu1/m v|v| + mu2/m v|v|^3 + zeta' - k_2 (v - zeta))``,
    all with the *believed* ``m, mu1, mu2, alpha, v_c``.  With the exact model
    ``V_2' = -k_1 e^2 - k_2 (v - zeta)^2``.

    Parameters
    ----------
    model : VehicleParams
    Ts : float, s
    k1 : float, 1/s, > 0
    k2 : float, 1/s, > 0

    Notes
    -----
    Defaults k1 = 1, k2 = 2: a 1 m step asks for ``m/alpha (1 + k_2 k_1) = 37.5 N``
    at t = 0, inside ``T_max``; with the exact model the error dynamics in
    ``(e, v - zeta)`` have the characteristic polynomial
    ``s^2 + (k1 + k2) s + k1 k2 + 1 = s^2 + 3 s + 3`` (poles -1.5 +- 0.87j) and a
    1 m step settles (2 %) in about 2.5 s.
    """

    name = "Backstepping"
    gain_names = ("k1", "k2")
    internals = ("zeta",)

    def __init__(self, model, Ts=0.01, k1=1.0, k2=2.0):
        super().__init__(model, Ts)
        self.k1 = V.positive("k1", k1, "1/s")
        self.k2 = V.positive("k2", k2, "1/s")
        self.reset()

    def update(self, x, r):
        p, v = x
        mdl = self.model
        e = p - r
        # zeta = -v_c - k1 e
        zeta = -mdl.v_c - self.k1 * e
        # zeta' = -k1 e' = -k1 (v + v_c)
        zeta_dot = -self.k1 * (v + mdl.v_c)
        av = _abs(v)
        # T = m/alpha (-e + mu1/m v|v| + mu2/m v|v|^3 + zeta' - k2 (v - zeta))
        T_unsat = (mdl.m * (-e + zeta_dot - self.k2 * (v - zeta))
                   + mdl.mu1 * v * av + mdl.mu2 * v * av * av * av) / mdl.alpha
        self.signals = {"zeta": zeta}
        return sat(T_unsat, mdl.T_max)

    def steady_state_error(self, truth):
        """Predicted ``e = p - r`` at equilibrium on the true vehicle (m).

        At equilibrium ``v = -v_c`` and ``alpha T = drag(v)``; with
        ``D = v_c_believed - v_c`` the law gives
        ``e = -((k1 + k2) D + alpha_b/m_b (T* - T_ff)) / (1 + k1 k2)``, where
        ``T*`` is the true holding thrust and ``T_ff = drag_b(-v_c)/alpha_b``
        the believed one.  Valid while ``|T*| < T_max``.
        """
        D, T_star, T_ff = _mismatch(self.model, truth)
        mdl = self.model
        return -((self.k1 + self.k2) * D + mdl.alpha / mdl.m * (T_star - T_ff)) / (1.0 + self.k1 * self.k2)


# ---------------------------------------------------------------------------
# Section 4: feedback linearization
# ---------------------------------------------------------------------------
class FeedbackLinearization(Controller):
    """Feedback linearizing control of section 4.

    ``x_1 = p - r``, ``x_2 = v + v_c``, ``nu = -k_1 x_1 - k_2 x_2``,
    ``T = m/alpha (mu1/m v|v| + mu2/m v|v|^3 + nu)``, with the believed
    parameters.  With the exact model the error obeys
    ``x_1'' + k_2 x_1' + k_1 x_1 = 0``.

    Parameters
    ----------
    model : VehicleParams
    Ts : float, s
    k1 : float, 1/s^2, > 0   (``omega_n^2``)
    k2 : float, 1/s, > 0     (``2 zeta omega_n``)

    Notes
    -----
    Defaults: omega_n = 1 rad/s, damping 0.9 (k1 = 1, k2 = 1.8): a 1 m step asks
    for ``m/alpha k_1 = 12.5 N``; settling (2 %) in about 4.7 s.
    Use :meth:`from_natural_frequency` to set ``omega_n`` and the damping ratio.
    """

    name = "Feedback linearization"
    gain_names = ("k1", "k2")
    internals = ("nu",)

    def __init__(self, model, Ts=0.01, k1=1.0, k2=1.8):
        super().__init__(model, Ts)
        self.k1 = V.positive("k1", k1, "1/s^2")
        self.k2 = V.positive("k2", k2, "1/s")
        self.reset()

    @classmethod
    def from_natural_frequency(cls, model, Ts=0.01, omega_n=1.0, damping=0.9):
        """``k_1 = omega_n^2``, ``k_2 = 2 zeta omega_n`` (section 4)."""
        omega_n = V.positive("omega_n", omega_n, "rad/s")
        damping = V.positive("damping", damping)
        return cls(model, Ts, k1=omega_n ** 2, k2=2.0 * damping * omega_n)

    def update(self, x, r):
        p, v = x
        mdl = self.model
        # x1 = p - p_r,  x2 = v + v_c
        x1 = p - r
        x2 = v + mdl.v_c
        # nu = -k1 x1 - k2 x2
        nu = -self.k1 * x1 - self.k2 * x2
        av = _abs(v)
        # T = m/alpha (mu1/m v|v| + mu2/m v|v|^3 + nu)
        T_unsat = (mdl.mu1 * v * av + mdl.mu2 * v * av * av * av + mdl.m * nu) / mdl.alpha
        self.signals = {"nu": nu}
        return sat(T_unsat, mdl.T_max)

    def steady_state_error(self, truth):
        """Predicted equilibrium error (m): ``e = -(k2 D + alpha_b/m_b (T* - T_ff)) / k1``.

        Same notation as :meth:`Backstepping.steady_state_error`.
        """
        D, T_star, T_ff = _mismatch(self.model, truth)
        mdl = self.model
        return -(self.k2 * D + mdl.alpha / mdl.m * (T_star - T_ff)) / self.k1


# ---------------------------------------------------------------------------
# Section 5: sliding mode
# ---------------------------------------------------------------------------
class SlidingMode(Controller):
    """Sliding mode control of section 5, with the boundary layer.

    ``s = v + v_c + k_s e``,
    ``rho(x) = 1/alpha_min (mu1_max v^2 + mu2_max v^4 + k_s m_max (|v| + v_c_max))``,
    ``T = -(rho(x) + beta_0) sat(s/eps)``.

    The bounds come from the believed parameters and the relative
    uncertainty ``spread``: ``alpha_min = (1-spread) alpha``,
    ``m_max = (1+spread) m``, ``mu_i,max = (1+spread) mu_i``.

    Parameters
    ----------
    model : VehicleParams
    Ts : float, s
    k_s : float, 1/s, > 0
        Slope of the sliding surface; on ``s = 0``, ``e' = -k_s e``.
    beta0 : float, N, > 0
        Extra gain; outside the layer ``|s|' <= -alpha_min/m_max beta0``.
    eps : float, m/s, > 0
        Boundary-layer width; ultimate bound ``|e| <= eps/k_s`` when the
        believed current is right.
    spread : float in [0, 1)
        Parameter uncertainty the bounds cover (0.2: the notes' +-20 %).
    v_c_max : float, m/s, >= 0
        Bound on the magnitude of the *true* current, ``|v_c| <= v_c_max``:
        ``s'`` contains ``k_s (v + v_c)`` with the true ``v_c``, whatever the
        controller believes.  0.5 m/s covers section 9's current.
    rho : {"derived", "notes"}
        "derived" (default) uses ``mu_i,max``; "notes" uses the nominal
        ``mu_i`` as printed in section 5, which does not bound the drag of a
        heavier-drag vehicle (ERRATA.md, E7).

    Notes
    -----
    Defaults k_s = 1, beta0 = 5, eps = 0.05: at Ts = 0.01 the discrete
    boundary layer is stable while ``b (rho + beta0)/eps Ts < 2``; the layer
    gives ``|e| <= 0.05 m`` in the worst case and zero error when the current is
    known and there is none.
    """

    name = "Sliding mode"
    gain_names = ("k_s", "beta0", "eps", "spread", "v_c_max", "rho")
    internals = ("s", "rho_x")

    def __init__(self, model, Ts=0.01, k_s=1.0, beta0=5.0, eps=0.05, spread=0.2, v_c_max=0.5, rho="derived"):
        super().__init__(model, Ts)
        self.k_s = V.positive("k_s", k_s, "1/s")
        self.beta0 = V.positive("beta0", beta0, "N")
        self.eps = V.positive("eps", eps, "m/s")
        self.spread = V.real_scalar("spread", spread, low=0.0, high=1.0, high_open=True)
        self.v_c_max = V.nonnegative("v_c_max", v_c_max, "m/s")
        self.rho = V.choice("rho", rho, ("derived", "notes"))
        mdl = self.model
        up = 1.0 + self.spread
        self.alpha_min = (1.0 - self.spread) * mdl.alpha
        self.m_max = up * mdl.m
        self.mu1_max = up * mdl.mu1 if self.rho == "derived" else mdl.mu1
        self.mu2_max = up * mdl.mu2 if self.rho == "derived" else mdl.mu2
        self.reset()

    def update(self, x, r):
        p, v = x
        mdl = self.model
        e = p - r
        # s = v + v_c + k_s e
        s = v + mdl.v_c + self.k_s * e
        av = _abs(v)
        # rho(x) = 1/alpha_min (mu1 v^2 + mu2 v^4 + k_s m_max (|v| + v_c,max))
        rho_x = (self.mu1_max * av * av + self.mu2_max * av ** 4
                 + self.k_s * self.m_max * (av + self.v_c_max)) / self.alpha_min
        # T = -(rho(x) + beta0) sat(s/eps)
        T_unsat = -(rho_x + self.beta0) * sat(s / self.eps, 1.0)
        self.signals = {"s": s, "rho_x": rho_x}
        return sat(T_unsat, mdl.T_max)

    def rho_of(self, v):
        """``rho`` (N) at velocity ``v`` (m/s)."""
        av = np.abs(v)
        return (self.mu1_max * av ** 2 + self.mu2_max * av ** 4 + self.k_s * self.m_max * (av + self.v_c_max)) / self.alpha_min

    def steady_state_error(self, truth):
        """Predicted equilibrium error (m) inside the boundary layer.

        At equilibrium ``v = -v_c``, ``T = T*`` and ``T = -(rho + beta0) s/eps``,
        so ``s = -eps T*/(rho(-v_c) + beta0)`` and ``e = (s - D)/k_s`` with
        ``D = v_c_believed - v_c``.  With ``D = 0`` this is inside the notes'
        ultimate bound ``|e| <= eps/k_s``.
        """
        D, T_star, _ = _mismatch(self.model, truth)
        s = -self.eps * T_star / (self.rho_of(-truth.v_c) + self.beta0)
        return (s - D) / self.k_s

    def ultimate_bound(self):
        """The notes' ultimate bound ``eps / k_s`` on ``|e|`` (m), section 5."""
        return self.eps / self.k_s
