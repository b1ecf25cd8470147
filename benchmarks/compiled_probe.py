"""What a compiled kernel would buy: the PID loop of uuvlib.simulate under numba, side by side.

Evidence for the decision asked for in issue 4 (targets 1 and 2 are below what
plain numpy can reach); **numba is not a dependency of uuvlib** and nothing in
the package imports it.  Run in an environment that has it::

    python -m venv /tmp/nbvenv && /tmp/nbvenv/bin/pip install numba -e .
    /tmp/nbvenv/bin/python benchmarks/compiled_probe.py

The kernel below is the PID closed loop of ``uuvlib.simulate`` written out
for numba: zero-order hold, one RK4 step per sample, plant saturation,
trapezoidal integral with back-calculation.  It prints, for the benchmark
scenario of ``benchmarks/run.py`` (figures 1 and 2): the first-call (JIT
compile) time, best-of times for one vehicle and for a batch of 1000,
uuvlib's times measured in the same run, and ``max |p_numba - p_uuvlib|``,
which shows the two compute the same loop.
"""

from __future__ import annotations

import time

import numpy as np

import uuvlib as uv

try:
    import numba
except ImportError:  # pragma: no cover - a probe, not a test
    raise SystemExit("compiled_probe.py needs numba (pip install numba); it is not a uuvlib dependency") from None


@numba.njit(cache=False, fastmath=False)
def _pid_loop(N, Ts, r, kp, ki, kd, Tmax_c, m, mu1, mu2, alpha, vc, Tmax):
    # time outside, vehicles inside: the inner loop has no dependence between iterations,
    # so the compiler can use SIMD across the batch
    n = m.shape[0]
    P = np.empty((N + 1, n))
    p = np.zeros(n)
    v = np.zeros(n)
    integ = np.zeros(n)
    e1 = np.zeros(n)
    bm, c1, c2 = alpha / m, mu1 / m, mu2 / m
    h, h2, h6 = Ts, Ts / 2.0, Ts / 6.0
    for k in range(N + 1):
        for i in range(n):
            P[k, i] = p[i]
            # controller: I += Ts/2 (e + e_prev); T = -kp e - ki I - kd v; back-calculation
            e = p[i] - r
            I = integ[i] + Ts / 2.0 * (e + e1[i])
            e1[i] = e
            vi = v[i]
            Tu = -kp * e - ki * I - kd * vi
            T = min(max(Tu, -Tmax_c), Tmax_c)
            integ[i] = I + Ts / ki * (Tu - T)
            # plant saturation, then RK4 with T held
            T = min(max(T, -Tmax[i]), Tmax[i])
            bT = bm[i] * T
            a = abs(vi)
            k1 = bT - vi * a * (c1[i] + c2[i] * a * a)
            v2 = vi + h2 * k1
            a = abs(v2)
            k2 = bT - v2 * a * (c1[i] + c2[i] * a * a)
            v3 = vi + h2 * k2
            a = abs(v3)
            k3 = bT - v3 * a * (c1[i] + c2[i] * a * a)
            v4 = vi + h * k3
            a = abs(v4)
            k4 = bT - v4 * a * (c1[i] + c2[i] * a * a)
            p[i] = p[i] + h6 * (vi + 2.0 * v2 + 2.0 * v3 + v4) + h * vc[i]
            v[i] = vi + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return P.T


def run_kernel(ctrl, plant, t_final=20.0):
    N = int(round(t_final / ctrl.Ts))
    cols = [np.atleast_1d(np.asarray(getattr(plant, f), dtype=float)) for f in ("m", "mu1", "mu2", "alpha", "v_c", "T_max")]
    n = max(c.size for c in cols)
    cols = [np.broadcast_to(c, (n,)).copy() for c in cols]
    return _pid_loop(N, ctrl.Ts, 1.0, ctrl.kp, ctrl.ki, ctrl.kd, ctrl.model.T_max, *cols)


def best(fn, repeat):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main():
    ctrl = uv.PID(uv.VehicleParams())
    truth = uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=1)
    batch = uv.VehicleParams.sample(1000, 0.2, seed=0, v_c=0.5)
    t0 = time.perf_counter()
    run_kernel(ctrl, truth)
    t_jit = time.perf_counter() - t0
    dp1 = np.max(np.abs(run_kernel(ctrl, truth)[0] - uv.simulate(ctrl, truth, substeps=1).p))
    dpn = np.max(np.abs(run_kernel(ctrl, batch) - uv.simulate(ctrl, batch, substeps=1).p))
    nb1 = best(lambda: run_kernel(ctrl, truth), 20)
    nbn = best(lambda: run_kernel(ctrl, batch), 10)
    uv1 = best(lambda: uv.simulate(ctrl, truth, substeps=1), 10)
    uvn = best(lambda: uv.simulate(ctrl, batch, substeps=1), 3)
    print(f"numba {numba.__version__}, numpy {np.__version__}; PID, 1 m step, 20 s at Ts = 0.01 (2001 samples)")
    print(f"first call (JIT compile)   {t_jit * 1e3:8.0f} ms")
    print(f"single run   numba {nb1 * 1e3:8.3f} ms   uuvlib {uv1 * 1e3:8.3f} ms   uuvlib/numba {uv1 / nb1:6.1f}x"
          f"   max|dp| {dp1:.1e} m")
    print(f"batch 1000   numba {nbn * 1e3:8.3f} ms   uuvlib {uvn * 1e3:8.3f} ms   uuvlib/numba {uvn / nbn:6.1f}x"
          f"   max|dp| {dpn:.1e} m")
    print(f"batch/single numba {nbn / nb1:8.1f}x      uuvlib {uvn / uv1:8.1f}x")


if __name__ == "__main__":
    main()
