"""What each control law costs in a batch's loop over vehicles, alone, and whether LLVM made it SIMD.

    python benchmarks/law_cost.py            # every law at its defaults and with its options
    python benchmarks/law_cost.py --n 1000 --samples 2000

The loop of ``uv.simulate``'s batch path, cut down to the law: for every sample, for every block
of ``BLOCK`` vehicles, for every vehicle ``l`` of the block,
``x[T] = law(g, block_lane(S[b], l), x[p], x[v], r, block_lane(SIG[b], l))`` with
``x = block_lane(W[b], l)`` -- the same inlined law, the same memory layout (blocks
``X[block, row, vehicle]``, :func:`uuvlib._jit.block_lane`) and the same compiler options as
``uuvlib.simulation``, with no plant, no saturation, no recording.  The states are fixed, so each
law does the same arithmetic every sample.

Printed per law and option set: ns per vehicle-sample (best of 5, each ``samples`` x ``n``),
the ratio to PID at its defaults (the probe's law, ``benchmarks/compiled_probe.py``), and
``simd``: whether LLVM's loop vectorizer transformed the loop over vehicles (the
``llvm.loop.isvectorized`` mark in the optimized IR).  A vectorized loop can still be slow
when part of it is not (a load or store under a condition is emulated lane by lane), which
is what the time shows.  This is issue 22's "MRAC within 2x of PID" at the level where it is
decided.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

import uuvlib as uv
from uuvlib import simulation as S
from uuvlib._jit import BLOCK, block_lane


def _loop(law, afn):
    # the same options as the entry points in uuvlib.simulation (afn: MRAC's ||e|| as a sqrt;
    # error_model="numpy" as every kernel of uuvlib._jit.njit)
    @njit(fastmath={"afn"} if afn else False, error_model="numpy")
    def loop(g, mem, sig, W, r, n, samples):
        for _ in range(samples):
            for b in range(W.shape[0]):
                s, q, w = mem[b], sig[b], W[b]
                for l in range(min(BLOCK, n - b * BLOCK)):
                    x = block_lane(w, l)
                    x[2] = law(g, block_lane(s, l), x[0], x[1], r, block_lane(q, l))
    return loop


CASES = [
    ("PID", lambda M: uv.PID(M)),
    ("PID sigma=0.05, antiwindup=notes", lambda M: uv.PID(M, sigma=0.05, antiwindup="notes")),
    ("Backstepping", lambda M: uv.Backstepping(M)),
    ("Backstepping pdot=measured", lambda M: uv.Backstepping(M, pdot="measured", sigma=0.05)),
    ("FeedbackLinearization", lambda M: uv.FeedbackLinearization(M)),
    ("SlidingMode", lambda M: uv.SlidingMode(M)),
    ("LQR", lambda M: uv.LQR(M)),
    ("MRAC", lambda M: uv.MRAC(M)),
]


_LOOPS: dict = {}


def thrust(ctrl, p, v, r, samples):
    """``ctrl``'s law run ``samples`` times on the vehicles' fixed states ``p``, ``v`` (arrays, one entry
    per vehicle), from the memory of ``ctrl.reset()``.

    Returns ``(T, loop, args)``: the last sample's thrust, the compiled loop, and its arguments without
    the sample count (``loop(*args, samples)`` runs it again, on the memory it left).
    ``tests/test_law_cost.py`` checks ``T`` against ``ctrl.update``, so that what is timed is the law.
    """
    law = type(ctrl)._law
    if law not in _LOOPS:
        _LOOPS[law] = _loop(S._inlined(law), law is S.LAWS[-1])
    loop = _LOOPS[law]
    ctrl.reset()
    n = p.shape[0]
    nb = -(-n // BLOCK)
    # the batch layout of uuvlib.simulation: memory, signals and the state (p, v, T) in blocks of BLOCK vehicles
    mem = np.empty((nb, ctrl._s.size, BLOCK))
    mem[...] = ctrl._s[None, :, None]
    W = S._to_blocks(np.stack([p, v, np.zeros(n)]), nb)
    args = (tuple(ctrl._g.tolist()), mem, np.empty((nb, ctrl._n_signals, BLOCK)), W, float(r), n)
    loop(*args, samples)
    return S._from_blocks(W, n)[2], loop, args


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="vehicles (default 1000)")
    ap.add_argument("--samples", type=int, default=2000, help="samples per timed call (default 2000)")
    a = ap.parse_args(argv)
    M = uv.VehicleParams()
    rng = np.random.default_rng(0)
    p, v = 0.1 * rng.standard_normal(a.n), 0.1 * rng.standard_normal(a.n)
    rows = []
    for label, make in CASES:
        _, loop, args = thrust(make(M), p, v, 1.0, 1)
        simd = "llvm.loop.isvectorized" in loop.inspect_llvm(loop.signatures[0])
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            loop(*args, a.samples)
            best = min(best, time.perf_counter() - t0)
        rows.append((label, best / (a.n * a.samples) * 1e9, simd))
    base = rows[0][1]
    print(f"the law alone in the batch loop: {a.n} vehicles x {a.samples} samples, best of 5")
    print(f"{'law':36s} {'ns/vehicle-sample':>18s} {'/ PID':>7s}  simd")
    for label, ns, simd in rows:
        print(f"{label:36s} {ns:18.2f} {ns / base:7.2f}  {'yes' if simd else 'no'}")


if __name__ == "__main__":
    main()
