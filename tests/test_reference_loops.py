"""The benchmark baselines are the same closed loops as uuvlib's (benchmarks/reference_loops.py).

``benchmarks/run.py`` times ``uuvlib.simulate`` against these python-control
systems; the ratio only means something if they compute the same thing.  They
are also an independent check of uuvlib's loop: the discrete laws there are
written out separately (MRAC with numpy 3-vectors), and python-control runs them.
"""

import pathlib
import sys

import numpy as np
import pytest

import uuvlib as uv

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import reference_loops as rl  # noqa: E402

TS = 0.01
TRUTH = uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=1)


def _rounding_envelope(ctrl, step, delta=1e-12):
    """How far the loop itself moves (max |dp|, |dv|, |dT|) when its initial position moves by ``delta`` m.

    Two implementations of the same arithmetic differ by rounding (about 1e-16 relative per
    operation, a few hundred operations per sample); the closed loop then carries such a
    difference along as it carries any small perturbation of its state.  A perturbation of
    1e-12 m, some 1e4 times one sample's rounding, traced through the real loop, bounds what
    rounding can do; the tolerances below are 10 times that envelope (plus a floor of 1e-12),
    so they follow the loop's own sensitivity (MRAC's high adaptation gains, saturation
    switching) instead of one machine's rounding.
    """
    a = uv.simulate(ctrl, TRUTH, step, t_final=20.0, substeps=1)
    b = uv.simulate(ctrl, TRUTH, step, t_final=20.0, substeps=1, x0=(delta, 0.0))
    return tuple(float(np.max(np.abs(x - y))) for x, y in ((a.p, b.p), (a.v, b.v), (a.thrust, b.thrust)))


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda C: C.__name__)
@pytest.mark.parametrize("step", [1.0, 20.0], ids=["1m", "20m-saturating"])
def test_sampled_nlsys_reproduces_uuvlib_samples(C, step):
    ctrl = C(uv.VehicleParams(), TS)
    res = uv.simulate(ctrl, TRUTH, step, t_final=20.0, substeps=1)
    out = rl.run_sampled(rl.sampled_loop(ctrl, TRUTH, substeps=1), res.t, step)
    p, v, T = out.outputs
    env_p, env_v, env_T = _rounding_envelope(ctrl, step)
    assert np.max(np.abs(p - res.p)) <= 10 * env_p + 1e-12 * max(1.0, step)
    assert np.max(np.abs(v - res.v)) <= 10 * env_v + 1e-12
    assert np.max(np.abs(T - res.thrust)) <= 10 * env_T + 1e-12
    # the envelope is a rounding-level quantity, not a loose bound that would hide a real difference
    assert env_p < 1e-8 * max(1.0, step) and env_T < 1e-5
    if step == 20.0:      # the hard case really saturates, so anti-windup and hedging were exercised
        assert np.mean(np.abs(res.thrust) >= TRUTH.T_max - 1e-9) > 0.1


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda C: C.__name__)
def test_continuous_nlsys_is_the_same_loop_up_to_sampling(C):
    ctrl = C(uv.VehicleParams(), TS)
    res = uv.simulate(ctrl, TRUTH, 1.0, t_final=20.0)
    ref = rl.run(rl.closed_loop(ctrl, TRUTH), res.t, 1.0, method="LSODA", rtol=1e-8, atol=1e-10)
    dp = np.max(np.abs(ref.outputs[0] - res.p))
    # the zero-order hold at Ts = 0.01 s moves the response by millimetres, not more
    assert dp < 1e-2
    # and the two end at the same place (integral action or the same steady-state law)
    assert abs(ref.outputs[0][-1] - res.p[-1]) < 5e-3
