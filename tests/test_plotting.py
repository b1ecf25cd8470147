import contextlib
import io

import numpy as np

import uuvlib as uv


def _explorer(C=uv.PID):
    with contextlib.redirect_stdout(io.StringIO()):
        ex = uv.widgets.StepExplorer(C)
    ex._out = None          # Agg canvas in tests: no Output-area fallback display
    ex.figure.fig.canvas.draw()
    return ex


def test_blitted_update_paints_the_same_pixels_as_a_full_draw():
    ex = _explorer()
    blits = ex.figure.n_blits
    ex.sliders["kp"].value = 42.0            # a small change: limits stay, the lines are blitted
    assert ex.figure.n_blits == blits + 1
    canvas = ex.figure.fig.canvas
    blitted = np.asarray(canvas.buffer_rgba()).copy()
    canvas.draw()                            # a full draw of the same state
    full = np.asarray(canvas.buffer_rgba())
    assert np.mean(np.any(blitted != full, axis=-1)) < 1e-3   # identical up to antialiasing at a few pixels


def test_large_change_rescales_with_a_full_draw():
    ex = _explorer()
    blits = ex.figure.n_blits
    ylim = ex.figure.axes["p"].get_ylim()
    ex.sliders["step"].value = 10.0
    assert ex.figure.n_blits == blits                       # not blitted: the axes had to change
    assert ex.figure.axes["p"].get_ylim()[1] > 9.0 > ylim[1]
    p = ex.figure.lines["p"][0].get_ydata()
    lo, hi = ex.figure.axes["p"].get_ylim()
    assert lo <= p.min() and p.max() <= hi                  # every sample visible


def test_error_message_is_shown_and_escaped():
    ex = _explorer()
    ex.sliders["T_max"].min = 0.0
    ex.sliders["T_max"].value = 0.0          # T_max must be > 0
    assert ex.error is not None and "T_max" in ex.readout.value and "<script" not in ex.readout.value
    ex.sliders["T_max"].value = 50.0
    assert ex.error is None and "rise" in ex.readout.value
