"""Chapter 5 / ERRATA E19: what the notes' weights do, a design that uses the thrust, loop margins."""

import control as ct
import numpy as np
import pytest

import uuvlib as uv
from uuvlib.lqr import A_AUG

NOM = uv.VehicleParams()
FAST = dict(Q=np.diag([1.0, 1.0, 0.0]), R=1.0 / NOM.T_max ** 2)     # Bryson: 1 m s, 1 m, 1/T_max^2


def _loop(K, b=NOM.b):
    """L(s) = K (sI - A)^-1 B, the loop broken at the plant input."""
    return ct.ss(A_AUG, np.array([[0.0], [0.0], [b]]), np.atleast_2d(K), 0.0)


def test_integrator_settles_at_minus_K2_r_over_K1_and_v_at_minus_the_current():
    c = uv.LQR(NOM)
    res = uv.simulate(c, NOM.replace(v_c=0.5), 1.0, t_final=120.0)
    K1, K2, K3 = c.K
    T_hold = float(NOM.replace(v_c=0.5).equilibrium_thrust())
    # T = -K1 x_I - K2 r - K3 v at p = r, v = -v_c
    assert res.signals["integrator"][-1] == pytest.approx((-T_hold - K2 + K3 * 0.5) / K1, rel=1e-3)
    assert res.v[-1] == pytest.approx(-0.5, abs=1e-3)
    res0 = uv.simulate(c, NOM, 1.0, t_final=120.0)
    assert res0.signals["integrator"][-1] == pytest.approx(-K2 / K1, rel=1e-3)
    assert abs(res0.signals["integrator"][-1]) > 1.0                 # far from the zero the notes hope for


@pytest.mark.parametrize("design", ["notes", "fast"])
def test_margins_at_the_plant_input_contain_the_plus_minus_20_percent_box(design):
    K = uv.LQR(NOM).K if design == "notes" else uv.lqr_gain(NOM.b, **FAST)
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(_loop(K))
    assert pm >= 60.0                                 # LQR guarantee (single input)
    assert gm < 0.5                                   # lower gain margin: the loop tolerates gain down to gm ...
    lam = NOM.corners(0.2).b / NOM.b
    assert gm < lam.min() and lam.max() < np.inf      # ... and the box [0.67, 1.5] lies inside (gm, inf)
    # the margin is where it says: A - B (k b) K loses stability just below k = gm
    for k, stable in ((gm * 1.05, True), (gm * 0.95, False)):
        poles = np.linalg.eigvals(A_AUG - np.array([[0], [0], [k * NOM.b]]) @ np.atleast_2d(K))
        assert (poles.real.max() < 0) == stable


def test_a_design_that_uses_the_thrust_settles_fast_on_all_corners_with_current():
    notes = uv.simulate(uv.LQR(NOM), NOM, 1.0, t_final=60.0).metrics()
    fast_c = uv.LQR(NOM, **FAST)
    fast = uv.simulate(fast_c, NOM, 1.0, t_final=60.0).metrics()
    assert notes.settling_time > 15.0 and notes.peak_thrust < 2.0
    assert fast.settling_time < 5.0 and 5.0 < fast.peak_thrust < NOM.T_max
    corners = uv.simulate(fast_c, NOM.replace(v_c=0.5).corners(0.2), 1.0, t_final=60.0).metrics()
    assert np.all(corners.settled) and corners.settling_time.max() < 10.0
    big = uv.simulate(fast_c, NOM.replace(v_c=0.5).corners(0.2), 20.0, t_final=100.0)
    assert np.abs(big.e[:, -1]).max() < 1e-2
