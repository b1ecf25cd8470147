"""One simulation loop for every controller and for batches of vehicles.

The controller runs every ``Ts`` and its thrust is held (zero-order hold, as in the
notes' code) while the plant (:mod:`uuvlib.plant`) is integrated between samples
with classical Runge-Kutta (``substeps`` steps of ``Ts/substeps``).  The plant
saturates thrust at its own ``T_max``.  Measurement noise, if asked for, is added to
what the controller reads, never to the plant's state.

The six built-in controllers run in :func:`run_vehicles`, a compiled loop over
vehicles that calls the controller's one compiled law; any other object with ``Ts``,
``reset()``, ``update(x, r)`` and ``signals`` (e.g. a student's subclass of
:class:`~uuvlib.Controller`) runs in :func:`_run_python`, the same loop in plain Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _validate as V
from ._jit import njit
from .controllers import (Controller, backstepping_law, feedback_linearization_law, pid_law,
                          sliding_mode_law)
from .lqr import lqr_law
from .mrac import mrac_law
from .params import VehicleParams
from .plant import rk4_step
from .plant import sat as _sat


class SimulationDiverged(FloatingPointError, ValueError):
    """The state became non-finite; the message names the time, the vehicle and the controller."""


@dataclass(frozen=True, eq=False)
class SimResult:
    """Arrays of one run: shape ``(k,)``, or ``(n, k)`` for a batch plant.

    Attributes
    ----------
    t : (k,) time, s
    p : position, m
    v : water-relative velocity, m/s
    thrust : applied (saturated) thrust, N
    r : (k,) reference, m
    signals : dict of the controller's internal signals (e.g. ``"integrator"``);
        each an array with the time axis last but one for vector signals
        (``theta_hat``: ``(k, 3)`` or ``(n, k, 3)``).
    controller : the controller that was run
    plant : the true VehicleParams
    x0 : the initial state
    p_meas, v_meas : what the controller measured (``p``, ``v`` plus the noise; the same
        arrays as ``p``, ``v`` when there was no noise)
    noise : ``(sigma_p, sigma_v)`` of the run, or None
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    thrust: np.ndarray
    r: np.ndarray
    signals: dict
    controller: Controller
    plant: VehicleParams
    x0: tuple = field(default=(0.0, 0.0))
    p_meas: np.ndarray = None
    v_meas: np.ndarray = None
    noise: tuple = None

    @property
    def e(self):
        """Tracking error ``p - r``, m."""
        return self.p - self.r

    def metrics(self, threshold: float = 0.02):
        """Step metrics (see :func:`uuvlib.metrics.step_metrics`)."""
        from .metrics import step_metrics
        return step_metrics(self, threshold=threshold)


def _reference_samples(reference, t):
    if callable(reference):
        try:
            vals = np.array([reference(float(tk)) for tk in t], dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"reference(t) must return a real number for every t; {exc}") from None
        if vals.shape != t.shape:
            raise ValueError(f"reference(t) must return a scalar; got shape {vals.shape[1:]}")
        V.real_array("reference(t)", vals, unit="m")
        return vals
    r = V.real_scalar("reference", reference, unit="m")
    return np.full(t.shape, r)


#: Upper limit of the automatic substeps (a plant that needs more is refused with a message).
MAX_AUTO_SUBSTEPS = 2000


def _auto_substeps(plant, Ts, v0_max):
    """Fewest RK4 steps per sample with ``h |df/dv| <= 0.5`` for every speed the plant can reach."""
    v_top = 1.05 * max(v0_max, float(np.max(plant.max_speed)))
    # df/dv of -(mu1 v|v| + mu2 v|v|^3)/m is -(2 mu1 |v| + 4 mu2 |v|^3)/m
    lam = float(np.max((2.0 * plant.mu1 * v_top + 4.0 * plant.mu2 * v_top ** 3) / plant.m))
    need = math.ceil(Ts * lam / 0.5) if math.isfinite(lam) else math.inf
    if need > MAX_AUTO_SUBSTEPS:
        raise ValueError(f"this plant needs more than {MAX_AUTO_SUBSTEPS} RK4 substeps per sample to be integrated "
                         f"accurately (|df/dv| up to {lam:.3g} 1/s at |v| = {v_top:.3g} m/s, Ts = {Ts} s); "
                         "pass substeps= explicitly, or lower Ts, x0's speed or T_max")
    return int(max(1, need))


def square_wave(amplitude=1.0, period=20.0, offset=0.0):
    """``r(t)``: a square wave between ``offset +- amplitude`` (the notes' test signal).

    Starts high: ``r = offset + amplitude`` for ``0 <= t < period/2``.
    """
    amplitude = V.real_scalar("amplitude", amplitude, unit="m")
    period = V.positive("period", period, "s")
    offset = V.real_scalar("offset", offset, unit="m")

    def r(t):
        return offset + (amplitude if (t % period) < period / 2.0 else -amplitude)

    return r


# ---------------------------------------------------------------------------
# The compiled loop
# ---------------------------------------------------------------------------
#: The built-in laws, in the order of the chapters; a law's index is its code in the loop.
LAWS = (pid_law, backstepping_law, feedback_linearization_law, sliding_mode_law, lqr_law, mrac_law)


@njit
def _law(kind, g, s, p, v, r, sig):
    """Call built-in law number ``kind`` (an index into :data:`LAWS`)."""
    if kind == 0:
        return pid_law(g, s, p, v, r, sig)
    if kind == 1:
        return backstepping_law(g, s, p, v, r, sig)
    if kind == 2:
        return feedback_linearization_law(g, s, p, v, r, sig)
    if kind == 3:
        return sliding_mode_law(g, s, p, v, r, sig)
    if kind == 4:
        return lqr_law(g, s, p, v, r, sig)
    return mrac_law(g, s, p, v, r, sig)


@njit
def run_vehicles(kind, g, S, plant, x0, r, noise, sigma, substeps, Ts, record_every, P, Vv, T_out, SIG, PM, VM):
    """Simulate ``n`` vehicles, one after the other, with the same law and constants.

    ``S``: (n, state) controller memory, updated in place; ``plant``: (n, 6) rows
    ``(m, mu1, mu2, alpha, T_max, v_c)``; ``x0``: (n, 2); ``r``: (N+1,) reference samples;
    ``noise``: (n, 2, N+1) standard normal draws (or an empty array: no noise), scaled by
    ``sigma = (sigma_p, sigma_v)``.  Outputs, written in place:
    ``P, Vv, T_out, PM, VM``: (n, K); ``SIG``: (n, K, signals).  Returns, per vehicle, the sample
    index at which the state became non-finite (or ``|v| > 1e6`` m/s), or -1.
    """
    n = S.shape[0]
    N = r.shape[0] - 1
    h = Ts / substeps
    status = np.full(n, -1)
    noisy = noise.shape[0] > 0
    sig = np.empty(SIG.shape[2])
    for i in range(n):
        m, mu1, mu2, alpha, T_max, v_c = plant[i, 0], plant[i, 1], plant[i, 2], plant[i, 3], plant[i, 4], plant[i, 5]
        p, v = x0[i, 0], x0[i, 1]
        s = S[i]
        j = 0
        for k in range(N + 1):
            # what the controller reads: the state plus the sensor noise
            pm, vm = p, v
            if noisy:
                pm = p + sigma[0] * noise[i, 0, k]
                vm = v + sigma[1] * noise[i, 1, k]
            # the plant saturates thrust at its own T_max
            T = _sat(_law(kind, g, s, pm, vm, r[k], sig), T_max)
            if k % record_every == 0 or k == N:
                P[i, j], Vv[i, j], T_out[i, j], PM[i, j], VM[i, j] = p, v, T, pm, vm
                SIG[i, j, :] = sig
                j += 1
            if k == N:
                break
            # zero-order hold: T is constant over the sample
            for _ in range(substeps):
                p, v = rk4_step(p, v, T, h, m, mu1, mu2, alpha, v_c)
            # abs(v) < 1e6 is False for NaN and inf too
            if not (abs(v) < 1e6 and abs(p) < 1e300):
                status[i] = k + 1
                break
    return status


# ---------------------------------------------------------------------------
# The same loop in plain Python, for any controller object
# ---------------------------------------------------------------------------
_rk4_py = getattr(rk4_step, "py_func", rk4_step)


def _run_python(controller, plant_rows, x0, r, noise, sigma, substeps, Ts, record_every, batch):
    """The loop of :func:`run_vehicles` in Python, calling ``controller.update`` (vectorized over a batch)."""
    N = r.shape[0] - 1
    h = Ts / substeps
    m, mu1, mu2, alpha, T_max, v_c = (plant_rows[:, c] for c in range(6))
    if not batch:
        m, mu1, mu2, alpha, T_max, v_c = (float(a[0]) for a in (m, mu1, mu2, alpha, T_max, v_c))
        p, v = float(x0[0, 0]), float(x0[0, 1])
    else:
        p, v = x0[:, 0].copy(), x0[:, 1].copy()
    rows = {"p": [], "v": [], "T": [], "pm": [], "vm": []}
    sigs = []
    update = controller.update
    k = 0
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(N + 1):
            pm, vm = p, v
            if noise is not None:
                pm = p + sigma[0] * (noise[:, 0, k] if batch else noise[0, 0, k])
                vm = v + sigma[1] * (noise[:, 1, k] if batch else noise[0, 1, k])
            T = _check_thrust(update((pm, vm), float(r[k])), controller, batch)
            T = np.minimum(np.maximum(T, -T_max), T_max) if batch else _sat(T, T_max)
            if k % record_every == 0 or k == N:
                for key, val in (("p", p), ("v", v), ("T", T), ("pm", pm), ("vm", vm)):
                    rows[key].append(val)
                sigs.append(dict(getattr(controller, "signals", {}) or {}))
            if k == N:
                break
            for _ in range(substeps):
                p, v = _rk4_py(p, v, T, h, m, mu1, mu2, alpha, v_c)
            if not (np.all(np.abs(v) < 1e6) and np.all(np.abs(p) < 1e300)):
                bad = np.flatnonzero(~((np.abs(np.atleast_1d(v)) < 1e6) & (np.abs(np.atleast_1d(p)) < 1e300)))
                return None, (k + 1, bad)
    out = {key: np.array(val, dtype=float) for key, val in rows.items()}
    if batch:
        out = {key: val.T for key, val in out.items()}
    signals = {}
    for name in (sigs[0] if sigs else {}):
        try:
            a = np.array([sg[name] for sg in sigs], dtype=float)
        except (KeyError, TypeError, ValueError):
            continue            # a signal that is not numbers on every sample is not recorded
        if batch:
            # (K, n) -> (n, K); a vector signal recorded as (K, comps, n) -> (n, K, comps)
            a = np.moveaxis(a, -1, 0) if a.ndim == 2 else np.moveaxis(a, (0, 1, 2), (1, 2, 0))
        signals[name] = a
    return (out, signals), None


def _check_thrust(T, controller, batch):
    try:
        T = np.asarray(T, dtype=float) if batch else float(T)
    except (TypeError, ValueError):
        raise TypeError(f"{type(controller).__name__}.update(x, r) must return the thrust as a real number (N); "
                        f"got {type(T).__name__} {T!r:.60}") from None
    return T


def _check_protocol(controller):
    missing = [name for name in ("Ts", "reset", "update", "signals") if not hasattr(controller, name)]
    if missing:
        raise TypeError(f"controller must be a uuvlib controller (PID, Backstepping, ...) or an object with Ts, "
                        f"reset(), update(x, r) and signals (e.g. a subclass of uuvlib.Controller); "
                        f"{type(controller).__name__} has no {', '.join(missing)}")
    for name in ("reset", "update"):
        if not callable(getattr(controller, name)):
            raise TypeError(f"controller.{name} must be a method; got {type(getattr(controller, name)).__name__}")


# ---------------------------------------------------------------------------
# Noise
# ---------------------------------------------------------------------------
_NOISE_CACHE: dict = {}
_NO_NOISE = np.empty((0, 2, 0))
_NO_NOISE.setflags(write=False)      # read-only like the cached draws: one compiled signature


def _standard_noise(seed, n, N):
    """(n, 2, N+1) standard normal draws, one independent stream per vehicle; cached for an int seed."""
    key = (seed, n, N) if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) else None
    if key is not None and key in _NOISE_CACHE:
        return _NOISE_CACHE[key]
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, 2, N + 1))
    z.setflags(write=False)
    if key is not None:
        if len(_NOISE_CACHE) >= 8:
            _NOISE_CACHE.pop(next(iter(_NOISE_CACHE)))
        _NOISE_CACHE[key] = z
    return z


def _noise_pair(noise):
    if noise is None:
        return None
    if isinstance(noise, (str, bytes)) or np.ndim(noise) != 1 or len(noise) != 2:
        raise ValueError(f"noise must be a pair (sigma_p, sigma_v) in (m, m/s), each >= 0, or None; got {noise!r}")
    return (V.nonnegative("noise[0] (sigma_p)", noise[0], "m"), V.nonnegative("noise[1] (sigma_v)", noise[1], "m/s"))


# ---------------------------------------------------------------------------
def simulate(controller: Controller, plant: VehicleParams, reference=1.0, t_final: float = 20.0,
             Ts: float | None = None, x0=(0.0, 0.0), substeps: int | None = None, record_every: int = 1,
             noise=None, seed=None) -> SimResult:
    """Closed-loop simulation of ``controller`` on the true vehicle ``plant``.

    Parameters
    ----------
    controller : Controller
        Any of the six controllers, or any object with ``Ts``, ``reset()``,
        ``update(x, r)`` and ``signals``; ``reset()`` is called first.
    plant : VehicleParams
        The truth, scalar or a batch of ``n`` vehicles.
    reference : float or callable
        The reference position ``r`` (m): a constant (a step at t = 0) or ``r(t)``.
    t_final : float, s
        Final time; ``t_final >= Ts``.
    Ts : float, s, optional
        Sample period; must equal ``controller.Ts`` (the default).
    x0 : (p0, v0), m and m/s
        Initial state; floats, or arrays of shape (n,) for a batch.
    substeps : int >= 1, optional
        Runge-Kutta steps per sample.  Default: the fewest that keep
        ``h |df/dv| <= 0.5`` up to the fastest speed the plant can reach
        (``max(|v0|, max_speed)``), which is 1 for the notes' vehicle at
        Ts = 0.01 s (error against a tight ``solve_ivp`` below 1e-6 m).
    record_every : int >= 1
        Keep every ``record_every``-th sample, and the last one (decimation for long runs).
    noise : (sigma_p, sigma_v) or None
        Standard deviations (m, m/s) of white measurement noise, sampled at ``Ts`` and
        added to the position and velocity the controller reads (never to the plant's
        state).  Independent for each vehicle of a batch.
    seed : int or numpy Generator, optional
        Seed of the noise (the same seed gives the same noise).

    Returns
    -------
    SimResult

    Raises
    ------
    SimulationDiverged
        If the state becomes non-finite; names the time, the vehicle and the controller.
    """
    # the compiled loop runs a built-in law; a subclass that overrides update() runs in the plain loop
    builtin = (isinstance(controller, Controller) and type(controller)._law in LAWS
               and type(controller).update is Controller.update)
    if not builtin:
        _check_protocol(controller)
    if not isinstance(plant, VehicleParams):
        raise TypeError(f"plant must be a uuvlib.VehicleParams (the true vehicle); got {type(plant).__name__}")
    Ts_c = V.positive("controller.Ts", controller.Ts, "s")
    Ts = Ts_c if Ts is None else V.positive("Ts", Ts, "s")
    if not math.isclose(Ts, Ts_c, rel_tol=1e-12):
        raise ValueError(f"Ts must equal the controller's sample period {Ts_c} s; got {Ts}")
    t_final = V.positive("t_final", t_final, "s")
    if t_final < Ts * (1 - 1e-9):
        raise ValueError(f"t_final must be >= Ts = {Ts} s; got {t_final}")
    for name, val in (("substeps", 1 if substeps is None else substeps), ("record_every", record_every)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
            raise ValueError(f"{name} must be an integer >= 1; got {val!r}")
    n = plant.n
    batch = n is not None
    if not isinstance(x0, (tuple, list, np.ndarray)) or len(x0) != 2:
        raise ValueError(f"x0 must be a pair (p0, v0) of floats or (n,) arrays; got {x0!r}")
    p0 = V.real_array("x0[0] (p0)", x0[0], unit="m")
    v0 = V.real_array("x0[1] (v0)", x0[1], unit="m/s")
    for name, a in (("x0[0] (p0)", p0), ("x0[1] (v0)", v0)):
        if a.ndim > 1 or (a.ndim == 1 and (n is None or a.shape[0] != n)):
            want = "a float" if n is None else f"a float or shape ({n},)"
            raise ValueError(f"{name} must be {want} to match the plant; got shape {a.shape}")
    sigma = _noise_pair(noise)

    N = int(math.floor(t_final / Ts + 1e-9))
    t_all = np.arange(N + 1) * Ts
    r_all = _reference_samples(reference, t_all)
    keep = np.arange(0, N + 1, record_every)
    if keep[-1] != N:
        keep = np.append(keep, N)
    nv = 1 if n is None else n
    # plant rows (m, mu1, mu2, alpha, T_max, v_c) and initial states, one per vehicle
    plant_rows = np.stack([np.broadcast_to(np.asarray(getattr(plant, f), dtype=float), (nv,))
                           for f in ("m", "mu1", "mu2", "alpha", "T_max", "v_c")], axis=1)
    X0 = np.stack([np.broadcast_to(p0, (nv,)), np.broadcast_to(v0, (nv,))], axis=1).astype(float)
    if substeps is None:
        substeps = _auto_substeps(plant, Ts, float(np.max(np.abs(v0))))
    noise_arr = None        # standard normal draws; the loop scales them by sigma
    if sigma is not None and (sigma[0] > 0.0 or sigma[1] > 0.0):
        noise_arr = _standard_noise(seed, nv, N)
    sig_arr = np.array(sigma if sigma is not None else (0.0, 0.0))

    controller.reset()
    if builtin:
        out = _run_compiled(controller, plant_rows, X0, r_all, noise_arr, sig_arr, int(substeps), Ts,
                            int(record_every), keep.size, batch)
        status = out.pop("status")
        bad = np.flatnonzero(status >= 0)
        failure = (int(status[bad[0]]), bad) if bad.size else None
        signals = out.pop("signals")
    else:
        res, failure = _run_python(controller, plant_rows, X0, r_all, noise_arr, sig_arr, int(substeps), Ts,
                                   int(record_every), batch)
        if failure is None:
            out, signals = res
    if failure is not None:
        k, bad = failure
        which = f" (vehicle {int(bad[0])} of the batch{'' if bad.size == 1 else f', and {bad.size - 1} more'})" if batch else ""
        raise SimulationDiverged(
            f"the simulation diverged at t = {k * Ts:.3g} s{which} with {controller!r}: the state became "
            "non-finite or |v| > 1e6 m/s; lower the gains, or integrate more finely with substeps=")
    P, Vv, Th, PM, VM = out["p"], out["v"], out["T"], out["pm"], out["vm"]
    if noise_arr is None:
        PM, VM = P, Vv
    return SimResult(t=t_all[keep], p=P, v=Vv, thrust=Th, r=r_all[keep], signals=signals,
                     controller=controller, plant=plant, x0=(p0, v0), p_meas=PM, v_meas=VM, noise=sigma)


def _run_compiled(ctrl, plant_rows, X0, r_all, noise_arr, sigma, substeps, Ts, record_every, K, batch):
    nv = plant_rows.shape[0]
    ns = ctrl._n_signals
    S = np.repeat(ctrl._s[None, :], nv, axis=0)
    P, Vv, Th, PM, VM = (np.empty((nv, K)) for _ in range(5))
    SIG = np.empty((nv, K, ns))
    noise = _NO_NOISE if noise_arr is None else noise_arr
    status = run_vehicles(LAWS.index(type(ctrl)._law), ctrl._g, S, plant_rows, X0, r_all, noise, sigma, substeps,
                          Ts, record_every, P, Vv, Th, SIG, PM, VM)
    # the controller keeps its memory at the end of the run (as after calling update() in a loop)
    if batch:
        ctrl._S = S
    else:
        ctrl._s[:] = S[0]
    ctrl.signals = ctrl._unpack(SIG[:, -1, :].T if batch else SIG[0, -1, :])
    signals, i = {}, 0
    for name, comps in ctrl._layout:
        width = max(1, comps)
        a = SIG[:, :, i:i + width] if comps else SIG[:, :, i]
        signals[name] = a if batch else a[0]
        i += width
    out = {"p": P, "v": Vv, "T": Th, "pm": PM, "vm": VM}
    if not batch:
        out = {k: a[0] for k, a in out.items()}
    out["status"], out["signals"] = status, signals
    return out
