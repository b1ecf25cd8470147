"""Checkers for the chapter exercises.

>>> uv.exercises.check("pid-gamma", answer)

returns a :class:`Feedback` that says *correct*, *incorrect* (with a hint) or
*not answered yet*; it never raises, whatever the answer is.  The expected
answers are computed here from the library, so they cannot drift from the code.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

from .params import VehicleParams


@dataclass(frozen=True)
class Feedback:
    exercise: str
    status: str        # "correct", "incorrect" or "unanswered"
    message: str

    @property
    def correct(self) -> bool:
        return self.status == "correct"

    def __str__(self):
        mark = {"correct": "✔ correct", "incorrect": "✘ not yet", "unanswered": "… not answered yet"}[self.status]
        return f"[{self.exercise}] {mark}: {self.message}"

    def _repr_html_(self):
        color = {"correct": "#070", "incorrect": "#b00", "unanswered": "#666"}[self.status]
        return f"<span style='color:{color}'>{html.escape(str(self))}</span>"

    __repr__ = __str__


@dataclass(frozen=True)
class Exercise:
    name: str
    question: str
    kind: str          # "number", "vector", "symbolic", "set", "name"
    expected: object   # a value, or a callable returning it
    hint: str
    rtol: float = 1e-3

    def value(self):
        return self.expected() if callable(self.expected) else self.expected


def _nom():
    return VehicleParams()


def _pd_error():
    # PD (k_i = 0) on the nominal vehicle with a true current 0.5 m/s, k_p = 40, k_d = 40:
    # equilibrium v = -v_c, T = -k_p e + k_d v_c = T*  =>  e = (k_d v_c - T*)/k_p
    nom = _nom()
    return (40.0 * 0.5 - float(nom.equilibrium_thrust(0.5))) / 40.0


def _bs_error():
    from .controllers import Backstepping
    return float(Backstepping(_nom(), k1=1.0, k2=2.0).steady_state_error(VehicleParams(v_c=0.5)))


def _fl_error():
    from .controllers import FeedbackLinearization
    return float(FeedbackLinearization(_nom(), k1=1.0, k2=1.8).steady_state_error(VehicleParams(v_c=0.5)))


def _theta_star():
    from .mrac import MRAC
    truth = VehicleParams(m=12.0, mu1=30.0, alpha=0.64)
    return MRAC(_nom()).ideal_theta(truth)


def _offset(name):
    from . import controllers
    return abs(float(getattr(controllers, name)(_nom()).steady_state_error(VehicleParams(v_c=0.5))))


def _symbols():
    import sympy as sp
    return sp.symbols("alpha k_p k_d k_i k_1 k_2 v v_c e m mu_1 mu_2", real=True)


def _gamma_expr():
    alpha, k_p = _symbols()[:2]
    return alpha * k_p


def _zeta_dot_expr():
    syms = _symbols()
    k_1, v, v_c = syms[4], syms[6], syms[7]
    return -k_1 * (v + v_c)


EXERCISES = {e.name: e for e in (
    Exercise("model-hold-thrust", "Thrust (N) that holds the nominal vehicle still against a 0.5 m/s current.",
             "number", lambda: float(_nom().equilibrium_thrust(0.5)),
             "Station keeping needs p' = 0, so v = -v_c; then v' = 0 fixes alpha T. Mind the sign."),
    Exercise("model-max-speed", "Top water-relative speed (m/s) of the nominal vehicle at T = T_max.",
             "number", lambda: float(_nom().max_speed),
             "Set v' = 0 with T = T_max: mu1 v^2 + mu2 v^4 = alpha T_max is a quadratic in v^2."),
    Exercise("pid-gamma", "The gamma in V = gamma/2 (p - p_r)^2 + m/2 v^2 that cancels the cross term (sympy, in alpha, k_p).",
             "symbolic", _gamma_expr, "Collect the terms of V' in (p - p_r) v and make their coefficient zero."),
    Exercise("pid-pd-error", "Steady-state error (m) of PD control (k_p = k_d = 40, k_i = 0) on the nominal vehicle, true current 0.5 m/s.",
             "number", _pd_error, "At equilibrium v = -v_c and the PD thrust equals the holding thrust T*."),
    Exercise("bs-zeta-dot", "zeta' for zeta = -v_c - k_1 e (sympy, in k_1, v, v_c).",
             "symbolic", _zeta_dot_expr, "e' = p' - p_r' = v + v_c, and v_c, p_r are constant."),
    Exercise("bs-current-error", "Backstepping (k1 = 1, k2 = 2) believes v_c = 0; the true current is 0.5 m/s. Steady-state error (m)?",
             "number", _bs_error, "At equilibrium v = -v_c; substitute into zeta, zeta' and the law and solve for e."),
    Exercise("fl-gains", "(k1, k2) for omega_n = 2 rad/s and damping ratio 0.7.",
             "vector", (4.0, 2.8), "k1 = omega_n^2, k2 = 2 zeta omega_n."),
    Exercise("fl-current-error", "Feedback linearization (k1 = 1, k2 = 1.8) believes v_c = 0; true current 0.5 m/s. Steady-state error (m)?",
             "number", _fl_error, "x2 = v + v_c uses the believed current; at equilibrium nu must supply the missing thrust."),
    Exercise("smc-bound", "Ultimate bound on |e| (m) for eps = 0.05 m/s, k_s = 2 1/s (the notes' result).",
             "number", 0.025, "Inside the layer |s| <= eps and e' = -k_s e + s."),
    Exercise("smc-reach", "Upper bound on the time (s) to reach |s| = eps from s(0) = 1 m/s with beta0 = 5 N, for alpha_min = 0.64, m_max = 12 kg, eps = 0.05.",
             "number", (1.0 - 0.05) / (0.64 / 12.0 * 5.0),
             "|s|' <= -(alpha/m) beta0 <= -(alpha_min/m_max) beta0 outside the layer."),
    Exercise("lqr-k1", "The first LQR gain K_1 for Q = diag(8, 0, 200), R = 0.02 (any b > 0).",
             "number", 20.0, "For this chain of integrators K_1 = sqrt(Q_11 / R); check with uv.lqr_gain."),
    Exercise("lqr-bryson-R", "Bryson's rule: the input weight R (1/N^2) for a thrust limit of 50 N.",
             "number", 1.0 / 50.0 ** 2, "Bryson: R = 1/u_max^2, not 1/u_max (compare the notes, E8)."),
    Exercise("mrac-ideal-theta", "Theta* for the true vehicle m = 12, mu1 = 30, mu2 = 15, alpha = 0.64 (nominal belief).",
             "vector", _theta_star, "Lambda = (alpha/m)/b; Theta* = (1 - 1/Lambda, -mu1/alpha, -mu2/alpha)."),
    Exercise("mrac-proj-edge", "|Theta| at which the projection starts to act, for Theta_max = 2, eps = 0.1.",
             "number", 2.0 / np.sqrt(1.1), "Solve f(Theta) = 0; compare with the printed threshold."),
    Exercise("compare-largest-offset",
             "Belief nominal, v_c = 0; truth nominal with a 0.5 m/s current; default gains. Which of Backstepping, "
             "FeedbackLinearization, SlidingMode keeps the largest steady-state error? (a class name)",
             "name", lambda: max(("Backstepping", "FeedbackLinearization", "SlidingMode"), key=_offset),
             "Each chapter's steady_state_error(truth) predicts it; compare the three."),
    Exercise("compare-integral", "Which controllers reach zero steady-state error under current and parameter error? (a set of names)",
             "set", {"PID", "LQR", "MRAC"}, "Which laws contain an integrator of e?"),
)}


def check(name: str, answer) -> Feedback:
    """Check ``answer`` to exercise ``name``; never raises."""
    ex = EXERCISES.get(name) if isinstance(name, str) else None
    if ex is None:
        return Feedback(str(name), "incorrect", f"no exercise called {name!r}; known: {', '.join(sorted(EXERCISES))}")
    if answer is None or answer is Ellipsis:
        return Feedback(name, "unanswered", "replace the placeholder ... with your answer and run the cell again")
    try:
        ok = _compare(ex, answer)
    except Exception as exc:   # a student's answer may be anything; report, never raise
        return Feedback(name, "incorrect", f"could not read that answer ({type(exc).__name__}: {exc}). Hint: {ex.hint}")
    if ok:
        return Feedback(name, "correct", "well done")
    return Feedback(name, "incorrect", f"Hint: {ex.hint}")


def _compare(ex: Exercise, answer) -> bool:
    want = ex.value()
    if ex.kind == "number":
        a = float(answer)
        return bool(np.isfinite(a) and np.isclose(a, float(want), rtol=ex.rtol, atol=1e-9))
    if ex.kind == "vector":
        a = np.asarray(answer, dtype=float)
        w = np.asarray(want, dtype=float)
        return a.shape == w.shape and bool(np.allclose(a, w, rtol=ex.rtol, atol=1e-9))
    if ex.kind == "set":
        if isinstance(answer, str):
            raise TypeError("give a set or list of names, e.g. {'PID', 'LQR'}")
        return {str(x).strip() for x in answer} == set(want)
    if ex.kind == "name":
        name = getattr(answer, "__name__", answer)
        return str(name).strip().replace(" ", "").lower() == str(want).replace(" ", "").lower()
    if ex.kind == "symbolic":
        import sympy as sp
        by_name = {str(s): s for s in _symbols()}
        expr = sp.sympify(answer, locals=by_name)
        # a student's symbols may carry other assumptions (positive=True): match them by name
        expr = expr.subs({s: by_name[s.name] for s in expr.free_symbols if s.name in by_name})
        return sp.simplify(expr - want) == 0
    raise ValueError(ex.kind)
