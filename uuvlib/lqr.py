"""Section 6 (LQR with integrator) and sections 8-9 (observer-based MRAC).

Augmented state of section 9.1.1: ``x = (x_I, p, v)`` with
``x_I' = p - y_c``; the reference enters only through the integrator,
``B_ref = (-1, 0, 0)^T``.  Linearized at ``v = 0`` the drag terms vanish, so

``A = [[0, 1, 0], [0, 0, 1], [0, 0, 0]]``,  ``B = (0, 0, b)^T``,  ``b = alpha/m``.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from . import _validate as V
from .controllers import ANTIWINDUP, Controller, _abs, sat

#: State matrix of the integrator-augmented model, section 9.1.1.
A_AUG = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
#: Reference input matrix, section 9.1.1.
B_REF = np.array([-1.0, 0.0, 0.0])
#: The notes' weights, section 9.1.2.
Q_NOTES = np.diag([2.0, 0.0, 200.0])
R_NOTES = 0.02


def _psd(name, M, diag_ok=True):
    """A symmetric positive semidefinite 3x3 matrix from a matrix or (if ``diag_ok``) a length-3 diagonal."""
    if M is None or isinstance(M, (str, bytes, dict)):
        raise TypeError(f"{name} must be an array of shape (3, 3)" + (" or (3,) (the diagonal)" if diag_ok else "")
                        + f" of real numbers; got {type(M).__name__}")
    M = V.real_array(name, M, ndim=(1, 2) if diag_ok else 2)
    if M.ndim == 1:
        M = np.diag(V.real_array(name, M, shape=(3,), low=0.0))
    M = V.real_array(name, M, shape=(3, 3))
    if not np.allclose(M, M.T) or np.min(np.linalg.eigvalsh((M + M.T) / 2)) < -1e-12:
        raise ValueError(f"{name} must be a symmetric positive semidefinite 3x3 matrix"
                         + (" (or a length-3 diagonal >= 0)" if diag_ok else ""))
    return M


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
    try:
        K, _, _ = ct.lqr(A_AUG, b_matrix(b), Q, R)
    except Exception as exc:  # python-control raises when (A, Q) is not detectable
        raise ValueError(f"no stabilizing LQR gain for Q={Q.tolist()}, R={R}: {exc}. "
                         "Q[0, 0] (the weight on the integral of the error) must be > 0") from None
    K = np.asarray(K, dtype=float).ravel()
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
    return _lqr_cached(b, tuple(Q.ravel().tolist()), R).copy()


class LQR(Controller):
    """LQR with integrator, section 6 (the listing) on the model of section 9.1.

    ``x = (x_I, p, v)``, ``x_I = int (p - r) dt`` by the trapezoidal rule,
    ``T = -K x`` saturated at ``T_max``, ``K = lqr(A, B, Q, R)`` with
    ``B = (0, 0, alpha/m)^T`` from the believed parameters.

    Parameters
    ----------
    model : VehicleParams
    Ts : float, s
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
    internals = ("integrator",)

    def __init__(self, model, Ts=0.01, Q=Q_NOTES, R=R_NOTES, antiwindup="back-calculation"):
        super().__init__(model, Ts)
        self.Q, self.R = _weights(Q, R)
        self.antiwindup = V.choice("antiwindup", antiwindup, ANTIWINDUP)
        self.K = lqr_gain(self.model.b, self.Q, self.R)
        self._k = tuple(float(k) for k in self.K)
        self.reset()

    def reset(self):
        super().reset()
        self.integrator = 0.0
        self.error_d1 = 0.0

    def _integrate(self, error):
        # x_I' = p - y_c, trapezoidal rule
        self.integrator = self.integrator + (self.Ts / 2.0) * (error + self.error_d1)
        self.error_d1 = error

    def _antiwindup(self, T_unsat, T):
        k1 = self._k[0]
        if k1 != 0.0:
            if self.antiwindup == "back-calculation":
                # x_I += Ts/K_1 (T_unsat - T): with T = -K_1 x_I + ..., pulls T_unsat toward T
                self.integrator = self.integrator + (self.Ts / k1) * (T_unsat - T)
            elif self.antiwindup == "notes":
                # section 6 listing verbatim
                self.integrator = self.integrator + (self.Ts / k1) * (T - T_unsat)

    def update(self, x, r):
        p, v = x
        self._integrate(p - r)
        k1, k2, k3 = self._k
        # u = -K x,  x = (x_I, p, v)
        T_unsat = -(k1 * self.integrator + k2 * p + k3 * v)
        T = sat(T_unsat, self.model.T_max)
        self._antiwindup(T_unsat, T)
        self.signals = {"integrator": self.integrator}
        return T


# ---------------------------------------------------------------------------
# Sections 8-9: observer-based MRAC
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class MRACDesign:
    """Steps 2-3 of section 8 for ``B = (0, 0, b)^T``.

    Attributes
    ----------
    b : float
    K : (3,) LQR gain, ``u_lqr = -K x``
    A_ref : (3, 3) ``A - B K``
    P_nu : (3, 3) solution of ``P A_ref^T + A_ref P - P R_nu^-1 P + Q_nu = 0``   (9)
    L_nu : (3, 3) observer gain ``P_nu R_nu^-1``   (8)
    Q_nu, R_nu : (3, 3) ``Q_0 + (nu+1)/nu I`` and ``nu/(nu+1) I``
    poles : closed-loop poles of ``A_ref``
    """

    b: float
    Q: np.ndarray
    R: float
    nu: float
    Q0: np.ndarray
    K: np.ndarray
    A_ref: np.ndarray
    Q_nu: np.ndarray
    R_nu: np.ndarray
    P_nu: np.ndarray
    L_nu: np.ndarray
    poles: np.ndarray

    @property
    def B(self):
        return b_matrix(self.b)


@functools.lru_cache(maxsize=128)
def _mrac_cached(b, Q_key, R, nu, Q0_key):
    import control as ct

    Q = np.array(Q_key).reshape(3, 3)
    Q0 = np.array(Q0_key).reshape(3, 3)
    K = _lqr_cached(b, Q_key, R).copy()
    # A_ref = A - B K_lqr
    A_ref = A_AUG - b_matrix(b) @ K[None, :]
    eye = np.eye(3)
    # Q_nu = Q_0 + (nu+1)/nu I,  R_nu = nu/(nu+1) I
    Q_nu = Q0 + (nu + 1.0) / nu * eye
    R_nu = nu / (nu + 1.0) * eye
    # P A_ref^T + A_ref P - P R_nu^-1 P + Q_nu = 0  is the CARE of (A_ref^T, I)
    P_nu, _, _ = ct.care(A_ref.T, eye, Q_nu, R_nu)
    P_nu = (P_nu + P_nu.T) / 2.0
    # L_nu = P_nu R_nu^-1
    L_nu = P_nu @ np.linalg.inv(R_nu)
    return MRACDesign(b=b, Q=Q, R=R, nu=nu, Q0=Q0, K=K, A_ref=A_ref, Q_nu=Q_nu, R_nu=R_nu,
                      P_nu=P_nu, L_nu=L_nu, poles=np.linalg.eigvals(A_ref))


def mrac_design(b=0.08, Q=Q_NOTES, R=R_NOTES, nu=1e-3, Q0=None) -> MRACDesign:
    """LQR baseline and observer-like reference model, section 8 steps 2-3.

    Parameters
    ----------
    b : float, 1/kg
        Input gain in ``B = (0, 0, b)^T``.  ``alpha/m = 0.08`` reproduces the
        printed ``K``; ``b = 1`` reproduces the printed ``A_ref``, ``P_nu`` and
        ``L_nu`` (ERRATA.md, E9).
    Q, R : LQR weights (section 9.1.2 values by default).
    nu : float, > 0
        LTR-like tuning parameter of section 8.3 (0.001 in section 9.1.3).
    Q0 : (3, 3) array_like, optional
        Design matrix in ``Q_nu``; the printed ``P_nu`` is reproduced by
        ``Q0 = 0`` (the default), which the notes do not state.

    Returns
    -------
    MRACDesign

    Examples
    --------
    >>> d = mrac_design(b=0.08)
    >>> d.K.round(4)
    array([ 10.    ,  45.9539, 105.5881])
    """
    b = V.positive("b", b, "1/kg")
    Q, R = _weights(Q, R)
    nu = V.positive("nu", nu)
    Q0 = np.zeros((3, 3)) if Q0 is None else _psd("Q0", Q0, diag_ok=False)
    d = _mrac_cached(b, tuple(Q.ravel().tolist()), R, nu, tuple(Q0.ravel().tolist()))
    # a fresh copy of every array, so a caller cannot alter the cached design
    return dataclasses.replace(d, **{f.name: np.array(getattr(d, f.name)) for f in dataclasses.fields(d)
                                     if isinstance(getattr(d, f.name), np.ndarray)})


def proj(theta, y, theta_max, eps=0.1, variant="derived"):
    """Element-wise projection operator, equations (11)-(12).

    ``f_i = ((1 + eps) Theta_i^2 - Theta_max_i^2) / (eps Theta_max_i^2)``;
    ``proj_i = (1 - f_i) y_i`` where ``f_i > 0`` (i.e.
    ``|Theta_i| > Theta_max_i / sqrt(1 + eps)``) and ``y_i Theta_i > 0``,
    otherwise ``y_i``.  The factor falls continuously from 1 at the inner
    edge to 0 at ``|Theta_i| = Theta_max_i``.

    Parameters
    ----------
    theta, y : float or array_like, shape (N,) or (..., N)
    theta_max : float or array_like, shape (N,), > 0
    eps : float, > 0
        Width of the transition region.
    variant : {"derived", "notes"}
        "notes" uses the printed threshold ``Theta_max/sqrt(1 + eps^2)``,
        where ``1 - f`` jumps (ERRATA.md, E10).

    Returns
    -------
    ndarray (or float for float inputs), the projected direction.
    """
    V.choice("variant", variant, ("derived", "notes"))
    eps = V.positive("eps", eps)
    scalar = all(np.ndim(a) == 0 for a in (theta, y, theta_max))
    theta = V.real_array("theta", theta)
    y = V.real_array("y", y)
    theta_max = V.real_array("theta_max", theta_max, low=0.0, low_open=True)
    try:
        np.broadcast_shapes(theta.shape, y.shape, theta_max.shape)
    except ValueError:
        raise ValueError(f"theta, y and theta_max must have matching shapes; got {theta.shape}, {y.shape}, "
                         f"{theta_max.shape}") from None
    tm2 = theta_max * theta_max
    # f(Theta) = ((1 + eps) Theta^2 - Theta_max^2) / (eps Theta_max^2)
    f = ((1.0 + eps) * theta * theta - tm2) / (eps * tm2)
    edge = f > 0.0 if variant == "derived" else np.abs(theta) >= theta_max / np.sqrt(1.0 + eps * eps)
    out = _proj(theta, y, f, edge)
    return float(out) if scalar else out


def _proj(theta, y, f, edge):
    """The projection rule: ``(1 - f) y`` where ``edge`` and ``y Theta > 0``, else ``y``.

    Floats or arrays, no checks: shared by :func:`proj` and the MRAC update's hot path.
    """
    if isinstance(f, float):
        return (1.0 - f) * y if (edge and y * theta > 0.0) else y
    return np.where(edge & (y * theta > 0.0), (1.0 - f) * y, y)


def dead_zone(e_norm, e0, delta):
    """``mu(||e||) = max(0, min(1, (||e|| - delta e0) / ((1 - delta) e0)))``; 1 when ``e0 = 0``."""
    if e0 == 0.0:
        return 1.0
    return sat((e_norm - delta * e0) / ((1.0 - delta) * e0) - 0.5, 0.5) + 0.5


def _foh_matrices(A, B, h):
    """First-order-hold discretization of ``z' = A z + B w``, ``w`` linear over ``h``.

    ``z_1 = Phi z_0 + Gamma_1 w_0 + Gamma_2 (w_1 - w_0)``, from the matrix
    exponential of ``[[A h, B h, 0], [0, 0, I], [0, 0, 0]]``.
    """
    from scipy.linalg import expm

    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * h
    M[:n, n:n + m] = B * h
    M[n:n + m, n + m:] = np.eye(m)
    E = expm(M)
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m:]


@functools.lru_cache(maxsize=128)
def _reference_model_steps(b, Q_key, R, nu, Ts):
    """FOH matrices of ``z' = (A_ref - L_nu) z + [B_ref, L_nu, B] (y_c, x, dT)`` over ``Ts`` (cached)."""
    d = _mrac_cached(b, Q_key, R, nu, (0.0,) * 9)      # the design of MRAC (Q0 = 0), already validated
    A_o = d.A_ref - d.L_nu
    B_all = np.hstack([B_REF[:, None], d.L_nu, d.B])
    return _foh_matrices(A_o, B_all, Ts)


class MRAC(LQR):
    """Observer-based model reference adaptive control, sections 8-9.

    Plant (section 9.1.1): ``x' = A x + B Lambda (u + Theta_d^T Phi_d) + B_ref y_c``.
    Control: ``u = u_lqr + u_ad``, ``u_lqr = -K x``,
    ``u_ad = -Theta_hat^T Phi``, ``Phi = (u_lqr, v|v|, v|v|^3)``.
    Reference model (7): ``x_ref' = A_ref x_ref + B_ref y_c + L_nu (x - x_ref)``.
    Adaptive law (10): ``Theta_hat' = Proj(Theta_hat, Gamma Phi mu(||e||) e^T P_nu^-1 B)``
    with **e = x - x_ref**.

    With that sign, ``e' = (A_ref - L_nu) e - B Lambda dTheta^T Phi`` and
    ``V = e^T P_nu^-1 e + Lambda dTheta^T Gamma^-1 dTheta`` has
    ``V' = -e^T (P_nu^-1 Q_nu P_nu^-1 + R_nu^-1) e <= 0``
    (``dTheta = Theta_hat - Theta*``; see :meth:`ideal_theta`).

    Parameters
    ----------
    model : VehicleParams
    Ts : float, s
    Q, R : LQR weights (the notes' by default)
    nu : float, > 0 (0.001)
    Gamma : (3, 3) or (3,) or float, > 0
        Adaptation gains.  Default ``diag(1e3, 1e6, 1e7)``.  With
        ``L_nu ~ 1000 I`` the error ``e`` is of order 1e-4 and the adaptation
        rate scales like ``Gamma b^2 |Phi|^2 / 1000``: the notes' ``Gamma = 10 I``
        leaves ``Theta_hat`` where it started for minutes (ERRATA.md, E12).  The
        default moves the estimates toward ``Theta*`` within a few square-wave
        periods while all 16 corners and the saturating steps stay stable.
    theta_max : (3,) array_like, > 0
        Projection bounds ``|Theta_i| <= Theta_max_i``.  Default (0.6, 60, 40),
        which contains the ideal values of every +-20 % vehicle; the notes'
        ``Theta_max = 2`` does not (ERRATA.md, E11).  Keep ``Theta_max[0] < 1``:
        ``u = (1 - Theta_u) u_lqr + ...``, and ``Theta_u > 1`` reverses the sign
        of the baseline, which stalls the vehicle on long saturated steps
        (ERRATA.md, E18).
    eps : float, > 0
        Projection transition width (0.1).
    e0, delta : float
        Dead zone ``mu(||e||)``; ``e0 = 0`` (default, as in section 9.1.4)
        switches it off.
    b : float, optional
        The ``b`` of ``B = (0, 0, b)^T`` used for design.  Default
        ``alpha/m`` of the believed model, so that ``Lambda ~ 1`` and the
        printed ``K`` is the baseline (ERRATA.md, E9).
    hedge : bool
        Add ``B (T - T_unsat)`` to the reference model so that thrust
        saturation is not mistaken for model error (default True).
    antiwindup : as for :class:`LQR`, on ``x_I``.

    Notes
    -----
    The reference model's observer gain ``L_nu ~ 1000 I`` is far too stiff for
    forward Euler at ``Ts = 0.01``; it is integrated exactly with a first-order
    hold on ``(y_c, x)`` between samples.  ``Theta_hat`` uses forward Euler and
    is then clipped to ``+-Theta_max``.  ``x_ref`` starts at the first measured
    ``x`` (``e(0) = 0``) and ``Theta_hat(0) = 0``.
    """

    name = "MRAC"
    gain_names = ("Q", "R", "nu", "Gamma", "theta_max", "eps", "e0", "delta", "b", "hedge", "antiwindup")
    internals = ("integrator", "x_ref", "theta_hat", "u_ad", "e")

    def __init__(self, model, Ts=0.01, Q=Q_NOTES, R=R_NOTES, nu=1e-3, Gamma=(1e3, 1e6, 1e7),
                 theta_max=(0.6, 60.0, 40.0), eps=0.1, e0=0.0, delta=0.5, b=None, hedge=True,
                 antiwindup="back-calculation"):
        Controller.__init__(self, model, Ts)
        self.Q, self.R = _weights(Q, R)
        self.antiwindup = V.choice("antiwindup", antiwindup, ANTIWINDUP)
        self.nu = V.positive("nu", nu)
        gamma_range = " > 0: a real number, a (3,) diagonal array or a (3, 3) positive definite array"
        if Gamma is None or isinstance(Gamma, (str, bytes, dict)):
            raise TypeError(f"Gamma must be{gamma_range}; got {type(Gamma).__name__}")
        G = V.real_array("Gamma", Gamma, ndim=(0, 1, 2), allowed=gamma_range)
        if G.ndim == 0:
            G = V.positive("Gamma", float(G)) * np.eye(3)
        elif G.ndim == 1:
            G = np.diag(V.real_array("Gamma", G, shape=(3,), low=0.0, low_open=True))
        G = V.real_array("Gamma", G, shape=(3, 3))
        if not np.allclose(G, G.T) or np.min(np.linalg.eigvalsh(G)) <= 0:
            raise ValueError("Gamma must be a symmetric positive definite 3x3 matrix, a length-3 diagonal > 0, or a float > 0")
        self.Gamma = G
        self.theta_max = V.real_array("theta_max", theta_max, shape=(3,), low=0.0, low_open=True)
        self.eps = V.positive("eps", eps)
        self.e0 = V.nonnegative("e0", e0)
        self.delta = V.real_scalar("delta", delta, low=0.0, high=1.0, high_open=True)
        self.b = self.model.b if b is None else V.positive("b", b, "1/kg")
        if not isinstance(hedge, (bool, np.bool_)):
            raise TypeError(f"hedge must be a bool (True or False); got {hedge!r}")
        self.hedge = bool(hedge)
        self.design = d = mrac_design(self.b, self.Q, self.R, self.nu)
        self.K = d.K
        self._k = tuple(float(k) for k in d.K)
        # P_nu^-1 B, the direction of e in the adaptive law
        self._PinvB = np.linalg.solve(d.P_nu, d.B).ravel()
        # reference model (7) plus hedging: z' = A_o z + B_w w + B dT,
        # w = (y_c, x_I, p, v) on a first-order hold, dT = T - T_unsat held
        Phi_d, G1, G2 = _reference_model_steps(self.b, tuple(self.Q.ravel().tolist()), self.R, self.nu, self.Ts)
        # z_k = Phi z_{k-1} + (G1 - G2) w_{k-1} + G2 w_k + G1_dT dT_{k-1}, as Python floats:
        # the update below is written component by component so that one code path is fast
        # for a single vehicle (floats) and vectorized for a batch ((n,) arrays)
        self._Phi_flat = _flat(Phi_d)
        self._Gw0_flat = _flat((G1 - G2)[:, :4])
        self._Gw1_flat = _flat(G2[:, :4])
        self._GdT = _flat(G1[:, 4])
        self._w = _flat(self._PinvB)
        self._Gam_flat = _flat(self.Gamma)
        self._tm = _flat(self.theta_max)
        # the projection's f_i = c_i Theta_i^2 - 1/eps with c_i = (1 + eps)/(eps Theta_max_i^2)
        self._proj_c = _flat((1.0 + self.eps) / (self.eps * self.theta_max ** 2))
        self.reset()

    def reset(self):
        LQR.reset(self)
        self._xr = None          # x_ref, three components
        self._th = None          # Theta_hat, three components
        self._carry = None       # (G1 - G2) w_{k-1} + G1_dT dT_{k-1}

    def ideal_theta(self, truth):
        """``Theta* = (1 - 1/Lambda, -mu1/alpha, -mu2/alpha)`` of the true vehicle.

        With ``Lambda = (alpha/m)/b``, ``Theta*`` makes ``B Lambda (u + Theta_d^T Phi_d)``
        equal ``B u_lqr``: the closed loop then *is* the reference model.
        Returns shape (3,) or (n, 3) for a batch.
        """
        lam = truth.b / self.b
        return np.stack(np.broadcast_arrays(1.0 - 1.0 / lam, -truth.mu1 / truth.alpha, -truth.mu2 / truth.alpha),
                        axis=-1)

    def lyapunov(self, truth, e, theta_hat):
        """``V = e^T P_nu^-1 e + Lambda dTheta^T Gamma^-1 dTheta`` (section 8 analysis).

        ``e`` and ``theta_hat`` have a last axis of length 3 (e.g. the recorded signals).
        """
        e = np.asarray(e, dtype=float)
        star, lam = self.ideal_theta(truth), np.asarray(truth.b / self.b)
        if truth.is_batch:      # recorded signals are (n, k, 3): one Theta* and Lambda per vehicle
            star, lam = star[:, None, :], lam[:, None]
        d = np.asarray(theta_hat, dtype=float) - star
        Pinv = np.linalg.inv(self.design.P_nu)
        Ginv = np.linalg.inv(self.Gamma)
        return (np.einsum("...i,ij,...j->...", e, Pinv, e)
                + lam * np.einsum("...i,ij,...j->...", d, Ginv, d))

    @property
    def x_ref(self):
        """Reference-model state ``(x_I, p, v)_ref``: shape (3,) or (n, 3); None before the first update."""
        return None if self._xr is None else np.stack(np.broadcast_arrays(*self._xr), axis=-1)

    @property
    def theta_hat(self):
        """Estimate ``Theta_hat``: shape (3,) or (n, 3)."""
        return np.zeros(3) if self._th is None else np.stack(np.broadcast_arrays(*self._th), axis=-1)

    @theta_hat.setter
    def theta_hat(self, value):
        value = np.asarray(value, dtype=float)
        self._th = [value[..., i] if value.ndim > 1 else float(value[i]) for i in range(3)]

    def update(self, x, r):
        p, v = x
        self._integrate(p - r)
        xI = self.integrator
        # x = (x_I, p, v), w = (y_c, x_I, p, v); written out component by component, without loops
        # or branches on the data: the same lines run on floats (a slider) and on (n,) arrays (a batch)
        if self._xr is None:
            # first sample after reset: x_ref = x, Theta_hat = 0 (unless set before)
            xr0, xr1, xr2 = xI + 0.0 * p, p + 0.0 * xI, v + 0.0 * xI
            if self._th is None:
                zero = 0.0 * p
                self._th = [zero, zero, zero]
        else:
            # x_ref' = A_ref x_ref + B_ref y_c + L_nu (x - x_ref) [+ B dT], exact over one sample:
            # x_ref_k = carry + G2 w_k, where carry was computed from sample k-1
            c0, c1, c2 = self._carry
            a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23 = self._Gw1_flat
            xr0 = c0 + a00 * r + a01 * xI + a02 * p + a03 * v
            xr1 = c1 + a10 * r + a11 * xI + a12 * p + a13 * v
            xr2 = c2 + a20 * r + a21 * xI + a22 * p + a23 * v
        k1, k2, k3 = self._k
        # u_lqr = -K x
        u_lqr = -(k1 * xI + k2 * p + k3 * v)
        av = _abs(v)
        # Phi = (u_lqr, v|v|, v|v|^3)
        f1 = v * av
        f2 = f1 * av * av
        th0, th1, th2 = self._th
        # u_ad = -Theta_hat^T Phi
        u_ad = -(th0 * u_lqr + th1 * f1 + th2 * f2)
        T_unsat = u_lqr + u_ad
        T = sat(T_unsat, self.model.T_max)
        # e = x - x_ref
        e0, e1, e2 = xI - xr0, p - xr1, v - xr2
        w0, w1, w2 = self._w
        # g = mu(||e||) e^T P_nu^-1 B
        g = w0 * e0 + w1 * e1 + w2 * e2
        if self.e0 > 0.0:
            g = g * dead_zone(_sqrt_any(e0 * e0 + e1 * e1 + e2 * e2), self.e0, self.delta)
        # y = Gamma Phi g
        G00, G01, G02, G10, G11, G12, G20, G21, G22 = self._Gam_flat
        y0 = (G00 * u_lqr + G01 * f1 + G02 * f2) * g
        y1 = (G10 * u_lqr + G11 * f1 + G12 * f2) * g
        y2 = (G20 * u_lqr + G21 * f1 + G22 * f2) * g
        # Proj (11)-(12), "derived": f_i = ((1 + eps) Theta_i^2 - Theta_max_i^2)/(eps Theta_max_i^2)
        # = c_i Theta_i^2 - 1/eps, acting where f_i > 0
        (c0, c1, c2), d = self._proj_c, 1.0 / self.eps
        q0 = c0 * th0 * th0 - d
        q1 = c1 * th1 * th1 - d
        q2 = c2 * th2 * th2 - d
        y0 = _proj(th0, y0, q0, q0 > 0.0)
        y1 = _proj(th1, y1, q1, q1 > 0.0)
        y2 = _proj(th2, y2, q2, q2 > 0.0)
        # Theta_hat' = Proj(Theta_hat, Gamma Phi g)      (10), forward Euler, then clip to the bounds
        Ts = self.Ts
        tm0, tm1, tm2 = self._tm
        new = [sat(th0 + Ts * y0, tm0), sat(th1 + Ts * y1, tm1), sat(th2 + Ts * y2, tm2)]
        self._th = new
        self._antiwindup(T_unsat, T)
        # inputs held over the next sample: hedging tells the reference model about saturation
        dT = (T - T_unsat) if self.hedge else 0.0
        xI = self.integrator
        # carry = Phi x_ref_k + (G1 - G2) w_k + G1_dT dT_k, used at sample k+1
        P00, P01, P02, P10, P11, P12, P20, P21, P22 = self._Phi_flat
        b00, b01, b02, b03, b10, b11, b12, b13, b20, b21, b22, b23 = self._Gw0_flat
        d0, d1, d2 = self._GdT
        self._carry = (P00 * xr0 + P01 * xr1 + P02 * xr2 + b00 * r + b01 * xI + b02 * p + b03 * v + d0 * dT,
                       P10 * xr0 + P11 * xr1 + P12 * xr2 + b10 * r + b11 * xI + b12 * p + b13 * v + d1 * dT,
                       P20 * xr0 + P21 * xr1 + P22 * xr2 + b20 * r + b21 * xI + b22 * p + b23 * v + d2 * dT)
        xr = [xr0, xr1, xr2]
        self._xr = xr
        self.signals = {"integrator": xI, "x_ref": xr, "theta_hat": new, "u_ad": u_ad, "e": [e0, e1, e2]}
        return T


def _flat(M):
    """The entries of ``M`` as a flat tuple of Python floats (row by row)."""
    return tuple(float(x) for x in np.asarray(M, dtype=float).ravel())


def _sqrt_any(x):
    return x ** 0.5 if isinstance(x, float) else np.sqrt(x)
