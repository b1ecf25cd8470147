import control as ct
import numpy as np
import pytest

import uuvlib as uv


def test_defaults_are_the_notes_values():
    p = uv.VehicleParams()
    assert (p.m, p.mu1, p.mu2, p.alpha, p.T_max, p.v_c) == (10.0, 25.0, 15.0, 0.8, 50.0, 0.0)
    assert p.b == pytest.approx(0.08)
    assert p.max_speed == pytest.approx(1.0)                      # 25 v^2 + 15 v^4 = 40
    # holding station against 0.5 m/s: alpha T = mu1 v|v| + mu2 v|v|^3 at v = -0.5
    assert p.equilibrium_thrust(0.5) == pytest.approx(-(25 * 0.25 + 15 * 0.0625) / 0.8)


def test_perturbed_sample_corners():
    nom = uv.VehicleParams(v_c=0.5, T_max=40.0)
    one = nom.perturbed(0.2, seed=1)
    assert one == nom.perturbed(0.2, seed=1) and not one.is_batch
    for f in uv.params.UNCERTAIN:
        assert 0.8 <= getattr(one, f) / getattr(nom, f) <= 1.2
    batch = uv.VehicleParams.sample(1000, spread=0.2, seed=0)
    assert batch.n == 1000 and batch.m.shape == (1000,)
    assert 7.99 < batch.m.min() < 8.1 and 11.9 < batch.m.max() < 12.01
    c = nom.corners(0.2)
    assert c.n == 16 and c.v_c == 0.5 and c.T_max == 40.0
    combos = {tuple(np.round([c.m[i] / 10, c.mu1[i] / 25, c.mu2[i] / 15, c.alpha[i] / 0.8], 9)) for i in range(16)}
    assert len(combos) == 16 and all(set(x) <= {0.8, 1.2} for x in combos)
    with pytest.raises(ValueError, match="spread"):
        nom.perturbed(1.0)
    assert batch[3].m == batch.m[3]


def test_batch_fields_are_immutable():
    b = uv.VehicleParams.sample(4, seed=0)
    with pytest.raises(ValueError):
        b.m[0] = 1.0
    with pytest.raises(Exception):
        b.m = 3.0


def test_metrics_agree_with_step_info_on_a_linear_loop():
    """Exact model + feedback linearization is the LTI loop 1/(s^2 + k2 s + k1): compare with control.step_info."""
    nom = uv.VehicleParams()
    res = uv.simulate(uv.FeedbackLinearization(nom, k1=1.0, k2=0.8), nom, 1.0, t_final=30.0)
    m = res.metrics()
    info = ct.step_info(ct.tf([1.0], [1.0, 0.8, 1.0]), T=np.linspace(0, 30, 30001))
    # the sampled loop (ZOH, Ts = 0.01 s: about Ts/2 of delay) overshoots a little more than the continuous one
    assert m.overshoot == pytest.approx(info["Overshoot"], abs=0.6)
    assert m.rise_time == pytest.approx(info["RiseTime"], abs=0.03)
    assert m.settling_time == pytest.approx(info["SettlingTime"], abs=0.05)
    assert m.settled and abs(m.steady_state_error) < 1e-3
    assert m.peak_thrust == pytest.approx(np.abs(res.thrust).max()) and m.peak_thrust >= 12.5   # m/alpha k1 at t = 0
    assert m.saturated_time == 0.0


def test_metrics_say_did_not_settle_when_current_wins():
    nom = uv.VehicleParams()
    truth = uv.VehicleParams(v_c=2.0)        # stronger than full thrust can hold (max speed 1 m/s)
    res = uv.simulate(uv.PID(nom), truth, 1.0, t_final=30.0)
    m = res.metrics()
    assert not m.settled and m.settling_time == np.inf
    assert m.saturated_time > 25.0
    assert "did not settle" in m.summary()


def test_batch_metrics_are_arrays(corners_current):
    res = uv.simulate(uv.PID(uv.VehicleParams()), corners_current, 1.0, t_final=40.0)
    m = res.metrics()
    assert m.settling_time.shape == (16,) and m.settled.dtype == bool


# -- what the metrics say when a run has not settled (issue 10, items 1 and 5)
def test_peak_to_peak_is_batch_aware_and_zero_at_rest():
    nom = uv.VehicleParams()
    res = uv.simulate(uv.PID(nom), nom, 1.0, t_final=30.0)
    assert uv.metrics.peak_to_peak(res) < 0.01              # at rest: well inside the 2 % band
    batch = uv.simulate(uv.PID(nom), nom.corners(), 1.0, t_final=30.0)
    ptp = uv.metrics.peak_to_peak(batch)
    assert ptp.shape == (16,) and np.all(ptp < 0.02)
    assert uv.metrics.peak_to_peak(res, tail=1.0) == pytest.approx(res.p.max() - res.p.min())
    with pytest.raises(ValueError, match="tail"):
        uv.metrics.peak_to_peak(res, tail=0.0)


def test_a_pure_offset_is_not_an_overshoot():
    """PD (k_i = 0) in a 0.5 m/s current rests 0.725 m past the reference: state "offset", not 72.5 % overshoot."""
    nom = uv.VehicleParams()
    res = uv.simulate(uv.PID(nom, ki=0.0), nom.replace(v_c=0.5), 1.0, t_final=30.0)
    m = res.metrics()
    assert m.state == "offset" and not m.settled
    assert m.steady_state_error == pytest.approx(0.725, abs=0.01)
    assert m.overshoot < 1.0
    assert "did not settle" in m.summary() and "offset" in m.summary()


def test_a_limit_cycle_has_no_steady_state_error():
    """Feedback linearization on mu1, mu2 -20 %, alpha +20 % in 0.8 m/s (issue 10's table: p-p 1.21 m)."""
    nom = uv.VehicleParams()
    truth = nom.replace(mu1=20.0, mu2=12.0, alpha=0.96, v_c=0.8)
    m = uv.simulate(uv.FeedbackLinearization(nom), truth, 1.0, t_final=150.0).metrics()
    assert m.state == "limit cycle" and not m.settled
    assert np.isnan(m.steady_state_error) and np.isnan(m.overshoot)
    assert m.peak_to_peak == pytest.approx(1.21, abs=0.05)
    assert "limit cycle (p-p 1.21 m)" in m.verdict()


def test_a_runaway_is_moving_not_a_limit_cycle():
    nom = uv.VehicleParams()
    m = uv.simulate(uv.PID(nom), nom.replace(v_c=2.0), 1.0, t_final=30.0).metrics()
    assert m.state == "moving" and np.isnan(m.steady_state_error)


def test_batch_metrics_give_a_state_per_vehicle():
    nom = uv.VehicleParams()
    truth = nom.replace(v_c=0.5).corners()
    m = uv.simulate(uv.PID(nom, ki=0.0), truth, 1.0, t_final=30.0).metrics()
    assert m.state.shape == (16,) and set(m.state) == {"offset"}
    assert np.all(m.overshoot < 5.0)


# --------------------------------------------------------------------------- issue 14, item 4
def test_regulation_is_detected_for_a_step_that_is_zero_up_to_rounding():
    nom = uv.VehicleParams()
    # 0.1 + 0.2 != 0.3 in floating point: a vehicle on target all along
    m = uv.simulate(uv.PID(nom), nom, 0.3, x0=(0.1 + 0.2, 0.0)).metrics()
    assert m.settled and m.state == "settled" and m.overshoot == 0.0


def test_a_run_continued_from_a_settled_state_has_no_overshoot():
    nom = uv.VehicleParams()
    first = uv.simulate(uv.PID(nom), nom, 1.0, t_final=60.0)
    assert abs(first.p[-1] - 1.0) < 1e-6
    m = uv.simulate(uv.PID(nom), nom, 1.0, t_final=20.0, x0=(first.p[-1], first.v[-1])).metrics()
    assert m.settled and m.overshoot == 0.0          # was 170,011,123 %: the "step" was 1e-7 m


def test_effort_and_saturated_time_do_not_depend_on_the_decimation():
    nom = uv.VehicleParams()
    full = uv.simulate(uv.PID(nom), nom, 20.0, t_final=80.0).metrics()
    thin = uv.simulate(uv.PID(nom), nom, 20.0, t_final=80.0, record_every=499).metrics()
    assert full.saturated_time > 10.0
    assert thin.saturated_time == pytest.approx(full.saturated_time, abs=1e-9)      # 39.9 s vs 68.2 s before
    assert thin.thrust_effort == pytest.approx(full.thrust_effort, rel=1e-12)


def test_summary_of_batch_metrics_gives_the_worst_case():
    nom = uv.VehicleParams()
    text = uv.simulate(uv.FeedbackLinearization(nom), nom.replace(v_c=0.5).corners(), 1.0).metrics().summary()
    assert text.startswith("16 vehicles: settled 0/16 (not settled: offset 16)")
    assert "worst |offset|" in text
