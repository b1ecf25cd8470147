"""One simulation loop for every controller and for batches of vehicles.

The controller runs every ``Ts`` and its thrust is held (zero-order hold, as in the
notes' code) while the plant (:mod:`uuvlib.plant`) is integrated between samples
with classical Runge-Kutta (``substeps`` steps of ``Ts/substeps``).  The plant
saturates thrust at its own ``T_max``.  Measurement noise, if asked for, is added to
what the controller reads, never to the plant's state.

The six built-in controllers run in :func:`_advance`, a compiled loop written once and
specialized per law (``ENTRIES``: the law inlined by numba), that advances every vehicle
of a batch one sample at a time (vehicles innermost: SIMD); it returns to Python about
every 0.1 s, so Ctrl-C stops it and a long run shows a progress bar.  Any other object
with ``Ts``, ``reset()``, ``update(x, r)`` and ``signals`` (e.g. a student's subclass of
:class:`~uuvlib.Controller`) runs in :func:`_run_python`, the same loop in plain Python.
"""

from __future__ import annotations

import math
import numbers
import os
import sys
import threading
import time
import weakref
from dataclasses import dataclass, field

import numpy as np

from . import _validate as V
from . import _jit
from ._jit import BLOCK, block_lane, njit, on_arrays
from .controllers import (Controller, backstepping_law, feedback_linearization_law, pid_law,
                          sliding_mode_law)
from .lqr import lqr_law
from .mrac import mrac_law
from .params import VehicleParams
from .plant import rk4_step, unit_mass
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

    ``t``, and ``r`` of a constant reference, are read-only arrays shared by the runs that
    have the same samples (a slider's runs, a sweep), up to ``SHARED_RECORD_MAX`` (131,072) kept
    samples; ``res.t.copy()`` gives one to change.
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
        if type(reference) is float and reference - reference == 0.0:     # finite: the common case, fast
            return np.array([reference])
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


#: Longest automatic RK4 step (s): with ``h |df/dv| <= 0.5`` alone the error grew to 1e-5 m at Ts = 0.02.
MAX_AUTO_STEP = 0.01


def _auto_substeps(plant, Ts, v0_max, max_speed=None):
    """Fewest RK4 steps per sample with ``h <= 0.01 s`` and ``h |df/dv| <= 0.5`` for every speed the
    plant can reach (the measured error: :func:`simulate`'s table)."""
    max_speed = float(np.max(plant.max_speed)) if max_speed is None else max_speed
    v_top = np.float64(1.05 * max(v0_max, max_speed))
    # df/dv of -(mu1 v|v| + mu2 v|v|^3)/m is -(2 mu1 |v| + 4 mu2 |v|^3)/m (inf, not an error, if it overflows)
    with np.errstate(over="ignore", invalid="ignore"):
        lam = float(np.max((2.0 * plant.mu1 * v_top + 4.0 * plant.mu2 * v_top ** 3) / plant.m))
    need = math.ceil(Ts * lam / 0.5) if math.isfinite(lam) else math.inf
    if need > MAX_AUTO_SUBSTEPS:
        raise ValueError(f"this plant needs more than {MAX_AUTO_SUBSTEPS} RK4 substeps per sample to be integrated "
                         f"accurately (|df/dv| up to {lam:.3g} 1/s at |v| = {v_top:.3g} m/s, Ts = {Ts} s); "
                         "pass substeps= explicitly, or lower Ts, x0's speed or T_max")
    return int(max(1, need, math.ceil(Ts / MAX_AUTO_STEP - 1e-9)))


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
#: The built-in laws, in the order of the chapters.
LAWS = (pid_law, backstepping_law, feedback_linearization_law, sliding_mode_law, lqr_law, mrac_law)

# rows of the plant array (one column per vehicle): the model per unit mass (plant.unit_mass), T_max
_B, _C1, _C2, _VC, _TMAX = range(5)


# rows of a block of the state array W: the state, the sums over the samples, then scratch
_P, _V, _EFFORT, _SATURATED, _T, _PM, _VM = range(7)
# W's rows in the records REC = (p, v, T[, p_meas, v_meas])
_RECORDED = (_P, _V, _T, _PM, _VM)


@njit(inline=True)
def _record_row(dst, X, row, n):
    """``dst[i] = X[i // BLOCK, row, i % BLOCK]`` for the ``n`` vehicles: one row of a blocked array into
    one row of the records."""
    for b in range(X.shape[0]):
        o = b * BLOCK
        src = X[b, row]
        for l in range(min(BLOCK, n - o)):
            dst[o + l] = src[l]


@njit(inline=True)
def _advance(law, g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts, record_every, j):
    """Samples ``k0 .. k1-1`` of ``n`` vehicles with the same ``law`` and constants ``g``: time outside,
    vehicles inside, so that the compiler runs vehicles side by side (SIMD, and independent
    instructions in flight); each vehicle's numbers are those of a run on its own.

    The per-vehicle arrays are blocks of :data:`BLOCK` vehicles, ``X[b, row, l]`` for vehicle
    ``i = b BLOCK + l`` (:func:`block_lane`; the tail of the last block is never touched): ``S`` the
    controller memory (``block_lane(S[b], l)`` is the law's ``s``), ``SIG`` the signals the law writes,
    ``plant`` the rows ``(alpha/m, mu1/m, mu2/m, v_c, T_max)``, and ``W`` the state ``p``, ``v``, the
    sums ``effort`` (``|T| Ts``) and ``saturated`` (``Ts`` where ``|T| >= T_max``) over the samples
    ``0 .. N-1``, then scratch (the thrust and the measured ``p``, ``v``).  ``status``: (n,).
    ``r``: (N+1,) reference samples, or (1,) for a constant; ``noise``: (n, 2, N+1) standard normal
    draws (or an empty array: no noise), scaled by ``sigma = (sigma_p, sigma_v)``.  Every
    ``record_every``-th sample and the last one (``N``) go to row ``j`` (then ``j += 1``) of the
    time-major records ``REC = (p, v, T[, p_meas, v_meas])``, each (K, n), and of ``SIGREC``
    (K, signals, n) unless it has no rows (``simulate(signals=False)``).  Returns ``(j, k)``: ``k`` the
    first sample after which some vehicle's state is non-finite (or ``|v| > 1e6`` m/s;
    ``status[i] = k`` for those), else -1.
    """
    n = status.shape[0]
    nb = W.shape[0]
    noisy = noise.shape[0] > 0
    h = Ts / substeps
    constant_r = r.shape[0] == 1
    keep_signals = SIGREC.shape[0] > 0
    for k in range(k0, k1):
        rk = r[0] if constant_r else r[k]
        record = k % record_every == 0 or k == N
        # int |T| dt and the time at the limit are summed over the samples 0 .. N-1 (T held over a sample)
        live = 1.0 if k < N else 0.0
        for b in range(nb):
            o = b * BLOCK
            w, q, s, sig = W[b], plant[b], S[b], SIG[b]
            if noisy:
                for l in range(min(BLOCK, n - o)):
                    x = block_lane(w, l)
                    x[_PM] = x[_P] + sigma[0] * noise[o + l, 0, k]
                    x[_VM] = x[_V] + sigma[1] * noise[o + l, 1, k]
            for l in range(min(BLOCK, n - o)):
                x = block_lane(w, l)
                T_max = block_lane(q, l)[_TMAX]
                # what the controller reads: the state, or the state plus the sensor noise (rows read at fixed
                # offsets, then one kept: a row chosen at run time would cost the loop its SIMD)
                p, v, p_meas, v_meas = x[_P], x[_V], x[_PM], x[_VM]
                pm, vm = (p_meas, v_meas) if noisy else (p, v)
                # the plant saturates thrust at its own T_max
                T = _sat(law(g, block_lane(s, l), pm, vm, rk, block_lane(sig, l)), T_max)
                x[_T] = T
                a = abs(T)
                x[_EFFORT] = x[_EFFORT] + a * Ts * live
                x[_SATURATED] = x[_SATURATED] + (Ts * live if a >= T_max * (1.0 - 1e-9) else 0.0)
        if record:
            if n == 1:
                # a single run: element by element (a view per record row costs more than its one element)
                for c in range(REC.shape[0]):
                    REC[c, j, 0] = W[0, _RECORDED[c], 0]
                if keep_signals:
                    for c in range(SIG.shape[1]):
                        SIGREC[j, c, 0] = SIG[0, c, 0]
            else:
                for c in range(REC.shape[0]):
                    _record_row(REC[c, j], W, _RECORDED[c], n)
                if keep_signals:
                    for c in range(SIG.shape[1]):
                        _record_row(SIGREC[j, c], SIG, c, n)
            j += 1
        if k == N:
            break
        # zero-order hold: T is constant over the sample
        finite = True
        for _ in range(substeps):
            for b in range(nb):
                w, q = W[b], plant[b]
                for l in range(min(BLOCK, n - b * BLOCK)):
                    x = block_lane(w, l)
                    c = block_lane(q, l)
                    pi, vi = rk4_step(x[_P], x[_V], x[_T], h, c[_B], c[_C1], c[_C2], c[_VC])
                    x[_P] = pi
                    x[_V] = vi
                    # abs(v) < 1e6 is False for NaN and inf too
                    finite &= (abs(vi) < 1e6) & (abs(pi) < 1e300)
        if not finite:
            for b in range(nb):
                for l in range(min(BLOCK, n - b * BLOCK)):
                    pi, vi = W[b, _P, l], W[b, _V, l]
                    if not (abs(vi) < 1e6 and abs(pi) < 1e300):
                        status[b * BLOCK + l] = k + 1
            return j, k + 1
    return j, -1


def _to_blocks(a, nb):
    """``(rows, n)`` -> ``(nb, rows, BLOCK)``: vehicle ``i`` at ``[i // BLOCK, :, i % BLOCK]``."""
    rows, n = a.shape
    out = np.zeros((nb, rows, BLOCK))
    full = n // BLOCK
    if full:
        out[:full] = a[:, :full * BLOCK].reshape(rows, full, BLOCK).transpose(1, 0, 2)
    if full < nb:
        out[full, :, :n - full * BLOCK] = a[:, full * BLOCK:]
    return out


def _from_blocks(a, n):
    """``(nb, rows, BLOCK)`` -> ``(rows, n)`` (a copy)."""
    nb, rows, _ = a.shape
    return a.transpose(1, 0, 2).reshape(rows, nb * BLOCK)[:, :n]


def _inlined(law):
    """The same law (its Python function) as numba inlines it into a loop; ``law`` itself stays a compiled
    function of its own (``update()`` and the chapters' checks call it)."""
    return njit(inline=True)(getattr(law, "py_func", law))


_PID, _BACKSTEPPING, _FL, _SLIDING_MODE, _LQR, _MRAC = (_inlined(law) for law in LAWS)


# One compiled entry point per law: numba copies ``_advance`` into the entry and the law into it (the
# small kernels they call, plant and saturation, are inlined by LLVM): the loop is written once above,
# specialized six times here.
@njit(inline=False)
def _run_pid(g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts, record_every, j):
    return _advance(_PID, g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts,
                    record_every, j)


@njit(inline=False)
def _run_backstepping(g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts,
                      record_every, j):
    return _advance(_BACKSTEPPING, g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N,
                    substeps, Ts, record_every, j)


@njit(inline=False)
def _run_feedback_linearization(g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts,
                                record_every, j):
    return _advance(_FL, g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1,
                    N, substeps, Ts, record_every, j)


@njit(inline=False)
def _run_sliding_mode(g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts,
                      record_every, j):
    return _advance(_SLIDING_MODE, g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N,
                    substeps, Ts, record_every, j)


@njit(inline=False)
def _run_lqr(g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts, record_every, j):
    return _advance(_LQR, g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts,
                    record_every, j)


# afn ("approximate functions"): lets LLVM compute MRAC's ||e|| = (e.e) ** 0.5 with the vector square
# root instead of a call to pow() per vehicle, which would keep the loop scalar; the two agree to an
# ulp (pow and sqrt are both correctly rounded or nearly so), and no other library function is used
@njit(inline=False, fastmath={"afn"})
def _run_mrac(g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts, record_every, j):
    return _advance(_MRAC, g, S, SIG, SIGREC, REC, W, plant, r, noise, sigma, status, k0, k1, N, substeps, Ts,
                    record_every, j)


#: law -> its compiled loop
ENTRIES = dict(zip(LAWS, (_run_pid, _run_backstepping, _run_feedback_linearization, _run_sliding_mode, _run_lqr,
                          _run_mrac)))


# ---------------------------------------------------------------------------
# Slices, progress, the first compile
# ---------------------------------------------------------------------------
#: Wall time (s) a compiled run spends between returns to Python: Ctrl-C (KeyboardInterrupt) is
#: seen, and the progress bar moves, once per slice.
SLICE_SECONDS = 0.1
#: A run expected to take longer than this (s) shows a progress bar (``progress=None``, the default).
PROGRESS_AFTER = 2.0
#: A run expected to take longer than this (s) says how long, before it goes on.
ANNOUNCE_AFTER = 30.0
#: ``UUVLIB_PROGRESS=0`` (or ``off``, ``false``, ``no``) turns the automatic progress bar off (tests, book builds).
PROGRESS_ENV = "UUVLIB_PROGRESS"
# a guess of the cost of one vehicle-sample-substep before the first slice is timed (s), to size that slice
_COST_GUESS_SINGLE, _COST_GUESS_PER_VEHICLE, _FIRST_SLICE = 1e-7, 1e-8, 0.03


def _progress_wanted(progress):
    if progress is None:
        return os.environ.get(PROGRESS_ENV, "1").strip().lower() not in ("0", "off", "false", "no")
    if not isinstance(progress, (bool, np.bool_)):
        raise TypeError(f"progress must be True, False or None (automatic: a bar for runs expected to take over "
                        f"{PROGRESS_AFTER:g} s unless {PROGRESS_ENV}=0); got {type(progress).__name__} {progress!r:.40}")
    return bool(progress)


def _duration(seconds):
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _bar_class():
    """tqdm's widget bar inside a running IPython kernel, its text bar anywhere else (None without tqdm).

    Not ``tqdm.auto``: it picks the widget as soon as ``ipykernel.zmqshell`` has been imported, which
    a plain Python process (a test run, a script) may have done without any front end to show it."""
    try:
        from tqdm.std import tqdm
    except ImportError:   # pragma: no cover - tqdm is a dependency
        return None
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    if shell is not None and getattr(shell, "kernel", None) is not None:
        try:
            from tqdm.notebook import tqdm as notebook_tqdm
            return notebook_tqdm
        except ImportError:   # pragma: no cover - ipywidgets is a dependency
            pass
    return tqdm


class _Progress:
    """Decides, once the run has gone on for a moment, whether to show a bar (tqdm: a widget in a
    notebook's kernel, text anywhere else) and whether to say how long the run will take."""

    def __init__(self, total, what, mode):
        self.total, self.what, self.mode = total, what, mode       # mode: True (always), None (auto), False
        self.t0 = time.perf_counter()
        self.decided = mode is False
        self.bar = None

    def update(self, done):
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
            return
        if self.decided or done <= 0:
            return
        elapsed = time.perf_counter() - self.t0
        if elapsed < 0.05 and done < self.total and self.mode is not True:
            return
        self.decided = True
        estimate = elapsed * self.total / done
        if done >= self.total or not (self.mode is True or estimate > PROGRESS_AFTER):
            return
        if self.mode is None and not _progress_wanted(None):     # UUVLIB_PROGRESS=0
            return
        what = self.what() if callable(self.what) else self.what
        line = (f"uuvlib.simulate: {what}: about {_duration(estimate)} in all "
                "(Ctrl-C, or interrupting the kernel, stops it)")
        tqdm = _bar_class()
        if tqdm is not None:
            self.bar = tqdm(total=self.total, initial=done, unit="sample", unit_scale=True, desc=what,
                            leave=False, mininterval=0.5)
            if estimate > ANNOUNCE_AFTER:
                self.bar.write(line, file=sys.stderr)
        elif estimate > ANNOUNCE_AFTER:
            print(line, file=sys.stderr, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _what(ctrl, nv, N):
    return f"{ctrl.name}, {N + 1:,} samples" + (f" x {nv:,} vehicles" if nv > 1 else "")


def _in_slices(run, args, N, work_per_sample, progress, what):
    """Run the compiled loop ``run`` over samples 0..N in slices of about :data:`SLICE_SECONDS` each."""
    total = N + 1
    guess = _COST_GUESS_SINGLE * work_per_sample if work_per_sample == 1 else _COST_GUESS_PER_VEHICLE * work_per_sample
    count = max(1, int(_FIRST_SLICE / guess))
    if count >= total:          # one slice (a run of about 30 ms or less): no bar could come of it
        args[11], args[12], args[17] = 0, total, 0
        return run(*args)
    bar = _Progress(total, what, progress)
    k = j = 0
    try:
        while k < total:
            k1 = min(total, k + count)
            args[11], args[12], args[17] = k, k1, j
            t0 = time.perf_counter()
            j, fail = run(*args)
            dt = time.perf_counter() - t0
            if fail >= 0:
                return j, fail
            # the next slice takes about SLICE_SECONDS (at most 8 times the last one while the rate settles)
            count = max(1, min(int((k1 - k) * SLICE_SECONDS / max(dt, 1e-6)), 8 * (k1 - k)))
            k = k1
            bar.update(k)
    finally:
        bar.close()
    return j, -1


#: Rough cold-cache compile time (s) of each law's loop on a 2-core machine (the notice's estimate).
COMPILE_SECONDS = 10


def _first_compile(run, args, ctrl):
    """Compile (or load from numba's cache) the loop of ``ctrl``'s law; say so when it takes a while."""
    done = threading.Event()
    said = []

    def notice():
        # with no cache it is compiling for sure: say so at once; else only if it is not a quick cache load
        if not done.wait(0.0 if _jit.CACHE_PROBLEM else 1.0):
            where = ("compiled in memory: numba cannot cache here, see above" if _jit.CACHE_PROBLEM else
                     "cached on disk afterwards")
            said.append(time.perf_counter())
            print(f"uuvlib: compiling the simulation loop of {ctrl.name} (once per machine; about "
                  f"{COMPILE_SECONDS} s; {where}) ...", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    threading.Thread(target=notice, daemon=True).start()
    a = list(args)
    a[11] = a[12] = 0           # no samples: only the compile
    try:
        run(*a)
    finally:
        done.set()
    if said:
        print(f"uuvlib: ... {ctrl.name} ready in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------
# The same loop in plain Python, for any controller object
# ---------------------------------------------------------------------------
_rk4_py = on_arrays(rk4_step)      # plain Python: runs on floats and on the (n,) arrays of a batch


def _run_python(controller, plant_cols, x0, r, N, noise, sigma, substeps, Ts, record_every, batch, progress,
                keep_signals=True):
    """The loop of :func:`_advance` in Python, calling ``controller.update`` (vectorized over a batch)."""
    h = Ts / substeps
    b, c1, c2, v_c, T_max = plant_cols
    nv = plant_cols.shape[1]
    if not batch:
        b, c1, c2, v_c, T_max = (float(a[0]) for a in (b, c1, c2, v_c, T_max))
        p, v = float(x0[0]), float(x0[1])
    else:
        p, v = (np.broadcast_to(np.asarray(a, dtype=float), (nv,)).copy() for a in x0)
    rows = {"p": [], "v": [], "T": [], "pm": [], "vm": []}
    effort = saturated = 0.0
    sigs = []
    update = controller.update
    bar = _Progress(N + 1, _what(controller, nv, N), progress)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(N + 1):
                pm, vm = p, v
                if noise is not None:
                    pm = p + sigma[0] * (noise[:, 0, k] if batch else noise[0, 0, k])
                    vm = v + sigma[1] * (noise[:, 1, k] if batch else noise[0, 1, k])
                rk = float(r[0] if r.shape[0] == 1 else r[k])
                T = _check_thrust(update((pm, vm), rk), controller, nv if batch else None, k, Ts, pm, vm, rk)
                T = np.minimum(np.maximum(T, -T_max), T_max) if batch else _sat(T, T_max)
                if k % record_every == 0 or k == N:
                    for key, val in (("p", p), ("v", v), ("T", T), ("pm", pm), ("vm", vm)):
                        rows[key].append(val)
                    if keep_signals:
                        sigs.append(dict(getattr(controller, "signals", {}) or {}))
                if k == N:
                    break
                effort = effort + np.abs(T) * Ts
                saturated = saturated + (np.abs(T) >= T_max * (1.0 - 1e-9)) * Ts
                for _ in range(substeps):
                    p, v = _rk4_py(p, v, T, h, b, c1, c2, v_c)
                if not (np.all(np.abs(v) < 1e6) and np.all(np.abs(p) < 1e300)):
                    bad = np.flatnonzero(~((np.abs(np.atleast_1d(v)) < 1e6) & (np.abs(np.atleast_1d(p)) < 1e300)))
                    return None, (k + 1, bad)
                if k % 256 == 255:
                    bar.update(k + 1)
    finally:
        bar.close()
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


class ControllerOutputError(ValueError):
    """``update(x, r)`` returned a thrust that is not a finite real number (or array of the batch's shape)."""


def _check_thrust(T, controller, n, k, Ts, pm, vm, r):
    """The thrust ``update()`` returned, as a float (or an (n,) array for a batch of ``n``); a clear error if not."""
    who = f"{type(controller).__name__}.update(x, r)"
    if isinstance(T, float):                 # the common case, at full speed
        if T - T == 0.0:
            return T
        arr = np.asarray(T)
    else:
        want = "a real number (N)" if n is None else f"one real number per vehicle (an array of shape ({n},), N)"
        if isinstance(T, (bool, np.bool_)):
            raise TypeError(f"{who} must return the thrust as {want}; got the boolean {T!r} at sample {k} "
                            f"(t = {k * Ts:g} s)")
        if isinstance(T, (numbers.Real, np.floating, np.integer)):
            arr = np.asarray(float(T))
        else:
            try:
                arr = np.asarray(T)
            except (TypeError, ValueError):
                arr = np.asarray(None)
            if arr.dtype.kind not in "iuf":
                kind = {"b": "booleans", "c": "complex numbers", "U": "a string", "S": "bytes"}.get(arr.dtype.kind,
                                                                                                       type(T).__name__)
                raise TypeError(f"{who} must return the thrust as {want}; got {kind}: {T!r:.60} at sample {k} "
                                f"(t = {k * Ts:g} s)")
            if n is None and arr.ndim != 0 and arr.size != 1:
                raise ValueError(f"{who} must return the thrust as {want}; got an array of shape {arr.shape} at "
                                 f"sample {k} (t = {k * Ts:g} s)")
            if n is not None and arr.shape not in ((), (n,)):
                raise ValueError(f"{who} must return the thrust as {want} (or one number for all); got an array "
                                 f"of shape {arr.shape} at sample {k} (t = {k * Ts:g} s)")
            arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(np.atleast_1d(arr)))
        i = int(bad[0])
        where = "" if n is None or arr.ndim == 0 else f" for vehicle {i} of the batch" + (
            f" (and {bad.size - 1} more)" if bad.size > 1 else "")
        p_i = float(np.atleast_1d(pm)[i if np.ndim(pm) else 0])
        v_i = float(np.atleast_1d(vm)[i if np.ndim(vm) else 0])
        raise ControllerOutputError(
            f"{who} returned {float(np.atleast_1d(arr)[i])!r} as the thrust{where} at sample {k} (t = {k * Ts:g} s), "
            f"reading x = ({p_i:.6g} m, {v_i:.6g} m/s) and r = {r:g} m: the thrust must be a finite real number (N)")
    if n is None:
        return float(arr.reshape(()) if arr.ndim else arr)
    return arr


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
_NO_SIGMA = np.zeros(2)
_NO_SIGMA.setflags(write=False)
_NO_NOISE.setflags(write=False)      # read-only like the cached draws: one compiled signature


def _standard_noise(seed, n, N):
    """(n, 2, N+1) standard normal draws, one independent stream per vehicle; cached for an int seed."""
    key = (seed, n, N) if isinstance(seed, int) else None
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


def _check_seed(seed):
    """``None``, an integer >= 0 (as a Python int) or a numpy Generator; anything else refused naming ``seed``."""
    if seed is None or isinstance(seed, np.random.Generator):
        return seed
    allowed = "seed must be None, an integer >= 0 or a numpy Generator (np.random.default_rng(...))"
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{allowed}; got {type(seed).__name__} {seed!r:.40}")
    if seed < 0:
        raise ValueError(f"{allowed}; got {seed!r}")
    return int(seed)


def _noise_pair(noise):
    if noise is None:
        return None
    pair = isinstance(noise, (tuple, list)) or (isinstance(noise, np.ndarray) and noise.ndim == 1)
    if not pair or len(noise) != 2:
        raise ValueError(f"noise must be a pair (sigma_p, sigma_v) in (m, m/s), each >= 0, or None; got {noise!r:.60}")
    a, b = noise
    if type(a) is float and type(b) is float and 0.0 <= a < math.inf and 0.0 <= b < math.inf:   # the common case
        return (a, b)
    return (V.nonnegative("noise[0] (sigma_p)", noise[0], "m"), V.nonnegative("noise[1] (sigma_v)", noise[1], "m/s"))


#: Largest ``substeps=`` (RK4 steps per sample) and ``record_every=`` accepted.
MAX_SUBSTEPS = 10 ** 6
MAX_SAMPLES = 10 ** 10


def _count(name, value, high, default=None):
    if type(value) is int and 1 <= value <= high:      # the common case
        return value
    if value is None and default is not None:
        return default
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer >= 1 and <= {high:.0e}; got {type(value).__name__} {value!r:.40}")
    if not 1 <= value <= high:
        raise ValueError(f"{name} must be an integer >= 1 and <= {high:.0e}; got {value!r:.40}")
    return int(value)


# per-plant constants (the plant is frozen, with read-only arrays): (5, n) columns and the fastest speed
_PLANTS: dict = {}


def _plant_columns(plant):
    ref, got = _PLANTS.get(id(plant), (None, None))
    if ref is None or ref() is not plant:
        nv = 1 if plant.n is None else plant.n
        cols = np.empty((5, nv))
        cols[_B], cols[_C1], cols[_C2] = unit_mass(plant.m, plant.mu1, plant.mu2, plant.alpha)
        cols[_VC], cols[_TMAX] = plant.v_c, plant.T_max
        # the compiled loop's layout: blocks of BLOCK vehicles (_advance)
        blocks = _to_blocks(cols, -(-nv // BLOCK))
        for a in (cols, blocks):
            a.setflags(write=False)
        got = (cols, blocks, float(np.max(plant.max_speed)), {})
        if len(_PLANTS) >= 64:
            _PLANTS.pop(next(iter(_PLANTS)))
        _PLANTS[id(plant)] = (weakref.ref(plant), got)
    return got


_FIELDS = ("p", "v", "thrust")


# ---------------------------------------------------------------------------
def simulate(controller: Controller, plant: VehicleParams, reference=1.0, t_final: float = 20.0,
             Ts: float | None = None, x0=(0.0, 0.0), substeps: int | None = None, record_every: int = 1,
             noise=None, seed=None, progress: bool | None = None, signals: bool = True) -> SimResult:
    """Closed-loop simulation of ``controller`` on the true vehicle ``plant``.

    Parameters
    ----------
    controller : Controller
        Any of the six controllers, or any object with ``Ts``, ``reset()``,
        ``update(x, r)`` and ``signals``; ``reset()`` is called first.
        ``update`` must return the thrust (N) as a finite real number, or for a
        batch plant an array of shape ``(n,)`` (one number is applied to all).
    plant : VehicleParams
        The truth, scalar or a batch of ``n`` vehicles.
    reference : float or callable
        The reference position ``r`` (m): a constant (a step at t = 0) or ``r(t)``.
    t_final : float, s
        Final time; ``t_final >= Ts``, at most 1e10 samples.
    Ts : float, s, optional
        Sample period; must equal ``controller.Ts`` (the default).
    x0 : (p0, v0), m and m/s
        Initial state; floats, or arrays of shape (n,) for a batch.
    substeps : int in [1, 1e6], optional
        Runge-Kutta steps per sample.  Default: the fewest that keep ``h <= 0.01 s``
        and ``h |df/dv| <= 0.5`` up to the fastest speed the plant can reach
        (``max(|v0|, max_speed)``): 1 for the notes' vehicle at Ts <= 0.01 s, Ts/0.01
        above.  Measured against an independent loop (``update()`` sample by sample,
        the plant by ``solve_ivp`` DOP853 at rtol 1e-12; the six controllers, the
        nominal vehicle and three +-20 % corners with a 0.5 m/s current, a +-1 m square
        wave and a 20 m step, 20 s; ``benchmarks/substeps_accuracy.py``), worst
        ``max |p - p_ref|``::

            Ts (s)   substeps   worst error (m)   (h |df/dv| <= 0.5 alone)
            0.01     1          9.7e-8
            0.02     2          8.8e-7            (1: 1.2e-5, sliding mode)
            0.05     5          1.4e-7 *          (2: 2.3e-6 *)
            0.1      10         1.4e-7 *          (3: about 4e-5 *)

        * without the sliding mode: sampled at Ts >= 0.05 s its boundary layer
        chatters and the loop amplifies any difference (0.04-0.14 m whatever the
        substeps), a property of that loop, not of the integration.
    record_every : int in [1, 1e10]
        Keep every ``record_every``-th sample, and the last one (decimation for long runs).
    noise : (sigma_p, sigma_v) or None
        Standard deviations (m, m/s) of white measurement noise, sampled at ``Ts`` and
        added to the position and velocity the controller reads (never to the plant's
        state).  Independent for each vehicle of a batch.
    seed : None, int >= 0 or numpy Generator
        Seed of the noise (the same seed gives the same noise).
    progress : None, True or False
        A progress bar (tqdm: a widget in a notebook's kernel, text anywhere else).
        None (default): shown for a run expected to take more than 2 s, unless the
        environment variable ``UUVLIB_PROGRESS=0`` (tests, book builds); a run expected
        to take more than 30 s also says how long first.
    signals : bool
        Record the controller's internal signals (``result.signals``) at every kept
        sample (default).  False records none (``result.signals == {}``; the
        controller's ``signals`` still hold the last sample's): a Monte Carlo batch
        that needs only ``p``, ``v`` and the thrust: 3 numbers per vehicle and sample
        instead of 14 for MRAC (a batch of 1000 x 20 s: 46 instead of 214 MB), of
        4-6 for the other laws.

    Returns
    -------
    SimResult
        The arrays of a batch are ``(n, k)`` views of time-major records (not C-contiguous).

    Raises
    ------
    SimulationDiverged
        If the state becomes non-finite; names the time, the vehicle and the controller.
    ControllerOutputError
        If ``update()`` returns NaN or inf (named, with the sample and what it read).
    KeyboardInterrupt
        Ctrl-C (or interrupting the Jupyter kernel) stops a run within about 0.1 s,
        compiled or not; nothing is returned, and the controller keeps the memory it
        had where the run stopped.

    Notes
    -----
    A built-in controller runs in a compiled loop (one per law) that advances every
    vehicle of a batch one sample at a time, so a batch costs little more than one run
    per vehicle than its arithmetic; each vehicle's numbers are bit-identical to a run
    of that vehicle alone.  The first run of a law compiles its loop (about 10 s, said
    on stderr when it takes over a second; numba caches it on disk afterwards).
    """
    # the compiled loop runs a built-in law; a subclass that overrides update() runs in the plain loop
    tc = type(controller)
    builtin = isinstance(controller, Controller) and tc._law in ENTRIES and tc.update is Controller.update
    if not builtin:
        _check_protocol(controller)
    if not isinstance(plant, VehicleParams):
        raise TypeError(f"plant must be a uuvlib.VehicleParams (the true vehicle); got {type(plant).__name__}")
    Ts_c = controller.Ts if builtin else V.positive("controller.Ts", controller.Ts, "s")   # built-in: checked
    Ts = Ts_c if Ts is None else V.positive("Ts", Ts, "s")
    if Ts != Ts_c and not math.isclose(Ts, Ts_c, rel_tol=1e-12):
        raise ValueError(f"Ts must equal the controller's sample period {Ts_c} s; got {Ts}")
    t_final = t_final if type(t_final) is float and 0.0 < t_final < math.inf else V.positive("t_final", t_final, "s")
    if t_final < Ts * (1 - 1e-9):
        raise ValueError(f"t_final must be >= Ts = {Ts} s; got {t_final}")
    substeps = 0 if substeps is None else _count("substeps", substeps, MAX_SUBSTEPS)
    if type(record_every) is not int or record_every != 1:
        record_every = _count("record_every", record_every, MAX_SAMPLES)
    if signals is not True and signals is not False:
        if not isinstance(signals, np.bool_):
            raise TypeError(f"signals must be True (record the controller's signals) or False; got "
                            f"{type(signals).__name__} {signals!r:.40}")
        signals = bool(signals)
    if progress is not None:     # None: automatic (the environment is read only if the run turns out long)
        progress = _progress_wanted(progress)
    n = plant.n
    batch = n is not None
    nv = 1 if n is None else n
    if not isinstance(x0, (tuple, list, np.ndarray)) or len(x0) != 2:
        raise ValueError(f"x0 must be a pair (p0, v0) of floats or (n,) arrays; got {x0!r}")
    p0, v0 = x0
    if type(p0) is float and type(v0) is float and p0 - p0 == 0.0 and v0 - v0 == 0.0:
        X0 = (p0, v0)           # floats (the same for every vehicle of a batch)
        v0_max = abs(v0)
    else:
        p0 = V.real_array("x0[0] (p0)", p0, unit="m")
        v0 = V.real_array("x0[1] (v0)", v0, unit="m/s")
        for name, a in (("x0[0] (p0)", p0), ("x0[1] (v0)", v0)):
            if a.ndim > 1 or (a.ndim == 1 and (n is None or a.shape[0] != n)):
                want = "a float" if n is None else f"a float or shape ({n},)"
                raise ValueError(f"{name} must be {want} to match the plant; got shape {a.shape}")
        X0 = (p0, v0)           # floats or (n,) arrays
        v0_max = float(np.max(np.abs(v0)))
        if not batch:
            p0, v0 = float(p0), float(v0)
    sigma = None if noise is None else _noise_pair(noise)
    if seed is not None:
        seed = _check_seed(seed)

    ratio = t_final / Ts
    if ratio > MAX_SAMPLES:
        raise ValueError(f"t_final / Ts must be <= 1e10 samples; got t_final = {t_final:g} s at Ts = {Ts:g} s")
    N = int(math.floor(ratio + 1e-9))
    if abs(N * Ts - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(f"t_final must be a whole number of sample periods (Ts = {Ts:g} s); got t_final = "
                         f"{t_final:g} s, which is {ratio:.6g} samples: use t_final = {N * Ts:g} or {(N + 1) * Ts:g}")
    noisy = sigma is not None and (sigma[0] > 0.0 or sigma[1] > 0.0)
    # samples kept: every record_every-th and the last one; checked against memory before anything is allocated
    K = N // record_every + 1 + (1 if N % record_every else 0)
    _check_memory(controller, builtin, nv, K, N, noisy, callable(reference), record_every, signals)
    r_all = _reference_samples(reference, N, Ts)
    plant_cols, plant_blocks, max_speed, substeps_of = _plant_columns(plant)
    if not substeps:
        key = (Ts, v0_max)
        substeps = substeps_of.get(key) or substeps_of.setdefault(key, _auto_substeps(plant, Ts, v0_max, max_speed))
    noise_arr = _standard_noise(seed, nv, N) if noisy else None   # standard normal draws; scaled by sigma
    sig_arr = np.array(sigma) if sigma is not None else _NO_SIGMA

    controller.reset()
    if builtin:
        res, failure = _run_compiled(controller, plant_blocks, nv, X0, r_all, N, noise_arr, sig_arr, substeps, Ts,
                                     record_every, K, batch, progress, signals)
    else:
        res, failure = _run_python(controller, plant_cols, X0, r_all, N, noise_arr, sig_arr, substeps, Ts,
                                   record_every, batch, progress, signals)
    if failure is not None:
        k, bad = failure
        which = f" (vehicle {int(bad[0])} of the batch{'' if bad.size == 1 else f', and {bad.size - 1} more'})" if batch else ""
        raise SimulationDiverged(
            f"the simulation diverged at t = {k * Ts:.3g} s{which} with {controller!r}: the state became "
            "non-finite or |v| > 1e6 m/s; lower the gains, or integrate more finely with substeps=")
    out, signals = res
    P, Vv, Th = out["p"], out["v"], out["T"]
    PM, VM = (out["pm"], out["vm"]) if noise_arr is not None else (P, Vv)
    effort, saturated = out["effort"], out["saturated"]
    if not batch:
        effort, saturated = float(effort if np.ndim(effort) == 0 else effort[0]), \
            float(saturated if np.ndim(saturated) == 0 else saturated[0])
    t, r_rec = _time_and_reference(N, Ts, record_every, r_all)
    return SimResult(t=t, p=P, v=Vv, thrust=Th, r=r_rec, signals=signals,
                     controller=controller, plant=plant, x0=(p0, v0), p_meas=PM, v_meas=VM, noise=sigma,
                     thrust_effort=effort, saturated_time=saturated, Ts=Ts)


# the sample times and a constant reference's record, read-only and shared by the runs that have the same ones
# (a slider's runs, a sweep): two fewer arrays to make per run
_TIMES: dict = {}

#: Longest records shared that way (samples): a long run's arrays are its own, not kept after it is dropped.
SHARED_RECORD_MAX = 2 ** 17


def _time_and_reference(N, Ts, record_every, r_all):
    """``(t, r)`` of the kept samples: every ``record_every``-th of ``0..N`` and the last one."""
    const = r_all.shape[0] == 1
    key = (N, Ts, record_every, float(r_all[0]) if const else None)
    got = _TIMES.get(key)
    if got is None:
        keep = np.arange(0, N + 1, record_every)
        if keep[-1] != N:
            keep = np.append(keep, N)
        t = keep * Ts
        r_const = np.full(t.size, r_all[0]) if const else None
        if t.size <= SHARED_RECORD_MAX:
            for a in (t, r_const):
                if a is not None:
                    a.setflags(write=False)
            if len(_TIMES) >= 16:
                _TIMES.pop(next(iter(_TIMES)))
            _TIMES[key] = (t, keep, r_const)
    else:
        t, keep, r_const = got
    return t, (r_const if const else r_all if record_every == 1 else r_all[keep])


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


def _check_memory(controller, builtin, nv, K, N, noisy, callable_reference, record_every, signals=True):
    """Refuse, before allocating, a run whose recorded arrays would not fit in memory."""
    if nv * (N + 1) < 2 ** 20 and not callable_reference:     # under 256 MiB whatever the channels
        return
    signals = 0 if not signals else (controller._n_signals if builtin else
                                     max(4, len(getattr(controller, "signals", {}) or ())))
    channels = 3 + (2 if noisy else 0) + signals
    need = 8 * (nv * K * channels + (2 * nv * (N + 1) if noisy else 0) + (N + 1 if callable_reference else 0))
    if need < 2 ** 28:          # 256 MiB fit anywhere this runs; /proc/meminfo is read for larger runs only
        return
    have = 0.8 * _available_memory()
    if need > have:
        fit = max(1, int(math.ceil(record_every * 4 * need / have)))
        raise MemoryError(f"this run would need {need / 2 ** 30:.1f} GiB ({nv} vehicle(s) x {K} recorded samples "
                          f"x {channels} channels of 8 bytes) and {have / 2 ** 30:.1f} GiB are available: record "
                          f"fewer samples with record_every={fit} (or more), or simulate fewer vehicles per call")


_READY: set = set()         # the compiled loops this process has compiled or loaded


def _run_compiled(ctrl, plant_blocks, nv, X0, r_all, N, noise_arr, sigma, substeps, Ts, record_every, K, batch,
                  progress, keep_signals=True):
    nb = plant_blocks.shape[0]
    ns = ctrl._n_signals
    # the per-vehicle arrays in blocks of BLOCK vehicles (_advance): the controller's memory (its own for
    # every vehicle of a batch), the signals of the current sample, the state
    S = np.empty((nb, ctrl._s.size, BLOCK))
    S[...] = ctrl._s[None, :, None]
    W = np.zeros((nb, 7, BLOCK))
    p0, v0 = X0
    if type(p0) is float and type(v0) is float:
        W[:, _P], W[:, _V] = p0, v0
    else:
        W[:, _P:_V + 1] = _to_blocks(np.stack([np.broadcast_to(p0, (nv,)), np.broadcast_to(v0, (nv,))]), nb)
    SIG = np.empty((nb, ns, BLOCK))
    REC = np.empty((5 if noise_arr is not None else 3, K, nv))
    SIGREC = np.empty((K if keep_signals else 0, ns, nv))
    status = np.empty(nv, dtype=np.int64)
    status.fill(-1)
    noise = _NO_NOISE if noise_arr is None else noise_arr
    run = ENTRIES[type(ctrl)._law]
    # the constants as a tuple: values the compiler holds in registers, so that a law's options (anti-windup
    # variant, dirty derivative, ...) are known not to change in the loop over the vehicles
    g = tuple(ctrl._g.tolist())
    args = [g, S, SIG, SIGREC, REC, W, plant_blocks, r_all, noise, sigma, status, 0, 0, N, substeps, Ts,
            record_every, 0]
    if run not in _READY:       # (run.signatures would cost 60 us per call)
        _first_compile(run, args, ctrl)
        _READY.add(run)
    j, fail = _in_slices(run, args, N, nv * substeps, progress, lambda: _what(ctrl, nv, N))
    # the controller keeps its memory at the end of the run (as after calling update() in a loop)
    if batch:
        ctrl._S = np.ascontiguousarray(_from_blocks(S, nv).T)
    else:
        ctrl._s[:] = S[0, :, 0]
    if fail >= 0:
        return None, (fail, np.flatnonzero(status >= 0))
    last = SIGREC[K - 1] if keep_signals else _from_blocks(SIG, nv)
    ctrl.signals = ctrl._unpack(last if batch else last[:, 0])
    signals, i = {}, 0
    for name, comps in (ctrl._layout if keep_signals else ()):
        if comps:   # (K, comps, n) -> (n, K, comps)
            a = SIGREC[:, i:i + comps, :].transpose(2, 0, 1)
        else:       # (K, n) -> (n, K)
            a = SIGREC[:, i, :].T
        signals[name] = a if batch else a[0]
        i += max(1, comps)
    # (K, n) records -> (n, K) views
    effort, saturated = _from_blocks(W[:, _EFFORT:_SATURATED + 1], nv)
    out = {"p": REC[0].T, "v": REC[1].T, "T": REC[2].T, "effort": effort, "saturated": saturated}
    if noise_arr is not None:
        out["pm"], out["vm"] = REC[3].T, REC[4].T
    if not batch:
        out = {key: a[0] for key, a in out.items()}
    return (out, signals), None
