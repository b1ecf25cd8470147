"""StepFigure: every frame is a complete image equal to a full draw; figures save to vector formats;
bad arguments are named."""

import contextlib
import io

import numpy as np
import pytest

import uuvlib as uv


def _explorer(C=uv.PID, **kw):
    with contextlib.redirect_stdout(io.StringIO()):
        ex = uv.widgets.StepExplorer(C, **kw)
    ex._out = None          # Agg canvas in tests: no Output-area fallback display
    return ex


def _from_browser(ex, slider, value):
    """A value as the browser sends it; when an asyncio loop is current (Playwright's, after the browser
    tests), the explorer defers it to call_later: do now what call_later would."""
    slider.set_state({"value": value})
    if ex._pending:
        ex._flush()


@pytest.mark.parametrize("C", [uv.PID, uv.MRAC], ids=lambda c: c.__name__)
@pytest.mark.parametrize("band", [False, True], ids=["no band", "band"])
def test_every_update_paints_exactly_what_a_full_draw_paints(C, band):
    """The frame an update leaves in the buffer (background + data artists) == canvas.draw(), 0 pixels off."""
    ex = _explorer(C, band=band, t_final=10.0)
    canvas = ex.figure.fig.canvas
    first = ex.gain_specs[0]
    s = ex.sliders[first.name]
    for factor in (1.03, 1.06, 0.5, 2.0):       # small moves (background reused) and large ones (rescaled)
        s.value = min(max(s.value * factor, s.min if not first.log else 10 ** s.min),
                      s.max if not first.log else 10 ** s.max)
        shown = np.asarray(canvas.buffer_rgba()).copy()
        canvas.draw()
        full = np.asarray(canvas.buffer_rgba())
        assert np.count_nonzero(np.any(shown != full, axis=-1)) == 0, factor
    np.testing.assert_array_equal(ex.figure.lines["p"][0].get_ydata(), ex.result.p)


def test_band_is_drawn_and_contains_the_corners():
    ex = _explorer(uv.PID, band=True, t_final=10.0)
    assert ex.band_result is not None and ex.band_result.p.shape[0] == 16
    (poly,) = ex.figure.bands["p"]
    verts = poly.get_xy()
    assert verts[:, 1].max() == pytest.approx(ex.band_result.p.max())
    assert verts[:, 1].min() == pytest.approx(ex.band_result.p.min())
    ex.band_toggle.value = False
    assert ex.band_result is None and ex.figure.bands["p"] == []


def test_large_change_rescales_and_every_sample_is_visible():
    ex = _explorer()
    ylim = ex.figure.axes["p"].get_ylim()
    ex.sliders["step"].value = 10.0
    assert ex.figure.axes["p"].get_ylim()[1] > 9.0 > ylim[1]
    p = ex.figure.lines["p"][0].get_ydata()
    lo, hi = ex.figure.axes["p"].get_ylim()
    assert lo <= p.min() and p.max() <= hi


def test_bounds_do_not_set_the_scale():
    """LQR asks about 1 N for a 1 m step: the thrust axis follows the data, not +-T_max = 50 N."""
    ex = _explorer(uv.LQR)
    lo, hi = ex.figure.axes["thrust"].get_ylim()
    T = ex.result.thrust
    assert hi - lo < 3 * (T.max() - T.min()) and hi < 10.0
    ex = _explorer(uv.MRAC)
    lo, hi = ex.figure.axes["theta_hat"].get_ylim()
    th = ex.result.signals["theta_hat"]
    assert hi - lo < 3 * (th.max() - th.min())            # not the +-60 of the projection bounds
    assert [ln.get_label() for ln in ex.figure.lines["theta_hat"]] == list(uv.plotting.THETA_NAMES)


def test_x_ref_panel_holds_one_unit():
    ex = _explorer(uv.MRAC)
    assert [ln.get_label() for ln in ex.figure.lines["x_ref"]] == [r"$p_\mathrm{ref}$", "p"]
    assert ex.figure.axes["x_ref"].get_ylabel().endswith("[m]")


def test_text_is_at_least_10_pt():
    ex = _explorer(uv.MRAC, band=True)
    fig = ex.figure.fig
    fig.canvas.draw()
    sizes = [t.get_fontsize() for t in fig.findobj(lambda a: hasattr(a, "get_fontsize") and hasattr(a, "get_text"))
             if t.get_text() and t.get_visible()]
    assert sizes and min(sizes) >= 10.0


@pytest.mark.parametrize("fmt", ["pdf", "svg", "eps", "png"])
def test_plot_step_saves_to_every_format_with_its_curves(fmt, tmp_path):
    nom = uv.VehicleParams()
    res = uv.simulate(uv.PID(nom), nom, 1.0, t_final=5.0)
    sf = uv.plotting.plot_step(res)
    sf.redraw()
    path = tmp_path / f"step.{fmt}"
    sf.fig.savefig(path)
    assert path.stat().st_size > 1000
    assert not any(a.get_animated() for a in sf.fig.findobj())     # vector backends skip animated artists
    if fmt == "svg":
        text = path.read_text()
        # the position curve is in the file: its last point's y coordinate is drawn as a path
        assert text.count("<path") > 20
        sf.lines["p"][0].set_gid("uuv-p-curve")
        sf.fig.savefig(path)
        assert 'id="uuv-p-curve"' in path.read_text()


def test_compare_figure_names_its_parameter():
    with pytest.raises(ValueError, match="results"):
        uv.plotting.compare_figure({})
    with pytest.raises(ValueError, match="results"):
        uv.plotting.compare_figure([])


def test_unknown_panel_names_its_parameter():
    with pytest.raises(ValueError, match="panels") as info:
        uv.plotting.StepFigure(("p", "speed"))
    assert "speed" in str(info.value)


def test_plot_envelope_says_the_line_is_the_median():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ln = uv.plotting.plot_envelope(ax, np.arange(5.0), np.random.default_rng(0).normal(size=(16, 5)), label="PID")
    assert "median" in ln.get_label()
    plt.close(fig)


def test_error_message_is_shown_and_escaped():
    ex = _explorer()
    ex.sliders["T_max"].min = 0.0
    ex.sliders["T_max"].value = 0.0          # T_max must be > 0
    assert ex.error is not None and "T_max" in ex.readout.value and "<script" not in ex.readout.value
    ex.sliders["T_max"].value = 50.0
    assert ex.error is None and "rise" in ex.readout.value


def test_pushed_frame_is_a_png_of_exactly_the_buffer():
    """The frame encoder (filter none, zlib 1) is lossless: PIL decodes the figure's own pixels."""
    from PIL import Image

    ex = _explorer(uv.PID, band=True, t_final=5.0)
    px = np.asarray(ex.figure.fig.canvas.buffer_rgba()).copy()
    data = uv.plotting._png(px)
    back = np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))
    np.testing.assert_array_equal(back, px)
    assert len(data) < px.nbytes / 5          # compressed, not stored


def test_kernel_work_waits_for_the_rest_only_in_the_worst_case_column():
    """While dragging (interactive) the band's column keeps its last values, greyed; at rest it is current."""
    ex = _explorer(uv.PID, band=True, t_final=10.0)
    full = ex.readout.value
    _from_browser(ex, ex.sliders["kp"], 80.0)
    assert "uuv-stale" in ex.readout.value and ex.figure.bands["p"]
    ex.settle()
    assert "uuv-stale" not in ex.readout.value and ex.readout.value != full
    ex.sliders["kp"].value = 80.0                      # from code: complete at once
    assert "uuv-stale" not in ex.readout.value


def test_while_dragging_the_limits_only_grow_and_rescale_only_a_few_times():
    """A drag rescales (a full redraw of axes and ticks, 40-55 ms) only when the data leave the limits; data
    growing steadily, with an undershoot that comes and goes (LQR's thrust as q_I sweeps two decades), must
    neither shrink the side that did not grow nor rescale every other move; at rest the limits fit again."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.set_ylim(-0.6, 1.9)
    rescales, (lo0, hi0) = 0, ax.get_ylim()
    for k in range(40):
        a = 1.1 ** k                                   # x45 over the drag
        data = np.array([-0.5 * a * (k % 2), a])
        rescales += uv.plotting.StepFigure._sticky_ylim(ax, [data], shrink=False)
        lo, hi = ax.get_ylim()
        assert lo <= lo0 and hi >= hi0, f"move {k}: the limits shrank while dragging"
        assert lo <= data.min() and data.max() <= hi, f"move {k}: data outside the limits"
        lo0, hi0 = lo, hi
    assert rescales <= 8, f"{rescales} rescales in 40 moves"
    # at rest: fitted to the data again (they fill more than 30 % of the limits)
    assert uv.plotting.StepFigure._sticky_ylim(ax, [np.array([0.0, 1.0])], shrink=True)
    lo, hi = ax.get_ylim()
    assert hi - lo < 1.0 / 0.3
    plt.close(fig)


@pytest.mark.parametrize("C", uv.CONTROLLERS, ids=lambda c: c.__name__)
def test_dragging_renders_only_the_panels_that_rescale_and_every_frame_equals_a_full_draw(C):
    """Moves as the browser sends them (interactive: the limits only grow) and from code, and rests: each
    frame equals canvas.draw() pixel for pixel, and some rescales re-rendered only their panels."""
    ex = _explorer(C, t_final=10.0)
    canvas = ex.figure.fig.canvas
    spec = ex.gain_specs[0]
    s = ex.sliders[spec.name]
    lo, hi = (10 ** s.min, 10 ** s.max) if spec.log else (s.min, s.max)
    rng = np.random.default_rng(1)
    for k in range(16):
        v = float(np.clip(s.value * rng.choice([0.7, 0.9, 1.1, 1.5, 3.0]), lo, hi))
        if k % 3:
            _from_browser(ex, s, v)
        else:
            s.value = v
        if k % 5 == 4:
            ex.settle()
        shown = np.asarray(canvas.buffer_rgba()).copy()
        canvas.draw()
        assert np.count_nonzero(np.any(shown != np.asarray(canvas.buffer_rgba()), axis=-1)) == 0, k
    assert ex.figure.n_partial >= 1


def test_a_panel_whose_limits_change_is_rendered_alone(monkeypatch):
    from matplotlib.axes import Axes

    ex = _explorer(uv.PID, t_final=10.0, band=False)
    f = ex.figure
    drawn = []
    orig = Axes.draw
    monkeypatch.setattr(Axes, "draw", lambda self, renderer: (drawn.append(self), orig(self, renderer))[1])
    ax = f.axes["p"]
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, 3 * hi)
    n = f.n_partial
    f.redraw(axes={"p"})
    assert f.n_partial == n + 1 and drawn == [ax]
    shown = np.asarray(f.fig.canvas.buffer_rgba()).copy()
    f.fig.canvas.draw()
    np.testing.assert_array_equal(shown, np.asarray(f.fig.canvas.buffer_rgba()))


def test_clicks_back_and_forth_restore_the_backgrounds_already_rendered_and_paint_a_full_draw():
    """LQR's two q_I values 10 and 10**-0.5 need different limits in some panel at each rest and each click;
    after the first round trip every click and rest finds its background kept (nothing rendered again), and
    every frame is still what canvas.draw() paints."""
    ex = _explorer(uv.LQR, band=True, t_final=10.0)
    f, canvas = ex.figure, ex.figure.fig.canvas
    s = ex.sliders["q_I"]
    rendered = []
    for k, v in enumerate([10.0, 10 ** -0.5] * 4):   # 60 % and 30 % of the track, as the browser test clicks
        _from_browser(ex, s, v)                  # a click
        ex.settle()                              # the rest: limits fitted to the data again
        rendered.append(f.n_backgrounds)
        shown = np.asarray(canvas.buffer_rgba()).copy()
        canvas.draw()
        assert np.count_nonzero(np.any(shown != np.asarray(canvas.buffer_rgba()), axis=-1)) == 0, k
    assert rendered[1] > rendered[0], "the two values should need different limits (else this tests nothing)"
    assert rendered[-1] == rendered[3] and f.n_restored >= 4
    # a state not seen before is rendered, not restored
    n = f.n_backgrounds
    _from_browser(ex, s, 300.0)
    ex.settle()
    assert f.n_backgrounds > n
    assert len(f._bg_cache) <= uv.plotting.BACKGROUNDS_KEPT


def _track(ex, frac):
    """The first gain slider's value at ``frac`` of its track (a log slider's track is in exponents)."""
    spec, s = ex.gain_specs[0], ex.sliders[ex.gain_specs[0].name]
    v = s.min + (s.max - s.min) * frac
    return s, (10.0 ** v if spec.log else v)


def _clicks(ex, fracs):
    """Clicks at ``fracs`` of the first gain slider's track, each followed by a rest: backgrounds rendered per click
    (the click and its rest), after checking that the data fit the limits and the frame equals canvas.draw()."""
    f, canvas = ex.figure, ex.figure.fig.canvas
    renders = []
    for frac in fracs:
        s, v = _track(ex, frac)
        n = f.n_backgrounds
        _from_browser(ex, s, v)
        ex.settle()
        renders.append(f.n_backgrounds - n)
        for name in f.panels:
            lo, hi = uv.plotting._data_range(f._scale[name])
            y0, y1 = f.axes[name].get_ylim()
            assert y0 <= lo and hi <= y1, (frac, name, (lo, hi), (y0, y1))
        shown = np.asarray(canvas.buffer_rgba()).copy()
        canvas.draw()
        assert np.count_nonzero(np.any(shown != np.asarray(canvas.buffer_rgba()), axis=-1)) == 0, frac
    return renders


@pytest.mark.parametrize("C", [uv.LQR, uv.MRAC], ids=lambda c: c.__name__)
def test_a_click_back_to_a_value_takes_kept_limits_that_hold_its_data_and_renders_nothing(C, monkeypatch):
    """Clicks at 60 % and 30 % of the track with rests between, as the browser test makes them: the rest after
    the 30 % click fits the limits to it, and the next 60 % click outgrows them.  A kept background whose
    limits hold the data (and that the data fill at rest) is taken: from the third click on nothing is
    rendered.  Without that choice the third click renders a panel again (so this scenario needs it)."""
    fracs = [0.6, 0.3, 0.6, 0.3, 0.6]
    renders = _clicks(_explorer(C, band=True), fracs)
    assert renders[0] + renders[1] > 0 and renders[2:] == [0, 0, 0], renders
    monkeypatch.setattr(uv.plotting.StepFigure, "_reuse_kept_limits", lambda self, before, shrink: False)
    without = _clicks(_explorer(C, band=True), fracs)
    assert without[2] > 0, without


def test_while_dragging_the_readout_follows_at_its_own_pace_and_is_current_at_rest():
    """A drag updates the readout on its first move, then at most every READOUT_DRAG_S (each update makes the
    browser lay the page out again); at rest it shows the last run."""
    import time

    ex = _explorer(uv.PID, band=True, t_final=10.0)
    changes = []
    ex.readout.observe(lambda ch: changes.append(ch["new"]), names="value")
    t0 = time.perf_counter()
    for k in range(12):
        _from_browser(ex, ex.sliders["kp"], 41.0 + k)
    elapsed = time.perf_counter() - t0
    assert 1 <= len(changes) <= 1 + elapsed / uv.widgets.READOUT_DRAG_S + 1, (len(changes), elapsed)
    assert changes[0] != changes[-1] or len(changes) == 1
    ex.settle()
    assert ex.readout.value == ex.readout_html(band_now=True) and "uuv-stale" not in ex.readout.value
    ex.sliders["kp"].value = 60.0                               # from code: at once
    assert ex.readout.value == ex.readout_html(band_now=True)


def test_data_range_ignores_non_finite_values_and_widens_a_constant():
    r = uv.plotting._data_range
    assert r([np.array([1.0, np.nan, 3.0]), np.array([np.inf, -2.0])]) == (-2.0, 3.0)
    assert r([np.array([np.nan, np.inf])]) is None and r([]) is None and r([np.array([])]) is None
    lo, hi = r([np.full(5, 4.0)])
    assert lo < 4.0 < hi and hi - lo == pytest.approx(0.4)
    assert r([np.array([2.0, 5.0])]) == (2.0, 5.0)


def test_the_band_of_a_batch_with_a_nan_sample_is_the_envelope_of_its_finite_values():
    """min/max with a fallback to nanmin/nanmax: a NaN in one corner's record does not blank the band."""
    nom = uv.VehicleParams()
    ctrl = uv.PID(nom)
    res = uv.simulate(ctrl, nom, t_final=2.0)
    band = uv.simulate(ctrl, nom.corners(0.2), t_final=2.0)
    band.p[3, 50] = np.nan
    f = uv.plotting.StepFigure(panels=("p",))
    f.update(res, band=band)
    xy = f.bands["p"][0].get_xy()
    k = band.p.shape[1]
    lo, hi = xy[:k, 1], xy[k:2 * k, 1][::-1]
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    np.testing.assert_array_equal(lo, np.nanmin(band.p, axis=0))
    np.testing.assert_array_equal(hi, np.nanmax(band.p, axis=0))
