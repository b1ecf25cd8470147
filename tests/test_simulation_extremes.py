"""Numerical edge cases: v = 0, stiff gains, tiny Ts, long runs, huge steps, a current the thrust cannot hold."""

import math
import re

import numpy as np
import pytest

import uuvlib as uv

NOM = uv.VehicleParams()
IDS = lambda c: c.__name__  # noqa: E731


def assert_finite(res):
    for name in ("t", "p", "v", "thrust", "r"):
        assert np.all(np.isfinite(getattr(res, name))), name
    for name, arr in res.signals.items():
        assert np.all(np.isfinite(arr)), name
    assert np.all(np.abs(res.thrust) <= np.max(res.plant.T_max))


# ---------------------------------------------------------------------------
# v = 0 exactly
# ---------------------------------------------------------------------------
MODELS = [NOM, uv.VehicleParams(v_c=0.5), uv.VehicleParams(v_c=-1.0, T_max=5.0), uv.VehicleParams(m=1.0, alpha=2.0)]


def all_controllers(model):
    yield from (C(model) for C in uv.CONTROLLERS)
    yield uv.PID(model, sigma=0.05)
    yield uv.PID(model, antiwindup="notes")
    yield uv.SlidingMode(model, rho="notes", v_c_max=0.0)
    yield uv.MRAC(model, e0=0.01, hedge=False)


@pytest.mark.parametrize("model", MODELS, ids=["nominal", "current", "weak", "light"])
def test_zero_velocity_gives_finite_thrust(model):
    for ctrl in all_controllers(model):
        ctrl.reset()
        for p, r in ((0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (-5.0, 5.0), (1e3, -1e3), (0.0, 0.0)):
            for v in (0.0, -0.0):
                T = ctrl.update((p, v), r)
                assert math.isfinite(T) and abs(T) <= model.T_max, (ctrl, p, v, r, T)
        # arrays of zeros (a batch at rest), including p = r exactly (s = 0 for sliding mode)
        ctrl.reset()
        for _ in range(3):
            T = np.asarray(ctrl.update((np.zeros(4), np.zeros(4)), 0.0))
            assert T.shape in ((), (4,)) and np.all(np.isfinite(T)), ctrl
        for name, val in ctrl.signals.items():
            assert np.all(np.isfinite(val)), (ctrl, name)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=IDS)
def test_at_rest_on_target_nothing_happens(C):
    res = uv.simulate(C(NOM), NOM, reference=0.0, t_final=5.0)
    assert_finite(res)
    np.testing.assert_allclose(res.p, 0.0, atol=1e-12)
    np.testing.assert_allclose(res.thrust, 0.0, atol=1e-12)
    m = res.metrics()          # a zero step: the regulation branch
    assert m.settled and m.settling_time == 0.0


# ---------------------------------------------------------------------------
# very large gains: a stiff loop at Ts = 0.01
# ---------------------------------------------------------------------------
STIFF = [
    ("FL-k1=1e6-k2=1e4", lambda: uv.FeedbackLinearization(NOM, k1=1e6, k2=1e4)),
    ("PID-kd=1e5", lambda: uv.PID(NOM, kd=1e5)),
    ("PID-kp=1e6", lambda: uv.PID(NOM, kp=1e6)),
    ("PID-ki=1e6", lambda: uv.PID(NOM, ki=1e6)),
    ("PID-sigma-kd=1e5", lambda: uv.PID(NOM, kd=1e5, sigma=1e-3)),
    ("BS-k1=1e3-k2=1e4", lambda: uv.Backstepping(NOM, k1=1e3, k2=1e4)),
    ("SMC-beta0=1e6-eps=1e-6", lambda: uv.SlidingMode(NOM, k_s=1e3, beta0=1e6, eps=1e-6)),
    ("LQR-Q=1e8-R=1e-8", lambda: uv.LQR(NOM, Q=[1e8, 0.0, 1e8], R=1e-8)),
    ("MRAC-Gamma=1e12", lambda: uv.MRAC(NOM, Gamma=(1e9, 1e12, 1e13))),
    ("MRAC-R=1e-6-nu=1e-6", lambda: uv.MRAC(NOM, R=1e-6, nu=1e-6)),
]


@pytest.mark.parametrize("make", [m for _, m in STIFF], ids=[i for i, _ in STIFF])
@pytest.mark.parametrize("truth", [NOM, uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=3)], ids=["exact", "perturbed"])
def test_stiff_gains_saturate_or_report_divergence(make, truth):
    ctrl = make()
    try:
        res = uv.simulate(ctrl, truth, 1.0, t_final=20.0)
    except uv.SimulationDiverged as exc:
        msg = str(exc)
        assert "diverged" in msg and re.search(r"t = [0-9.e+-]+ s", msg), msg
        assert type(ctrl).__name__ in msg
        return
    assert_finite(res)                                 # never NaN arrays
    m = res.metrics()
    # the stiff loop hits the thrust limit -- except MRAC, whose huge Gamma only speeds up
    # estimates that projection keeps bounded: the loop stays bounded (it may ring, and the
    # metrics then say "did not settle", which is the honest answer)
    if isinstance(ctrl, uv.MRAC):
        assert np.all(np.abs(res.signals["theta_hat"]) <= ctrl.theta_max + 1e-12)
        assert np.abs(res.e[..., -int(5 / ctrl.Ts):]).max() < 0.5, m.summary()
    else:
        assert m.saturated_time > 0, m.summary()


# ---------------------------------------------------------------------------
# tiny sample period
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=IDS)
def test_tiny_sample_period(C):
    truth = uv.VehicleParams(v_c=0.3).perturbed(0.2, seed=5)
    fine = uv.simulate(C(NOM, Ts=1e-4), truth, 1.0, t_final=0.5)
    assert_finite(fine)
    assert fine.t.size == 5001 and fine.t[-1] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(np.diff(fine.t), 1e-4, rtol=1e-9)
    # the sampled loop converges as Ts -> 0: 1e-4 and 1e-3 agree to well within a millimetre at 0.5 s
    coarse = uv.simulate(C(NOM, Ts=1e-3), truth, 1.0, t_final=0.5)
    assert abs(fine.p[-1] - coarse.p[-1]) < 1e-3, (fine.p[-1], coarse.p[-1])


# ---------------------------------------------------------------------------
# long runs, decimated
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=IDS)
def test_1000_s_step_with_record_every_100(C):
    truth = uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=7)
    belief = NOM.replace(v_c=0.5)        # the current is known; its error is a separate question
    ctrl = C(belief)
    res = uv.simulate(ctrl, truth, 1.0, t_final=1000.0, record_every=100)
    assert_finite(res)
    assert res.t.size == 1001 and res.t[-1] == pytest.approx(1000.0)
    assert res.p.shape == res.v.shape == res.thrust.shape == (1001,)
    for name, arr in res.signals.items():
        assert arr.shape[0] == 1001, name
    # still where the theory puts it after 1000 s: on target with integral action, else at the
    # predicted offset of the parameter error (BS, FL, SMC)
    predicted = float(ctrl.steady_state_error(truth)) if hasattr(ctrl, "steady_state_error") else 0.0
    assert abs(res.e[-1] - predicted) < 1e-3, (res.e[-1], predicted)
    assert np.max(np.abs(res.p[-100:] - res.p[-1])) < 1e-6   # and at rest: no slow drift


@pytest.mark.parametrize("C", [uv.PID, uv.LQR, uv.MRAC], ids=IDS)
def test_1000_s_square_wave_reaches_a_periodic_steady_state(C):
    """Integrators and estimates do not drift: the last two periods coincide."""
    truth = uv.VehicleParams(v_c=0.5).perturbed(0.2, seed=8)
    res = uv.simulate(C(NOM), truth, uv.square_wave(1.0, 40.0), t_final=1000.0, record_every=100)
    assert_finite(res)
    last, before = res.p[-41:-1], res.p[-81:-41]      # 1 s samples, 40 s period
    np.testing.assert_allclose(last, before, atol=1e-3)


# ---------------------------------------------------------------------------
# steps of 100 m: saturated for a long time, then settle without runaway
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("C", [uv.PID, uv.LQR, uv.MRAC], ids=IDS)
@pytest.mark.parametrize("step", [100.0, -100.0])
@pytest.mark.parametrize("v_c", [0.0, 0.5])
def test_100_m_step_settles_without_runaway(C, step, v_c):
    truth = uv.VehicleParams(v_c=v_c).perturbed(0.2, seed=11)
    # at most ~1.2 m/s through the water (+- the current): >= 70 s of travel; allow 500 s
    res = uv.simulate(C(NOM), truth, step, t_final=500.0, record_every=10)
    assert_finite(res)
    m = res.metrics()
    assert m.settled, m.summary()
    assert m.settling_time < 400.0, m.summary()
    assert m.overshoot < 10.0, m.summary()                      # no runaway integrator
    assert np.max(np.abs(res.p)) < 1.1 * abs(step)
    assert abs(res.p[-1] - step) < 0.02 * abs(step)
    assert m.saturated_time > 30.0                              # it really was a saturating step


# ---------------------------------------------------------------------------
# a current stronger than the thrust can hold
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=IDS)
@pytest.mark.parametrize("v_c_believed", [0.0, 2.0])
def test_current_stronger_than_the_thrust_drifts_without_crash(C, v_c_believed):
    truth = uv.VehicleParams(v_c=2.0)
    assert truth.max_speed < 2.0                                  # full thrust cannot hold station
    res = uv.simulate(C(NOM.replace(v_c=v_c_believed)), truth, 1.0, t_final=60.0)
    assert_finite(res)
    # the vehicle drifts downstream at no less than v_c - max_speed once it pushes with all it has
    drift = 2.0 - float(truth.max_speed)
    late = res.t > 30.0
    speed = np.polyfit(res.t[late], res.p[late], 1)[0]
    assert speed >= 0.95 * drift
    assert np.all(res.thrust[late] == -truth.T_max)             # pushing against it, saturated
    m = res.metrics()
    assert m.settled is False and m.settling_time == np.inf
    assert "did not settle" in m.summary()


def test_current_stronger_than_the_thrust_on_a_batch():
    truth = uv.VehicleParams(v_c=2.0).corners(0.2)
    res = uv.simulate(uv.PID(NOM), truth, 1.0, t_final=60.0)
    assert_finite(res)
    m = res.metrics()
    assert m.settled.shape == (16,) and not np.any(m.settled)
    assert np.all(np.isinf(m.settling_time))


def test_batch_initial_state_may_mix_an_array_and_a_float():
    """x0 = (p0 array of n, v0 float) is documented for a batch (floats, or arrays of shape (n,))."""
    batch = NOM.corners(0.2)
    p0 = np.linspace(-1.0, 1.0, 16)
    res = uv.simulate(uv.PID(NOM), batch, 1.0, t_final=1.0, x0=(p0, 0.0))
    np.testing.assert_array_equal(res.p[:, 0], p0)
    np.testing.assert_array_equal(res.v[:, 0], 0.0)
