"""The simulation loop: accuracy, sample-and-hold, batches, and a python-control cross-check."""

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import uuvlib as uv


class Hold(uv.Controller):
    """A test controller: a thrust schedule fixed per sample (so the ZOH plant is an exact ODE between samples)."""

    name = "hold"

    def __init__(self, model, Ts, schedule):
        super().__init__(model, Ts)
        self.schedule = schedule
        self.k = 0
        self.resets = 0

    def reset(self):
        super().reset()
        self.k = 0
        self.resets += 1

    def update(self, x, r):
        T = self.schedule(self.k * self.Ts)
        self.k += 1
        return T


def test_integration_error_against_solve_ivp():
    truth = uv.VehicleParams(m=9.0, mu1=28.0, mu2=13.0, alpha=0.9, v_c=0.4)
    Ts = 0.01
    sched = lambda t: 40.0 * np.sin(0.7 * t) + 10.0 * np.sign(np.sin(2.3 * t))  # noqa: E731
    res = uv.simulate(Hold(truth, Ts, sched), truth, 0.0, t_final=10.0, x0=(0.5, -0.3))
    # reference: the same piecewise-constant thrust, a tight adaptive integrator sample by sample
    x = np.array([0.5, -0.3])
    ref = [x.copy()]
    for k in range(res.t.size - 1):
        Tk = res.thrust[k]

        def f(t, y):
            vv = y[1]
            return [vv + truth.v_c, (-truth.mu1 * vv * abs(vv) - truth.mu2 * vv * abs(vv) ** 3 + truth.alpha * Tk) / truth.m]

        x = solve_ivp(f, (0, Ts), x, rtol=1e-12, atol=1e-13, method="DOP853").y[:, -1]
        ref.append(x)
    ref = np.array(ref)
    err = max(np.abs(res.p - ref[:, 0]).max(), np.abs(res.v - ref[:, 1]).max())
    # the automatic choice (one RK4 step per sample here) is within 1e-6 of the tight reference
    assert err < 1e-6, err
    # and RK4 converges at fourth order: four substeps are ~4^4 times closer
    res4 = uv.simulate(Hold(truth, Ts, sched), truth, 0.0, t_final=10.0, x0=(0.5, -0.3), substeps=4)
    err4 = max(np.abs(res4.p - ref[:, 0]).max(), np.abs(res4.v - ref[:, 1]).max())
    assert err4 < err / 50 and err4 < 1e-8, (err, err4)


def test_automatic_substeps_follow_the_fastest_reachable_speed():
    nom = uv.VehicleParams()
    assert uv.simulate.__globals__["_auto_substeps"](nom, 0.01, 0.0) == 1
    # starting at 3 m/s the drag is stiff (df/dv ~ 240 1/s): more substeps, and the run stays finite
    assert uv.simulate.__globals__["_auto_substeps"](nom, 0.01, 3.0) > 4
    res = uv.simulate(uv.PID(nom), nom, 0.0, t_final=2.0, x0=(0.0, 3.0))
    assert np.all(np.isfinite(res.v)) and np.all(np.diff(res.v[:30]) < 0) and abs(res.v[-1]) < 0.5


def test_zero_order_hold_and_reset():
    truth = uv.VehicleParams()
    c = Hold(truth, 0.5, lambda t: 10.0 * (t >= 1.0))
    c.k = 99                   # stale state from "an earlier run"
    res = uv.simulate(c, truth, 0.0, t_final=3.0)
    assert c.resets == 1       # simulate() calls reset() first, exactly once
    np.testing.assert_array_equal(res.t, np.arange(7) * 0.5)
    np.testing.assert_array_equal(res.thrust, [0, 0, 10, 10, 10, 10, 10])
    # nothing moves before the thrust arrives at t = 1 s, and v rises after
    assert np.all(res.v[:3] == 0.0) and res.v[3] > 0


def test_plant_saturates_at_its_own_T_max():
    belief = uv.VehicleParams(T_max=500.0)
    truth = uv.VehicleParams(T_max=20.0)
    res = uv.simulate(uv.PID(belief), truth, 5.0, t_final=5.0)
    assert np.abs(res.thrust).max() == pytest.approx(20.0)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_batch_equals_single_runs(C):
    nom = uv.VehicleParams()
    batch = uv.VehicleParams.sample(5, 0.2, seed=3, v_c=0.3)
    ctrl = C(nom)
    rb = uv.simulate(ctrl, batch, uv.square_wave(1.0, 10.0), t_final=12.0)
    assert rb.p.shape == (5, rb.t.size)
    for i in range(5):
        rs = uv.simulate(ctrl, batch[i], uv.square_wave(1.0, 10.0), t_final=12.0)
        # the same arithmetic in each lane of the batch loop: bit-identical to the run on its own
        np.testing.assert_array_equal(rb.p[i], rs.p)
        np.testing.assert_array_equal(rb.v[i], rs.v)
        np.testing.assert_array_equal(rb.thrust[i], rs.thrust)
        assert rb.thrust_effort[i] == rs.thrust_effort and rb.saturated_time[i] == rs.saturated_time
        for name, arr in rs.signals.items():
            np.testing.assert_array_equal(rb.signals[name][i], arr)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_a_large_batch_with_noise_equals_its_single_runs_bit_for_bit(C):
    """1003 vehicles: the SIMD body and the remainder loop of the batch loop both give a vehicle's own run."""
    batch = uv.VehicleParams.sample(1003, 0.2, seed=5, v_c=0.4)
    ctrl = C(uv.VehicleParams())
    rb = uv.simulate(ctrl, batch, 2.0, t_final=3.0, noise=(0.01, 0.02), seed=9)
    noise = uv.simulation._standard_noise(9, 1003, rb.t.size - 1)
    clean_b = uv.simulate(ctrl, batch, 2.0, t_final=3.0)
    for i in (0, 1, 2, 3, 500, 1000, 1001, 1002):
        rs = uv.simulate(ctrl, batch[i], 2.0, t_final=3.0)
        np.testing.assert_array_equal(clean_b.p[i], rs.p)
        np.testing.assert_array_equal(clean_b.thrust[i], rs.thrust)
        # what vehicle i read: its own state plus its own stream of the draws
        np.testing.assert_array_equal(rb.p_meas[i], rb.p[i] + 0.01 * noise[i, 0])
        np.testing.assert_array_equal(rb.v_meas[i], rb.v[i] + 0.02 * noise[i, 1])
    # vehicle 0 draws the stream a single run with the same seed draws
    alone = uv.simulate(ctrl, batch[0], 2.0, t_final=3.0, noise=(0.01, 0.02), seed=9)
    np.testing.assert_array_equal(rb.p[0], alone.p)
    assert rb.p.shape == (1003, 301)


def test_checkpoints_do_not_change_the_numbers(monkeypatch):
    """A long run is cut into slices (Ctrl-C is seen between them); the slices change nothing."""
    nom = uv.VehicleParams()
    batch = uv.VehicleParams.sample(7, 0.2, seed=2, v_c=0.3)
    whole = uv.simulate(uv.MRAC(nom), batch, uv.square_wave(1.0, 8.0), t_final=20.0, record_every=3)
    monkeypatch.setattr(uv.simulation, "_FIRST_SLICE", 1e-9)      # first slice: one sample
    monkeypatch.setattr(uv.simulation, "SLICE_SECONDS", 1e-9)     # then one sample per slice
    sliced = uv.simulate(uv.MRAC(nom), batch, uv.square_wave(1.0, 8.0), t_final=20.0, record_every=3)
    for name in ("p", "v", "thrust"):
        np.testing.assert_array_equal(getattr(sliced, name), getattr(whole, name))
    np.testing.assert_array_equal(sliced.signals["theta_hat"], whole.signals["theta_hat"])
    np.testing.assert_array_equal(sliced.thrust_effort, whole.thrust_effort)


# --------------------------------------------------------------------------- issue 23: the loop's edges
class _Returns(uv.Controller):
    """A controller whose update() returns ``value`` (or ``value(x)``), to test what simulate accepts."""

    def __init__(self, model, value):
        super().__init__(model, 0.01)
        self.value = value

    def update(self, x, r):
        return self.value(x) if callable(self.value) else self.value


NOM = uv.VehicleParams()
BATCH4 = uv.VehicleParams.sample(4, seed=0)


@pytest.mark.parametrize("value, plant, exc, match", [
    ("1.0", NOM, TypeError, r"_Returns.update\(x, r\) must return the thrust as a real number \(N\); got a string"),
    (True, NOM, TypeError, r"update\(x, r\) must return the thrust .* got the boolean True"),
    (np.bool_(False), NOM, TypeError, r"update\(x, r\) must return the thrust .* got the boolean"),
    (1 + 0j, NOM, TypeError, r"update\(x, r\) must return the thrust .* got complex"),
    (None, NOM, TypeError, r"update\(x, r\) must return the thrust .* got NoneType"),
    ([1.0, 2.0], NOM, ValueError, r"update\(x, r\) must return the thrust as a real number .* shape \(2,\)"),
    (float("nan"), NOM, uv.simulation.ControllerOutputError,
     r"update\(x, r\) returned nan as the thrust at sample 0 \(t = 0 s\), reading x = \(0 m, 0 m/s\) and r = 1 m"),
    (float("-inf"), NOM, uv.simulation.ControllerOutputError, r"returned -inf as the thrust at sample 0"),
    (lambda x: np.ones(3), BATCH4, ValueError, r"one real number per vehicle \(an array of shape \(4,\).* shape \(3,\)"),
    (lambda x: np.ones((4, 1)), BATCH4, ValueError, r"shape \(4,\).* got an array of shape \(4, 1\)"),
    (lambda x: np.ones(4, dtype=bool), BATCH4, TypeError, r"one real number per vehicle .* got booleans"),
    (lambda x: np.where(np.arange(4) == 2, np.nan, 1.0), BATCH4, uv.simulation.ControllerOutputError,
     r"returned nan as the thrust for vehicle 2 of the batch at sample 0"),
])
def test_what_update_returns_is_checked_and_named(value, plant, exc, match):
    with pytest.raises(exc, match=match):
        uv.simulate(_Returns(NOM, value), plant, 1.0, t_final=1.0)


def test_a_nan_thrust_later_in_the_run_names_its_sample_and_state():
    late = _Returns(NOM, lambda x: np.nan if x[0] > 0.5 else 30.0)
    with pytest.raises(uv.simulation.ControllerOutputError, match=r"returned nan as the thrust at sample (\d+) "
                       r"\(t = [0-9.]+ s\), reading x = \(0.5\d* m"):
        uv.simulate(late, NOM, 1.0, t_final=20.0)


def test_a_real_number_of_any_numeric_type_is_taken():
    for value in (10, np.float32(10.0), np.int64(10), np.array(10.0), np.array([10.0])):
        res = uv.simulate(_Returns(NOM, value), NOM, 1.0, t_final=0.05)
        assert np.all(res.thrust == 10.0), value
    # a batch: (n,) or one number for every vehicle
    res = uv.simulate(_Returns(NOM, lambda x: np.full(4, 10.0)), BATCH4, 1.0, t_final=0.05)
    same = uv.simulate(_Returns(NOM, 10.0), BATCH4, 1.0, t_final=0.05)
    np.testing.assert_array_equal(res.p, same.p)


@pytest.mark.parametrize("seed, exc", [("abc", TypeError), (1.5, TypeError), (float("nan"), TypeError),
                                       (object(), TypeError), (-1, ValueError), (np.array(3), TypeError),
                                       (True, TypeError), (np.int64(-2), ValueError)])
def test_a_bad_seed_is_refused_naming_seed(seed, exc):
    with pytest.raises(exc, match=r"seed must be None, an integer >= 0 or a numpy Generator"):
        uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0, noise=(0.01, 0.02), seed=seed)


def test_good_seeds_are_taken():
    a = uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0, noise=(0.01, 0.02), seed=np.int64(3))
    b = uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0, noise=(0.01, 0.02), seed=3)
    np.testing.assert_array_equal(a.p_meas, b.p_meas)
    c = uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0, noise=(0.01, 0.02), seed=np.random.default_rng(3))
    np.testing.assert_array_equal(c.p_meas, b.p_meas)       # default_rng(3), the same stream
    uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0, noise=(0.01, 0.02), seed=2 ** 70)


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"substeps": 10 ** 30}, ValueError, r"substeps must be an integer >= 1 and <= 1e\+06; got 1000"),
    ({"substeps": 2 ** 64}, ValueError, r"substeps must be an integer >= 1 and <= 1e\+06"),
    ({"substeps": 10 ** 6 + 1}, ValueError, r"substeps must be an integer >= 1 and <= 1e\+06"),
    ({"record_every": 10 ** 30}, ValueError, r"record_every must be an integer >= 1 and <= 1e\+10"),
    ({"record_every": 2 ** 63}, ValueError, r"record_every must be an integer >= 1 and <= 1e\+10"),
    ({"substeps": 1.5}, TypeError, r"substeps must be an integer >= 1"),
    ({"noise": ((0.01,), 0.02)}, TypeError, r"noise\[0\] \(sigma_p\) must be a real number >= 0 m; got tuple"),
    ({"noise": (0.01, [0.02, 0.03])}, TypeError, r"noise\[1\] \(sigma_v\) must be a real number"),
    ({"noise": np.array(0.01)}, ValueError, r"noise must be a pair"),
])
def test_huge_counts_and_nested_noise_are_refused_with_their_range(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0, **kwargs)


def test_the_largest_counts_still_run():
    res = uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=0.03, record_every=10 ** 10)
    np.testing.assert_allclose(res.t, [0.0, 0.03])
    assert uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=0.01, substeps=10 ** 6).p.shape == (2,)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda C: C.__name__)
@pytest.mark.parametrize("n", [None, 3], ids=["single", "batch"])
def test_record_every_decimates_every_array_and_signal(C, n):
    nom = uv.VehicleParams()
    plant = nom.perturbed(0.2, seed=4) if n is None else uv.VehicleParams.sample(n, 0.2, seed=4, v_c=0.3)
    full = uv.simulate(C(nom), plant, 1.0, t_final=5.0)
    dec = uv.simulate(C(nom), plant, 1.0, t_final=5.0, record_every=10)
    np.testing.assert_array_equal(dec.t, full.t[::10])
    for name in ("p", "v", "thrust"):
        np.testing.assert_array_equal(getattr(dec, name), getattr(full, name)[..., ::10])
    assert set(dec.signals) == set(full.signals) == set(C.internals)
    lead = (51,) if n is None else (n, 51)
    for name, arr in full.signals.items():
        vector = arr.ndim > len(lead)
        assert dec.signals[name].shape == lead + ((3,) if vector else ())
        np.testing.assert_array_equal(dec.signals[name], arr[..., ::10, :] if vector else arr[..., ::10])


def test_cross_check_with_python_control_input_output_response():
    """Feedback linearization on the exact model is a linear loop; python-control's nlsys agrees."""
    truth = uv.VehicleParams(v_c=0.2)
    k1, k2 = 1.0, 1.8

    def plant_rhs(t, x, u, params):
        vv = x[1]
        return [vv + truth.v_c, (-truth.drag(vv) + truth.alpha * u[0]) / truth.m]

    def ctrl_out(t, x, u, params):
        p_, v_, r_ = u
        nu = -k1 * (p_ - r_) - k2 * (v_ + truth.v_c)
        return [np.clip((truth.drag(v_) + truth.m * nu) / truth.alpha, -truth.T_max, truth.T_max)]

    plant = ct.nlsys(plant_rhs, lambda t, x, u, params: x, states=2, inputs=["T"], outputs=["p", "v"], name="plant")
    law = ct.nlsys(None, ctrl_out, inputs=["p", "v", "r"], outputs=["T"], name="ctrl")
    loop = ct.interconnect([plant, law], inputs=["r"], outputs=["p", "v"])
    t = np.arange(0, 15.0001, 0.01)
    ref = ct.input_output_response(loop, t, np.ones_like(t), X0=[0, 0], solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    res = uv.simulate(uv.FeedbackLinearization(truth, k1=k1, k2=k2), truth, 1.0, t_final=15.0)
    # sampled (Ts = 0.01) versus continuous control: close, not equal
    assert np.abs(res.p - ref.outputs[0]).max() < 5e-3
    # and the sampled loop converges to the same place
    assert abs(res.p[-1] - ref.outputs[0][-1]) < 1e-4


def test_diverging_run_names_time_and_controller():
    nom = uv.VehicleParams()
    stiff = uv.PID(nom.replace(T_max=1e12), kp=0.0, ki=0.0, kd=1e6)
    with pytest.raises(uv.SimulationDiverged, match=r"diverged at t = .* s with PID"):
        uv.simulate(stiff, nom.replace(T_max=1e12), 1.0, t_final=5.0, x0=(0.0, 1.0), substeps=4)


def test_automatic_substeps_refuse_a_plant_they_cannot_integrate_accurately():
    nom = uv.VehicleParams()
    # T_max = 1e12 N lets the vehicle reach ~500 m/s, where the drag is far too stiff for any
    # affordable number of RK4 steps: the automatic choice says so instead of capping silently
    with pytest.raises(ValueError, match=r"needs more than \d+ RK4 substeps .* pass substeps="):
        uv.simulate(uv.PID(nom), nom.replace(T_max=1e12), 1.0, t_final=1.0)


def test_reference_callable_and_square_wave():
    nom = uv.VehicleParams()
    sq = uv.square_wave(2.0, 10.0)
    res = uv.simulate(uv.PID(nom), nom, sq, t_final=12.0)
    assert res.r[0] == 2.0 and res.r[600] == -2.0 and res.r[1100] == 2.0


# --------------------------------------------------------------------------- issue 14: nothing silently wrong
def test_record_every_keeps_the_final_sample():
    nom = uv.VehicleParams()
    res = uv.simulate(uv.PID(nom), nom, 20.0, t_final=25.0, record_every=1000)
    np.testing.assert_allclose(res.t, [0.0, 10.0, 20.0, 25.0])
    full = uv.simulate(uv.PID(nom), nom, 20.0, t_final=25.0)
    assert res.p[-1] == full.p[-1] and res.r[-1] == full.r[-1]


def test_shared_sample_times_and_constant_reference_are_read_only_and_right_for_every_decimation():
    """t (and r of a constant reference) are shared by runs with the same samples: read-only, so one run's
    caller cannot change another's; each decimation, length and reference still gets its own."""
    nom = uv.VehicleParams()
    a = uv.simulate(uv.PID(nom), nom, 1.0, t_final=2.0)
    b = uv.simulate(uv.LQR(nom), nom, 1.0, t_final=2.0)
    assert a.t is b.t and a.r is b.r
    with pytest.raises(ValueError, match="read-only"):
        a.t[0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        a.r += 1.0
    np.testing.assert_array_equal(a.t, np.arange(201) * 0.01)
    np.testing.assert_array_equal(a.r, np.ones(201))
    c = uv.simulate(uv.PID(nom), nom, -3.0, t_final=2.0)
    np.testing.assert_array_equal(c.r, np.full(201, -3.0))
    assert a.r[0] == 1.0        # another reference did not change the shared record
    for every, want in ((7, np.r_[np.arange(0, 201, 7), 200]), (50, np.arange(0, 201, 50))):
        d = uv.simulate(uv.PID(nom), nom, 2.0, t_final=2.0, record_every=every)
        np.testing.assert_allclose(d.t, want * 0.01, rtol=0, atol=1e-15)
        assert d.r.shape == d.t.shape == d.p.shape and np.all(d.r == 2.0)
    sq = uv.square_wave(1.0, 1.0)
    e = uv.simulate(uv.PID(nom), nom, sq, t_final=2.0, record_every=7)
    np.testing.assert_array_equal(e.r, [sq(k * 0.01) for k in np.r_[np.arange(0, 201, 7), 200]])
    e.r[0] = 0.0        # a time-varying reference's record is the run's own
    # a long run's records are its own (not kept once the result is dropped), and writable
    T = (uv.simulation.SHARED_RECORD_MAX + 10) * 0.01
    f, g = (uv.simulate(uv.PID(nom), nom, 1.0, t_final=T) for _ in range(2))
    assert f.t is not g.t and f.t.flags.writeable and f.r.flags.writeable
    np.testing.assert_array_equal(f.t, g.t)
    assert f.t.size == uv.simulation.SHARED_RECORD_MAX + 11 and f.t[-1] == pytest.approx(T)


def test_effort_and_saturated_time_are_counted_at_the_full_rate_whatever_the_decimation():
    nom = uv.VehicleParams()
    full = uv.simulate(uv.PID(nom), nom, 20.0, t_final=25.0)
    thin = uv.simulate(uv.PID(nom), nom, 20.0, t_final=25.0, record_every=499)
    assert full.saturated_time > 10.0                  # the 20 m step saturates for seconds
    assert thin.saturated_time == pytest.approx(full.saturated_time, abs=1e-9)
    assert thin.thrust_effort == pytest.approx(full.thrust_effort, rel=1e-12)
    # and they are what the full-rate samples say: |T_k| held over [k Ts, (k+1) Ts) for k = 0 .. N-1
    T = full.thrust[:-1]
    assert full.thrust_effort == pytest.approx(np.sum(np.abs(T)) * 0.01, rel=1e-12)
    assert full.saturated_time == pytest.approx(np.sum(np.abs(T) >= nom.T_max * (1 - 1e-9)) * 0.01, abs=1e-9)


def test_t_final_that_is_not_a_whole_number_of_samples_is_refused_not_truncated():
    nom = uv.VehicleParams()
    with pytest.raises(ValueError, match=r"t_final must be a whole number of sample periods .* use t_final = 25 or 25.01"):
        uv.simulate(uv.PID(nom), nom, 1.0, t_final=25.005)
    with pytest.raises(ValueError, match=r"t_final / Ts must be <= 1e10"):
        uv.simulate(uv.PID(nom), nom, 1.0, t_final=1e308)


def test_a_run_that_cannot_fit_in_memory_is_refused_before_allocating_with_advice():
    nom = uv.VehicleParams()
    with pytest.raises(MemoryError, match=r"would need .* GiB .* record_every=\d+"):
        uv.simulate(uv.MRAC(nom), uv.VehicleParams.sample(1_000_000, seed=0), 1.0, t_final=20.0)
    with pytest.raises(MemoryError, match=r"record_every="):
        uv.simulate(uv.PID(nom), nom, 1.0, t_final=1e8)


def test_a_constant_reference_costs_no_memory_per_simulated_sample():
    nom = uv.VehicleParams()
    # 2e6 samples recorded every 1e5: the result holds 21 samples, and no full-rate t or r is kept
    res = uv.simulate(uv.PID(nom), nom, 1.0, t_final=2e4, record_every=100_000)
    assert res.t.size == res.r.size == 21
    assert sum(a.nbytes for a in (res.t, res.r, res.p, res.v, res.thrust)) < 1000


def test_fast_initial_speed_is_integrated_accurately_with_the_automatic_substeps():
    nom = uv.VehicleParams()
    # v0 = 12 m/s: the old cap of 16 substeps left 0.55 m/s of error in v; the automatic choice now follows
    # the stiffness, and agrees with a far finer integration
    auto = uv.simulate(uv.PID(nom), nom, 0.0, t_final=2.0, x0=(0.0, 12.0))
    fine = uv.simulate(uv.PID(nom), nom, 0.0, t_final=2.0, x0=(0.0, 12.0), substeps=400)
    assert np.max(np.abs(auto.v - fine.v)) < 1e-3 and np.max(np.abs(auto.p - fine.p)) < 1e-4
    # 15 m/s is a benign motion too (it decays): no spurious divergence
    fast = uv.simulate(uv.PID(nom), nom, 0.0, t_final=2.0, x0=(0.0, 15.0))
    assert np.all(np.isfinite(fast.v)) and abs(fast.v[-1]) < 1.0


def test_one_diverging_vehicle_of_a_batch_is_named():
    nom = uv.VehicleParams()
    batch = uv.VehicleParams(m=[10.0, 10.0, 10.0], T_max=[50.0, 1e12, 50.0])
    stiff = uv.PID(nom.replace(T_max=1e12), kp=0.0, ki=0.0, kd=1e6)
    with pytest.raises(uv.SimulationDiverged, match=r"vehicle 1 of the batch"):
        uv.simulate(stiff, batch, 1.0, t_final=2.0, x0=(0.0, np.array([0.0, 1.0, 0.0])), substeps=4)


def test_a_diverging_vehicle_in_a_later_block_of_the_batch_loop_is_named():
    """The compiled loop keeps a batch in blocks of BLOCK vehicles: vehicle i of block b is
    i = b BLOCK + l; the one that diverges is named by its index in the batch, not in its block."""
    nom = uv.VehicleParams()
    n = uv._jit.BLOCK + 40
    bad = uv._jit.BLOCK + 17
    T_max = np.full(n, 50.0)
    T_max[bad] = 1e12
    v0 = np.zeros(n)
    v0[bad] = 1.0
    stiff = uv.PID(nom.replace(T_max=1e12), kp=0.0, ki=0.0, kd=1e6)
    with pytest.raises(uv.SimulationDiverged, match=rf"vehicle {bad} of the batch\)"):
        uv.simulate(stiff, uv.VehicleParams(m=np.full(n, 10.0), T_max=T_max), 1.0, t_final=2.0, x0=(0.0, v0),
                    substeps=4)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_the_memory_a_batch_leaves_is_each_vehicles_own_across_blocks(C):
    """After a batch, ``ctrl`` holds each vehicle's memory (as after ``update()`` on arrays), read back from
    the blocks of the compiled loop: a vehicle in the second, partial block has the memory its own run leaves."""
    n = uv._jit.BLOCK + 9
    batch = uv.VehicleParams.sample(n, 0.2, seed=8, v_c=0.3)
    ctrl = C(uv.VehicleParams())
    uv.simulate(ctrl, batch, 1.5, t_final=4.0)
    assert ctrl._S.shape == (n, ctrl._s.size)
    for i in (0, 1, uv._jit.BLOCK - 1, uv._jit.BLOCK, n - 1):
        alone = C(uv.VehicleParams())
        uv.simulate(alone, batch[i], 1.5, t_final=4.0)
        np.testing.assert_array_equal(ctrl._S[i], alone._s, err_msg=f"vehicle {i}")
    # and the next update() on arrays continues from that memory, vehicle by vehicle
    x = (np.linspace(0.9, 1.1, n), np.zeros(n))
    T = ctrl.update(x, 1.5)
    alone = C(uv.VehicleParams())
    uv.simulate(alone, batch[n - 1], 1.5, t_final=4.0)
    assert T[n - 1] == alone.update((x[0][n - 1], 0.0), 1.5)


@pytest.mark.parametrize("kwargs, match", [({"x0": (0.0, 1e110)}, r"needs more than \d+ RK4 substeps"),
                                           ({"mu1": 1e200}, r"needs more than \d+ RK4 substeps")])
def test_absurd_plants_get_a_message_not_an_overflow(kwargs, match):
    nom = uv.VehicleParams()
    x0 = kwargs.pop("x0", (0.0, 0.0))
    with pytest.raises(ValueError, match=match):
        uv.simulate(uv.PID(nom), nom.replace(**kwargs), 1.0, t_final=1.0, x0=x0)


class Vectorized(uv.Controller):
    """A PD law written with numpy operations: it takes floats or (n,) arrays."""

    def update(self, x, r):
        p, v = x
        T = np.clip(-40.0 * (p - r) - 40.0 * v, -self.model.T_max, self.model.T_max)
        self.signals = {"T_law": T}
        return T


def test_a_python_controller_runs_on_a_batch_plant_and_equals_its_single_runs():
    nom = uv.VehicleParams()
    corners = nom.replace(v_c=0.3).corners()
    batch = uv.simulate(Vectorized(nom, 0.01), corners, 1.0, t_final=5.0)
    assert batch.p.shape == (16, 501) and batch.signals["T_law"].shape == (16, 501)
    for i in (0, 7, 15):
        single = uv.simulate(Vectorized(nom, 0.01), corners[i], 1.0, t_final=5.0)
        np.testing.assert_allclose(batch.p[i], single.p, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda C: C.__name__)
@pytest.mark.parametrize("n", [None, 9])
def test_signals_false_records_no_signals_and_changes_nothing_else(C, n):
    """signals=False exists to save the memory of the signal records (a Monte Carlo batch): the run, the
    controller's memory and its last signals are those of the full run, and no signal array is kept."""
    nom = uv.VehicleParams()
    plant = nom.perturbed(0.2, seed=4) if n is None else uv.VehicleParams.sample(n, 0.2, seed=4, v_c=0.3)
    full_ctrl, bare_ctrl = C(nom), C(nom)
    full = uv.simulate(full_ctrl, plant, 1.0, t_final=3.0, noise=(0.01, 0.01), seed=2)
    bare = uv.simulate(bare_ctrl, plant, 1.0, t_final=3.0, noise=(0.01, 0.01), seed=2, signals=False)
    for name in ("t", "p", "v", "thrust", "p_meas", "v_meas", "thrust_effort", "saturated_time"):
        np.testing.assert_array_equal(getattr(bare, name), getattr(full, name))
    assert full.signals and bare.signals == {}
    assert set(bare_ctrl.signals) == set(full_ctrl.signals)
    for name, value in full_ctrl.signals.items():
        np.testing.assert_array_equal(np.asarray(bare_ctrl.signals[name]), np.asarray(value))
    # the controller's memory after the run is the same too
    np.testing.assert_array_equal(bare_ctrl._s if n is None else bare_ctrl._S, full_ctrl._s if n is None else full_ctrl._S)


def test_signals_false_with_a_python_controller_keeps_the_run_and_drops_the_signals():
    nom = uv.VehicleParams()
    corners = nom.replace(v_c=0.3).corners()
    full = uv.simulate(Vectorized(nom, 0.01), corners, 1.0, t_final=2.0)
    bare = uv.simulate(Vectorized(nom, 0.01), corners, 1.0, t_final=2.0, signals=False)
    np.testing.assert_array_equal(bare.p, full.p)
    assert "T_law" in full.signals and bare.signals == {}


def test_signals_false_counts_no_signal_memory_in_the_memory_check(monkeypatch):
    """The memory check is what refuses a too-large run: without signals MRAC's batch needs about a fifth."""
    from uuvlib import simulation as sim
    monkeypatch.setattr(sim, "_available_memory", lambda: 1.25 * 8 * 16 * 2 ** 24)    # 16 channels fit, 4 do
    big = uv.VehicleParams.sample(2 ** 10, 0.2, seed=0)
    with pytest.raises(MemoryError, match="record_every"):
        uv.simulate(uv.MRAC(uv.VehicleParams()), big, 1.0, t_final=2 ** 14 * 0.01 * 2)
    assert sim._check_memory(uv.MRAC(uv.VehicleParams()), True, 2 ** 10, 2 ** 15 + 1, 2 ** 15, False, False, 1,
                             signals=False) is None
