"""Section 6: LQR with integrator (observer-based MRAC, sections 8-9, is in :mod:`uuvlib.mrac`).

Augmented state of section 9.1.1: ``x = (x_I, p, v)`` with
``x_I' = p - y_c``; the reference enters only through the integrator,
``B_ref = (-1, 0, 0)^T``.  Linearized at ``v = 0`` the drag terms vanish, so

``A = [[0, 1, 0], [0, 0, 1], [0, 0, 0]]``,  ``B = (0, 0, b)^T``,  ``b = alpha/m``.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

from . import _validate as V
from ._jit import njit
from .controllers import ANTIWINDUP, Controller, _constants, _Memory, integrator_antiwindup
from .plant import sat as _sat

#: State matrix of the integrator-augmented model, section 9.1.1.
A_AUG = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
#: Reference input matrix, section 9.1.1.
B_REF = np.array([-1.0, 0.0, 0.0])
#: The notes' weights, section 9.1.2.
Q_NOTES = np.diag([2.0, 0.0, 200.0])
Q_NOTES.setflags(write=False)
R_NOTES = 0.02


def _psd(name, M, diag_ok=True, max_entry=None):
    """A symmetric positive semidefinite 3x3 matrix from a matrix or (if ``diag_ok``) a length-3 diagonal.

    Validated once, here; returns a private, read-only copy (a caller's later change to its
    array cannot reach a design).
    """
    want = "an array of shape (3, 3)" + (" or (3,) (the diagonal)" if diag_ok else "") + " of real numbers"
    if M is None or isinstance(M, (str, bytes, dict)):
        raise TypeError(f"{name} must be {want}; got {type(M).__name__}")
    M = V.real_array(name, M, ndim=(1, 2) if diag_ok else 2, allowed=f" {want}")
    if M.ndim == 1:
        if M.shape != (3,) or np.any(M < 0.0):
            raise ValueError(f"{name} given as a diagonal must have shape (3,) with entries >= 0; got {M.tolist()}")
        M = np.diag(M)
    if M.shape != (3, 3):
        raise ValueError(f"{name} must have shape (3, 3); got shape {M.shape}")
    max_entry = MAX_WEIGHT if max_entry is None else max_entry
    if np.abs(M).max() > max_entry:
        raise ValueError(f"{name} must have entries of magnitude <= {max_entry:g}; got {_entries(M)}")
    # scaled to its largest entry first: M + M^T of entries near 1e308 would overflow
    top = np.abs(M).max()
    S = M / top if top > 0 else M
    if not np.allclose(S, S.T) or np.min(np.linalg.eigvalsh((S + S.T) / 2)) < -1e-12:
        raise ValueError(f"{name} must be a symmetric positive semidefinite 3x3 matrix"
                         + (" (or a length-3 diagonal >= 0)" if diag_ok else "") + f"; got {_entries(M)}")
    # symmetric up to rounding (allclose) made exactly symmetric: the Riccati solvers demand it
    M = S * top / 2 + S.T * top / 2 if top > 0 else M
    M.setflags(write=False)        # a fresh array: the copy is ours
    return M


#: Largest magnitude of a weight-matrix entry (Q, Q0): far beyond any design, and its square stays finite.
MAX_WEIGHT = 1e100


def _entries(M):
    return np.array2string(np.asarray(M), precision=3, separator=", ").replace("\n", "")


def _weights(Q, R):
    Q = _psd("Q", Q)
    if not Q[0, 0] > 0.0:
        raise ValueError(f"Q[0, 0] (the weight on the integral of the error) must be > 0; got {Q[0, 0]!r}: "
                         "without it the integrator is not driven and the vehicle never moves")
    R = V.positive("R", R, "1/N^2")
    return Q, R


def b_matrix(b):
    """``B = (0, 0, b)^T`` as a (3, 1) array."""
    return np.array([[0.0], [0.0], [float(b)]])


@functools.lru_cache(maxsize=256)
def _lqr_cached(b, Q_key, R):
    import control as ct

    Q = np.array(Q_key, dtype=float).reshape(3, 3)
    B = b_matrix(b)
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")     # e.g. scipy's "invalid value encountered in cast" for huge weights
            K, P, poles = ct.lqr(A_AUG, B, Q, R)
    except Exception as exc:  # python-control raises when (A, Q) is not detectable or the solver fails
        raise ValueError(f"no stabilizing LQR gain for b={b:g}, Q={Q.tolist()}, R={R:g}: {exc}") from None
    K = np.asarray(K, dtype=float).ravel()
    P = np.asarray(P, dtype=float)
    # check what the solver returned: the Riccati residual A^T P + P A - P B R^-1 B^T P + Q, relative to its
    # terms, and a stable closed loop (badly scaled weights can give K = 0 or a wrong gain without an error)
    with np.errstate(all="ignore"):
        PB = P @ B
        quad = PB @ PB.T / R
        residual = A_AUG.T @ P + P @ A_AUG - quad + Q
        scale = max(np.abs(Q).max(), np.abs(quad).max(), np.abs(P).max(), np.finfo(float).tiny)
        rel = float(np.abs(residual).max() / scale)
    rel = rel if np.isfinite(rel) else np.inf
    if not (np.all(np.isfinite(K)) and rel < 1e-8 and np.max(np.real(poles)) < 0.0):
        raise ValueError(f"the LQR design for b={b:g}, Q={Q.tolist()}, R={R:g} could not be computed reliably "
                         f"(relative Riccati residual {rel:.1e}, slowest closed-loop pole {np.max(np.real(poles)):.3g}): "
                         "Q, R and b are too badly scaled; keep the weights within about 1e-8..1e8 of each other "
                         "and b = alpha/m within 1e-6..1e6 1/kg")
    K.setflags(write=False)
    return K


def lqr_gain(b, Q=Q_NOTES, R=R_NOTES):
    """LQR gain ``K`` (shape (3,)) of the augmented model with ``B = (0, 0, b)^T``.

    Minimizes ``int x^T Q x + R u^2 dt`` (section 8.2) with ``control.lqr``.

    Parameters
    ----------
    b : float, 1/kg
        Input gain; ``alpha/m = 0.08`` for the notes' vehicle.
    Q : (3, 3) or (3,) array_like
    R : float
    """
    b = V.positive("b", b, "1/kg")
    Q, R = _weights(Q, R)
    # cached: a slider re-builds the controller on every event
    return _lqr_cached(b, _key(Q), R).copy()


def _key(Q):
    """A hashable key of a validated weight matrix, for the design caches."""
    return tuple(Q.ravel().tolist())


@njit
def lqr_law(g, s, p, v, r, sig):
    """LQR with integrator, section 6 listing.  ``g = (Ts, K1, K2, K3, T_max, antiwindup)``;
    memory ``s = (x_I, e_{k-1})``; ``sig = (x_I,)``."""
    Ts, k1, k2, k3, T_max, aw = g[0], g[1], g[2], g[3], g[4], g[5]
    # x_I' = p - y_c, trapezoidal rule
    s[0] = s[0] + Ts / 2.0 * ((p - r) + s[1])
    s[1] = p - r
    # u = -K x,  x = (x_I, p, v)
    T_unsat = -(k1 * s[0] + k2 * p + k3 * v)
    T = _sat(T_unsat, T_max)
    s[0] = s[0] + integrator_antiwindup(aw, Ts, k1, T_unsat, T)
    sig[0] = s[0]
    return T


class LQR(Controller):
    """LQR with integrator, section 6 (the listing) on the model of section 9.1.

    ``x = (x_I, p, v)``, ``x_I = int (p - r) dt`` by the trapezoidal rule,
    ``T = -K x`` saturated at ``T_max``, ``K = lqr(A, B, Q, R)`` with
    ``B = (0, 0, alpha/m)^T`` from the believed parameters.

    Parameters
    ----------
    model : VehicleParams
    Ts : float, s, in [1e-6, 10]
    Q : (3, 3) or (3,) array_like
        State weight; default the notes' ``diag(2, 0, 200)``.
    R : float
        Input weight; default the notes' ``1/T_max = 0.02``.
    antiwindup : {"back-calculation", "notes", "none"}
        "back-calculation" (default): ``x_I += Ts/K_1 (T_unsat - T)``.
        "notes": the listing's ``x_I += Ts/K_1 (T - T_unsat)``, whose sign
        feeds windup (ERRATA.md, E4).  "none": plain integrator.

    Notes
    -----
    With the notes' weights and ``b = 0.08`` the gain is the printed
    ``K = (10.0000, 45.9539, 105.5881)`` and the closed-loop poles are -8 and
    -0.224 +- 0.224j: a 1 m step settles (2 %) in about 17 s.  Because the
    reference enters only through the integrator there is no proportional kick.
    """

    name = "LQR"
    gain_names = ("Q", "R", "antiwindup")
    derived = {"K": ("Q", "R", "model")}
    internals = ("integrator",)
    _law = staticmethod(lqr_law)
    _state_size = 2
    _layout = (("integrator", 0),)

    def __init__(self, model, Ts=0.01, Q=Q_NOTES, R=R_NOTES, antiwindup="back-calculation"):
        super().__init__(model, Ts)
        self.Q, self.R = _weights(Q, R)
        self.antiwindup = V.choice("antiwindup", antiwindup, ANTIWINDUP)
        # validated once above: the cached design, not lqr_gain (which would check Q and R again)
        self.K = _lqr_cached(float(self.model.b), _key(self.Q), self.R)
        self._g = _constants(self.Ts, *self.K, self.model.T_max, ANTIWINDUP.index(self.antiwindup))
        self._freeze()
        self.reset()

    integrator = _Memory(0, "m s", "``x_I = int (p - r) dt`` (m s), including the anti-windup correction.")
    error_d1 = _Memory(1, "m", "``p - r`` at the previous sample (m), for the trapezoidal rule.")
