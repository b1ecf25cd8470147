"""uuvlib._validate: every value that is not a finite real in range is refused, naming the parameter.

Issue 14, item 7: 0-d arrays holding a string or a bool, complex numbers, integers too large for a
float, lists of strings or bools, boolean states and references that return strings were accepted or
gave a bare TypeError/OverflowError from deep inside numpy.
"""

import numpy as np
import pytest

import uuvlib as uv

NOM = uv.VehicleParams()

REFUSED = [
    # (label, call, exception, words the message must contain)
    ("0-d string", lambda: uv.VehicleParams(m=np.array("12")), TypeError, "m must be a real number"),
    ("0-d bool", lambda: uv.VehicleParams(m=np.array(True)), TypeError, "m must be a real number"),
    ("bool", lambda: uv.VehicleParams(m=True), TypeError, "m must be a real number"),
    ("0-d complex", lambda: uv.VehicleParams(m=np.array(1 + 2j)), TypeError, "m must be a real number"),
    ("complex", lambda: uv.VehicleParams(mu1=3 + 0j), TypeError, "mu1 must be a real number"),
    ("int too large for a float", lambda: uv.VehicleParams(m=10 ** 400), ValueError, "m must be finite"),
    ("complex array", lambda: uv.VehicleParams(m=np.array([1 + 1j, 2.0])), TypeError, "complex numbers"),
    ("list of strings", lambda: uv.VehicleParams(m=["10", "11"]), TypeError, "strings"),
    ("list of bools", lambda: uv.VehicleParams(m=[True, True]), TypeError, "booleans"),
    ("object array", lambda: uv.VehicleParams(m=np.array([1.0, None], dtype=object)), TypeError, "m must be"),
    ("huge ints in a list", lambda: uv.VehicleParams(m=[10 ** 400, 1]), ValueError, "m must be finite"),
    ("boolean state", lambda: uv.simulate(uv.PID(NOM), NOM, 1.0, x0=(True, False)), TypeError, "x0[0] (p0)"),
    ("reference returns a string", lambda: uv.simulate(uv.PID(NOM), NOM, lambda t: "1", t_final=0.1),
     TypeError, "reference(t) must return a real number (a scalar, m)"),
    ("reference returns a bool", lambda: uv.simulate(uv.PID(NOM), NOM, lambda t: True, t_final=0.1),
     TypeError, "returned bool"),
    ("reference returns a complex", lambda: uv.simulate(uv.PID(NOM), NOM, lambda t: 1j, t_final=0.1),
     TypeError, "returned complex"),
    ("complex state in update", lambda: uv.PID(NOM).update((1j, 0.0), 0.0), TypeError, "x[0] (p)"),
    ("string state in update", lambda: uv.Backstepping(NOM).update(("a", 0.0), 0.0), TypeError, "x[0] (p)"),
    ("complex array state in update", lambda: uv.LQR(NOM).update((np.array([1j]), np.zeros(1)), 0.0),
     TypeError, "x[0] (p)"),
    ("state that is not a pair", lambda: uv.PID(NOM).update(0.3, 0.0), TypeError, "x must be the state (p, v)"),
    ("MRAC nu far too small", lambda: uv.MRAC(NOM, nu=1e-20), ValueError, "nu = 1e-20 is too small"),
    ("lqr_gain with absurd b", lambda: uv.lqr_gain(1e300), ValueError, "b=1e+300"),
    ("lqr_gain with absurd Q", lambda: uv.lqr_gain(0.08, Q=[1e100, 0, 0]), ValueError, "could not be computed reliably"),
    ("dead zone delta = 1", lambda: uv.dead_zone(0.1, 0.01, 1.0), ValueError, "delta must be in [0, 1)"),
    ("sat with a negative limit", lambda: uv.sat(0.5, -1.0), ValueError, "limit must be >= 0"),
    ("theta_hat NaN", lambda: setattr(uv.MRAC(NOM), "theta_hat", [np.nan, 0, 0]), ValueError, "theta_hat must be finite"),
    ("theta0 outside the bounds", lambda: uv.MRAC(NOM, theta0=(0.9, 0, 0)), ValueError, "theta0 must lie inside"),
    ("noise not a pair", lambda: uv.simulate(uv.PID(NOM), NOM, 1.0, noise=0.1), ValueError, "noise must be a pair"),
]


@pytest.mark.parametrize("label, call, exc, words", REFUSED, ids=[r[0] for r in REFUSED])
def test_bad_value_is_refused_with_a_message_that_names_it(label, call, exc, words):
    with pytest.raises(exc) as info:
        call()
    assert words in str(info.value), str(info.value)


def test_lqr_gain_blames_b_not_q_when_b_is_the_problem():
    with pytest.raises(ValueError) as info:
        uv.lqr_gain(1e300)
    assert "Q[0, 0]" not in str(info.value)


def test_well_formed_values_still_pass():
    # ints, numpy scalars, 0-d float arrays and lists of numbers are all fine
    p = uv.VehicleParams(m=np.float32(10.0), mu1=np.int64(25), mu2=np.array(15.0), alpha=[0.8, 0.9])
    assert p.n == 2 and p.m == 10.0
    res = uv.simulate(uv.PID(NOM), NOM, np.float64(1.0), x0=(np.int64(0), 0), t_final=1.0)
    assert res.p.shape == (101,)
    # a reference returning numpy reals or 0-d arrays is fine too
    res = uv.simulate(uv.PID(NOM), NOM, lambda t: np.array(1.0) if t < 0.5 else np.float32(2.0), t_final=1.0)
    assert res.r[-1] == 2.0
