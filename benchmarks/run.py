"""Performance figures of uuvlib, measured side by side in one run, printed as one table.

Run from anywhere::

    python benchmarks/run.py               # figures 1-5 (about 1-2 min on 2 cores)
    python benchmarks/run.py --profile     # + cProfile of the two slowest controllers
    python benchmarks/run.py --notebooks   # + figure 6, the notebook suite under nbval
    python benchmarks/run.py --only 1,4    # a subset of the figures

Progress goes to stderr; stdout carries the table (and, with ``--profile``, the
profile section after it).  Benchmarks are not tests: a FAIL row is a
measurement against a target, and the script exits 0 either way.  The targets
are ratios against a baseline measured in the same process, so they carry over
between machines better than absolute limits (figure 3 is the exception: its
30 ms budget is what a slider needs to feel live).

Common scenario: believed model ``uv.VehicleParams()``, truth
``uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=1)``, 1 m step, 20 s at
``Ts = 0.01`` (2001 samples), every controller at its default gains.

Methods
-------
All times come from ``time.perf_counter``; ``gc.collect()`` runs before each
timed call (the collector stays enabled during it, as in real use); walking the
heap, it also empties the CPU caches, so a sub-millisecond call is timed cold, as
a notebook cell runs it (figure 1 also shows the back-to-back time, as in a
parameter sweep).  Figure 2 also reports the system (kernel) time of each batch:
the first write to fresh memory is a page fault per page, and on a virtual machine
a costly one, so a batch's fresh records can cost more than its loop.  The last row
of figure 2 measures that floor on the machine at hand: 4 KB pages against the
2 MB pages numpy asks for on large arrays (madvise), which the kernel grants only
while it has unfragmented memory (on this 2-core VM: 0.47 against 0.06 ms/MB on a
fresh boot; after hours of use a batch's system time came to 1.5-1.6 ms per MB of
records).  Every
timed function is called once untimed first (warm-up: lazy imports, LQR/CARE
designs, caches); for python-control the tight-tolerance run of figure 1 is
that warm-up.

1. **Single run vs python-control.**  ``uv.simulate(ctrl, truth)`` (controller
   built once outside the timer; ``simulate`` resets it) is timed best-of-14:
   7 runs before and 7 after the python-control runs, so that a change in
   machine load during the figure affects both sides.
   Two baselines from ``benchmarks/reference_loops.py``, each run by
   ``control.input_output_response``; the ratio column shows both
   (``same / continuous``):

   * *same loop*: the sampled-data loop of ``uv.simulate`` as one
     discrete-time ``control.nlsys`` with ``dt = Ts`` (same controller
     arithmetic, one RK4 plant step per sample), best-of-3.  Its samples equal
     uuvlib's to rounding error (sanity column ``max|dp| same``), so this is
     the like-for-like comparison;
   * *continuous*: the closed loop in continuous time (one closed-loop
     ``control.nlsys``) integrated with ``t_eval`` at the same 2001 points,
     best-of-3 (fewer once 1.5 s are spent: MRAC with RK45 takes over a
     second per run) for each of two solvers: the default RK45 and LSODA
     (which handles MRAC's stiff observer, ``L_nu ~ 1000 I``); the faster of
     the two is used, so it is the conservative one.  Sanity column
     ``max|dp| continuous``: against a tight-tolerance run (LSODA, rtol 1e-8,
     atol 1e-10), so it measures sampling (zero-order hold at ``Ts``), not
     solver error.

   The continuous loop built as plant + controller ``nlsys`` joined by
   ``control.interconnect`` (RK45, one run) is shown for reference.
   Target (issue 13): ``t_same_loop / t_uuvlib >= 100``, every controller.
2. **Monte Carlo batch.**  ``uv.simulate(ctrl, VehicleParams.sample(1000, 0.2,
   seed=0, v_c=0.5))``, best-of-3 passes over the six controllers; each pass
   also times the single run (3 runs), interleaved with the batch runs.
   Target (issue 13): 1000 runs of python-control's same sampled loop (one run
   timed in figure 1, times 1000) over the batch ``>= 3000``; and all six
   controllers x 1000 vehicles x 20 s under 0.1 s (one pass, best of 3).
   The single run takes the float path of ``simulate`` (a scalar plant); the
   extra column also times the same vehicle as a batch of one (the vectorized
   path with ``n = 1``, best of 3), whose ratio to the batch of 1000 shows how
   much of a step is per-call overhead that the batch shares.
   Also printed: the speed-up over 1000 single runs estimated as
   ``1000 t_single / t_batch``, and the wall time of one pass over all six
   controllers (best of the 3 passes).  Then the floor, in the same run:
   ``benchmarks/compiled_probe.py``'s hand-inlined PID loop (vehicles innermost,
   recording ``p`` only) on the same batch, best of 5 interleaved with uuvlib's PID
   batch (and with ``record_every=100``, which leaves the loop's arithmetic);
   target (issue 22): uuvlib within 2x of the probe, and MRAC's batch within 2x of
   PID's.  Last, reported without a target: the machine's cost of first touching
   fresh memory (200 MB filled after 3 s idle, then 5 times back to back; numpy's
   huge-page advice off and on).
3. **Slider round trip, kernel side.**  Matplotlib backend Agg.  For each
   ``uv.widgets.StepExplorer(C)`` (defaults: t_final = 30 s, the chapter's
   panels) the first gain slider is set to 20 distinct values near its default
   (``default * (1 +- 0.01 j)``); each change runs the widget's own observer
   (``refresh``: build controller and plant, ``simulate``, ``set_data``,
   metrics readout; ``StepFigure`` blits the lines when the axes need not change)
   and, when the update asked for a full draw (``draw_idle``, which ipympl turns
   into one draw requested by the browser), by ``fig.canvas.draw()``; then the
   frame that ipympl sends is PNG-encoded as matplotlib's WebAgg core makes it
   (a "diff" frame: changed pixels, the rest zeroed; ``_Frames`` below).  The
   target figure is the issue's round trip: slider change to redrawn canvas
   (simulate, ``set_data``, metrics, canvas draw or blit); the same with the
   frame encoding (which ipympl does in the kernel, in ``blit``/``draw``) is
   printed next to it, and a full-frame PNG of the same canvas (the upper
   bound of a frame) is timed outside both and shown in the extra column.  The
   widget falls back to an ``Output`` area on a non-ipympl canvas; its
   ``display`` call (a ``print`` outside a kernel) is silenced.  Median over
   the 20 changes; target <= 30 ms.  The break-down (simulate, set_data, rest
   of refresh = metrics and readout, draw) comes from timing wrappers on the
   instance's ``run`` and ``figure.update``.  Next to it: the full re-render
   that ``interact`` + the inline backend performs per event (simulate,
   metrics, a new figure as ``uv.plotting.plot_step`` builds it, ``savefig``
   to PNG in memory with ``bbox_inches="tight"``, close), median over the
   first 10 of the same values; the ratio is full re-render / (round trip +
   ipympl frame), both of which end in one PNG encode.  ``plot_step``
   ends with ``draw_idle``, which on Agg is a full draw of its own; the
   benchmark builds the same ``StepFigure`` with ``update(res, draw=False)``
   so that the PNG render is the only one (the conservative comparison).
4. **Import.**  ``python -c "import uuvlib"`` in a fresh subprocess, median of
   5 (``python -c "pass"`` and ``python -c "import numpy"``, the floor, shown
   next to it; the ratio is against the bare interpreter).  A separate
   subprocess checks that ``sympy``, ``ipywidgets``, ``jupyterlab`` and
   ``IPython`` are not in ``sys.modules`` after ``import uuvlib``.
5. **Memory.**  In a fresh subprocess per setting: a batch of 10,000 vehicles,
   20 s at Ts = 0.01, ``uv.PID``, with ``record_every=1`` and ``10``, simulated
   twice after the plant and controller are built: once untraced for the
   peak-RSS increase (``VmHWM`` after minus before) and the wall time, once
   under ``tracemalloc`` for the peak of traced bytes (numpy reports its
   buffers to tracemalloc; tracemalloc's own bookkeeping inflates RSS, hence
   two runs).  Recorded bytes = the ``nbytes`` of every array in the
   ``SimResult`` (t, p, v, thrust, r, signals).  Criterion:
   ``max(traced peak, RSS increase) <= 1.5 x recorded + F`` with a fixed
   overhead ``F = 16 MiB``, which covers the per-step temporaries of ``(n,)``
   arrays (about 40 alive at once = 3 MiB at n = 10,000) and the ``(N+1,)``
   time and reference vectors; it does not grow with ``n k``.
6. **Notebook suite** (``--notebooks``).  ``pytest --nbval-lax
   --nbval-current-env notebooks/`` in the repository root, one run, wall
   time; PASS when pytest exits 0.  A second row sums pytest's
   ``--durations=0`` per notebook (kernel start-up falls in each notebook's
   first cell) and names the largest share and the slowest cell, to show
   whether one chapter dominates.

7. **JIT cost.**  In two fresh subprocesses sharing a new, empty
   ``NUMBA_CACHE_DIR``: the first (cold cache) compiles and caches, the second
   (warm cache) loads.  Each reports ``import uuvlib``, the first ``update()`` of
   each controller (its law's own compiled entry point), then the first and a
   second ``simulate()`` of each (the compiled loop holds all six laws, so the
   first controller's first run pays for the loop).
8. **Cost of noise.**  A single run with ``noise=(0.01, 0.02)`` against the same
   run without, interleaved, best of 21 each; seeded (the draws are cached per
   seed) and fresh draws (``seed=None``).  Target: seeded <= 1.10x.

Profile (``--profile``).  ``cProfile`` of one single run and one 1000-vehicle
batch run of the two controllers with the slowest single runs in figure 1
(figure 1 is measured first if it was not selected); top 10 functions by
internal time.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import gc
import io
import json
import os
import platform
import pstats
import re
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import uuvlib as uv  # noqa: E402

import reference_loops as rl  # noqa: E402  (benchmarks/ is sys.path[0] when run as a script)

REPO = Path(__file__).resolve().parent.parent
TS = 0.01
T_FINAL = 20.0
T_EVAL = np.arange(int(round(T_FINAL / TS)) + 1) * TS    # the same 2001 points as uuvlib
BELIEF = uv.VehicleParams()
TRUTH = uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=1)
HEAVY = ("sympy", "ipywidgets", "jupyterlab", "IPython")


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def timed(fn, repeat, warmup=1):
    """Times (s) of ``repeat`` calls of ``fn`` after ``warmup`` untimed calls; returns (times, last value)."""
    out = None
    for _ in range(warmup):
        out = fn()
    times = []
    for _ in range(repeat):
        gc.collect()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def timed_budget(fn, repeat=3, budget=1.5):
    """Like :func:`timed` without warm-up, but stops repeating once ``budget`` seconds are spent."""
    times, out = [], None
    while len(times) < repeat and sum(times) < budget:
        gc.collect()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def ms(seconds):
    if seconds < 1e-3:
        return f"{seconds * 1e3:.3f} ms"
    return f"{seconds * 1e3:.1f} ms" if seconds < 10 else f"{seconds:.1f} s"


class Table:
    """Rows of (figure, case, target, measured, ratio, extra, status)."""

    HEAD = ("#", "case", "target", "measured", "ratio", "extra", "status")

    def __init__(self):
        self.rows = []

    def add(self, fig, case, target, measured, ratio, extra, ok):
        status = "PASS" if ok is True else ("FAIL" if ok is False else str(ok))
        self.rows.append((str(fig), case, target, measured, ratio, extra, status))

    def render(self):
        cols = list(zip(self.HEAD, *self.rows))
        width = [max(len(x) for x in c) for c in cols]
        line = "  ".join("-" * w for w in width)
        out = ["  ".join(h.ljust(w) for h, w in zip(self.HEAD, width)), line]
        last = None
        for r in self.rows:
            if last is not None and r[0] != last:
                out.append(line)
            last = r[0]
            out.append("  ".join(x.ljust(w) for x, w in zip(r, width)))
        return "\n".join(out)


# ---------------------------------------------------------------------------
# figure 1: single run vs python-control
# ---------------------------------------------------------------------------
def fig_single(table, state):
    single = {}
    for C in uv.CONTROLLERS:
        ctrl = C(BELIEF, TS)
        t_uv, res = timed(lambda: uv.simulate(ctrl, TRUTH, 1.0, T_FINAL), repeat=7)
        # the same sampled-data loop as a discrete-time nlsys: identical samples
        sys_dt = rl.sampled_loop(ctrl, TRUTH)
        t_dt, same = timed(lambda: rl.run_sampled(sys_dt, T_EVAL, 1.0), repeat=3)
        dp_same = float(np.max(np.abs(res.p - same.outputs[0])))
        # the continuous-time loop, integrated by solve_ivp
        sys_cl = rl.closed_loop(ctrl, TRUTH)
        ref = rl.run(sys_cl, T_EVAL, 1.0, method="LSODA", rtol=1e-8, atol=1e-10)   # also the warm-up
        dp = float(np.max(np.abs(res.p - ref.outputs[0])))
        t_rk45, _ = timed_budget(lambda: rl.run(sys_cl, T_EVAL, 1.0))
        t_lsoda, _ = timed_budget(lambda: rl.run(sys_cl, T_EVAL, 1.0, method="LSODA"))
        sys_ic = rl.interconnected_loop(ctrl, TRUTH)
        t_ic, _ = timed(lambda: rl.run(sys_ic, T_EVAL, 1.0), repeat=1, warmup=0)
        t_uv += timed(lambda: uv.simulate(ctrl, TRUTH, 1.0, T_FINAL), repeat=7, warmup=0)[0]
        best_uv = min(t_uv)
        # back to back, without the gc.collect() that empties the CPU caches before each timed call (a sweep)
        t_warm = []
        for _ in range(20):
            t0 = time.perf_counter()
            uv.simulate(ctrl, TRUTH, 1.0, T_FINAL)
            t_warm.append(time.perf_counter() - t0)
        best_ct = min(min(t_rk45), min(t_lsoda))
        single[C] = best_uv
        r_same, r_cont = min(t_dt) / best_uv, best_ct / best_uv
        state.setdefault("same_loop", {})[C] = min(t_dt)
        table.add(1, f"{C.__name__} single run", "same loop/uuvlib >= 100x",
                  f"uuvlib {ms(best_uv)}; same loop dt=Ts {ms(min(t_dt))}; "
                  f"continuous RK45 {ms(min(t_rk45))}, LSODA {ms(min(t_lsoda))}",
                  f"{r_same:.1f}x / {r_cont:.1f}x",
                  f"back to back {ms(min(t_warm))} ({min(t_dt) / min(t_warm):.0f}x); "
                  f"max|dp| same {dp_same:.0e} m, continuous {dp * 1e3:.2f} mm; "
                  f"interconnect RK45 {ms(min(t_ic))} ({min(t_ic) / best_uv:.0f}x)",
                  r_same >= 100)
        log(f"  fig 1 {C.__name__}: uuvlib {ms(best_uv)}, same loop {ms(min(t_dt))}, continuous {ms(best_ct)}")
    state["single"] = single


# ---------------------------------------------------------------------------
# figure 2: Monte Carlo batch
# ---------------------------------------------------------------------------
def fig_batch(table, state):
    batch = uv.VehicleParams.sample(1000, 0.2, seed=0, v_c=0.5)
    ctrls = {C: C(BELIEF, TS) for C in uv.CONTROLLERS}
    for c in ctrls.values():           # warm-up
        uv.simulate(c, batch, 1.0, T_FINAL)
        uv.simulate(c, TRUTH, 1.0, T_FINAL)
    # the benchmark vehicle as a batch of one: the vectorized loop with n = 1
    one = uv.VehicleParams(**{f: np.array([float(getattr(TRUTH, f))])
                              for f in ("m", "mu1", "mu2", "alpha", "T_max", "v_c")})
    passes, singles, ones = [], {C: [] for C in ctrls}, {C: [] for C in ctrls}
    sys_time, nbytes = {C: [] for C in ctrls}, {}
    b2b, b2b_sys = {C: [] for C in ctrls}, {C: [] for C in ctrls}
    for _ in range(3):
        per = {}
        for C, c in ctrls.items():
            singles[C] += timed(lambda: uv.simulate(c, TRUTH, 1.0, T_FINAL), repeat=3, warmup=0)[0]
            ones[C] += timed(lambda: uv.simulate(c, one, 1.0, T_FINAL), repeat=1, warmup=0)[0]
            gc.collect()
            s0 = resource.getrusage(resource.RUSAGE_SELF).ru_stime
            t0 = time.perf_counter()
            res = uv.simulate(c, batch, 1.0, T_FINAL)
            per[C] = time.perf_counter() - t0
            # the kernel's time in this call: first touch of the fresh pages the records are written to
            sys_time[C].append(resource.getrusage(resource.RUSAGE_SELF).ru_stime - s0)
            nbytes[C] = _record_bytes(res)
            del res
            # back to back: the records land on the memory the last call just freed (a sweep in a loop)
            s0 = resource.getrusage(resource.RUSAGE_SELF).ru_stime
            t0 = time.perf_counter()
            res = uv.simulate(c, batch, 1.0, T_FINAL)
            b2b[C].append(time.perf_counter() - t0)
            b2b_sys[C].append(resource.getrusage(resource.RUSAGE_SELF).ru_stime - s0)
            del res
        passes.append(per)
    same_loop = state.get("same_loop") or _same_loop_times()
    for C in uv.CONTROLLERS:
        tb = min(p[C] for p in passes)
        ts = min(singles[C])
        t1 = min(ones[C])
        # 1000 runs of python-control's same sampled loop, estimated from one run of it
        ratio = 1000 * same_loop[C] / tb
        best = min(range(3), key=lambda i: passes[i][C])
        table.add(2, f"{C.__name__} batch of 1000", "1000 ct same loop/batch >= 3000x",
                  f"batch {ms(tb)}; 1000 x ct same loop {1000 * same_loop[C]:.1f} s", f"{ratio:.0f}x",
                  f"single {ms(ts)}: batch/single {tb / ts:.0f}x, {1000 * ts / tb:.1f}x faster than 1000 single "
                  f"runs; batch of one {ms(t1)}; records {nbytes[C] / 2 ** 20:.0f} MB, system time "
                  f"{ms(sys_time[C][best])} of the best pass (median {ms(statistics.median(sys_time[C]))}); "
                  f"back to back {ms(min(b2b[C]))} = {1000 * same_loop[C] / min(b2b[C]):.0f}x, system time "
                  f"{ms(min(b2b_sys[C]))}", ratio >= 3000)
        log(f"  fig 2 {C.__name__}: {ms(tb)}")
    wall = min(sum(p.values()) for p in passes)
    table.add(2, "all six x 1000 x 20 s (one pass)", "aim < 0.1 s", f"wall {ms(wall)}", "", "best of 3 passes",
              wall < 0.1)
    # the floor: benchmarks/compiled_probe.py's PID loop, hand-inlined, vehicles innermost, recording p only;
    # timed interleaved with uuvlib's PID batch (full records, and record_every=100: the loop's arithmetic)
    import compiled_probe as cp
    pid = ctrls[uv.PID]
    cp.run_kernel(pid, batch)
    t_probe, t_pid, t_thin = [], [], []
    for _ in range(5):
        t_probe += timed(lambda: cp.run_kernel(pid, batch), repeat=1, warmup=0)[0]
        t_pid += timed(lambda: uv.simulate(pid, batch, 1.0, T_FINAL), repeat=1, warmup=0)[0]
        t_thin += timed(lambda: uv.simulate(pid, batch, 1.0, T_FINAL, record_every=100), repeat=1, warmup=0)[0]
    dp = float(np.max(np.abs(cp.run_kernel(pid, batch) - uv.simulate(pid, batch, 1.0, T_FINAL).p)))
    tp, tu, tt = min(t_probe), min(t_pid), min(t_thin)
    table.add(2, "PID batch of 1000 vs hand-inlined probe", "uuvlib/probe <= 2x",
              f"uuvlib {ms(tu)}; probe {ms(tp)}", f"{tu / tp:.2f}x",
              f"record_every=100 (the loop without most of the recording) {ms(tt)} = {tt / tp:.2f}x probe; "
              f"probe records p only, uuvlib p, v, T and 2 signals; max|dp| {dp:.0e} m", tu / tp <= 2.0)
    tb = {C: min(p[C] for p in passes) for C in uv.CONTROLLERS}
    # the same two batches recording every 100th sample: the loops' arithmetic without the 224 / 80 MB of records
    mrac = ctrls[uv.MRAC]
    t_m100, t_p100, t_mbare, t_pbare = [], [], [], []
    for _ in range(5):
        t_m100 += timed(lambda: uv.simulate(mrac, batch, 1.0, T_FINAL, record_every=100), repeat=1, warmup=0)[0]
        t_p100 += timed(lambda: uv.simulate(pid, batch, 1.0, T_FINAL, record_every=100), repeat=1, warmup=0)[0]
        t_mbare += timed(lambda: uv.simulate(mrac, batch, 1.0, T_FINAL, signals=False), repeat=1, warmup=0)[0]
        t_pbare += timed(lambda: uv.simulate(pid, batch, 1.0, T_FINAL, signals=False), repeat=1, warmup=0)[0]
    table.add(2, "MRAC batch / PID batch", "<= 2x", f"MRAC {ms(tb[uv.MRAC])}; PID {ms(tb[uv.PID])}",
              f"{tb[uv.MRAC] / tb[uv.PID]:.2f}x",
              f"records MRAC {nbytes[uv.MRAC] / 2 ** 20:.0f} MB, PID {nbytes[uv.PID] / 2 ** 20:.0f} MB; "
              f"record_every=100: MRAC {ms(min(t_m100))}, PID {ms(min(t_p100))} = "
              f"{min(t_m100) / min(t_p100):.2f}x; signals=False: MRAC {ms(min(t_mbare))}, PID {ms(min(t_pbare))} = "
              f"{min(t_mbare) / min(t_pbare):.2f}x; back to back: MRAC {ms(min(b2b[uv.MRAC]))}, PID "
              f"{ms(min(b2b[uv.PID]))} = {min(b2b[uv.MRAC]) / min(b2b[uv.PID]):.2f}x; single runs: MRAC/PID "
              f"{min(singles[uv.MRAC]) / min(singles[uv.PID]):.2f}x",
              tb[uv.MRAC] / tb[uv.PID] <= 2.0)
    # the floor under a batch's records: the first write to fresh memory, with and without huge pages
    touch = _first_touch_ms_per_mb()
    if touch:
        (small, huge), mode = (touch[0][False], touch[0][True]), touch[1]
        table.add(2, "first touch of fresh memory (machine)", "(report)",
                  f"4 KB pages {small[0]:.2f} / {small[1]:.2f} ms/MB; huge pages {huge[0]:.2f} / {huge[1]:.2f} ms/MB",
                  "", f"after 3 s idle / back to back (200 MB filled); transparent huge pages: {mode} (numpy asks for "
                  f"them on arrays of 4 MB and more); at {huge[0]:.2f} ms/MB MRAC's "
                  f"{nbytes[uv.MRAC] / 2 ** 20:.0f} MB of records cost {ms(huge[0] / 1e3 * nbytes[uv.MRAC] / 2 ** 20)} "
                  f"before its loop does any work", "INFO")


def _first_touch_ms_per_mb(mb=200, repeat=5, pause=3.0):
    """ms per MB of filling a fresh ``np.empty`` of ``mb`` MB, at 4 KB pages and at huge pages (numpy's
    huge-page advice off and on: ``numpy._core.multiarray._set_madvise_hugepage``, private, so None when this
    numpy lacks it): ``{advise: (after a pause, back to back)}`` (the first fill after ``pause`` s idle; the
    median of ``repeat`` fills back to back), and the kernel's transparent-huge-page mode.  On a VM whose
    balloon reports free pages (virtio-balloon free page reporting), memory freed a couple of seconds ago has
    gone back to the host and costs a host fault per page on the next touch; memory freed just now has not."""
    try:
        from numpy._core import multiarray as ma
    except ImportError:                                  # numpy < 2
        from numpy.core import multiarray as ma
    if not hasattr(ma, "_set_madvise_hugepage"):
        return None
    try:
        mode = Path("/sys/kernel/mm/transparent_hugepage/enabled").read_text().split("[")[1].split("]")[0]
    except (OSError, IndexError):
        mode = "unknown"

    def fill():
        t0 = time.perf_counter()
        a = np.empty(mb * 2 ** 20 // 8)
        a.fill(1.0)
        return (time.perf_counter() - t0) * 1e3 / mb

    was = ma._get_madvise_hugepage()
    out = {}
    try:
        for advise in (False, True):
            ma._set_madvise_hugepage(advise)
            time.sleep(pause)
            after_pause = fill()
            out[advise] = (after_pause, statistics.median(fill() for _ in range(repeat)))
    finally:
        ma._set_madvise_hugepage(was)
    return out, mode


def _record_bytes(res):
    """Bytes of the arrays a run returned (states, thrust, measured states when noisy, signals)."""
    arrays = [res.p, res.v, res.thrust] + ([res.p_meas, res.v_meas] if res.p_meas is not res.p else [])
    return sum(a.nbytes for a in arrays) + sum(np.asarray(a).nbytes for a in res.signals.values())


def _same_loop_times():
    """One run of python-control's same sampled loop per controller (when figure 1 was not run)."""
    out = {}
    for C in uv.CONTROLLERS:
        sys_dt = rl.sampled_loop(C(BELIEF, TS), TRUTH)
        out[C] = min(timed(lambda: rl.run_sampled(sys_dt, T_EVAL, 1.0), repeat=2)[0])
    return out


# ---------------------------------------------------------------------------
# figure 3: slider round trip
# ---------------------------------------------------------------------------
def _wrap_timer(fn, sink):
    def wrapper(*a, **k):
        t0 = time.perf_counter()
        out = fn(*a, **k)
        sink.append(time.perf_counter() - t0)
        return out
    return wrapper


class _Frames:
    """The PNG frames ipympl sends for a canvas, as ``backend_webagg_core.get_diff_image`` makes them.

    matplotlib's WebAgg core (which ipympl's canvas subclasses) keeps the last
    frame; when the size is unchanged and every pixel is opaque it sends a
    "diff" frame, the changed pixels with the rest zeroed, else the full frame
    (matplotlib 3.11, ``FigureCanvasWebAggCore.get_diff_image``).  ``send``
    encodes that frame; ``t_full`` times a full-frame PNG of the same canvas
    for comparison (outside the figure's total).
    """

    def __init__(self):
        self.last = None
        self.n_diff = 0
        self.t_full = []

    def send(self, canvas):
        from PIL import Image

        pixels = np.asarray(canvas.buffer_rgba())
        buff = pixels.view(np.uint32).squeeze(2)
        if self.last is None or buff.shape != self.last.shape or (pixels[:, :, 3] != 255).any():
            out = buff
        else:
            out = np.where(buff != self.last, buff, 0)
            self.n_diff += 1
        self.last = buff.copy()
        with io.BytesIO() as png:
            Image.fromarray(out.view(np.uint8).reshape((*out.shape, 4))).save(png, format="png")
            size = png.tell()
        return size

    def full(self, canvas):
        from PIL import Image

        t0 = time.perf_counter()
        Image.fromarray(np.asarray(canvas.buffer_rgba())).save(io.BytesIO(), format="png")
        self.t_full.append(time.perf_counter() - t0)


def fig_widgets(table, state, n_changes=20, n_full=10):
    import matplotlib.pyplot as plt

    for C in uv.CONTROLLERS:
        with contextlib.redirect_stdout(io.StringIO()):
            ex = uv.widgets.StepExplorer(C)
        canvas = ex.figure.fig.canvas
        canvas.draw()
        # Agg's draw_idle draws at once; ipympl's only asks the browser, which requests the
        # one full draw done below.  StepFigure blits instead when only the lines changed.
        pending = []
        canvas.draw_idle = lambda *args, **kwargs: pending.append(1)
        spec = ex.gain_specs[0]
        slider = ex.sliders[spec.name]
        default = float(slider.value)
        values = [default * (1 + 0.01 * ((j + 2) // 2) * (1 if j % 2 == 0 else -1)) for j in range(n_changes)]
        t_run, t_upd = [], []
        ex.run = _wrap_timer(ex.run, t_run)
        ex.figure.update = _wrap_timer(ex.figure.update, t_upd)
        total, with_frame, refresh, draw, encode, errors = [], [], [], [], [], 0
        frame = _Frames()
        frame.send(canvas)             # the first frame (full); the slider changes then send diffs
        sink = io.StringIO()
        for val in values:
            gc.collect()
            with contextlib.redirect_stdout(sink):
                t0 = time.perf_counter()
                slider.value = val             # observer -> ex.refresh() (blits, or asks for a draw)
                t1 = time.perf_counter()
                if pending:                    # the full draw the browser would request
                    canvas.draw()
                    pending.clear()
                t2 = time.perf_counter()
                # what ipympl then sends: the frame as matplotlib's webagg core encodes it
                frame.send(canvas)
                t3 = time.perf_counter()
            frame.full(canvas)
            errors += ex.error is not None
            total.append(t2 - t0)
            with_frame.append(t3 - t0)
            refresh.append(t1 - t0)
            draw.append(t2 - t1)
            encode.append(t3 - t2)
        med = statistics.median(total)
        med_run, med_upd = statistics.median(t_run), statistics.median(t_upd)
        rest = statistics.median([r - a - b for r, a, b in zip(refresh, t_run, t_upd)])

        # the same updates as a full re-render (interact + inline)
        panels = ex.figure.panels
        full = []
        for val in values[:n_full]:
            v = ex.values()
            v[spec.name] = val
            gc.collect()
            t0 = time.perf_counter()
            res = ex.run(v)
            res.metrics().summary()
            # plot_step(res, panels, ...) without its draw_idle (an extra full draw on Agg):
            # the PNG render below is then the only one, so the ratio is conservative
            sf = uv.plotting.StepFigure(panels, figsize=(8.0, 6.5), title=C.name).update(res, draw=False)
            buf = io.BytesIO()
            sf.fig.savefig(buf, format="png", bbox_inches="tight")
            plt.close(sf.fig)
            full.append(time.perf_counter() - t0)
        plt.close(ex.figure.fig)
        med_full = statistics.median(full)
        table.add(3, f"{C.__name__} slider {spec.name}", "median <= 30 ms",
                  f"{ms(med)}; + ipympl frame {ms(statistics.median(with_frame))}; full re-render {ms(med_full)}",
                  f"{med_full / statistics.median(with_frame):.1f}x",
                  f"sim {ms(med_run)} set_data {ms(med_upd)} metrics+readout {ms(rest)} "
                  f"draw {ms(statistics.median(draw))} frame {ms(statistics.median(encode))} "
                  f"({frame.n_diff} diff frames; a full-frame PNG {ms(statistics.median(frame.t_full))}); "
                  f"blits {ex.figure.n_blits}/{n_changes}"
                  + (f"; {errors} errors" if errors else ""),
                  med <= 0.030)
        log(f"  fig 3 {C.__name__}: {ms(med)} (full {ms(med_full)})")


# ---------------------------------------------------------------------------
# figure 4: import
# ---------------------------------------------------------------------------
def _subprocess_time(code, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, cwd="/")
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def fig_import(table, state):
    t_py = _subprocess_time("pass")
    t_np = _subprocess_time("import numpy")
    t_uv = _subprocess_time("import uuvlib")
    probe = ("import json, sys, uuvlib\n"
             f"print(json.dumps({{m: m in sys.modules for m in {list(HEAVY) + ['control', 'scipy', 'matplotlib']}}}))")
    loaded = json.loads(subprocess.run([sys.executable, "-c", probe], check=True, cwd="/",
                                       capture_output=True, text=True).stdout)
    table.add(4, "python -c 'import uuvlib'", "(report)", f"{ms(t_uv)} median of 5",
              f"{t_uv / t_py:.1f}x", f"bare interpreter {ms(t_py)}; python -c 'import numpy' {ms(t_np)}", "INFO")
    bad = [m for m in HEAVY if loaded[m]]
    table.add(4, "/".join(HEAVY) + " after import", "none loaded",
              "loaded: " + (", ".join(bad) or "none"), "",
              "control/scipy/matplotlib loaded: " + (", ".join(m for m in ("control", "scipy", "matplotlib") if loaded[m]) or "none"),
              not bad)
    log(f"  fig 4: {ms(t_uv)}")


# ---------------------------------------------------------------------------
# figure 5: memory
# ---------------------------------------------------------------------------
_MEM_PROBE = r"""
import gc, json, sys, time, tracemalloc
import uuvlib as uv

def status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key):
                return int(line.split()[1]) * 1024

every = int(sys.argv[1])
plant = uv.VehicleParams.sample(10_000, 0.2, seed=0, v_c=0.5)
ctrl = uv.PID(uv.VehicleParams(), 0.01)
uv.simulate(ctrl, uv.VehicleParams(v_c=0.5), 1.0, 0.1)      # warm-up, small
# run 1, untraced: peak RSS (VmHWM) increase and wall time
hwm0 = status("VmHWM:")
t0 = time.perf_counter()
res = uv.simulate(ctrl, plant, 1.0, 20.0, record_every=every)
wall = time.perf_counter() - t0
rss_delta = status("VmHWM:") - hwm0
arrays = [res.t, res.p, res.v, res.thrust, res.r] + list(res.signals.values())
recorded = int(sum(a.nbytes for a in arrays))
shape = list(res.p.shape)
del res, arrays
gc.collect()
# run 2, traced: peak of the bytes numpy and Python allocate during simulate (incl. the result)
tracemalloc.start()
res = uv.simulate(ctrl, plant, 1.0, 20.0, record_every=every)
cur, peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
print(json.dumps({"peak": peak, "recorded": recorded, "rss_delta": rss_delta, "shape": shape, "wall": wall}))
"""

MIB = 2 ** 20
FIXED_OVERHEAD = 16 * MIB


def fig_memory(table, state):
    for every in (1, 10):
        out = subprocess.run([sys.executable, "-c", _MEM_PROBE, str(every)], check=True, cwd="/",
                             capture_output=True, text=True)
        d = json.loads(out.stdout)
        limit = 1.5 * d["recorded"] + FIXED_OVERHEAD
        worst = max(d["peak"], d["rss_delta"])
        table.add(5, f"PID 10k x 20 s, record_every={every}", "peak <= 1.5 rec + 16 MiB",
                  f"traced peak {d['peak'] / MIB:.0f} MiB, RSS +{d['rss_delta'] / MIB:.0f} MiB; "
                  f"recorded {d['recorded'] / MIB:.0f} MiB",
                  f"{worst / d['recorded']:.2f}x",
                  f"limit {limit / MIB:.0f} MiB; arrays {tuple(d['shape'])}; run {ms(d['wall'])}",
                  worst <= limit)
        log(f"  fig 5 record_every={every}: peak {d['peak'] / MIB:.0f} MiB, RSS +{d['rss_delta'] / MIB:.0f} MiB")


# ---------------------------------------------------------------------------
# figure 6: notebooks
# ---------------------------------------------------------------------------
def fig_notebooks(table, state):
    nbdir = REPO / "notebooks"
    nbs = sorted(nbdir.glob("*.ipynb"))
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=0",
           "--nbval-lax", "--nbval-current-env", "notebooks/"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    lines = proc.stdout.strip().splitlines()
    tail = (lines or [""])[-1]
    ok = proc.returncode == 0 if nbs else "N/A"
    # pytest's durations: "1.23s call     notebooks/05-lqr.ipynb::Cell 9" (setup/teardown included)
    per_nb, slowest = {}, (0.0, "")
    for ln in lines:
        m = re.match(r"\s*([0-9.]+)s\s+(call|setup|teardown)\s+notebooks/([^:]+)::(.*)", ln)
        if m:
            sec, name = float(m.group(1)), m.group(3)
            per_nb[name] = per_nb.get(name, 0.0) + sec
            if m.group(2) == "call" and sec > slowest[0]:
                slowest = (sec, f"{name} {m.group(4)}")
    table.add(6, f"nbval notebooks/ ({len(nbs)} notebooks)", "exit 0 (report time)", f"wall {ms(wall)}", "",
              f"pytest rc={proc.returncode}: {tail[:70]}", ok)
    if per_nb:
        total = sum(per_nb.values())
        top = max(per_nb, key=per_nb.get)
        table.add(6, "per notebook (sum of cell times)", "(report)",
                  ", ".join(f"{k.split('-')[0]} {v:.1f} s" for k, v in sorted(per_nb.items())), "",
                  f"largest {top} {per_nb[top] / total:.0%} of {total:.1f} s; slowest cell {slowest[1]} "
                  f"{slowest[0]:.1f} s", "INFO")
    log(f"  fig 6: {ms(wall)} rc={proc.returncode}")


# ---------------------------------------------------------------------------
# figure 7: JIT cost, cold and warm cache
# ---------------------------------------------------------------------------
_JIT_PROBE = r"""
import json, time
t0 = time.perf_counter()
import uuvlib as uv
out = {"import": time.perf_counter() - t0, "jit": uv._jit.ENABLED}
nom = uv.VehicleParams()
for C in uv.CONTROLLERS:
    c = C(nom)                      # the design (LQR, CARE, expm) outside the timer
    t0 = time.perf_counter()
    c.update((0.0, 0.0), 1.0)       # the law's own entry point (what update() and the notebooks call)
    out[C.__name__ + " update"] = time.perf_counter() - t0
for C in uv.CONTROLLERS:
    c = C(nom)
    t0 = time.perf_counter()
    uv.simulate(c, nom, 1.0, 20.0)  # the compiled loop (all six laws in it: the first one compiles it)
    out[C.__name__] = time.perf_counter() - t0
    t0 = time.perf_counter()
    uv.simulate(c, nom, 1.0, 20.0)
    out[C.__name__ + " again"] = time.perf_counter() - t0
print(json.dumps(out))
"""


def fig_jit(table, state):
    import tempfile
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        runs = {}
        for label in ("cold cache", "warm cache"):
            out = subprocess.run([sys.executable, "-c", _JIT_PROBE], check=True, cwd="/", env=env,
                                 capture_output=True, text=True)
            runs[label] = json.loads(out.stdout)
    for label, d in runs.items():
        first = ", ".join(f"{C.__name__} {ms(d[C.__name__])}" for C in uv.CONTROLLERS)
        upd = ", ".join(f"{C.__name__} {ms(d[C.__name__ + ' update'])}" for C in uv.CONTROLLERS)
        table.add(7, f"import + first update(), {label}", "(report)", f"import {ms(d['import'])}; {upd}", "",
                  "each law's own kernel", "INFO")
        table.add(7, f"first simulate(), {label}", "(report)", first, "",
                  "second call: " + ", ".join(f"{ms(d[C.__name__ + ' again'])}" for C in uv.CONTROLLERS)
                  + ("" if d["jit"] else " (JIT disabled)"), "INFO")
    log(f"  fig 7: cold first PID {ms(runs['cold cache']['PID'])}, warm {ms(runs['warm cache']['PID'])}")


# ---------------------------------------------------------------------------
# figure 8: the cost of measurement noise
# ---------------------------------------------------------------------------
def fig_noise(table, state):
    for C in uv.CONTROLLERS:
        c = C(BELIEF, TS)
        t_clean, t_noisy, t_fresh = [], [], []
        for _ in range(7):          # interleaved, so that a change of load hits all three
            t_clean += timed(lambda: uv.simulate(c, TRUTH, 1.0, T_FINAL), repeat=3)[0]
            t_noisy += timed(lambda: uv.simulate(c, TRUTH, 1.0, T_FINAL, noise=(0.01, 0.02), seed=1), repeat=3)[0]
            t_fresh += timed(lambda: uv.simulate(c, TRUTH, 1.0, T_FINAL, noise=(0.01, 0.02)), repeat=3)[0]
        ratio = min(t_noisy) / min(t_clean)
        table.add(8, f"{C.__name__} noise=(1 cm, 2 cm/s)", "noisy/clean <= 1.10",
                  f"clean {ms(min(t_clean))}; seeded {ms(min(t_noisy))}", f"{ratio:.2f}x",
                  f"fresh draws (seed=None) {ms(min(t_fresh))} ({min(t_fresh) / min(t_clean):.2f}x)",
                  ratio <= 1.10)
    log("  fig 8 done")


# ---------------------------------------------------------------------------
# profile
# ---------------------------------------------------------------------------
def profile_section(state):
    if "single" not in state:
        fig_single(Table(), state)
    slowest = sorted(state["single"], key=state["single"].get, reverse=True)[:2]
    batch = uv.VehicleParams.sample(1000, 0.2, seed=0, v_c=0.5)
    out = ["", "=" * 100, "PROFILE (cProfile, top 10 by internal time)", "=" * 100]
    for C in slowest:
        ctrl = C(BELIEF, TS)
        for label, plant in (("single run", TRUTH), ("batch of 1000", batch)):
            uv.simulate(ctrl, plant, 1.0, T_FINAL)            # warm-up
            pr = cProfile.Profile()
            pr.enable()
            uv.simulate(ctrl, plant, 1.0, T_FINAL)
            pr.disable()
            s = io.StringIO()
            st = pstats.Stats(pr, stream=s)
            st.strip_dirs().sort_stats("tottime").print_stats(10)
            text = s.getvalue().strip().splitlines()
            start = next(i for i, ln in enumerate(text) if ln.lstrip().startswith("ncalls"))
            out.append(f"\n--- {C.__name__}, {label}: {st.total_calls} calls, {st.total_tt * 1e3:.0f} ms under cProfile")
            out.extend(text[start:])
    return "\n".join(out)


FIGURES = {1: fig_single, 2: fig_batch, 3: fig_widgets, 4: fig_import, 5: fig_memory, 6: fig_notebooks,
           7: fig_jit, 8: fig_noise}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--notebooks", action="store_true", help="also time the notebook suite under nbval (figure 6)")
    ap.add_argument("--profile", action="store_true", help="cProfile the two slowest controllers")
    ap.add_argument("--only", default=None, help="comma-separated figure numbers, e.g. 1,4")
    args = ap.parse_args(argv)
    figs = [1, 2, 3, 4, 5, 7, 8] + ([6] if args.notebooks else [])
    if args.only:
        figs = [int(x) for x in args.only.split(",")]
    table, state = Table(), {}
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    spent = {}
    for f in figs:
        log(f"figure {f} ...")
        t1 = time.perf_counter()
        FIGURES[f](table, state)
        spent[f] = time.perf_counter() - t1
    prof = profile_section(state) if args.profile else ""
    import control
    import matplotlib as mpl
    print(f"uuvlib {uv.__version__} | Python {platform.python_version()} | numpy {np.__version__} | "
          f"control {control.__version__} | matplotlib {mpl.__version__} ({mpl.get_backend()}) | "
          f"{os.cpu_count()} CPUs | load average {load0:.1f} at start, {os.getloadavg()[0]:.1f} at end")
    print(table.render())
    print(f"\ntotal benchmark time {time.perf_counter() - t0:.0f} s ("
          + ", ".join(f"fig {f} {t:.0f} s" for f, t in spent.items())
          + (", profile" if prof else "") + ")")
    if prof:
        print(prof)
    return 0


if __name__ == "__main__":
    sys.exit(main())
