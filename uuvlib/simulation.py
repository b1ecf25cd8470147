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
import numbers
from dataclasses import dataclass, field

import numpy as np

from . import _validate as V
from ._jit import njit, on_arrays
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
    thrust_effort : ``int |T| dt`` over the whole run (N s), at the full sample rate whatever
        ``record_every`` (float, or (n,) for a batch)
    saturated_time : time (s) with ``|T| >= T_max`` of the plant, counted sample by sample over
        ``[0, t_final)`` at the full rate (each sample's thrust is held for ``Ts``)
    Ts : sample period (s)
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
    thrust_effort: object = None
    saturated_time: object = None
    Ts: float = None

    @property
    def e(self):
        """Tracking error ``p - r``, m."""
        return self.p - self.r

    def metrics(self, threshold: float = 0.02):
        """Step metrics (see :func:`uuvlib.metrics.step_metrics`)."""
        from .metrics import step_metrics
        return step_metrics(self, threshold=threshold)


def _reference_samples(reference, N, Ts):
    """The reference at the N + 1 sample times, or one value for a constant (a step at t = 0)."""
    if not callable(reference):
        return np.array([V.real_scalar("reference", reference, unit="m")])
    vals = np.empty(N + 1)
    for k in range(N + 1):
        try:
            rk = reference(k * Ts)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"reference(t) must be a function of the time t (s) that returns a real number (m); "
                            f"calling it at t = {k * Ts:g} s raised: {exc}") from None
        if isinstance(rk, (bool, np.bool_)) or not isinstance(rk, (numbers.Real, np.floating, np.integer)):
            if not (isinstance(rk, np.ndarray) and rk.ndim == 0 and rk.dtype.kind in "iuf"):
                raise TypeError(f"reference(t) must return a real number (a scalar, m) for every t; at "
                                f"t = {k * Ts:g} s it returned {type(rk).__name__} {rk!r:.40}")
        vals[k] = float(rk)
    V.real_array("reference(t)", vals, unit="m")
    return vals


#: Upper limit of the automatic substeps (a plant that needs more is refused with a message).
MAX_AUTO_SUBSTEPS = 2000


def _auto_substeps(plant, Ts, v0_max):
    """Fewest RK4 steps per sample with ``h |df/dv| <= 0.5`` for every speed the plant can reach."""
    v_top = np.float64(1.05 * max(v0_max, float(np.max(plant.max_speed))))
    # df/dv of -(mu1 v|v| + mu2 v|v|^3)/m is -(2 mu1 |v| + 4 mu2 |v|^3)/m (inf, not an error, if it overflows)
    with np.errstate(over="ignore", invalid="ignore"):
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

    Parameters
    ----------
    amplitude : float, m
    period : float, s, > 0
    offset : float, m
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
def run_vehicles(kind, g, S, plant, x0, r, N, noise, sigma, substeps, Ts, record_every, P, Vv, T_out, SIG, PM, VM,
                 effort, saturated):
    """Simulate ``n`` vehicles, one after the other, with the same law and constants.

    ``S``: (n, state) controller memory, updated in place; ``plant``: (n, 6) rows
    ``(m, mu1, mu2, alpha, T_max, v_c)``; ``x0``: (n, 2); ``r``: (N+1,) reference samples, or
    (1,) for a constant; ``N``: the number of samples after the first;
    ``noise``: (n, 2, N+1) standard normal draws (or an empty array: no noise), scaled by
    ``sigma = (sigma_p, sigma_v)``.  Outputs, written in place:
    ``P, Vv, T_out``: (n, K); ``PM, VM``: (n, K), or (n, 0) when there is no noise; ``SIG``:
    (n, K, signals); ``effort``, ``saturated``: (n,) sums of ``|T| Ts`` and of ``Ts`` where
    ``|T| >= T_max`` over the samples ``0 .. N-1``.  Returns, per vehicle, the sample
    index at which the state became non-finite (or ``|v| > 1e6`` m/s), or -1.
    """
    n = S.shape[0]
    h = Ts / substeps
    status = np.full(n, -1)
    noisy = noise.shape[0] > 0
    constant_r = r.shape[0] == 1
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
            T = _sat(_law(kind, g, s, pm, vm, r[0] if constant_r else r[k], sig), T_max)
            if k % record_every == 0 or k == N:
                P[i, j], Vv[i, j], T_out[i, j] = p, v, T
                if noisy:
                    PM[i, j], VM[i, j] = pm, vm
                SIG[i, j, :] = sig
                j += 1
            if k == N:
                break
            # int |T| dt and the time at the limit, at the full rate (T is held over the sample)
            effort[i] += abs(T) * Ts
            if abs(T) >= T_max * (1.0 - 1e-9):
                saturated[i] += Ts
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
_rk4_py = on_arrays(rk4_step)      # plain Python: runs on floats and on the (n,) arrays of a batch


def _run_python(controller, plant_rows, x0, r, N, noise, sigma, substeps, Ts, record_every, batch):
    """The loop of :func:`run_vehicles` in Python, calling ``controller.update`` (vectorized over a batch)."""
    h = Ts / substeps
    m, mu1, mu2, alpha, T_max, v_c = (plant_rows[:, c] for c in range(6))
    if not batch:
        m, mu1, mu2, alpha, T_max, v_c = (float(a[0]) for a in (m, mu1, mu2, alpha, T_max, v_c))
        p, v = float(x0[0, 0]), float(x0[0, 1])
    else:
        p, v = x0[:, 0].copy(), x0[:, 1].copy()
    rows = {"p": [], "v": [], "T": [], "pm": [], "vm": []}
    effort = saturated = 0.0
    sigs = []
    update = controller.update
    k = 0
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(N + 1):
            pm, vm = p, v
            if noise is not None:
                pm = p + sigma[0] * (noise[:, 0, k] if batch else noise[0, 0, k])
                vm = v + sigma[1] * (noise[:, 1, k] if batch else noise[0, 1, k])
            T = _check_thrust(update((pm, vm), float(r[0] if r.shape[0] == 1 else r[k])), controller, batch)
            T = np.minimum(np.maximum(T, -T_max), T_max) if batch else _sat(T, T_max)
            if k % record_every == 0 or k == N:
                for key, val in (("p", p), ("v", v), ("T", T), ("pm", pm), ("vm", vm)):
                    rows[key].append(val)
                sigs.append(dict(getattr(controller, "signals", {}) or {}))
            if k == N:
                break
            effort = effort + np.abs(T) * Ts
            saturated = saturated + (np.abs(T) >= T_max * (1.0 - 1e-9)) * Ts
            for _ in range(substeps):
                p, v = _rk4_py(p, v, T, h, m, mu1, mu2, alpha, v_c)
            if not (np.all(np.abs(v) < 1e6) and np.all(np.abs(p) < 1e300)):
                bad = np.flatnonzero(~((np.abs(np.atleast_1d(v)) < 1e6) & (np.abs(np.atleast_1d(p)) < 1e300)))
                return None, (k + 1, bad)
    out = {key: np.array(val, dtype=float) for key, val in rows.items()}
    if batch:
        out = {key: val.T for key, val in out.items()}
    out["effort"], out["saturated"] = effort, saturated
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

    ratio = t_final / Ts
    if ratio > 1e10:
        raise ValueError(f"t_final / Ts must be <= 1e10 samples; got t_final = {t_final:g} s at Ts = {Ts:g} s")
    N = int(math.floor(ratio + 1e-9))
    if abs(N * Ts - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(f"t_final must be a whole number of sample periods (Ts = {Ts:g} s); got t_final = "
                         f"{t_final:g} s, which is {ratio:.6g} samples: use t_final = {N * Ts:g} or {(N + 1) * Ts:g}")
    nv = 1 if n is None else n
    # samples kept: every record_every-th and the last one; checked against memory before anything is allocated
    K = N // record_every + 1 + (1 if N % record_every else 0)
    _check_memory(controller, builtin, nv, K, N, sigma is not None and max(sigma) > 0.0,
                  callable(reference), record_every)
    keep = np.arange(0, N + 1, record_every)
    if keep[-1] != N:
        keep = np.append(keep, N)
    r_all = _reference_samples(reference, N, Ts)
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
        out = _run_compiled(controller, plant_rows, X0, r_all, N, noise_arr, sig_arr, int(substeps), Ts,
                            int(record_every), keep.size, batch)
        status = out.pop("status")
        bad = np.flatnonzero(status >= 0)
        failure = (int(status[bad[0]]), bad) if bad.size else None
        signals = out.pop("signals")
    else:
        res, failure = _run_python(controller, plant_rows, X0, r_all, N, noise_arr, sig_arr, int(substeps), Ts,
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
    effort, saturated = out["effort"], out["saturated"]
    if not batch:
        effort, saturated = float(np.squeeze(effort)), float(np.squeeze(saturated))
    r_rec = np.full(keep.size, r_all[0]) if r_all.shape[0] == 1 else r_all[keep]
    return SimResult(t=keep * Ts, p=P, v=Vv, thrust=Th, r=r_rec, signals=signals,
                     controller=controller, plant=plant, x0=(p0, v0), p_meas=PM, v_meas=VM, noise=sigma,
                     thrust_effort=effort, saturated_time=saturated, Ts=Ts)


def _available_memory():
    """Bytes the kernel can still allocate (MemAvailable), or 8 GiB where /proc is not there."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 8 * 2 ** 30


def _check_memory(controller, builtin, nv, K, N, noisy, callable_reference, record_every):
    """Refuse, before allocating, a run whose recorded arrays would not fit in memory."""
    signals = controller._n_signals if builtin else max(4, len(getattr(controller, "signals", {}) or ()))
    channels = 3 + (2 if noisy else 0) + signals
    need = 8 * (nv * K * channels + (2 * nv * (N + 1) if noisy else 0) + (N + 1 if callable_reference else 0))
    have = 0.8 * _available_memory()
    if need > have:
        fit = max(1, int(math.ceil(record_every * 4 * need / have)))
        raise MemoryError(f"this run would need {need / 2 ** 30:.1f} GiB ({nv} vehicle(s) x {K} recorded samples "
                          f"x {channels} channels of 8 bytes) and {have / 2 ** 30:.1f} GiB are available: record "
                          f"fewer samples with record_every={fit} (or more), or simulate fewer vehicles per call")


def _run_compiled(ctrl, plant_rows, X0, r_all, N, noise_arr, sigma, substeps, Ts, record_every, K, batch):
    nv = plant_rows.shape[0]
    ns = ctrl._n_signals
    S = np.repeat(ctrl._s[None, :], nv, axis=0)
    P, Vv, Th = (np.empty((nv, K)) for _ in range(3))
    PM, VM = (np.empty((nv, K if noise_arr is not None else 0)) for _ in range(2))
    SIG = np.empty((nv, K, ns))
    effort, saturated = np.zeros(nv), np.zeros(nv)
    noise = _NO_NOISE if noise_arr is None else noise_arr
    status = run_vehicles(LAWS.index(type(ctrl)._law), ctrl._g, S, plant_rows, X0, r_all, N, noise, sigma,
                          substeps, Ts, record_every, P, Vv, Th, SIG, PM, VM, effort, saturated)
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
    out = {"p": P, "v": Vv, "T": Th, "pm": PM, "vm": VM, "effort": effort, "saturated": saturated}
    if not batch:
        out = {k: a[0] for k, a in out.items()}
    out["status"], out["signals"] = status, signals
    return out
