"""The controllers of the notes, sections 2-5, behind one interface (LQR: ``lqr``, MRAC: ``mrac``).

Every controller is built from what it *believes* about the vehicle (a scalar
:class:`~uuvlib.VehicleParams`, including the current ``model.v_c`` it
believes) and the sample period ``Ts``.  Then

>>> ctrl.reset()
>>> T = ctrl.update((p, v), r)

``p`` and ``v`` are floats (or arrays of shape ``(n,)``: one independent controller
memory per element); the returned thrust is saturated to ``+-model.T_max``.

Each law is written once, as a plain scalar function ``law(g, s, p, v, r, sig) -> T``
(``g``: the controller's constants, ``s``: its memory, updated in place, ``sig``: the
internal signals it reports) and compiled by numba (:mod:`uuvlib._jit`).  The same
function serves ``update()``, the compiled simulation loop, batches and the chapters'
math-meets-code checks.

Sign conventions: ``e = p - r`` (section 1, ``e = p - p_r``), and
``p_r' = p_r'' = 0`` as the notes assume.

Writing your own controller
---------------------------
Subclass :class:`Controller` and implement ``reset()`` (call ``super().reset()``) and
``update(x, r) -> T``; put the internal signals you want recorded in ``self.signals``
(a dict of floats, or lists of floats for a vector).  :func:`uuvlib.simulate` runs any
object with ``Ts``, ``reset()``, ``update(x, r)`` and ``signals`` in its plain Python loop.
"""

from __future__ import annotations

import numpy as np

from . import _validate as V
from ._jit import njit, on_arrays
from .params import VehicleParams
from .plant import drag
from .plant import sat as _sat

ANTIWINDUP = ("back-calculation", "notes", "none")
#: Integer codes of the anti-windup variants inside the kernels.
AW_BACK, AW_NOTES, AW_NONE = 0, 1, 2
PDOT = ("model", "measured")


def sat(u, limit):
    """Saturate ``u`` to ``[-limit, limit]`` (floats stay floats; arrays element-wise).

    Parameters
    ----------
    u : float or array_like
        +-inf saturate to +-limit; NaN is refused.
    limit : float or array_like, >= 0
        A negative limit is no saturation interval and is refused; ``inf``: no saturation.
    """
    # the fast path of a student's loop: two floats (NaN fails the comparisons)
    if (isinstance(u, (float, int)) and isinstance(limit, (float, int)) and not isinstance(u, bool)
            and not isinstance(limit, bool) and limit >= 0.0 and (u <= 0.0 or u > 0.0)):
        try:
            return _sat(float(u), float(limit))
        except OverflowError:       # an int too large for a float: the checks below say so
            pass
    u_arr = V.real_array("u", u, allow_inf=True, allowed=" a real number or array of real numbers")
    lim = V.real_array("limit", limit, low=0.0, allow_inf=True,
                       allowed=" >= 0, a real number or array of real numbers (saturate to [-limit, limit])")
    try:
        shape = np.broadcast_shapes(u_arr.shape, lim.shape)
    except ValueError:
        raise ValueError(f"u and limit must have shapes that broadcast together; got {u_arr.shape} and "
                         f"{lim.shape}") from None
    if not shape:
        return _sat(float(u_arr), float(lim))
    # sat(u, limit) = min(max(u, -limit), limit), element-wise
    return np.minimum(np.maximum(u_arr, -lim), lim)


#: Sample periods every controller accepts (s): from 1 microsecond (a 1 MHz loop) to 10 s, well past
#: the coarsest period at which any law of the notes still holds the vehicle (about 1 s).
TS_RANGE = (1e-6, 10.0)


class Controller:
    """Base class: ``reset()``, ``update(x, r) -> T``, ``replace(**gains)``.

    Parameters
    ----------
    model : VehicleParams
        What the controller believes about the vehicle (a single vehicle).
    Ts : float, s, in [1e-6, 10]
        Sample period (:data:`TS_RANGE`).

    Subclasses define ``name``, ``gain_names`` and ``internals`` (the names of the
    internal signals that :func:`uuvlib.simulate` records, e.g. the integrator state).

    The built-in controllers also define a compiled law (``_law``) with its constants
    ``_g`` and memory ``_s``; :func:`uuvlib.simulate` then runs them in the compiled
    loop.  A subclass of your own needs none of that: it runs in the plain loop.
    """

    name = "controller"
    gain_names: tuple = ()
    internals: tuple = ()
    #: The compiled law (built-in controllers) and the size of its memory.
    _law = None
    _state_size = 0
    #: ``(name, components)`` of the recorded signals; 0 components: a scalar.
    _layout: tuple = ()
    #: How many numbers the law writes to ``sig`` (from ``_layout``, set per class).
    _n_signals = 0

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls._n_signals = sum(max(1, c) for _, c in cls._layout)

    def __init__(self, model: VehicleParams, Ts: float):
        if not isinstance(model, VehicleParams):
            raise TypeError(f"model must be a uuvlib.VehicleParams (what the controller believes); "
                            f"got {type(model).__name__}")
        if model.is_batch:
            raise ValueError(f"model must be a single vehicle (scalar VehicleParams); got a batch of n={model.n}. "
                             "Pass the batch as the plant to simulate() instead.")
        object.__setattr__(self, "_frozen", False)
        self.model = model
        self.Ts = V.real_scalar("Ts", Ts, low=TS_RANGE[0], high=TS_RANGE[1], unit="s")
        self.signals = {}

    #: Design attributes computed at construction from the parameters: ``{name: (what it comes from)}``.
    derived: dict = {}
    #: What changes while the controller runs (``reset()``, ``update()``, the simulation loop).
    _RUNTIME = frozenset({"signals", "_s", "_S", "_frozen"})

    # design attributes are fixed at construction: a slider builds a new controller with replace()
    def __setattr__(self, name, value):
        self._refuse_change(name)
        object.__setattr__(self, name, value)

    def __delattr__(self, name):
        self._refuse_change(name)
        object.__delattr__(self, name)

    def _refuse_change(self, name):
        d = self.__dict__
        if not d.get("_frozen", False) or name in self._RUNTIME:
            return
        cls = type(self).__name__
        if name in self.gain_names or name in ("model", "Ts"):
            raise AttributeError(f"{cls}.{name} is fixed at construction (the compiled law already uses it); "
                                 f"build a new controller: ctrl.replace({name}=...)")
        if name in self.derived:
            src = self.derived[name]
            raise AttributeError(f"{cls}.{name} is fixed at construction (derived from {', '.join(src)}; the "
                                 f"compiled law already uses it); build a new controller with other values: "
                                 f"ctrl.replace({src[0]}=...)")
        if name in d.get("_fixed", ()):
            raise AttributeError(f"{cls}.{name} is fixed at construction (the compiled law already uses it); "
                                 f"build a new controller with ctrl.replace(...) of its parameters "
                                 f"({', '.join(('model', 'Ts') + tuple(self.gain_names))})")

    def _freeze(self):
        # everything set so far is design: fixed from now on (attributes a subclass adds later are its own)
        object.__setattr__(self, "_fixed", frozenset(self.__dict__) - self._RUNTIME)
        object.__setattr__(self, "_frozen", True)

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
        if self._law is not None:
            self._s = np.zeros(self._state_size)
            self._S = None      # memory per element when update() is called with arrays
            self._initial_state(self._s)

    def _initial_state(self, s):
        """Write the memory a reset controller starts from (zeros unless a law says otherwise)."""

    def update(self, x, r):
        """Thrust (N) for the state ``x = (p, v)`` (m, m/s) and reference ``r`` (m)."""
        if self._law is None:
            raise NotImplementedError(f"{type(self).__name__}.update(x, r) must return the thrust (N)")
        try:
            p, v = x
        except (TypeError, ValueError):
            raise TypeError(f"x must be the state (p, v) in (m, m/s); got {x!r:.60}") from None
        # one call from Python: the law's plain-Python source (the same function the compiled loop runs,
        # a few microseconds here, without a compiled dispatch per call)
        law = on_arrays(self._law)
        if np.ndim(p) == 0 and np.ndim(v) == 0 and np.ndim(r) == 0:
            sig = np.empty(self._n_signals)
            T = law(self._g, self._s, _real("x[0] (p)", p), _real("x[1] (v)", v), _real("r", r), sig)
            self.signals = self._unpack(sig)
            return float(T)
        # arrays: one memory per element, the same law on each
        p, v, r = np.broadcast_arrays(*(_real_array(name, a) for name, a in (("x[0] (p)", p), ("x[1] (v)", v),
                                                                              ("r", r))))
        n = p.size
        if self._S is None or self._S.shape[0] != n:
            self._S = np.repeat(self._s[None, :], n, axis=0)
        sig = np.empty((n, self._n_signals))
        T = np.empty(n)
        for i in range(n):
            T[i] = law(self._g, self._S[i], float(p.flat[i]), float(v.flat[i]), float(r.flat[i]), sig[i])
        self.signals = self._unpack(sig.T)
        return T.reshape(p.shape)

    # the law's memory by index: s[i] for one controller, a column of the per-element memory after
    # update() with arrays; setting an array gives each element its own memory
    def _memory_get(self, i):
        return self._s[i] if self._S is None else self._S[:, i].copy()

    def _memory_set(self, name, i, value, unit):
        if np.ndim(value) == 0:
            self._s[i] = V.real_scalar(name, value, unit=unit)
            if self._S is not None:
                self._S[:, i] = self._s[i]
            return
        arr = V.real_array(name, value, ndim=1, unit=unit)
        if self._S is None or self._S.shape[0] != arr.size:
            self._S = np.repeat(self._s[None, :], arr.size, axis=0)
        self._S[:, i] = arr

    def _unpack(self, sig):
        """Signals dict from a row of the law's ``sig`` output (floats, or lists for vectors)."""
        out, i = {}, 0
        if isinstance(sig, np.ndarray) and sig.ndim == 1:      # one controller: floats in one call
            vals = sig.tolist()
            for name, comps in self._layout:
                out[name] = vals[i:i + comps] if comps else vals[i]
                i += max(1, comps)
            return out
        for name, comps in self._layout:
            if comps:
                out[name] = [_item(sig[i + j]) for j in range(comps)]
                i += comps
            else:
                out[name] = _item(sig[i])
                i += 1
        return out

    def __repr__(self):
        g = ", ".join(f"{k}={v!r}" if not isinstance(v, np.ndarray) else f"{k}=array{v.shape}"
                      for k, v in self.gains.items())
        return f"{type(self).__name__}(Ts={self.Ts}, {g})"


#: What update() accepts: positions and references within 1e9 m, speeds within 1e6 m/s (the simulation loop
#: calls a run diverged beyond that speed); far beyond any vehicle, and no law overflows inside them.
STATE_LIMITS = {"x[0] (p)": (1e9, "m"), "x[1] (v)": (1e6, "m/s"), "r": (1e9, "m")}


def _real(name, value):
    """A float from a real scalar (int, float, numpy real) within :data:`STATE_LIMITS`; booleans, strings,
    complex numbers, NaN and inf refused."""
    bound, unit = STATE_LIMITS[name]
    if isinstance(value, float) and -bound <= value <= bound:      # the fast path (NaN fails the comparison)
        return value
    return V.real_scalar(name, value, low=-bound, high=bound, unit=unit)


def _real_array(name, value):
    bound, unit = STATE_LIMITS[name]
    arr = V.real_array(name, value, allowed=f" a real number or array of real numbers in [{-bound:g}, {bound:g}] {unit}")
    if np.any(np.abs(arr) > bound):
        raise ValueError(f"{name} must be in [{-bound:g}, {bound:g}] {unit}; got {V._describe(value)}")
    return arr


class _Memory:
    """One slot ``s[index]`` of a compiled law's memory, as an attribute (settable, float or one per element)."""

    def __init__(self, index, unit, doc):
        self.index, self.unit, self.__doc__ = index, unit, doc

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, owner=None):
        return self if obj is None else obj._memory_get(self.index)

    def __set__(self, obj, value):
        obj._memory_set(self.name, self.index, value, self.unit)


def _item(x):
    return float(x) if np.ndim(x) == 0 else np.array(x)


def _constants(*values):
    """The constants of a compiled law as a read-only float array."""
    g = np.array([float(x) for x in values])
    g.setflags(write=False)
    return g


# ---------------------------------------------------------------------------
# The dirty derivative of section 2's listing, shared by PID and the pdot="measured" laws
# ---------------------------------------------------------------------------
@njit
def dirty_derivative(s, i, p, beta, gain2):
    """``d_k = beta d_{k-1} + 2/(2 sigma + Ts) (p_k - p_{k-1})``; memory ``s[i:i+3] = (p_{k-1}, d, started)``.

    ``beta = (2 sigma - Ts)/(2 sigma + Ts)``, ``gain2 = 2/(2 sigma + Ts)``: the Tustin
    discretization of ``s/(sigma s + 1)``.  The first sample starts the filter without a kick.
    """
    # (p_{k-1} read and "started" written whatever the test gives: a load or a store under a condition
    # keeps a batch's loop over vehicles scalar)
    p_prev = s[i]
    if s[i + 2] == 0.0:
        p_prev = p
    s[i + 2] = 1.0
    # d_k = beta d_{k-1} + gain2 (p_k - p_{k-1})
    s[i + 1] = beta * s[i + 1] + gain2 * (p - p_prev)
    s[i] = p
    return s[i + 1]


@njit
def integrator_antiwindup(aw, Ts, k1, T_unsat, T):
    """Correction of the integrator ``x_I`` after saturation (PID, LQR and MRAC; listings of sections 2 and 6).

    ``k1`` is the gain on ``x_I`` in ``T`` (``k_i`` of the PID, ``K_1`` of the LQR).  "back-calculation":
    ``x_I += Ts/k1 (T_unsat - T)``; with ``T = -k1 x_I + ...`` it pulls ``T_unsat`` toward ``T``.
    "notes": the listings' ``x_I += Ts/k1 (T - T_unsat)``, which feeds windup (ERRATA.md, E4).
    The correction is returned, not added, so that a batch's loop over vehicles has no conditional
    store and stays SIMD.
    """
    if k1 == 0.0:
        return 0.0
    if aw == AW_BACK:
        return Ts / k1 * (T_unsat - T)
    if aw == AW_NOTES:
        return Ts / k1 * (T - T_unsat)
    return 0.0


def _filter_gains(sigma, Ts):
    # beta = (2 sigma - Ts)/(2 sigma + Ts), gain2 = 2/(2 sigma + Ts), section 2 listing
    return (2.0 * sigma - Ts) / (2.0 * sigma + Ts), 2.0 / (2.0 * sigma + Ts)


# ---------------------------------------------------------------------------
# Section 2: PID
# ---------------------------------------------------------------------------
@njit
def pid_law(g, s, p, v, r, sig):
    """PID of section 2, eq. (2).  ``g = (Ts, kp, ki, kd, dirty, beta, gain2, T_max, antiwindup)``;
    memory ``s = (integrator, e_{k-1}, p_{k-1}, pdot, started)``; ``sig = (integrator, T_unsat)``."""
    Ts, kp, ki, kd = g[0], g[1], g[2], g[3]
    T_max, aw = g[7], g[8]
    # e = p - p_r
    error = p - r
    # trapezoidal rule: I_k = I_{k-1} + Ts/2 (e_k + e_{k-1})
    increment = Ts / 2.0 * (error + s[1])
    if aw == AW_NOTES and not abs(v) < 0.5:
        # the notes' "crude anti-windup": integrate only while |v| < 0.5 m/s
        increment = 0.0
    s[0] = s[0] + increment
    s[1] = error
    if g[4] != 0.0:
        d = dirty_derivative(s, 2, p, g[5], g[6])
    else:
        d = v
    # T = -k_p e - k_i int(e) - k_d v        (2)
    T_unsat = -kp * error - ki * s[0] - kd * d
    T = _sat(T_unsat, T_max)
    # back-calculation: I += Ts/k_i (T_unsat - T), which pulls T_unsat toward T (since T = -k_i I + ...);
    # "notes": the section 2 listing verbatim, I += Ts/k_i (T - T_unsat)
    s[0] = s[0] + integrator_antiwindup(aw, Ts, ki, T_unsat, T)
    sig[0] = s[0]
    sig[1] = T_unsat
    return T


class PID(Controller):
    """PID control of section 2, equation (2), with the notes' discrete-time details.

    ``T = -k_p e - k_i int(e) - k_d v``, with ``e = p - r``; the integral is the
    trapezoidal rule and the thrust is saturated at ``model.T_max``.

    Parameters
    ----------
    model : VehicleParams
        What the controller believes (only ``T_max`` is used).
    Ts : float, s, in [1e-6, 10]
        Sample period.
    kp : float, N/m, >= 0
    ki : float, N/(m s), >= 0
    kd : float, N s/m, >= 0
    sigma : float or None, s
        ``None`` (default): the derivative term uses the measured velocity
        ``v``, as in the notes' listing.  A number: a dirty derivative of the
        position with bandwidth ``1/sigma`` (:func:`dirty_derivative`); it
        estimates ``e' = v + v_c``.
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
    _law = staticmethod(pid_law)
    _state_size = 5
    _layout = (("integrator", 0), ("T_unsat", 0))

    def __init__(self, model, Ts=0.01, kp=40.0, ki=8.0, kd=40.0, sigma=None, antiwindup="back-calculation"):
        super().__init__(model, Ts)
        self.kp = V.nonnegative("kp", kp, "N/m")
        self.ki = V.nonnegative("ki", ki, "N/(m s)")
        self.kd = V.nonnegative("kd", kd, "N s/m")
        self.sigma = None if sigma is None else V.positive("sigma", sigma, "s")
        self.antiwindup = V.choice("antiwindup", antiwindup, ANTIWINDUP)
        beta, gain2 = (0.0, 0.0) if self.sigma is None else _filter_gains(self.sigma, self.Ts)
        self._g = _constants(self.Ts, self.kp, self.ki, self.kd, self.sigma is not None, beta, gain2,
                             self.model.T_max, ANTIWINDUP.index(self.antiwindup))
        self._freeze()
        self.reset()

    integrator = _Memory(0, "m s", "``int e dt`` (m s), including the anti-windup correction.")
    error_d1 = _Memory(1, "m", "``e`` at the previous sample (m), for the trapezoidal rule.")
    pdot = _Memory(3, "m/s", "The dirty derivative of ``p`` (m/s), when ``sigma`` is set.")


# ---------------------------------------------------------------------------
# The estimate of e' = p' that the model-based laws use
# ---------------------------------------------------------------------------
@njit
def _pdot(g, s, p, v, i_sigma):
    """``e' = p'``: ``v + v_c`` with the believed current (``pdot="model"``), or the dirty
    derivative of the measured ``p`` (``pdot="measured"``); constants at ``g[i_sigma:i_sigma+3]``
    = (measured, beta, gain2), memory at ``s[0:3]``."""
    if g[i_sigma] != 0.0:
        return dirty_derivative(s, 0, p, g[i_sigma + 1], g[i_sigma + 2])
    return v + g[5]


def _pdot_constants(pdot, sigma, Ts):
    pdot = V.choice("pdot", pdot, PDOT)
    sigma = V.positive("sigma", sigma, "s")
    beta, gain2 = _filter_gains(sigma, Ts)
    return pdot, sigma, (pdot == "measured", beta, gain2)


_PDOT_DOC = """pdot : {"model", "measured"}
    How the law gets ``e' = p' = v + v_c``.  "model" (default, the notes'
    law): ``v`` plus the *believed* current ``model.v_c``.  "measured": the
    dirty derivative of the measured position (bandwidth ``1/sigma``), which
    needs no belief about the current.
sigma : float, s
    Bandwidth of that dirty derivative (used with ``pdot="measured"``)."""


# ---------------------------------------------------------------------------
# Section 3: backstepping
# ---------------------------------------------------------------------------
@njit
def backstepping_law(g, s, p, v, r, sig):
    """Backstepping of section 3.  ``g = (k1, k2, m, mu1, mu2, v_c, alpha, T_max, measured, beta, gain2)``;
    ``sig = (zeta, pdot)``."""
    k1, k2, m, mu1, mu2, alpha, T_max = g[0], g[1], g[2], g[3], g[4], g[6], g[7]
    e = p - r
    # e' = p' = v + v_c (believed v_c, or measured)
    pd = _pdot(g, s, p, v, 8)
    # zeta = -v_c - k1 e, so  v - zeta = e' + k1 e
    v_minus_zeta = pd + k1 * e
    # zeta' = -k1 e'
    zeta_dot = -k1 * pd
    # T = m/alpha (-e + mu1/m v|v| + mu2/m v|v|^3 + zeta' - k2 (v - zeta))
    T_unsat = (m * (-e + zeta_dot - k2 * v_minus_zeta) + drag(v, mu1, mu2)) / alpha
    sig[0] = v - v_minus_zeta
    sig[1] = pd
    return _sat(T_unsat, T_max)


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
    Ts : float, s, in [1e-6, 10]
    k1 : float, 1/s, > 0
    k2 : float, 1/s, > 0
    {pdot}

    Notes
    -----
    Defaults k1 = 1, k2 = 2: a 1 m step asks for ``m/alpha (1 + k_2 k_1) = 37.5 N``
    at t = 0, inside ``T_max``; with the exact model the error dynamics in
    ``(e, v - zeta)`` have the characteristic polynomial
    ``s^2 + (k1 + k2) s + k1 k2 + 1 = s^2 + 3 s + 3`` (poles -1.5 +- 0.87j) and a
    1 m step settles (2 %) in about 2.5 s.
    """

    name = "Backstepping"
    gain_names = ("k1", "k2", "pdot", "sigma")
    internals = ("zeta", "pdot")
    _law = staticmethod(backstepping_law)
    _state_size = 3
    _layout = (("zeta", 0), ("pdot", 0))

    def __init__(self, model, Ts=0.01, k1=1.0, k2=2.0, pdot="model", sigma=0.05):
        super().__init__(model, Ts)
        self.k1 = V.positive("k1", k1, "1/s")
        self.k2 = V.positive("k2", k2, "1/s")
        self.pdot, self.sigma, filt = _pdot_constants(pdot, sigma, self.Ts)
        mdl = self.model
        self._g = _constants(self.k1, self.k2, mdl.m, mdl.mu1, mdl.mu2, mdl.v_c, mdl.alpha, mdl.T_max, *filt)
        self._freeze()
        self.reset()

    def steady_state_error(self, truth):
        """Predicted ``e = p - r`` (m) at equilibrium on the true vehicle; NaN where it does not hold.

        At equilibrium ``v = -v_c`` and ``alpha T = drag(v)``; with
        ``D = v_c_believed - v_c`` (0 with ``pdot="measured"``) the law gives
        ``e = -((k1 + k2) D + alpha_b/m_b (T* - T_ff)) / (1 + k1 k2)``, where
        ``T*`` is the true holding thrust and ``T_ff = drag_b(-v_c)/alpha_b``
        the believed one.  NaN where ``|T*| >= T_max`` or the equilibrium is
        unstable (cancelling an over-estimated drag slope removes damping);
        the verdict is local, see :func:`uuvlib.analysis.steady_state_error`.
        """
        from .analysis import steady_state_error
        return steady_state_error(self, truth)


# ---------------------------------------------------------------------------
# Section 4: feedback linearization
# ---------------------------------------------------------------------------
@njit
def feedback_linearization_law(g, s, p, v, r, sig):
    """Feedback linearization of section 4.  ``g = (k1, k2, m, mu1, mu2, v_c, alpha, T_max, measured,
    beta, gain2)``; ``sig = (nu, pdot)``."""
    k1, k2, m, mu1, mu2, alpha, T_max = g[0], g[1], g[2], g[3], g[4], g[6], g[7]
    # x1 = p - p_r,  x2 = e' = v + v_c (believed v_c, or measured)
    x1 = p - r
    x2 = _pdot(g, s, p, v, 8)
    # nu = -k1 x1 - k2 x2
    nu = -k1 * x1 - k2 * x2
    # T = m/alpha (mu1/m v|v| + mu2/m v|v|^3 + nu)
    T_unsat = (drag(v, mu1, mu2) + m * nu) / alpha
    sig[0] = nu
    sig[1] = x2
    return _sat(T_unsat, T_max)


class FeedbackLinearization(Controller):
    """Feedback linearizing control of section 4.

    ``x_1 = p - r``, ``x_2 = v + v_c``, ``nu = -k_1 x_1 - k_2 x_2``,
    ``T = m/alpha (mu1/m v|v| + mu2/m v|v|^3 + nu)``, with the believed
    parameters.  With the exact model the error obeys
    ``x_1'' + k_2 x_1' + k_1 x_1 = 0``.

    Parameters
    ----------
    model : VehicleParams
    Ts : float, s, in [1e-6, 10]
    k1 : float, 1/s^2, > 0   (``omega_n^2``)
    k2 : float, 1/s, > 0     (``2 zeta omega_n``)
    {pdot}

    Notes
    -----
    Defaults: omega_n = 1 rad/s, damping 0.9 (k1 = 1, k2 = 1.8): a 1 m step asks
    for ``m/alpha k_1 = 12.5 N``; settling (2 %) in about 4.7 s.
    Use :meth:`from_natural_frequency` to set ``omega_n`` and the damping ratio.
    """

    name = "Feedback linearization"
    gain_names = ("k1", "k2", "pdot", "sigma")
    internals = ("nu", "pdot")
    _law = staticmethod(feedback_linearization_law)
    _state_size = 3
    _layout = (("nu", 0), ("pdot", 0))

    def __init__(self, model, Ts=0.01, k1=1.0, k2=1.8, pdot="model", sigma=0.05):
        super().__init__(model, Ts)
        self.k1 = V.positive("k1", k1, "1/s^2")
        self.k2 = V.positive("k2", k2, "1/s")
        self.pdot, self.sigma, filt = _pdot_constants(pdot, sigma, self.Ts)
        mdl = self.model
        self._g = _constants(self.k1, self.k2, mdl.m, mdl.mu1, mdl.mu2, mdl.v_c, mdl.alpha, mdl.T_max, *filt)
        self._freeze()
        self.reset()

    @classmethod
    def from_natural_frequency(cls, model, Ts=0.01, omega_n=1.0, damping=0.9, **kwargs):
        """``k_1 = omega_n^2``, ``k_2 = 2 zeta omega_n`` (section 4); ``omega_n`` (rad/s) and ``damping`` in
        [1e-100, 1e100], so that both gains are positive floats."""
        # in [1e-100, 1e100]: k1 = omega_n^2 and k2 = 2 zeta omega_n are then positive floats
        omega_n = V.real_scalar("omega_n", omega_n, low=1e-100, high=1e100, unit="rad/s")
        damping = V.real_scalar("damping", damping, low=1e-100, high=1e100)
        return cls(model, Ts, k1=omega_n ** 2, k2=2.0 * damping * omega_n, **kwargs)

    def steady_state_error(self, truth):
        """Predicted equilibrium error (m): ``e = -(k2 D + alpha_b/m_b (T* - T_ff)) / k1``; NaN where it does not hold.

        Same notation and the same NaN rule as :meth:`Backstepping.steady_state_error`
        (:func:`uuvlib.analysis.steady_state_error`).
        """
        from .analysis import steady_state_error
        return steady_state_error(self, truth)


# ---------------------------------------------------------------------------
# Section 5: sliding mode
# ---------------------------------------------------------------------------
@njit
def sliding_mode_rho(v, k_s, m_max, mu1_max, mu2_max, v_c_max, alpha_min):
    """``rho(x)`` (N) of section 5, the bound the switching gain must dominate."""
    av = abs(v)
    # rho(x) = 1/alpha_min (mu1 v^2 + mu2 v^4 + k_s m_max (|v| + v_c,max))
    return (mu1_max * av * av + mu2_max * av * av * av * av + k_s * m_max * (av + v_c_max)) / alpha_min


@njit
def sliding_mode_law(g, s, p, v, r, sig):
    """Sliding mode of section 5 with the boundary layer.  ``g = (k_s, beta0, m_max, mu1_max, mu2_max,
    v_c, alpha_min, T_max, measured, beta, gain2, eps, v_c_max)``; ``sig = (s, rho, pdot)``."""
    k_s, beta0, m_max, mu1_max, mu2_max, alpha_min, T_max = g[0], g[1], g[2], g[3], g[4], g[6], g[7]
    eps, v_c_max = g[11], g[12]
    e = p - r
    # e' = v + v_c (believed v_c, or measured)
    pd = _pdot(g, s, p, v, 8)
    # s = e' + k_s e = v + v_c + k_s e
    s_ = pd + k_s * e
    rho_x = sliding_mode_rho(v, k_s, m_max, mu1_max, mu2_max, v_c_max, alpha_min)
    # T = -(rho(x) + beta0) sat(s/eps)
    T_unsat = -(rho_x + beta0) * _sat(s_ / eps, 1.0)
    sig[0] = s_
    sig[1] = rho_x
    sig[2] = pd
    return _sat(T_unsat, T_max)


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
    Ts : float, s, in [1e-6, 10]
    k_s : float, 1/s, > 0
        Slope of the sliding surface; on ``s = 0``, ``e' = -k_s e``.
    beta0 : float, N, > 0
        Extra gain; outside the layer ``|s|' <= -alpha/m beta0``.
    eps : float, m/s, > 0
        Boundary-layer width; ultimate bound ``|e| <= eps/k_s`` when the
        estimate of ``e'`` is right.
    spread : float in [0, 1)
        Parameter uncertainty the bounds cover (0.2: the notes' +-20 %).
    v_c_max : float, m/s, >= 0
        Bound on the magnitude of the *true* current, ``|v_c| <= v_c_max``:
        ``s'`` contains ``k_s (v + v_c)`` with the true ``v_c``, whatever the
        controller believes.  0.5 m/s covers section 9's current.
    rho : {{"derived", "notes"}}
        "derived" (default) uses ``mu_i,max``; "notes" uses the nominal
        ``mu_i`` as printed in section 5, which does not bound the drag of a
        heavier-drag vehicle (ERRATA.md, E7).
    {pdot}

    Notes
    -----
    Defaults k_s = 1, beta0 = 5, eps = 0.05: at Ts = 0.01 the discrete
    boundary layer is stable while ``b (rho + beta0)/eps Ts < 2``; the layer
    gives ``|e| <= 0.05 m`` in the worst case and zero error when the current is
    known and there is none.
    """

    name = "Sliding mode"
    gain_names = ("k_s", "beta0", "eps", "spread", "v_c_max", "rho", "pdot", "sigma")
    derived = {"alpha_min": ("spread", "model"), "m_max": ("spread", "model"),
               "mu1_max": ("spread", "model", "rho"), "mu2_max": ("spread", "model", "rho")}
    internals = ("s", "rho_x", "pdot")
    _law = staticmethod(sliding_mode_law)
    _state_size = 3
    _layout = (("s", 0), ("rho_x", 0), ("pdot", 0))

    def __init__(self, model, Ts=0.01, k_s=1.0, beta0=5.0, eps=0.05, spread=0.2, v_c_max=0.5, rho="derived",
                 pdot="model", sigma=0.05):
        super().__init__(model, Ts)
        self.k_s = V.positive("k_s", k_s, "1/s")
        self.beta0 = V.positive("beta0", beta0, "N")
        self.eps = V.positive("eps", eps, "m/s")
        self.spread = V.real_scalar("spread", spread, low=0.0, high=1.0, high_open=True)
        self.v_c_max = V.nonnegative("v_c_max", v_c_max, "m/s")
        self.rho = V.choice("rho", rho, ("derived", "notes"))
        self.pdot, self.sigma, filt = _pdot_constants(pdot, sigma, self.Ts)
        mdl = self.model
        up = 1.0 + self.spread
        self.alpha_min = (1.0 - self.spread) * mdl.alpha
        self.m_max = up * mdl.m
        self.mu1_max = up * mdl.mu1 if self.rho == "derived" else mdl.mu1
        self.mu2_max = up * mdl.mu2 if self.rho == "derived" else mdl.mu2
        self._g = _constants(self.k_s, self.beta0, self.m_max, self.mu1_max, self.mu2_max, mdl.v_c,
                             self.alpha_min, mdl.T_max, *filt, self.eps, self.v_c_max)
        self._freeze()
        self.reset()

    def rho_of(self, v):
        """``rho`` (N) at velocity ``v`` (m/s)."""
        v = V.real_array("v", v, unit="m/s", allowed=" a real number or array of real numbers (m/s)")
        with np.errstate(over="ignore", invalid="ignore"):
            out = on_arrays(sliding_mode_rho)(v, self.k_s, self.m_max, self.mu1_max, self.mu2_max, self.v_c_max,
                                              self.alpha_min)
        if not np.all(np.isfinite(out)):
            raise ValueError(f"v is too large: rho(v) overflows a float (|v| up to about 1e75 m/s); got {V._describe(v)}")
        return out

    def steady_state_error(self, truth):
        """Predicted equilibrium error (m) inside the boundary layer; NaN where it does not hold.

        At equilibrium ``v = -v_c``, ``T = T*`` and ``T = -(rho + beta0) s/eps``,
        so ``s = -eps T*/(rho(-v_c) + beta0)`` and ``e = (s - D)/k_s`` with
        ``D = v_c_believed - v_c`` (0 with ``pdot="measured"``).  With ``D = 0``
        this is inside the notes' ultimate bound ``|e| <= eps/k_s``.  NaN where
        ``|T*|`` reaches ``T_max`` or ``rho + beta0`` (no equilibrium inside the
        layer) or the sampled layer is unstable (``eps`` too thin for ``Ts``);
        see :func:`uuvlib.analysis.steady_state_error`.
        """
        from .analysis import steady_state_error
        return steady_state_error(self, truth)

    def ultimate_bound(self):
        """The notes' ultimate bound ``eps / k_s`` on ``|e|`` (m), section 5."""
        return self.eps / self.k_s


def _with_pdot_doc(doc):
    """Insert :data:`_PDOT_DOC` at ``{pdot}`` with that line's indentation (docstrings are dedented at
    compile time from Python 3.13 on, not before, so the indentation is read, not assumed)."""
    lines = doc.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.strip() == "{pdot}")
    indent = lines[i][:len(lines[i]) - len(lines[i].lstrip())]
    lines[i:i + 1] = [indent + ln for ln in _PDOT_DOC.splitlines()]
    return "\n".join(lines).replace("{{", "{").replace("}}", "}")


for _cls in (Backstepping, FeedbackLinearization, SlidingMode):
    _cls.__doc__ = _with_pdot_doc(_cls.__doc__)
del _cls

