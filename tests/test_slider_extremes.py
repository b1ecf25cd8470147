"""Every chapter's StepExplorer at the end stops of its sliders: nothing escapes.

For each widget we try (counts per widget are asserted in ``test_combination_counts``):

* every combination of the gain sliders' end stops (MRAC: 2^5 of its five
  design sliders, plus 2^4 of its projection bounds and dead zone, the rest at
  their defaults) times three plant settings: nominal, and two worst cases with
  all parameter errors at +-20 %, true current +-1.5 m/s, believed current of the
  opposite sign, T_max = 5 N and a +-20 m step;
* the 2^4 corners of (true v_c, believed v_c, T_max, step) with default gains,
  once with all parameter errors at +20 % and once at -20 %;
* 20 random points inside all sliders (seeded).

Each combination goes through the pure path ``ex.run(values)`` and through
``ex.refresh()`` with the sliders set (one refresh per combination).  Either the
result is finite (and the thrust within T_max), or ``ex.error`` is a clear message
(it says "diverged" or names a parameter), the readout shows it, and the
explorer keeps working afterwards.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

import contextlib  # noqa: E402
import html  # noqa: E402
import io  # noqa: E402
import itertools  # noqa: E402
import re  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import uuvlib as uv  # noqa: E402
from uuvlib import widgets as W  # noqa: E402

T_FINAL = {uv.MRAC: 10.0}           # MRAC is the slow one; the others use 30 s
MRAC_GROUPS = (("q_I", "q_v", "R", "nu", "gamma_scale"), ("theta_max_u", "theta_max_1", "theta_max_2", "e0"))

PLANT_DEFAULT = {s.name: s.default for s in W.PLANT_SLIDERS}
PLANTS = {
    "nominal": {},
    "worst+": dict(dm=20.0, dmu1=20.0, dmu2=20.0, dalpha=-20.0, v_c=1.5, v_c_hat=-1.5, T_max=5.0, step=20.0),
    "worst-": dict(dm=-20.0, dmu1=-20.0, dmu2=-20.0, dalpha=20.0, v_c=-1.5, v_c_hat=1.5, T_max=5.0, step=-20.0),
}
EXPECTED = {   # combinations tried per widget: gain corners x 3 plants + 2 x 2^4 plant corners + 20 random
    uv.PID: 2 ** 3 * 3 + 32 + 20,
    uv.Backstepping: 2 ** 2 * 3 + 32 + 20,
    uv.FeedbackLinearization: 2 ** 2 * 3 + 32 + 20,
    uv.SlidingMode: 2 ** 3 * 3 + 32 + 20,
    uv.LQR: 2 ** 3 * 3 + 32 + 20,
    uv.MRAC: (2 ** 5 + 2 ** 4) * 3 + 32 + 20,
}
PARAMETER_NAMES = {"kp", "ki", "kd", "k1", "k2", "k_s", "beta0", "eps", "spread", "v_c_max", "Q", "R", "nu",
                   "Gamma", "theta_max", "e0", "delta", "b", "m", "mu1", "mu2", "alpha", "T_max", "v_c",
                   "reference", "t_final", "Ts", "x0"} | {s.name for s in W.PLANT_SLIDERS}


def clear(message):
    """A message a student can act on: the run diverged, or a parameter is named."""
    return "diverged" in message or any(re.search(rf"(?<![\w.]){re.escape(n)}(?!\w)", message)
                                        for n in PARAMETER_NAMES)


def end_stops(spec):
    return (10.0 ** spec.min, 10.0 ** spec.max) if spec.log else (spec.min, spec.max)


def inside(spec, rng):
    x = rng.uniform(spec.min, spec.max)
    return 10.0 ** x if spec.log else x


def combinations(ex, C):
    """(label, values, raster) of every combination tried for this widget; ``raster`` marks the
    uniform corners (all swept gain sliders at their lower, or all at their upper stops)."""
    base = ex.values()
    specs = {s.name: s for s in ex.gain_specs}
    groups = MRAC_GROUPS if C is uv.MRAC else (tuple(specs),)
    out = []
    for group in groups:
        for ends in itertools.product(*(end_stops(specs[n]) for n in group)):
            for pname, plant in PLANTS.items():
                vals = dict(base, **PLANT_DEFAULT)
                vals.update(zip(group, ends))
                vals.update(plant)
                uniform = all(e == end_stops(specs[n])[0] for n, e in zip(group, ends)) or \
                    all(e == end_stops(specs[n])[1] for n, e in zip(group, ends))
                out.append((f"{dict(zip(group, ends))} {pname}", vals, uniform))
    for sign in (1.0, -1.0):
        for v_c, v_c_hat, T_max, step in itertools.product((-1.5, 1.5), (-1.5, 1.5), (5.0, 100.0), (-20.0, 20.0)):
            vals = dict(base, dm=20 * sign, dmu1=20 * sign, dmu2=20 * sign, dalpha=20 * sign,
                        v_c=v_c, v_c_hat=v_c_hat, T_max=T_max, step=step)
            out.append((f"plant corner {vals}", vals, False))
    rng = np.random.default_rng(2024)
    for i in range(20):
        vals = {s.name: inside(s, rng) for s in ex.gain_specs + W.PLANT_SLIDERS}
        out.append((f"random {i}", vals, False))
    return out


@contextlib.contextmanager
def quiet():
    # refresh() redraws into an ipywidgets Output outside a notebook, which prints the figure's repr
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def set_sliders(ex, values):
    """Set every slider, then refresh once (the observers are detached meanwhile, so
    the explorer does not re-simulate after each of the eleven assignments)."""
    for s in ex.sliders.values():
        s.unobserve(ex._on_change, names="value")
    try:
        for name, value in values.items():
            ex.sliders[name].value = value
    finally:
        for s in ex.sliders.values():
            s.observe(ex._on_change, names="value")
    ex.refresh()


def assert_good_result(res, label):
    for name in ("p", "v", "thrust"):
        assert np.all(np.isfinite(getattr(res, name))), (label, name)
    for name, arr in res.signals.items():
        assert np.all(np.isfinite(arr)), (label, name)
    assert np.all(np.abs(res.thrust) <= res.plant.T_max), label


def assert_shows_error(ex, label):
    assert ex.error and clear(ex.error), (label, ex.error)
    assert ex.result is None
    assert ex.error in ex.readout.value or html.escape(ex.error) in ex.readout.value, (label, ex.readout.value)


@pytest.fixture(scope="module")
def tried():
    return {}


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_no_slider_combination_escapes(C, tried, monkeypatch):
    ex = W.StepExplorer(C, t_final=T_FINAL.get(C, 30.0), band=False)
    canvas = ex.figure.fig.canvas
    real_draw = canvas.draw
    draws = []
    # rasterizing costs 0.05-0.3 s on a loaded CI machine: every combination goes
    # through set_data and the rescaling, and the frame is counted; the Agg raster runs for
    # the uniform corners (all gains at their lower or all at their upper stops)
    monkeypatch.setattr(ex.figure, "redraw", lambda *a, **k: draws.append(1))
    defaults = ex.values()
    combos = combinations(ex, C)
    errors = []
    rasters = 0
    for label, vals, raster in combos:
        # pure path
        try:
            pure = ex.run(vals)
        except (ValueError, TypeError) as exc:     # SimulationDiverged is a ValueError
            assert clear(str(exc)), (label, str(exc))
            pure = None
        else:
            assert_good_result(pure, label)
        # the widget path: sliders set, one refresh
        n_before, d_before = ex.n_updates, len(draws)
        with quiet():
            set_sliders(ex, vals)
        assert ex.n_updates == n_before + 1, label
        if ex.error is None:
            assert pure is not None, (label, "refresh succeeded where run() failed")
            res = ex.result
            assert_good_result(res, label)
            np.testing.assert_array_equal(res.p, pure.p)          # the same pure function
            np.testing.assert_array_equal(ex.figure.lines["p"][0].get_ydata(), res.p)
            assert len(draws) == d_before + 1, label                  # one frame per update
            assert "rise" in ex.readout.value and "⚠" not in ex.readout.value, (label, ex.readout.value)
        else:
            assert pure is None, (label, ex.error)
            assert_shows_error(ex, label)
            if "diverged" not in ex.error:
                errors.append((label, ex.error))
        if raster and ex.error is None:
            real_draw()
            rasters += 1
    # whatever came last, the explorer still works: back to the defaults
    with quiet():
        set_sliders(ex, defaults)
    assert ex.error is None and "rise" in ex.readout.value
    tried[C] = len(combos)
    assert len(combos) == EXPECTED[C]      # the combinations the module docstring lists
    assert rasters == 2 * len(PLANTS) * (len(MRAC_GROUPS) if C is uv.MRAC else 1)
    # a diverged run is an acceptable outcome (reported in the readout); a parameter error
    # is not: every slider position is a legal value, so the slider range would be wrong
    assert not errors, errors[:5]


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_error_is_shown_and_the_explorer_recovers(C, monkeypatch):
    """An illegal value (the T_max slider widened to 0) shows a message naming T_max; the next legal change works."""
    ex = W.StepExplorer(C, t_final=T_FINAL.get(C, 30.0), band=False)
    monkeypatch.setattr(ex.figure, "redraw", lambda *a, **k: None)
    good_p = np.array(ex.figure.lines["p"][0].get_ydata())
    s = ex.sliders["T_max"]
    with quiet():
        s.min = 0.0
        s.value = 0.0
    assert_shows_error(ex, "T_max = 0")
    assert re.search(r"\bT_max\b", ex.error) and ">" in ex.error
    # the figure still shows the last good run
    np.testing.assert_array_equal(ex.figure.lines["p"][0].get_ydata(), good_p)
    n = ex.n_updates
    with quiet():
        s.value = 30.0
    assert ex.n_updates == n + 1
    assert ex.error is None and ex.result is not None
    assert "rise" in ex.readout.value
    assert ex.result.plant.T_max == 30.0
    # and a gain slider still drives it
    first = ex.gain_specs[0]
    with quiet():
        ex.sliders[first.name].value = end_stops(first)[1]
    assert ex.error is None and ex.n_updates == n + 2


BAD_GAIN = {   # a value outside every slider, passed through the pure path run(values)
    uv.PID: ("kp", -1.0, "kp"),
    uv.Backstepping: ("k1", 0.0, "k1"),
    uv.FeedbackLinearization: ("k2", -1.0, "k2"),
    uv.SlidingMode: ("eps", 0.0, "eps"),
    uv.LQR: ("R", 0.0, "R"),
    uv.MRAC: ("nu", 0.0, "nu"),
}


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_run_with_an_impossible_gain_names_it(C):
    ex = W.StepExplorer(C, t_final=T_FINAL.get(C, 30.0))
    slider, value, name = BAD_GAIN[C]
    vals = dict(ex.values(), **{slider: value})
    with pytest.raises(ValueError) as info:
        ex.run(vals)
    assert re.search(rf"\b{name}\b", str(info.value)) and ">" in str(info.value)
    assert ex.run(ex.values()) is not None
