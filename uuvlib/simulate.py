"""One simulation loop for every controller and for batches of vehicles.

The controller runs every ``Ts`` and its thrust is held (zero-order hold, as
in the notes' code) while the plant is integrated between samples with
classical Runge-Kutta (``substeps`` steps of ``Ts/substeps``).  The plant
saturates thrust at its own ``T_max``.  The loop preallocates its arrays,
never plots, and calls ``controller.reset()`` first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _validate as V
from .controllers import Controller
from .params import VehicleParams


class SimulationDiverged(FloatingPointError, ValueError):
    """The state became non-finite; the message names the time and the controller."""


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


MAX_AUTO_SUBSTEPS = 16


def _auto_substeps(plant, Ts, v0_max):
    """Fewest RK4 steps per sample with ``h |df/dv| <= 0.5`` for every speed the plant can reach."""
    v_top = 1.05 * max(v0_max, float(np.max(plant.max_speed)))
    # df/dv of -(mu1 v|v| + mu2 v|v|^3)/m is -(2 mu1 |v| + 4 mu2 |v|^3)/m
    lam = float(np.max((2.0 * plant.mu1 * v_top + 4.0 * plant.mu2 * v_top ** 3) / plant.m))
    # capped: a huge T_max makes the bound meaningless, and the divergence check still guards the run
    return int(min(MAX_AUTO_SUBSTEPS, max(1, math.ceil(Ts * lam / 0.5))))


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


def simulate(controller: Controller, plant: VehicleParams, reference=1.0, t_final: float = 20.0,
             Ts: float | None = None, x0=(0.0, 0.0), substeps: int | None = None, record_every: int = 1) -> SimResult:
    """Closed-loop simulation of ``controller`` on the true vehicle ``plant``.

    Parameters
    ----------
    controller : Controller
        Any of the six controllers; ``reset()`` is called first.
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
        Ts = 0.01 s (error against a tight ``solve_ivp`` below 1e-6 m).  A batch
        equals its single runs when both use the same ``substeps``.
    record_every : int >= 1
        Keep every ``record_every``-th sample (decimation for long runs).

    Returns
    -------
    SimResult

    Raises
    ------
    SimulationDiverged
        If the state becomes non-finite; names the time and the controller.
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a uuvlib controller (PID, Backstepping, ...); got {type(controller).__name__}")
    if not isinstance(plant, VehicleParams):
        raise TypeError(f"plant must be a uuvlib.VehicleParams (the true vehicle); got {type(plant).__name__}")
    if Ts is None:
        Ts = controller.Ts
    Ts = V.positive("Ts", Ts, "s")
    if not math.isclose(Ts, controller.Ts, rel_tol=1e-12):
        raise ValueError(f"Ts must equal the controller's sample period {controller.Ts} s; got {Ts}")
    t_final = V.positive("t_final", t_final, "s")
    if t_final < Ts * (1 - 1e-9):
        raise ValueError(f"t_final must be >= Ts = {Ts} s; got {t_final}")
    for name, val in (("substeps", 1 if substeps is None else substeps), ("record_every", record_every)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
            raise ValueError(f"{name} must be an integer >= 1; got {val!r}")
    n = plant.n
    if not isinstance(x0, (tuple, list, np.ndarray)) or len(x0) != 2:
        raise ValueError(f"x0 must be a pair (p0, v0) of floats or (n,) arrays; got {x0!r}")
    p0 = V.real_array("x0[0] (p0)", x0[0], unit="m")
    v0 = V.real_array("x0[1] (v0)", x0[1], unit="m/s")
    for name, a in (("x0[0] (p0)", p0), ("x0[1] (v0)", v0)):
        if a.ndim > 1 or (a.ndim == 1 and (n is None or a.shape[0] != n)):
            want = "a float" if n is None else f"a float or shape ({n},)"
            raise ValueError(f"{name} must be {want} to match the plant; got shape {a.shape}")

    N = int(math.floor(t_final / Ts + 1e-9))
    t_all = np.arange(N + 1) * Ts
    r_all = _reference_samples(reference, t_all)
    keep = np.arange(0, N + 1, record_every)
    K = keep.size
    shape = (K,) if n is None else (K, n)     # time first while recording (contiguous rows)

    if n is None:
        p, v = float(p0), float(v0)
    else:
        p = np.broadcast_to(p0, (n,)).astype(float)
        v = np.broadcast_to(v0, (n,)).astype(float)
    # plant constants (floats or (n,) arrays)
    vc, mu1, mu2, Tmax = plant.v_c, plant.mu1, plant.mu2, plant.T_max
    inv_m = 1.0 / plant.m
    alpha_m = plant.alpha * inv_m
    mu1_m, mu2_m = mu1 * inv_m, mu2 * inv_m
    if substeps is None:
        substeps = _auto_substeps(plant, Ts, max(float(np.max(np.abs(v0))), 0.0))
    h = Ts / substeps
    h2, h6 = h / 2.0, h / 6.0
    h_vc = h * vc
    absf = math.fabs if n is None else np.abs

    scalar = n is None
    if scalar:
        # a single vehicle logs Python floats into lists, stacked once at the end: appending costs a
        # fraction of an element assignment into a numpy array, and floats (unlike the signals dicts,
        # if those were kept) give the garbage collector nothing to traverse
        P, Vv, Th = [], [], []
        log_p, log_v, log_T = P.append, Vv.append, Th.append
    else:
        P = np.empty(shape)
        Vv = np.empty(shape)
        Th = np.empty(shape)
    layout = None       # [(signal name, number of components or 0)], from the first sample
    rec = {}            # signal name -> list (single vehicle) or (K, n[, comps]) array (batch)
    # Python floats for a single vehicle: float arithmetic is several times faster than numpy scalars
    r_seq = r_all.tolist() if scalar else r_all
    update = controller.update
    controller.reset()
    j = 0
    k = 0
    ok = True
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(N + 1):
                T = update((p, v), r_seq[k])
                # the plant saturates thrust at its own T_max
                if scalar:
                    T = Tmax if T > Tmax else (-Tmax if T < -Tmax else float(T))
                else:
                    T = np.minimum(np.maximum(T, -Tmax), Tmax)
                if k % record_every == 0:
                    sig = controller.signals
                    if layout is None:
                        # a list or tuple signal holds the components of a vector (last axis)
                        layout = [(name, len(val) if isinstance(val, (list, tuple)) else 0) for name, val in sig.items()]
                        rec = {name: [] if scalar else np.empty(shape + ((comps,) if comps else ()))
                               for name, comps in layout}
                    if scalar:
                        log_p(p)
                        log_v(v)
                        log_T(T)
                        for name, comps in layout:
                            if comps:
                                rec[name].extend(sig[name])
                            else:
                                rec[name].append(sig[name])
                    else:
                        P[j] = p
                        Vv[j] = v
                        Th[j] = T
                        for name, comps in layout:
                            if comps:
                                for i, comp in enumerate(sig[name]):
                                    rec[name][j, :, i] = comp
                            else:
                                rec[name][j] = sig[name]
                        j += 1
                if k == N:
                    break
                bT = alpha_m * T
                # RK4 on  p' = v + v_c,  v' = (alpha T - mu1 v|v| - mu2 v|v|^3)/m,  T held
                for _ in range(substeps):
                    a = absf(v)
                    k1 = bT - v * a * (mu1_m + mu2_m * a * a)
                    v2 = v + h2 * k1
                    a = absf(v2)
                    k2 = bT - v2 * a * (mu1_m + mu2_m * a * a)
                    v3 = v + h2 * k2
                    a = absf(v3)
                    k3 = bT - v3 * a * (mu1_m + mu2_m * a * a)
                    v4 = v + h * k3
                    a = absf(v4)
                    k4 = bT - v4 * a * (mu1_m + mu2_m * a * a)
                    # p' = v + v_c, integrated with the same stages: p += h/6 (v + 2 v2 + 2 v3 + v4) + h v_c
                    p = p + h6 * ((v + v4) + 2.0 * (v2 + v3)) + h_vc
                    # v += h/6 (k1 + 2 k2 + 2 k3 + k4)
                    v = v + h6 * ((k1 + k4) + 2.0 * (k2 + k3))
                if scalar:
                    # abs(v) < 1e6 is False for NaN and inf too
                    ok = abs(v) < 1e6 and math.isfinite(p)
                elif k % 16 == 15 or k == N - 1:
                    # NaN and inf persist, so checking every 16th sample loses nothing but the exact time
                    ok = bool(np.isfinite(p).all()) and float(np.max(np.abs(v))) < 1e6
                if not ok:
                    raise SimulationDiverged(
                        f"the simulation diverged at t = {(k + 1) * Ts:.3g} s with {controller!r}: "
                        "the state became non-finite or |v| > 1e6 m/s; lower the gains or raise Ts/substeps")
    except SimulationDiverged:
        raise
    except (OverflowError, FloatingPointError, ZeroDivisionError) as exc:
        raise SimulationDiverged(f"the simulation diverged at t = {k * Ts:.3g} s with {controller!r} ({exc}); "
                                 "lower the gains or raise Ts/substeps") from None
    if scalar:
        # vectors were logged flat: reshape to (K, components)
        rec = {name: np.array(rec[name], dtype=float).reshape((len(P), comps) if comps else (len(P),))
               for name, comps in (layout or ())}
        P, Vv, Th = np.array(P), np.array(Vv), np.array(Th)
    else:
        # (K, n, ...) -> (n, K, ...) as views: no copy, no second peak of memory
        P, Vv, Th = P.T, Vv.T, Th.T
        rec = {name: np.swapaxes(a, 0, 1) for name, a in rec.items()}
    return SimResult(t=t_all[keep], p=P, v=Vv, thrust=Th, r=r_all[keep], signals=rec,
                     controller=controller, plant=plant, x0=(p0, v0))
