"""Each mechanism tested by the thing it exists for: defaults, integral action on the
+-20 % corners with current, saturating steps (anti-windup), analytic predictions."""

import numpy as np
import pytest

import uuvlib as uv

NOM = uv.VehicleParams()
INTEGRAL = (uv.PID, uv.LQR, uv.MRAC)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_defaults_hold_a_1m_step_within_2_percent_from_20s(C):
    res = uv.simulate(C(NOM), NOM, 1.0, t_final=40.0)
    late = res.t >= 20.0 - 1e-9
    assert np.abs(res.e[late]).max() < 0.02
    assert np.abs(res.thrust).max() <= NOM.T_max


@pytest.mark.parametrize("C", INTEGRAL, ids=lambda c: c.__name__)
def test_integral_action_removes_error_on_all_corners_with_current(C, corners_current):
    res = uv.simulate(C(NOM), corners_current, 1.0, t_final=80.0)
    assert np.abs(res.e[:, -1]).max() < 1e-3
    assert np.all(res.metrics().settled)


@pytest.mark.parametrize("step", [5.0, -5.0, 20.0])
@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_saturating_steps_settle_without_runaway(C, step, corners_current):
    plant = corners_current if C in INTEGRAL else uv.VehicleParams().corners(0.2)
    t_final = 60.0 + abs(step) * 2.5
    res = uv.simulate(C(NOM), plant, step, t_final=t_final)
    m = res.metrics()
    if abs(step) >= 20.0:
        assert np.all(m.saturated_time > 5.0)              # the step really saturates thrust for seconds
    else:
        assert np.any(m.saturated_time > 0.5) or C in (uv.LQR, uv.MRAC)   # LQR's gentle gain: 5 m is linear
    tol = 1e-2 if C in INTEGRAL else 0.2                   # BS/FL/SMC keep their (predicted) offset
    assert np.abs(res.e[:, -1]).max() < tol
    assert np.all(m.overshoot < 60.0)


@pytest.mark.parametrize("C", (uv.PID, uv.LQR), ids=lambda c: c.__name__)
def test_notes_antiwindup_sign_winds_up_ours_does_not(C, corners_current):
    """E4: I += Ts/ki (T - T_unsat) with e = p - r feeds windup; back-calculation removes it."""
    ours = uv.simulate(C(NOM), corners_current, 20.0, t_final=80.0)
    notes = uv.simulate(C(NOM, antiwindup="notes"), corners_current, 20.0, t_final=80.0)
    none = uv.simulate(C(NOM, antiwindup="none"), corners_current, 20.0, t_final=80.0)
    assert np.abs(ours.e[:, -1]).max() < 1e-2
    assert np.abs(notes.e[:, -1]).max() > 1.0
    # back-calculation also beats no anti-windup on overshoot: the peak past the 20 m target (the plain
    # integrator may still be ringing at 80 s, so this reads the peak itself, not a settled-run metric)
    def peak_past_target(res):
        return np.max(res.p - 20.0)
    assert peak_past_target(ours) < peak_past_target(none)
    assert peak_past_target(none) > 1.0          # without anti-windup the wound-up integrator overshoots by metres


def test_notes_speed_gate_disables_integration_at_station_keeping():
    """E3: with |v| < 0.5 gating, a 0.6 m/s current needs v = -0.6: the integrator never runs."""
    truth = uv.VehicleParams(v_c=0.6)
    gate = uv.simulate(uv.PID(NOM, antiwindup="notes"), truth, 1.0, t_final=80.0)
    ours = uv.simulate(uv.PID(NOM), truth, 1.0, t_final=80.0)
    assert abs(ours.e[-1]) < 1e-3
    assert abs(gate.e[-1]) > 0.1


@pytest.mark.parametrize("C", (uv.Backstepping, uv.FeedbackLinearization, uv.SlidingMode), ids=lambda c: c.__name__)
@pytest.mark.parametrize("v_c_true", [0.0, 0.5])
def test_analytic_steady_state_error_matches_simulation(C, v_c_true):
    """Belief: nominal, v_c = 0.2; truth: the 16 corners with another current."""
    belief = uv.VehicleParams(v_c=0.2)
    truth = uv.VehicleParams(v_c=v_c_true).corners(0.2)
    c = C(belief)
    res = uv.simulate(c, truth, 1.0, t_final=80.0)
    pred = c.steady_state_error(truth)
    np.testing.assert_allclose(res.e[:, -1], pred, atol=1e-6)
    assert np.abs(pred).max() > 0.01          # a real offset, not a trivially zero prediction


def test_sliding_mode_ultimate_bound_with_known_current(corners_current):
    c = uv.SlidingMode(uv.VehicleParams(v_c=0.5))
    res = uv.simulate(c, corners_current, 1.0, t_final=60.0)
    late = res.t >= 30.0
    assert np.abs(res.e[:, late]).max() <= c.ultimate_bound()


def test_mrac_estimates_move_toward_ideal_values():
    """A known mismatch: Theta* is computable; a persistently exciting reference moves Theta_hat to it."""
    truth = NOM.replace(m=12.0, mu1=30.0, alpha=0.64)
    c = uv.MRAC(NOM)
    star = c.ideal_theta(truth)
    res = uv.simulate(c, truth, uv.square_wave(1.0, 20.0), t_final=200.0)
    th = res.signals["theta_hat"]
    dist = np.linalg.norm((th - star) / c.theta_max, axis=-1)
    assert dist[-1] < 0.3 * dist[0]
    # every component ends on the side of Theta* it started from or closer
    assert np.all(np.abs(th[-1] - star) < np.abs(th[0] - star))
    # the notes' settings (Gamma = 10 I, |Theta_i| <= 2) barely move (E11, E12)
    notes = uv.MRAC(NOM, Gamma=10.0, theta_max=(2.0, 2.0, 2.0))
    rn = uv.simulate(notes, truth, uv.square_wave(1.0, 20.0), t_final=200.0)
    dn = np.linalg.norm((rn.signals["theta_hat"] - star) / c.theta_max, axis=-1)
    assert dn[-1] > 0.9 * dn[0]


def test_mrac_projection_keeps_estimates_in_bounds(corners_current):
    c = uv.MRAC(NOM, theta_max=(0.5, 5.0, 5.0))
    res = uv.simulate(c, corners_current, uv.square_wave(1.0, 20.0), t_final=60.0)
    assert np.all(np.abs(res.signals["theta_hat"]) <= c.theta_max + 1e-12)


def test_mrac_lyapunov_function_does_not_increase():
    truth = NOM.replace(m=11.0, mu1=22.0, mu2=17.0, alpha=0.7, T_max=1e6)
    c = uv.MRAC(NOM.replace(T_max=1e6))
    res = uv.simulate(c, truth, uv.square_wave(0.5, 20.0), t_final=60.0)
    V = c.lyapunov(truth, res.signals["e"], res.signals["theta_hat"])
    assert V[-1] < V[0]
    # sampled-data, so allow a small per-sample increase relative to V itself
    assert np.max(np.diff(V) / V[:-1]) < 1e-3
